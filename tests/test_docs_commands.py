"""Every command the README and the user guide show runs as they say.

Each ``hiac-design …`` line of their bash blocks is run (its ``-o`` folder moved into a
temporary directory): none is refused as invalid input or fails internally, each prints
something, and the claims the README makes about the default sign-off hold (it exits 1:
stability passes, performance fails).
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest

from hiac_design.cli import main

ROOT = Path(__file__).resolve().parents[1]
# the README and every page of docs/
SOURCES = (ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")))


def _commands() -> list[tuple[str, list[str], int | None]]:
    """Each ``hiac-design`` line of a bash block once: (page, argv, the exit status its
    comment states as "exit N", or None)."""
    out = []
    for src in SOURCES:
        for block in re.findall(r"```bash\n(.*?)```", src.read_text(), flags=re.S):
            for line in block.splitlines():
                comment = line.split("  #", 1)[1] if "  #" in line else ""
                stated = re.search(r"\bexit (\d)\b", comment)
                for part in line.split("  #")[0].split("&&"):
                    words = shlex.split(part.strip()) if part.strip() else []
                    if words and words[0].endswith("hiac-design") and \
                            words[1:] not in [c for _, c, _ in out]:
                        out.append((src.name, words[1:],
                                    int(stated.group(1)) if stated else None))
    return out


COMMANDS = _commands()


def test_the_docs_show_commands():
    print(f"{len(COMMANDS)} documented commands on {len(SOURCES)} pages, "
          f"{sum(e is not None for *_, e in COMMANDS)} with a stated exit status")
    assert len({tuple(c) for _, c, _ in COMMANDS}) >= 15
    assert {"signoff", "axis", "validate", "adp"} <= {c[0] for _, c, _ in COMMANDS}


@pytest.mark.parametrize(("source", "argv", "stated"), COMMANDS,
                         ids=[f"{s}:{' '.join(a)}" for s, a, _ in COMMANDS])
def test_a_documented_command_runs(source, argv, stated, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the docs' paths are relative to the repository
    argv = list(argv)
    if "-o" in argv:
        i = argv.index("-o") + 1
        argv[i] = str(tmp_path / Path(argv[i]).name)
    code = main([*argv, "--quiet"])
    out, err = capsys.readouterr()
    assert code in (0, 1), f"{' '.join(argv)}: exit {code}: {err}"
    if stated is not None:  # the page says what it exits with
        assert code == stated, f"{source}: {' '.join(argv)} exits {code}, the page says {stated}"
    assert out.strip(), argv
    if argv[0] == "signoff" and "-o" in argv:
        report = json.loads((Path(argv[argv.index("-o") + 1]) / "report.json").read_text())
        assert code == (0 if report["passed"] else 1)
        if len(argv) == 3:  # the embedded default: the README's account
            assert report["verdict"] == {"stability": "pass", "performance": "fail"}
