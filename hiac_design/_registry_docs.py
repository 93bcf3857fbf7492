"""The docs' tables of the registries and of the modules, generated from the code.

Every block

    <!-- registry: NAME -->
    ...
    <!-- /registry -->

of a page is replaced by the table of the registry NAME (controllers, engines, exports, checks,
and the package's modules, from their docstrings) when the site is built
(docs/hooks/registries.py), and a test keeps the committed text equal to what is generated — so
a controller, an engine, an export or a check added to its registry is in the docs by the next
build, and in the committed pages by the next test run.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from ._lazy import load

__all__ = ["LAYERS", "TABLES", "modules_markdown", "render"]

TABLES = {"controllers": "hiac_design.controllers:markdown",
          "engines": "hiac_design.engines:markdown",
          "exports": "hiac_design.exports:markdown",
          "checks": "hiac_design.signoff.providers:markdown",
          "modules": "hiac_design._registry_docs:modules_markdown"}

# the package's folders, bottom layer first, as the module table groups them (a folder not
# named here is an error: a new folder says which layer it is)
LAYERS = {"": "the foundation, the configuration's objects and the design",
          "config": "configuration: TOML into parameter objects",
          "controllers": "the controllers, one class each",
          "stage1": "stage 1 — impedance iteration",
          "stage2": "stage 2 — optimal implementation",
          "stage2/implementation": "stage 2's implementation model",
          "robots": "robots in the loop",
          "signoff": "the sign-off",
          "cli": "the command line"}
_PACKAGE = Path(__file__).resolve().parent
_ROLE = re.compile(r":\w+:`~?\.?([^`]+)`")
_SENTENCE = re.compile(r"(?<=[.!?])\s+(?=[A-Z(`*])")
_BLOCK = re.compile(r"(<!-- registry: (?P<name>[a-z]+) -->\n)(?P<body>.*?)(<!-- /registry -->)",
                    re.S)


def _table(name: str) -> str:
    if name not in TABLES:
        raise ValueError(f"no registry {name!r}; the registries are {', '.join(TABLES)}")
    return load(TABLES[name])()


def _summary(path: Path) -> str:
    """The first sentence of a module's docstring, on one line (a module without one is an
    error: every module says what it holds)."""
    doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    if not doc:
        raise ValueError(f"{path.relative_to(_PACKAGE)} has no docstring; its first sentence "
                         "is its line of the docs' module table")
    first = " ".join(doc.split("\n\n")[0].split())
    first = _ROLE.sub(r"`\1`", _SENTENCE.split(first, maxsplit=1)[0])  # Sphinx roles: code
    return first.replace("``", "`").replace("|", "\\|")


def modules_markdown() -> str:
    """The package's modules, by layer, each with its docstring's first sentence."""
    rows = ["| module | what it holds |", "|---|---|"]
    by_folder: dict[str, list[Path]] = {}
    for path in sorted(_PACKAGE.rglob("*.py")):
        folder = path.parent.relative_to(_PACKAGE).as_posix().replace(".", "")
        if folder not in LAYERS:
            raise ValueError(f"the folder {folder!r} has no layer; add it to LAYERS")
        by_folder.setdefault(folder, []).append(path)
    for folder, title in LAYERS.items():
        rows.append(f"| **{title}** | |")
        for path in by_folder.get(folder, []):
            rows.append(f"| `{path.relative_to(_PACKAGE).as_posix()}` | {_summary(path)} |")
    return "\n".join(rows)


def render(text: str) -> str:
    """``text`` with every registry block's body replaced by its registry's table."""
    return _BLOCK.sub(lambda m: m.group(1) + _table(m.group("name")) + "\n" + m.group(4), text)
