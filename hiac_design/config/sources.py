"""Where a configuration's sections and keys come from (``--explain``, a report's sources).

A file overlays the embedded default key by key; its optional sections are its own.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from .loader import _ABSENT, _OPTIONAL, _SECTIONS, Config, _default_dict

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = []


def section_sources(path: str | Path | None = None) -> dict[str, dict[str, Any]]:
    """Where every section of a configuration comes from (``--explain``).

    A file overlays the embedded default key by key: a section it leaves out, or a key it
    leaves out of a section, is the embedded default's. The optional sections (``[target]``,
    ``[robot]``, ``[log]``, ``[controller]``) are the file's or absent: a file without
    ``[target]`` runs the LQR-optimal target (27), not the embedded default's fixed one.

    Parameters
    ----------
    path : the TOML file (None: the embedded default itself).

    Returns
    -------
    dict
        section → {``source``: "file", "file and embedded default", "embedded default",
        "absent"; ``from_file``, ``from_default``: the keys of each; ``meaning``: what an
        absent section means}.
    """
    default = _default_dict()
    data = default if path is None else tomllib.loads(Path(path).read_text(encoding="utf-8"))
    out: dict[str, dict[str, Any]] = {}
    for name in _SECTIONS:
        given = data.get(name) if isinstance(data.get(name), dict) else None
        if name in _OPTIONAL:
            out[name] = ({"source": "file" if path else "embedded default",
                          "from_file": sorted(given), "from_default": []} if given is not None
                         else {"source": "absent", "from_file": [], "from_default": [],
                               "meaning": _ABSENT[name]})
            continue
        keys = sorted(default.get(name, {}))
        mine = sorted(given or {})
        rest = [k for k in keys if k not in mine]
        source = ("embedded default" if path is None or not mine else
                  "file" if not rest else "file and embedded default")
        out[name] = {"source": source, "from_file": mine if path else [],
                     "from_default": rest if path else keys}
    return out


def key_sources(cfg: Config, path: str | Path | None = None) -> dict[str, str]:
    """Where every key of ``cfg`` (read from ``path``) comes from (``--explain``): "file",
    "embedded default" (a key the file leaves out, the embedded default's), or "built-in"
    (neither writes it: the section's own default).

    Parameters
    ----------
    cfg : the configuration read from ``path``.
    path : the TOML file (None: the embedded default itself).

    Returns
    -------
    dict
        dotted key → its source, for every key of ``cfg.to_dict()``.
    """
    default = _default_dict()
    data = default if path is None else tomllib.loads(Path(path).read_text(encoding="utf-8"))
    out = {}
    for name, section in cfg.to_dict().items():
        mine = data.get(name) if isinstance(data.get(name), dict) else {}
        theirs = default.get(name, {}) if name not in _OPTIONAL else {}
        for key in section:
            out[f"{name}.{key}"] = ("file" if key in mine and path is not None else
                                    "embedded default" if key in mine or key in theirs
                                    else "built-in")
    return out
