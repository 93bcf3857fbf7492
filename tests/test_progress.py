"""Progress on stderr (hiac_design._progress): a bar on a terminal; in a log, plain lines —
none for a short wait, one every LOG_EVERY seconds for a long one — and nothing under
--quiet."""

from __future__ import annotations

from hiac_design import _progress


def test_in_a_log_a_bar_is_lines_not_carriage_returns(monkeypatch, capsys):
    monkeypatch.setattr(_progress, "LOG_EVERY", 0.0)  # every update is "long enough"
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    for _ in _progress.bar(range(3), desc="a wait", unit="step"):
        pass
    err = capsys.readouterr().err
    assert "\r" not in err and "a wait" in err
    assert all(line.startswith("a wait") for line in err.splitlines()), err
    assert "3/3" in err.splitlines()[-1]


def test_a_short_wait_in_a_log_writes_nothing_and_quiet_writes_nothing(monkeypatch, capsys):
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    for _ in _progress.bar(range(3), desc="a short wait"):
        pass
    assert capsys.readouterr().err == ""  # under LOG_EVERY (15 s): no line at all
    monkeypatch.setattr(_progress, "LOG_EVERY", 0.0)
    monkeypatch.setenv("TQDM_DISABLE", "1")  # what --quiet sets
    for _ in _progress.bar(range(3), desc="quiet"):
        pass
    assert capsys.readouterr().err == ""
