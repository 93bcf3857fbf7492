"""The README's test command is the one .ci/run runs."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    cmd = ("python3 -m venv .venv && .venv/bin/pip install -e '.[test]' "
           "&& .venv/bin/python -m pytest")
    assert cmd in readme
    assert cmd in ci
