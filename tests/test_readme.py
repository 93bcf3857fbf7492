"""The README's commands, as a newcomer runs them.

The README's test command is the one .ci/run runs. Every other command of the README's fenced
blocks runs in a fresh virtual environment made by the README's own first command, in a copy
of the checkout: the one command that installs and runs the main job must install what every
command of the list needs (the robots, the cluster), and each command exits and prints as its
comment says.
"""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEST_COMMAND = ("python3 -m venv .venv && .venv/bin/pip install -e '.[test]' "
                "&& .venv/bin/python -m pytest")
# what a checkout's copy leaves out: environments, caches and outputs, none tracked
NOT_COPIED = shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.egg-info", "build",
                                    "dist", ".hypothesis", ".pytest_cache", ".ruff_cache",
                                    "site", "signoff-report", "design", "design-admittance",
                                    "out", "signoff-optimal", "ros2-admittance-report")


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert TEST_COMMAND in readme
    assert TEST_COMMAND in ci


def readme_commands() -> list[tuple[str, int | None, tuple[str, ...]]]:
    """Each shell line of the README's fenced blocks that installs or runs the toolbox, but
    the test command (CI's first step, verbatim): (the line without its comment, the exit
    status its comment states, the outputs it quotes in backticks)."""
    text = (ROOT / "README.md").read_text()
    out = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.splitlines():
            command, _, comment = line.partition("  #")
            if "hiac-design" not in command or TEST_COMMAND in command:
                continue
            stated = re.search(r"\bexit (\d)\b", comment)
            out.append((command.strip(), int(stated.group(1)) if stated else None,
                        tuple(re.findall(r"`([^`]+)`", comment))))
    return out


def test_the_readme_lists_its_commands_with_what_they_print():
    commands = readme_commands()
    assert commands[0][0].startswith("python3 -m venv .venv && .venv/bin/pip install . &&")
    assert len(commands) >= 15
    assert all(stated is not None and quoted for _, stated, quoted in commands), commands


@pytest.mark.slow
def test_every_readme_command_runs_in_a_fresh_venv_made_by_the_readme(tmp_path):
    """The README's first command, verbatim, in a copy of the checkout (a fresh virtual
    environment, ``pip install .`` from the package index), then every other command of the
    README with that environment's ``hiac-design`` first on the PATH: each exits as stated and
    prints what it quotes; the default's report says what the README says of it."""
    if shutil.which("python3") is None:
        pytest.fail("python3 is not on the PATH: the README's first command needs it")
    copy = tmp_path / "checkout"
    shutil.copytree(ROOT, copy, ignore=NOT_COPIED)
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PATH"] = f"{copy / '.venv' / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    failures, ran = [], []
    for command, stated, quoted in readme_commands():
        r = subprocess.run(["bash", "-c", command], cwd=copy, env=env, capture_output=True,
                           text=True, timeout=1200)
        ran.append(f"exit {r.returncode}: {command}")
        if command.startswith("python3 -m venv"):  # the install itself must have worked
            assert (copy / ".venv" / "bin" / "hiac-design").exists(), r.stderr[-3000:]
            where = subprocess.run([str(copy / ".venv" / "bin" / "python"), "-c",
                                    "import hiac_design; print(hiac_design.__file__)"],
                                   capture_output=True, text=True, env=env, cwd=tmp_path)
            # installed into the fresh environment, not this one's editable checkout
            assert str(copy / ".venv") in where.stdout, (where.stdout, where.stderr)
        if r.returncode not in (0, 1) or (stated is not None and r.returncode != stated):
            failures.append(f"{command}: exit {r.returncode}, the README says {stated}: "
                            f"{r.stderr.strip()[-500:]}")
        failures += [f"{command}: does not print {q!r}" for q in quoted if q not in r.stdout]
    print("\n".join(ran), file=sys.stderr)
    assert not failures, "\n".join(failures)
    report = json.loads((copy / "signoff-report" / "report.json").read_text())
    assert report["verdict"] == {"stability": "pass", "performance": "fail"}
    assert {s["source"] for s in report["sources"].values()} == {"embedded default", "absent"}
