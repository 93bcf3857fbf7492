"""A fuzzer over the controller files the toolbox reads: ``[controller] parameters`` (a
ros2_controllers parameter file whose gains are signed) and ``export --base`` (the file whose
signed keys are changed).

10 000 mutations of ros2_controllers' own test file (examples/my_controllers.yaml), seeded:
a byte flipped or a Latin-1 byte, a line deleted, duplicated or cut, its indentation moved, a
number replaced (NaN, inf, 1e300, −1, 0, an integer, a bool, text, a list, a map), a YAML
anchor and alias, a truncation. What must hold for every one:

- the reader raises nothing but the toolbox's own error, naming ``controller.parameters``
  (exit 2 on the command line): never another exception (exit 3);
- where it reads the file, the gains it signs are the file's as ROS 2 reads it: libyaml's
  events (the parser ROS 2's rcl_yaml_param_parser is built on) typed here by parse.c's
  rules through the C library's own strtoll and strtod (tests/test_ros_yaml.py), an alias
  refused as parse.c refuses it, without the toolbox's reader, its flattening, its type
  rules or its rule (M, ζ and K of the task axis, and D = 2 ζ √(M K)): no wrong number is
  signed.

400 of them also go through ``export --base`` (its writer, with one real sign-off's gains):
each is changed, its signed keys the signed gains, or refused naming ``--base``.
"""

from __future__ import annotations

import dataclasses
import math
import random
from pathlib import Path

import pytest
import yaml

from hiac_design import load_config, parse_config
from hiac_design.exceptions import HiacError

from .test_ros_yaml import ros_get_value

ROOT = Path(__file__).resolve().parents[1]
BASE = (ROOT / "examples" / "my_controllers.yaml").read_text()
NODE = "load_admittance_controller"
MUTATIONS = 10_000
TOKENS = ("nan", ".nan", ".inf", "-.inf", "1.0e300", "-1.0", "0.0", "7", "true", "abc", "[]",
          "[1.0, 2.0]", "{}", "~", "'5.5'", "0x10", "1_000.0", "&a 5.5", "*a", "!!str 5.5",
          "1e2", "5.", ".5", "0x1.8p3", "08", "1e400", "y", "!!float 5", "\"5.5\"")


def _mutate(text: str, rng: random.Random) -> str:
    lines = text.split("\n")
    kind = rng.randrange(9)
    i = rng.randrange(len(lines))
    if kind == 0:  # a byte flipped, as text
        b = bytearray(text.encode())
        j = rng.randrange(len(b))
        b[j] = rng.randrange(256)
        return b.decode("latin-1")
    if kind == 1:
        del lines[i]
    elif kind == 2:
        lines.insert(i, lines[i])
    elif kind == 3:
        lines[i] = lines[i][:rng.randrange(len(lines[i]) + 1)]
    elif kind == 4:
        lines[i] = " " * rng.randrange(1, 4) + lines[i] if rng.random() < 0.5 else \
            lines[i].lstrip()
    elif kind in (5, 6):  # a number replaced where there is one
        nums = [k for k, line in enumerate(lines) if line.strip().startswith("- ")
                and line.strip()[2:3].isdigit()] or [i]
        k = rng.choice(nums)
        head = lines[k].split("- ")[0]
        lines[k] = f"{head}- {rng.choice(TOKENS)}"
    elif kind == 7:  # an anchor on one value, its alias on another
        nums = [k for k, line in enumerate(lines) if line.strip().startswith("- ")]
        a, b = rng.sample(nums, 2)
        lines[a] = lines[a].replace("- ", "- &x ", 1)
        lines[b] = lines[b].split("- ")[0] + "- *x"
    else:
        return text[:rng.randrange(len(text))]
    return "\n".join(lines)


def _ros_tree(text: str):
    """The file as ROS 2 reads it, from libyaml's events: scalars typed by parse.c's rules
    (the C library's strtoll and strtod), quoted ones and ``!!str`` strings, an alias an
    error (None)."""
    events = iter(yaml.parse(text, Loader=yaml.CSafeLoader))

    def value(ev):
        if isinstance(ev, yaml.AliasEvent):
            raise ValueError("alias")
        if isinstance(ev, yaml.ScalarEvent):
            if ev.style in ("'", '"') or ev.tag == "tag:yaml.org,2002:str":
                return ev.value
            return ros_get_value(ev.value)
        if isinstance(ev, yaml.SequenceStartEvent):
            out = []
            while not isinstance(ev := next(events), yaml.SequenceEndEvent):
                out.append(value(ev))
            return out
        if isinstance(ev, yaml.MappingStartEvent):
            out = {}
            while not isinstance(ev := next(events), yaml.MappingEndEvent):
                if not isinstance(ev, yaml.ScalarEvent):
                    raise ValueError("a key that is not a name")
                out[ev.value] = value(next(events))
            return out
        raise ValueError(type(ev).__name__)

    for ev in events:
        if isinstance(ev, yaml.DocumentStartEvent):
            return value(next(events))
    return None


