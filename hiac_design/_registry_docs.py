"""The docs' lists of the registries, generated: every block

    <!-- registry: NAME -->
    ...
    <!-- /registry -->

of a page is replaced by the table of the registry NAME (controllers, engines, exports,
checks) when the site is built (docs/hooks/registries.py), and a test keeps the committed
text equal to what is generated — so a controller, an engine, an export or a check added to
its registry is in the docs by the next build, and in the committed pages by the next test run.
"""

from __future__ import annotations

import re

from ._lazy import load

__all__ = ["TABLES", "render"]

TABLES = {"controllers": "hiac_design.controllers:markdown",
          "engines": "hiac_design.engines:markdown",
          "exports": "hiac_design.exports:markdown",
          "checks": "hiac_design.signoff.providers:markdown"}
_BLOCK = re.compile(r"(<!-- registry: (?P<name>[a-z]+) -->\n)(?P<body>.*?)(<!-- /registry -->)",
                    re.S)


def _table(name: str) -> str:
    if name not in TABLES:
        raise ValueError(f"no registry {name!r}; the registries are {', '.join(TABLES)}")
    return load(TABLES[name])()


def render(text: str) -> str:
    """``text`` with every registry block's body replaced by its registry's table."""
    return _BLOCK.sub(lambda m: m.group(1) + _table(m.group("name")) + "\n" + m.group(4), text)
