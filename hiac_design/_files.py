"""Reading the files a user names (controller parameters, ``--base``): bounded, typed, named.

A path the toolbox reads must be a regular file (a FIFO would block forever, ``/dev/zero``
never ends), at most :data:`MAX_TEXT_BYTES`, and UTF-8 (a bad byte is named by its
position). YAML is composed first without expanding aliases: a document whose aliases
expand past :data:`MAX_YAML_NODES` nodes (an alias bomb) is refused before anything builds
it. Every refusal is a :class:`~hiac_design.exceptions.ParameterError` naming the key or flag
that gave the path.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from .exceptions import ParameterError

__all__ = []

MAX_TEXT_BYTES = 1 << 20   # 1 MiB: a controller's parameter file is a few kB
MAX_YAML_NODES = 100_000   # nodes of a YAML document with its aliases expanded


def read_text(path: str | os.PathLike, *, parameter: str, what: str = "file",
              limit: int = MAX_TEXT_BYTES) -> str:
    """The text of the regular file ``path`` (see the module notes)."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise ParameterError(f"{str(path)!r} cannot be read ({exc.strerror or exc}); give the "
                             f"{what}", parameter=parameter) from None
    if not stat.S_ISREG(st.st_mode):
        raise ParameterError(f"{str(path)!r} is not a regular file (a device, a pipe or a "
                             f"folder); give the {what}", parameter=parameter)
    if st.st_size > limit:
        raise ParameterError(f"{str(path)!r} holds {st.st_size} bytes, more than the "
                             f"{limit} a {what} may; give the {what}", parameter=parameter)
    try:
        with p.open("rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ParameterError(f"{str(path)!r} cannot be read ({exc.strerror or exc}); give the "
                             f"{what}", parameter=parameter) from None
    if len(data) > limit:  # it grew since stat
        raise ParameterError(f"{str(path)!r} is longer than {limit} bytes", parameter=parameter)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{str(path)!r} is not UTF-8 text (byte {exc.start}: "
                             f"{data[exc.start:exc.start + 1]!r}); save it as UTF-8",
                             parameter=parameter) from None


def _safe_loader():
    """PyYAML's safe loader, its C one (libyaml) where built: the same documents, ~10x faster."""
    import yaml

    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(text: str, *, parameter: str, name: str):
    """The YAML document ``text`` as Python values, composed once: refused (naming
    ``parameter``) where it is not YAML or its aliases expand past :data:`MAX_YAML_NODES`
    nodes, before anything expands it (``name``: the file, for the message)."""
    import yaml

    loader = _safe_loader()(text)
    try:
        root = loader.get_single_node()
        if root is not None:
            _check_size(root, parameter=parameter, name=name)
        return loader.construct_document(root) if root is not None else None
    except yaml.YAMLError as exc:
        raise ParameterError(f"{name!r} is not YAML ({exc.__class__.__name__}); give the "
                             "controller's parameter file", parameter=parameter) from None
    finally:
        loader.dispose()


def check_yaml(text: str, *, parameter: str, name: str) -> None:
    """Refuse a YAML document whose aliases expand past :data:`MAX_YAML_NODES` nodes, or
    that is not YAML, before anything expands it (``name``: the file, for the message)."""
    import yaml

    try:
        root = yaml.compose(text, Loader=_safe_loader())
    except yaml.YAMLError as exc:
        raise ParameterError(f"{name!r} is not YAML ({exc.__class__.__name__}); give the "
                             "controller's parameter file", parameter=parameter) from None
    if root is not None:
        _check_size(root, parameter=parameter, name=name)


def _check_size(root, *, parameter: str, name: str) -> None:
    """Refuse a composed document past :data:`MAX_YAML_NODES` nodes, aliases expanded."""
    import yaml

    sizes: dict[int, int] = {}

    def size(node) -> int:
        key = id(node)
        if key in sizes:  # a shared node (an alias): counted again, computed once
            return sizes[key]
        sizes[key] = 1  # a cycle counts once
        n = 1
        if isinstance(node, yaml.MappingNode):
            n += sum(size(k) + size(v) for k, v in node.value)
        elif isinstance(node, yaml.SequenceNode):
            n += sum(size(v) for v in node.value)
        sizes[key] = n
        if n > MAX_YAML_NODES:
            raise ParameterError(f"{name!r} expands to more than {MAX_YAML_NODES} YAML nodes "
                                 "through its aliases (an alias bomb?); write the values out",
                                 parameter=parameter)
        return n

    size(root)


def shared_with_others(text: str, node: str) -> bool:
    """Whether the ``ros__parameters`` of ``node`` share a YAML node (an anchor and its
    aliases) with anything outside them: changing one would change the other."""
    import yaml

    root = yaml.compose(text, Loader=_safe_loader())
    if not isinstance(root, yaml.MappingNode):
        return False
    mine = [i for i, (k, _) in enumerate(root.value)
            if str(k.value) == node or str(k.value).lstrip("/").split("/")[-1] == node]
    if not mine:
        return False

    def walk(n, into: set[int]) -> None:
        if id(n) in into:
            return
        into.add(id(n))
        children = ([x for kv in n.value for x in kv] if isinstance(n, yaml.MappingNode) else
                    list(n.value) if isinstance(n, yaml.SequenceNode) else [])
        for c in children:
            walk(c, into)

    inside: set[int] = set()
    walk(root.value[mine[0]][1], inside)
    outside: set[int] = set()
    for i, (k, v) in enumerate(root.value):  # every other node, through its own aliases
        if i not in mine:
            walk(k, outside)
            walk(v, outside)
    return bool(inside & outside)
