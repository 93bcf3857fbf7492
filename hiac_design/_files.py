"""Reading the files a user names (controller parameters, ``--base``): bounded, typed, named.

A path the toolbox reads must be a regular file (a FIFO would block forever, ``/dev/zero``
never ends), at most :data:`MAX_TEXT_BYTES`, and UTF-8 (a bad byte is named by its
position). Every refusal is a :class:`~hiac_design.exceptions.ParameterError` naming the key
or flag that gave the path.

A ROS 2 parameter file is read as ROS 2 reads it (rcl_yaml_param_parser, ``parse.c``:
``get_value`` and ``parse_events``), not by YAML's own types:

- an alias (``*name``) is refused, as ROS refuses it ("Will not support aliasing"), so no
  alias bomb is ever expanded and no two nodes share a value;
- a quoted scalar is a string; so is one tagged ``!!str`` (iron and later; humble ignores
  the tag). Other tags are ignored;
- an unquoted scalar is a bool if it is one of ``Y y yes Yes YES true True TRUE on On ON``
  (or their ``N … OFF`` negations), else an integer if ``strtoll(s, 0)`` reads all of it
  without overflow (``0x10`` is 16, ``010`` is 8), else a double if ``strtod`` reads all of
  it without a range error (``1e5``, ``.5``, ``inf``, ``08``; ``.inf``/``.nan`` spelt as
  YAML spells them), else a string (``1_000.0``, ``1e400``, ``~``).

So ``mass: 7`` is an integer (the controller's ``double_array`` refuses it), ``1.0e300`` is a
double (YAML 1.1 would make it a string), ``y`` is true.
"""

from __future__ import annotations

import math
import os
import re
import stat
from fractions import Fraction
from functools import cache
from pathlib import Path

from .exceptions import ParameterError

__all__ = []

MAX_TEXT_BYTES = 1 << 20   # 1 MiB: a controller's parameter file is a few kB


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


# rcl_yaml_param_parser's scalar rules (parse.c, get_value), for an unquoted scalar
_TRUE = frozenset(("Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"))
_FALSE = frozenset(("N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off",
                    "OFF"))