def _expected(text: str):
    """The task axis' (M, D, K) as ROS 2 reads the file, or None where it is no valid
    double array of six positive (K: non-negative) finite numbers."""
    try:
        tree = _ros_tree(text)
        adm = tree[NODE]["ros__parameters"]["admittance"]
        vals = [adm[k] for k in ("mass", "damping_ratio", "stiffness")]
    except Exception:
        return None
    if not all(isinstance(v, list) and len(v) == 6 and all(
            type(x) is float for x in v) for v in vals):
        return None
    M, z, K = (v[0] for v in vals)
    if not all(math.isfinite(x) for x in (M, z, K)) or M <= 0 or z <= 0 or K < 0:
        return None
    return M, 2.0 * z * math.sqrt(M * K), K


def _config(path: Path) -> str:
    head = f'[controller]\nparameters = "{path}"\nnode = "{NODE}"\n'
    return (ROOT / "examples" / "ros2_admittance.toml").read_text().replace(
        "[controller]\n", head, 1)


def _read(controller):
    """The [controller] section read again (its file validated where it is built, as
    load_config does) and the task axis' rule taken from it."""
    return dataclasses.replace(controller).rule("x")["gains"]


def test_ten_thousand_mutated_controller_files_are_read_or_refused_by_their_key(tmp_path):
    rng = random.Random(20261224)
    path = tmp_path / "ctrl.yaml"
    path.write_text(BASE)
    controller = parse_config(_config(path)).controller  # the clean file is read
    assert _read(controller)["inertia"] == 5.5
    seen = {"read": 0, "refused": 0}
    for n in range(MUTATIONS):
        text = _mutate(BASE, rng)
        path.write_bytes(text.encode("latin-1", errors="replace") if rng.random() < 0.05
                         else text.encode("utf-8", errors="surrogateescape"))
        raw = path.read_bytes()
        try:
            gains = _read(controller)
        except HiacError as exc:
            blamed = exc.parameter
        except Exception as exc:  # anything else is an internal error: the case is shown
            pytest.fail(f"mutation {n}: {type(exc).__name__}: {exc}\n{text}")
        else:
            blamed = None
        if blamed is not None:
            assert blamed in ("controller.parameters", "controller.node"), (n, blamed)
            seen["refused"] += 1
            continue
        seen["read"] += 1
        try:
            want = _expected(raw.decode("utf-8"))
        except UnicodeDecodeError:
            want = None
        assert want is not None, (n, "read a file ROS 2 does not read as six doubles", text)
        got = (gains["inertia"], gains["damping"], gains["stiffness"])
        assert got == pytest.approx(want, rel=1e-12, abs=0.0), (n, got, want)
    # not vacuous: both outcomes occur many times
    assert seen["read"] > 1000 and seen["refused"] > 1000, seen


def test_mutated_base_files_are_changed_or_refused_by_the_flag(tmp_path):
    """``export --to ros2-admittance --base`` of 400 mutated files, with the gains of one
    real sign-off (examples/ros2_admittance.toml): the writer changes the file or refuses
    it naming --base, never another exception; a file it writes parses, and carries the
    signed M, D/(2√(MK)) and K on the task axis."""
    from hiac_design.signoff import run_signoff
    from hiac_design.signoff.controllers import export_file

    report = run_signoff(load_config(ROOT / "examples" / "ros2_admittance.toml"))
    signed, ctx = report.signed_gains, report.controller
    j = "xyz".index(ctx["axes"][0])  # the task axis ("z" without a robot)
    rng = random.Random(7)
    base = tmp_path / "base.yaml"
    seen = {"written": 0, "refused": 0}
    for n in range(400):
        text = _mutate(BASE, rng)
        base.write_text(text, encoding="utf-8", errors="surrogateescape")
        try:
            out = export_file("ros2-admittance", signed, ctx, base=str(base), node_name=NODE)
        except HiacError as exc:
            blamed = exc.parameter
        except Exception as exc:
            pytest.fail(f"mutation {n}: {type(exc).__name__}: {exc}\n{text}")
        else:
            blamed = None
        if blamed is not None:
            assert blamed == "--base", (n, blamed)
            seen["refused"] += 1
            continue
        seen["written"] += 1
        adm = yaml.load(out, Loader=yaml.CSafeLoader)[NODE]["ros__parameters"]["admittance"]
        M, z, K = (float(adm[k][j]) for k in ("mass", "damping_ratio", "stiffness"))
        assert (signed["inertia"], signed["stiffness"]) == (M, K), n
        assert 2.0 * z * math.sqrt(M * K) == pytest.approx(signed["damping"], rel=1e-6), n
    assert seen["written"] > 40 and seen["refused"] > 40, seen
