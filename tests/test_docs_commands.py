"""Every command the docs show runs as they say (the README's run in a fresh virtual
environment made by its own first command: tests/test_readme.py).

Each ``hiac-design …`` line of a fenced block of docs/*.md and docs/reference/*.md is run
(its ``-o`` folder moved into a temporary directory): none is refused as invalid input or
fails internally, each prints something, each exits as its comment states ("exit N"), and
every output a comment quotes in backticks (```J2 = 1.499e-06```) is in what it prints — the
numbers the docs quote beside a command are that command's.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest

from hiac_design.cli import main

ROOT = Path(__file__).resolve().parents[1]
# every page of docs/
SOURCES = (*sorted((ROOT / "docs").glob("*.md")),
           *sorted((ROOT / "docs" / "reference").glob("*.md")))


def _commands() -> list[tuple[str, list[str], int | None, tuple[str, ...]]]:
    """Each ``hiac-design`` line of a fenced block once: (page, argv, the exit status its
    comment states as "exit N" or None, the outputs its comment quotes in backticks)."""
    out = []
    for src in SOURCES:
        for block in re.findall(r"```[a-z]*\n(.*?)```", src.read_text(), flags=re.S):
            for line in block.splitlines():
                if not re.match(r"\s*(\S*/)?(python3 .*&& )?\S*hiac-design ", line):
                    continue  # a TOML, YAML or Python line, or prose
                comment = line.split("  #", 1)[1] if "  #" in line else ""
                stated = re.search(r"\bexit (\d)\b", comment)
                quoted = tuple(re.findall(r"`([^`]+)`", comment))
                for part in line.split("  #")[0].split("&&"):
                    words = shlex.split(part.strip()) if part.strip() else []
                    if words and words[0].endswith("hiac-design") and \
                            words[1:] not in [c for _, c, _, _ in out]:
                        out.append((src.name, words[1:],
                                    int(stated.group(1)) if stated else None, quoted))
    return out


COMMANDS = _commands()


def _readme() -> dict[tuple[str, ...], tuple[int | None, tuple[str, ...]]]:
    """The README's commands (argv → stated exit, quoted outputs): they run in a fresh
    virtual environment (tests/test_readme.py), not again here."""
    from .test_readme import readme_commands

    out = {}
    for line, stated, quoted in readme_commands():
        for part in line.split("&&"):
            words = shlex.split(part.strip())
            if words and words[0].endswith("hiac-design"):
                out[tuple(words[1:])] = (stated, quoted)
    return out


README = _readme()


def test_the_docs_show_commands():
    """Every documented command states its exit status and quotes what it prints (a number
    beside it, checked by the next test); the counts are printed."""
    print(f"{len(COMMANDS)} documented commands on {len(SOURCES)} pages, "
          f"{sum(e is not None for _, _, e, _ in COMMANDS)} with a stated exit status, "
          f"{sum(len(q) for *_, q in COMMANDS)} quoted outputs")
    assert len({tuple(c) for _, c, _, _ in COMMANDS}) >= 15
    assert {"signoff", "axis", "validate", "adp"} <= {c[1][0] for c in COMMANDS}
    unstated = [f"{s}: {' '.join(a)}" for s, a, e, _ in COMMANDS if e is None]
    assert not unstated, unstated
    unquoted = [f"{s}: {' '.join(a)}" for s, a, _, q in COMMANDS if not q]
    assert not unquoted, unquoted


def test_a_page_showing_a_readme_command_says_what_the_readme_says():
    """A page's command that the README also shows states the README's exit and quotes
    only what the README quotes (which tests/test_readme.py checks)."""
    for source, argv, stated, quoted in COMMANDS:
        if tuple(argv) in README:
            r_stated, r_quoted = README[tuple(argv)]
            assert stated == r_stated and set(quoted) <= set(r_quoted), (source, argv)


RUN = [c for c in COMMANDS if tuple(c[1]) not in README]


@pytest.mark.parametrize(("source", "argv", "stated", "quoted"), RUN,
                         ids=[f"{s}:{' '.join(a)}" for s, a, _, _ in RUN])
def test_a_documented_command_runs(source, argv, stated, quoted, tmp_path, capsys,
                                   monkeypatch, shared_command):
    monkeypatch.chdir(ROOT)  # the docs' paths are relative to the repository
    argv = list(argv)
    if argv[0] == "design" and "-o" in argv:  # a long design, which a test reads too: once
        i = argv.index("-o")
        code, out, folder = shared_command(argv[:i] + argv[i + 2:])
        argv[i + 1], err = str(folder), ""
    else:
        if "-o" in argv:
            i = argv.index("-o") + 1
            argv[i] = str(tmp_path / Path(argv[i]).name)
        code = main([*argv, "--quiet"])
        out, err = capsys.readouterr()
    assert code in (0, 1), f"{' '.join(argv)}: exit {code}: {err}"
    if stated is not None:  # the page says what it exits with
        assert code == stated, f"{source}: {' '.join(argv)} exits {code}, the page says {stated}"
    assert out.strip(), argv
    for q in quoted:  # a number quoted beside the command is the command's
        assert q in out, f"{source}: {' '.join(argv)} does not print {q!r}:\n{out[:2000]}"
    if argv[0] == "signoff" and "-o" in argv:
        report = json.loads((Path(argv[argv.index("-o") + 1]) / "report.json").read_text())
        assert code == (0 if report["passed"] else 1)
        if len(argv) == 3:  # the embedded default: as the README says
            assert report["verdict"] == {"stability": "pass", "performance": "fail"}
            # where each section came from: with no file, the embedded default or absent
            assert {s["source"] for s in report["sources"].values()} == {
                "embedded default", "absent"}
