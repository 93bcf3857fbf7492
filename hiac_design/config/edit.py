"""A change to a configuration file, as TOML lines and applied to the file's text.

A remedy of the sign-off (and a design) names a change as ``(dotted key, value)`` pairs:
``("switching.duty_cycle", 0.4)`` sets a key, ``("target", None)`` removes a key or a whole
section. :func:`toml_lines` writes the lines a user pastes; :func:`apply_change` makes the
change in the file's own text with tomlkit, so its comments, order and every key the change
does not name stay as they were (a box quantity it does not mention is never dropped).
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = []  # apply_change and toml_lines: listed by hiac_design.config


def _pairs(change) -> list[tuple[str, object]]:
    items = change.items() if isinstance(change, dict) else change
    out = []
    for key, value in items:
        if not isinstance(key, str) or not key or any(not p for p in key.split(".")):
            raise ValueError(f"a change's key must be a dotted TOML key, got {key!r}")
        out.append((key, value))
    return out


def _value(value) -> str:
    """One key's value on one line as TOML writes it (floats to the last digit: the lines
    are exact); an array inline."""
    import tomli_w

    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def toml_lines(change: Iterable | dict) -> str:
    """The TOML lines that make ``change``: each section's keys under its header, and a
    ``# delete …`` line for what is removed. Empty for no change."""
    sections: dict[str, list[str]] = {}
    for key, value in _pairs(change):
        section, _, name = key.rpartition(".")
        if value is None:
            what = f"[{key}]" if not section else f"{name} from [{section}]"
            sections.setdefault("", []).append(f"# delete {what}")
        else:
            sections.setdefault(section, []).append(f"{name} = {_value(value)}")
    out = list(sections.pop("", []))
    for section, lines in sections.items():
        out += [f"[{section}]", *lines]
    return "\n".join(out)


def apply_change(text: str, change: Iterable | dict) -> str:
    """``text`` (a TOML file) with ``change`` made: keys set (their section added where it
    is missing), keys or sections removed; everything else, comments included, kept."""
    import tomlkit

    doc = tomlkit.parse(text)
    for key, value in _pairs(change):
        *path, name = key.split(".")
        table = doc
        for part in path:
            if part not in table:
                if value is None:
                    break  # removing what is not there: nothing to do
                table[part] = tomlkit.table()
            table = table[part]
        else:
            if value is None:
                if name in table:
                    del table[name]
            else:
                table[name] = value
    return tomlkit.dumps(doc)
