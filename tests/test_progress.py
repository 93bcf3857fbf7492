"""Progress on stderr (hiac_design._progress): a bar on a terminal; in a log, plain lines —
none for a short wait, one every LOG_EVERY seconds for a long one — and nothing under
--quiet."""

from __future__ import annotations

import pytest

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


def test_a_stage_of_two_seconds_gets_its_line_and_the_bar_its_end(monkeypatch, capsys):
    """In a log: a stage that lasted LOG_STAGE s or more is one line when it ends, a shorter
    one none; a bar that lasted that long says it is done, with its count; no carriage
    return anywhere."""
    monkeypatch.delenv("TQDM_DISABLE", raising=False)
    # the bar's own monotonic readings: built, started, then one per stage and one at close
    clock = iter([0.0, 0.0, 0.0, 0.5, 3.0, 3.1])
    monkeypatch.setattr(_progress, "LOG_STAGE", 2.0)
    import time

    monkeypatch.setattr(time, "monotonic", lambda: next(clock))
    b = _progress.bar(total=3, desc="sign-off", unit="stage")
    _progress.stage(b, "stage 1")   # t = 0
    b.update()
    _progress.stage(b, "stage 2")   # t = 0.5: stage 1 took 0.5 s, no line
    b.update()
    _progress.stage(b, "stage 3")   # t = 3.0: stage 2 took 2.5 s, its line
    b.update()
    b.close()                       # t = 3.1: stage 3 took 0.1 s, no line; the bar 3.1 s
    monkeypatch.undo()
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["sign-off: stage 2 (2 s)", "sign-off: done, 3/3 stage in 3 s"], lines


@pytest.mark.slow
@pytest.mark.parametrize("argv", [
    ["passivity"],
    ["validate", "--robot", "two-link"],
    ["signoff", "examples/panda.toml"]], ids=lambda a: a[0])
def test_a_long_command_in_a_log_says_each_stage_without_carriage_returns(argv, tmp_path,
                                                                          request):
    """stderr to a file, as a log or CI keeps it: not one carriage return; and, with every
    stage's line asked for (HIAC_DESIGN_LOG_STAGE=0, instead of only those of 2 s or more),
    each stage of the command has its line — the sign-off's every provider that applies to
    the Panda, passivity's port, validate's robot runs — and every bar its end. The Panda's
    sign-off is the run's one (conftest ``panda_signoff``, run just so)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    if argv[0] == "signoff":
        code, _, data = request.getfixturevalue("panda_signoff")
    else:
        log = tmp_path / "stderr.log"
        env = {**os.environ, "HIAC_DESIGN_LOG_STAGE": "0"}
        env.pop("TQDM_DISABLE", None)
        with log.open("wb") as fh:
            code = subprocess.run([sys.executable, "-m", "hiac_design.cli", *argv], cwd=root,
                                  env=env, stdout=subprocess.DEVNULL, stderr=fh).returncode
        data = log.read_bytes()
    text = data.decode()
    assert code in (0, 1), text
    assert b"\r" not in data and "Traceback" not in text, text
    lines = text.splitlines()
    assert any(": done, " in line for line in lines), text
    if argv[0] == "signoff":
        from hiac_design import load_config
        from hiac_design.signoff.providers import PROVIDERS

        cfg = load_config(root / "examples" / "panda.toml")
        for p in PROVIDERS:
            if p.covers in (None, "uncertainty box", "robot") or (
                    p.covers == "passivity" and cfg.signoff.passivity):
                assert any(line.startswith(f"sign-off: {p.stage} (") for line in lines), \
                    (p.stage, text)
    if argv[0] == "passivity":
        assert any("the port of each axis (" in line for line in lines), text