_SPACE = "[ \t\n\v\f\r]*"  # what strtoll and strtod skip first (C's isspace)
_STRTOLL = re.compile(_SPACE + r"([+-]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
_STRTOD_DEC = re.compile(_SPACE + r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_STRTOD_HEX = re.compile(_SPACE + r"([+-]?)0[xX]([0-9a-fA-F]*)\.?([0-9a-fA-F]*)"
                         r"(?:[pP]([+-]?[0-9]+))?")
_STRTOD_WORD = re.compile(_SPACE + r"([+-]?)(inf|infinity|nan(?:\([0-9A-Za-z_]*\))?)",
                          re.IGNORECASE)
_YAML_SPECIAL = frozenset((".nan", ".NaN", ".NAN", ".inf", ".Inf", ".INF", "+.inf", "+.Inf",
                           "+.INF", "-.inf", "-.Inf", "-.INF"))
_TINY = 2.2250738585072014e-308  # the smallest normal double: below it strtod may say ERANGE


def _strtoll(s: str) -> int | None:
    """``strtoll(s, &end, 0)`` where it reads all of ``s`` with errno 0, else None."""
    m = _STRTOLL.fullmatch(s)
    if m is None:
        return None
    digits = m.group(2)
    v = int(digits, 16) if digits[:2] in ("0x", "0X") else \
        int(digits, 8) if digits.startswith("0") else int(digits)
    v = -v if m.group(1) == "-" else v
    return v if -(1 << 63) <= v < (1 << 63) else None  # ERANGE: not an integer


def _strtod(s: str) -> float | None:
    """``strtod(s, &end)`` (C locale, glibc) where it reads all of ``s`` with errno 0."""
    s = s.lstrip(" \t\n\v\f\r")
    if _STRTOD_DEC.fullmatch(s):
        v = float(s)
        mantissa = re.split("[eE]", s)[0]
    elif (h := _STRTOD_HEX.fullmatch(s)) and (h.group(2) or h.group(3)):
        try:
            v = float.fromhex(s)
        except OverflowError:
            return None
        mantissa = h.group(2) + h.group(3)
    elif w := _STRTOD_WORD.fullmatch(s):
        v = math.inf if w.group(2).lower().startswith("inf") else math.nan
        return -v if w.group(1) == "-" else v
    else:
        return None
    if math.isinf(v):
        return None  # ERANGE: overflow
    if abs(v) < _TINY and mantissa.strip("+-0.xX") and (v == 0.0 or Fraction(v) != _exact(s)):
        return None  # ERANGE: a non-zero number whose tiny result is inexact (glibc)
    return v


def _exact(s: str) -> Fraction:
    """The number ``s`` (decimal or hexadecimal, as :func:`_strtod` matched it) exactly."""
    h = _STRTOD_HEX.fullmatch(s)
    if h is None:
        return Fraction(s)
    sign, whole, frac, exp = h.groups()
    x = Fraction(int(whole + frac, 16)) * Fraction(2) ** (int(exp or 0) - 4 * len(frac))
    return -x if sign == "-" else x


def ros_scalar(value: str, *, quoted: bool, str_tag: bool = False) -> object:
    """One scalar as ROS 2's parameter parser types it (see the module notes)."""
    if quoted or str_tag:
        return value
    if value in _TRUE or value in _FALSE:
        return value in _TRUE
    if (i := _strtoll(value)) is not None:
        return i
    if value in _YAML_SPECIAL:
        v = math.nan if "nan" in value.lower() else math.inf
        return -v if value.startswith("-") else v
    if (d := _strtod(value)) is not None:
        return d
    return value


@cache
def _ros_loader(release: str):
    """A YAML loader (libyaml's parser where built) that types scalars as ROS 2 does."""
    import yaml

    class Resolver(yaml.resolver.BaseResolver):
        def resolve(self, kind, value, implicit):
            if kind is yaml.ScalarNode and implicit[0]:
                return "!ros-plain"  # unquoted, untagged: typed by ROS's rules
            return super().resolve(kind, value, implicit)

    class Constructor(yaml.constructor.SafeConstructor):
        def construct_mapping(self, node, deep=False):
            # keys are names in ROS (parse_key); no merge keys (`<<` is a name)
            out = {}
            for k, v in node.value:
                if not isinstance(k, yaml.ScalarNode):
                    raise yaml.constructor.ConstructorError(
                        None, None, "a key that is not a name", k.start_mark)
                out[k.value] = self.construct_object(v, deep=deep)
            return out

        def construct_scalar_ros(self, node):
            str_tag = node.tag == "tag:yaml.org,2002:str" and release != "humble"
            return ros_scalar(node.value, quoted=node.style in ("'", '"'), str_tag=str_tag)

        def construct_other(self, node):  # ROS ignores a tag (bar !!str)
            if isinstance(node, yaml.ScalarNode):
                return self.construct_scalar_ros(node)
            if isinstance(node, yaml.SequenceNode):
                return [self.construct_object(v, deep=True) for v in node.value]
            return self.construct_mapping(node, deep=True)

    Constructor.add_constructor("!ros-plain", Constructor.construct_scalar_ros)
    Constructor.add_constructor("tag:yaml.org,2002:str", Constructor.construct_scalar_ros)
    for t in ("null", "bool", "int", "float", "binary", "timestamp", "omap", "pairs", "set"):
        Constructor.add_constructor(f"tag:yaml.org,2002:{t}", Constructor.construct_other)
    Constructor.add_multi_constructor("", lambda c, _suffix, node: c.construct_other(node))
    try:
        from yaml.cyaml import CParser
    except ImportError:  # PyYAML built without libyaml: its own parser, the same documents
        CParser = None
    parser = CParser

    class Loader(*((parser,) if parser else (yaml.reader.Reader, yaml.scanner.Scanner,
                                             yaml.parser.Parser, yaml.composer.Composer)),
                 Constructor, Resolver):
        def __init__(self, stream):
            if parser:
                parser.__init__(self, stream)
            else:
                yaml.reader.Reader.__init__(self, stream)
                yaml.scanner.Scanner.__init__(self)
                yaml.parser.Parser.__init__(self)
                yaml.composer.Composer.__init__(self)
            Constructor.__init__(self)
            Resolver.__init__(self)

    return Loader


def load_yaml(text: str, *, parameter: str, name: str, release: str = "rolling"):
    """The ROS 2 parameter file ``text`` as ROS 2 reads it (see the module notes): refused,
    naming ``parameter`` (``name``: the file, for the message), where it is not YAML or
    uses an alias; nothing is expanded before that is known."""
    import yaml

    loader_class = _ros_loader(release)
    try:
        for event in yaml.parse(text, Loader=loader_class):
            if isinstance(event, yaml.AliasEvent):
                raise ParameterError(
                    f"{name!r} uses a YAML alias (*{event.anchor}, line "
                    f"{event.start_mark.line + 1}) of an anchor: ROS 2's parameter parser "
                    "refuses aliases (\"Will not support aliasing\"), so the controller "
                    "could not load it; write the values out", parameter=parameter)
        loader = loader_class(text)
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        raise ParameterError(f"{name!r} is not YAML ({exc.__class__.__name__}); give the "
                             "controller's parameter file", parameter=parameter) from None
