"""How to install an extra, said with what any package index serves.

The toolbox is installed from its checkout (``pip install -e '.[test]'``), so
``pip install 'hiac-design[robots]'`` names a distribution no index has. The packages an extra
needs are read from the installed distribution's own metadata (its ``Requires-Dist``), so the
hint is the same list ``pyproject.toml`` declares and cannot fall behind it.
"""

from __future__ import annotations

import re

__all__ = ["install_hint"]

DIST = "hiac-design"


def install_hint(extra: str) -> str:
    """``pip install 'pkg>=v' …`` for the packages of ``extra``, and the checkout's form.

    Examples
    --------
    >>> install_hint("cluster").split(" (")[0]
    "pip install 'dask[distributed]>=2023.1'"
    """
    import importlib.metadata  # 25 ms of email parsing: only when a hint is given

    try:
        reqs = importlib.metadata.requires(DIST) or []
    except importlib.metadata.PackageNotFoundError:
        reqs = []
    marker = re.compile(r"""extra\s*==\s*["']""" + re.escape(extra) + r"""["']""")
    pkgs = [r.split(";")[0].strip() for r in reqs if ";" in r and marker.search(r.split(";")[1])]
    checkout = f"the {extra} extra: pip install -e '.[{extra}]' in the toolbox's checkout"
    if not pkgs:
        return f"pip install -e '.[{extra}]' in the toolbox's checkout"
    return "pip install " + " ".join(f"'{p}'" for p in pkgs) + f" ({checkout})"
