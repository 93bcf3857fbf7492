"""A ROS 2 parameter file read as ROS 2 reads it: rcl_yaml_param_parser's ``get_value``
(parse.c) against this module's own reference, which calls the C library's ``strtoll`` and
``strtod`` through ctypes, as parse.c does, with the bool words copied from parse.c.

The toolbox's reader (``hiac_design._files``) re-implements those C calls in Python (it must
run where no libc is at hand); here each string is typed by the real C functions, so a
difference of the two (hex, octal, overflow, underflow, ``inf``/``nan`` spellings, a partial
read) fails.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hiac_design._files import load_yaml, ros_scalar
from hiac_design.exceptions import ParameterError

_libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
_libc.strtod.restype = ctypes.c_double
_libc.strtod.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_char_p)]
_libc.strtoll.restype = ctypes.c_longlong
_libc.strtoll.argtypes = [ctypes.c_char_p, ctypes.POINTER(ctypes.c_char_p), ctypes.c_int]

# parse.c, get_value: the words it reads as a bool (unquoted), and its YAML spellings of
# inf and nan (it skips to the first letter and calls strtod, negating for a leading '-')
TRUE = ["Y", "y", "yes", "Yes", "YES", "true", "True", "TRUE", "on", "On", "ON"]
FALSE = ["N", "n", "no", "No", "NO", "false", "False", "FALSE", "off", "Off", "OFF"]
SPECIAL = [".nan", ".NaN", ".NAN", ".inf", ".Inf", ".INF", "+.inf", "+.Inf", "+.INF",
           "-.inf", "-.Inf", "-.INF"]


def _c_read(fn, value: str, *base):
    """``fn(value, &end, *base)``: its result where it read all of a non-empty ``value`` with
    errno 0 (parse.c's test), else None."""
    buf = ctypes.create_string_buffer(value.encode())
    end = ctypes.c_char_p()
    ctypes.set_errno(0)
    got = fn(buf, ctypes.byref(end), *base)
    errno = ctypes.get_errno()
    read = ctypes.cast(end, ctypes.c_void_p).value - ctypes.addressof(buf)
    return got if errno == 0 and value and read == len(value.encode()) and read > 0 else None


def ros_get_value(value: str):
    """parse.c's get_value for an unquoted, untagged scalar, through the C library."""
    if value in TRUE or value in FALSE:
        return value in TRUE
    i = _c_read(_libc.strtoll, value, 0)
    if i is not None:
        return int(i)
    if value in SPECIAL:
        d = _c_read(_libc.strtod, value.lstrip("+-."))
        return -d if value.startswith("-") else d
    d = _c_read(_libc.strtod, value)
    return value if d is None else float(d)


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return type(a) is type(b) and a == b


CASES = ["7", "-7", "+7", "7.0", "7.", ".7", "1e5", "1E-5", "1.0e300", "1e400", "-1e400",
         "1e-310", "4.9e-324", "0x1p-1074", "1e-400", "0e-999", "0", "-0", "00", "010", "08",
         "0x10", "0X1f", "0x", "0x1.8", "0x1.8p3", "0x1p", "1e", "1_000.0", "0o10", "0b1",
         "9223372036854775807", "9223372036854775808", "-9223372036854775809", "inf", "-inf",
         "Infinity", "INF", "nan", "NaN", "-nan", "nan(12)", "infinit", "abc", "~", "null",
         "y", "n", "Yes", "off", "tru", "1,0", "1.0.0", "--1", "+-1", ".", "e5", "5e+3",
         *TRUE, *FALSE, *SPECIAL]


@pytest.mark.parametrize("value", CASES)
def test_each_spelling_is_typed_as_ros_types_it(value):
    got, want = ros_scalar(value, quoted=False), ros_get_value(value)
    assert _same(got, want), (value, got, want)


@settings(max_examples=3000, deadline=None)
@given(st.text(alphabet="0123456789+-.eExXpPabcfinaty_ ", min_size=1, max_size=12))
def test_any_number_like_text_is_typed_as_the_c_library_reads_it(value):
    value = value.strip(" ")  # YAML strips a plain scalar's ends
    if value:
        got, want = ros_scalar(value, quoted=False), ros_get_value(value)
        assert _same(got, want), (value, got, want)


def test_a_file_is_typed_by_style_and_tag_as_ros_reads_it():
    """Quoted: a string; ``!!str``: a string (iron and later), ignored by humble; another
    tag ignored; keys are names; a merge key is a name."""
    text = ("n:\n  ros__parameters:\n    m: [7, 7.5, '7', \"8\", !!str 9, !!float 10, y]\n"
            "    1: x\n    <<: {a: 1}\n")
    rolling = load_yaml(text, parameter="p", name="f")["n"]["ros__parameters"]
    assert rolling["m"] == [7, 7.5, "7", "8", "9", 10, True]
    assert [type(v) for v in rolling["m"]] == [int, float, str, str, str, int, bool]
    assert rolling["1"] == "x" and rolling["<<"] == {"a": 1}
    humble = load_yaml(text, parameter="p", name="f", release="humble")["n"]["ros__parameters"]
    assert humble["m"][4] == 9 and type(humble["m"][4]) is int


def test_an_alias_is_refused_as_ros_refuses_it_naming_its_line():
    """parse_events: "Will not support aliasing"; refused before anything is expanded."""
    with pytest.raises(ParameterError, match=r"\*x, line 3") as e:
        load_yaml("a: &x [1.0]\nb:\n  c: *x\n", parameter="controller.parameters", name="f")
    assert e.value.parameter == "controller.parameters"
