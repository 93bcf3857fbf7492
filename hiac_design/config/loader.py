"""TOML configuration (docs/reference/configuration.md): load, validate, write, hash.

Sections map one-to-one to the method's parameter objects (:mod:`hiac_design.params`) and the
configuration's own settings (:mod:`.sections`, :mod:`.signoff`, :mod:`.robot`). Unknown
sections and keys are errors that give the key's dotted name. A section that is left out is
taken from the embedded default (the paper's Section 4 simulation), and so is a key left out
of a section, with one exception: ``[target]`` is optional, and without it the target is the
LQR-optimal one (27); when it is given, all four of its keys are required.
"""

from __future__ import annotations

import hashlib
import sys
from dataclasses import dataclass, fields
from dataclasses import replace as dataclasses_replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from .._validate import as_matrix, check_memory, samples_per
from ..exceptions import ConfigError, ParameterError, ShapeError
from ..params import (
    BOX_FIELDS,
    Adaptation,
    Environment,
    Exploration,
    InnerLoop,
    Reference,
    Target,
    UncertaintyBox,
)
from . import schema
from .controller import ControllerSettings
from .robot import RobotSettings
from .sections import (
    ComputeSettings,
    Cost,
    DesignSettings,
    DutyMapSettings,
    Implementation,
    LogSettings,
    Switching,
)
from .signoff import Signoff

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = []

_SECTIONS: dict[str, type] = {
    "environment": Environment,
    "adaptation": Adaptation,
    "target": Target,
    "inner_loop": InnerLoop,
    "switching": Switching,
    "implementation": Implementation,
    "reference": Reference,
    "cost": Cost,
    "duty_map": DutyMapSettings,
    "signoff": Signoff,
    "robot": RobotSettings,
    "log": LogSettings,
    "controller": ControllerSettings,
    "compute": ComputeSettings,
    "design": DesignSettings,
}
# sections that are absent unless given
_OPTIONAL = ("target", "robot", "log", "controller", "compute", "design")


def _keys(section: str) -> set[str]:
    """The keys of a section (its fields)."""
    return {f.name for f in fields(_SECTIONS[section])}


def config_key(name: str | None) -> str | None:
    """The dotted configuration key an engine argument ``name`` is filled from: the one
    section with a key of that name (an engine's argument *is* the key), else None.

    Examples
    --------
    >>> config_key("force_delay_samples"), config_key("horizon"), config_key("inertia")
    ('implementation.force_delay_samples', 'cost.horizon', None)
    """
    owners = [sec for sec in _SECTIONS if name in _keys(sec)]
    return f"{owners[0]}.{name}" if len(owners) == 1 else None


@dataclass(frozen=True, eq=False)
class Config:
    """A complete, validated HIAC configuration.

    ``target`` is ``None`` when the LQR-optimal target (27) is to be used.

    Parameters
    ----------
    environment : [environment].
    adaptation : [adaptation].
    target : [target], or None for the LQR-optimal target (27).
    inner_loop : [inner_loop].
    switching : [switching].
    implementation : [implementation].
    reference : [reference].
    cost : [cost].
    duty_map : [duty_map].
    signoff : [signoff].
    robot : [robot], or None: no robot in the loop.
    log : [log]: the topics of a ROS 2 bag, or None.
    controller : [controller]: the controller that is signed, or None (the paper's HIAC).
    compute : [compute]: where the cells run, or None (this process).
    design : [design]: what ``hiac-design design`` searches, or None (every tunable).
    """

    environment: Environment
    adaptation: Adaptation
    target: Target | None
    inner_loop: InnerLoop
    switching: Switching
    implementation: Implementation
    reference: Reference
    cost: Cost
    duty_map: DutyMapSettings
    signoff: Signoff
    robot: RobotSettings | None = None  # None: no robot in the loop
    log: LogSettings | None = None  # the topics of a ROS 2 bag (None: no [log] section)
    controller: ControllerSettings | None = None  # None: the paper's HIAC
    compute: ComputeSettings | None = None  # None: this process
    design: DesignSettings | None = None  # None: design searches every tunable parameter

    def __post_init__(self) -> None:
        n = self.environment.n
        for name in ("adaptation", "target", "inner_loop", "reference"):
            sec = getattr(self, name)
            if sec is not None and sec.n is not None and sec.n != n:
                raise ShapeError(
                    f"is {sec.n}-DOF but [environment] is {n}-DOF; give every section the "
                    "same number of degrees of freedom", parameter=name)
        for name in ("damping", "stiffness"):  # a negative spring or damper is not passive
            as_matrix(getattr(self.environment, name), name=f"environment.{name}",
                      definite="psd")
        Ht = self.environment.inertia + self.adaptation.virtual_inertia
        if np.linalg.eigvalsh(0.5 * (Ht + Ht.T)).min() <= 0:
            raise ParameterError(
                "H_t = H_m + H_d must be positive definite (19); increase the virtual inertia",
                parameter="adaptation.virtual_inertia")
        ts = self.implementation.sample_time
        samples_per(self.switching.period, ts, name="switching.period")
        samples_per(self.cost.horizon, ts, name="cost.horizon")
        # the delay line is part of every period map's state: a delay of thousands of samples
        # makes each of the N + 1 sample maps a matrix of that size, refused before any work
        d = self.implementation.force_delay_samples
        # the period's samples first: a period of 1e300 s is that key's fault, not the delay's
        check_memory(16.0 * (self.samples_per_period + 1) * 10 ** 2,
                     what=f"the period maps of {self.samples_per_period:.3g} samples per period",
                     parameter="switching.period")
        check_memory(16.0 * (self.samples_per_period + 1) * (d + 10) ** 2,
                     what=f"the period maps of a {d}-sample delay line",
                     parameter="implementation.force_delay_samples")

    @property
    def n(self) -> int:
        return self.environment.n

    @property
    def samples_per_period(self) -> int:
        """N = δ / t_s."""
        return samples_per(self.switching.period, self.implementation.sample_time,
                           name="switching.period")

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in fields(self):
            sec = getattr(self, f.name)
            if sec is not None:
                out[f.name] = schema.to_dict(sec)
        return out

    def to_toml(self) -> str:
        """The configuration as TOML text that :func:`parse_config` reads back."""
        return tomli_w.dumps(self.to_dict())

    def digest(self) -> str:
        """SHA-256 of the canonical TOML, for reports that must be reproducible; without
        ``[compute]`` and ``[design]``: where the cells ran and how gains were searched do
        not change what is signed."""
        what = {k: v for k, v in self.to_dict().items() if k not in ("compute", "design")}
        return hashlib.sha256(tomli_w.dumps(what).encode()).hexdigest()

    def replace(self, **sections: Any) -> Config:
        """A copy with some sections replaced (validated again)."""
        kw = {f.name: getattr(self, f.name) for f in fields(self)}
        kw.update(sections)
        return Config(**kw)

    def with_keys(self, keys: dict[str, Any]) -> Config:
        """A copy with some keys replaced, by their dotted names (a command's flags): the one
        override path. A section the configuration leaves out starts from its defaults;
        ``robot.kind`` naming another kind of robot starts from that kind's defaults.

        Examples
        --------
        >>> default_config().with_keys({"robot.kind": "two-link", "robot.engine": "native"}
        ...                            ).robot.engine
        'native'
        """
        changes: dict[str, dict[str, Any]] = {}
        for dotted, value in keys.items():
            section, _, key = dotted.partition(".")
            if section not in _SECTIONS or key not in _keys(section):
                raise ConfigError("is not a configuration key", parameter=dotted)
            changes.setdefault(section, {})[key] = value
        new = {}
        for section, ch in changes.items():
            base = getattr(self, section)
            if section == "robot" and (base is None or ch.get("kind", base.kind) != base.kind):
                base = RobotSettings(kind=ch.get("kind", "two-link"))
            new[section] = (_SECTIONS[section](**ch) if base is None
                            else dataclasses_replace(base, **ch))
        return self.replace(**new)


def _build_section(name: str, data: Any) -> Any:
    cls = _SECTIONS[name]
    if not isinstance(data, dict):
        raise ConfigError(f"must be a table [{name}], got {type(data).__name__}",
                          parameter=name)
    data = dict(data)
    if name == "duty_map":
        ds = data.pop("desired_stiffness", {})
        for key in data:
            raise ConfigError("is not a known key; the section takes desired_stiffness",
                              parameter=f"duty_map.{key}")
        if not isinstance(ds, dict):
            raise ConfigError("must be a table {start, stop, points}",
                              parameter="duty_map.desired_stiffness")
        allowed = {"start", "stop", "points"}
        for key in ds:
            if key not in allowed:
                raise ConfigError("is not a known key; use start, stop, points",
                                  parameter=f"duty_map.desired_stiffness.{key}")
        return schema.build(cls, ds, key=name)
    allowed = {("box" if f.name == "box_source" else f.name) for f in fields(cls)}
    if name == "signoff":  # the box's quantities are flat keys of [signoff]
        allowed = (allowed - {"uncertainty"}) | set(BOX_FIELDS)
    for key in data:
        if key not in allowed:
            raise ConfigError(
                f"is not a known key of [{name}]; known keys: {', '.join(sorted(allowed))}",
                parameter=f"{name}.{key}")
    if name == "adaptation" and "exploration" in data:
        ex = data["exploration"]
        if not isinstance(ex, dict):
            raise ConfigError("must be a table {amplitudes, frequencies}",
                              parameter="adaptation.exploration")
        for key in ex:
            if key not in ("amplitudes", "frequencies"):
                raise ConfigError("is not a known key; use amplitudes, frequencies",
                                  parameter=f"adaptation.exploration.{key}")
        try:
            data["exploration"] = schema.build(Exploration, ex, key="adaptation.exploration")
        except TypeError as exc:
            raise ConfigError("needs both amplitudes and frequencies",
                              parameter="adaptation.exploration") from exc
    if name == "signoff":
        if "box" in data:  # the TOML key of Signoff.box_source
            data["box_source"] = data.pop("box")
        data["uncertainty"] = schema.build(
            UncertaintyBox, {k: data.pop(k) for k in BOX_FIELDS if k in data}, key=name)
    try:
        return schema.build(cls, data, key=name)
    except TypeError as exc:
        missing = [f.name for f in fields(cls) if f.name not in data]
        raise ConfigError(f"is missing key(s): {', '.join(missing)}", parameter=name) from exc


def default_text() -> str:
    """The embedded default's TOML text (examples/default.toml), comments included."""
    return resources.files("hiac_design").joinpath("data/default.toml").read_text()


def _default_dict() -> dict[str, Any]:
    return tomllib.loads(default_text())


# n-DOF defaults. The embedded default is 1-DOF; for an n-DOF configuration a default that is
# a multiple of the identity extends to s·I_n, the 1-DOF adaptation experiment (K0, the
# exploration signal) is left out (Algorithm 1 is then not run), and a default that has no
# n-DOF meaning (the n x p reference maps) is left unset (None): it must be given, but only
# for the commands that use it (the engine that needs it names it then).
_SQUARE_KEYS = {"environment": ("inertia", "damping", "stiffness"),
                "adaptation": ("virtual_inertia", "Q1", "Q2", "R"),
                "inner_loop": ("Lp", "Lv")}
_ONE_DOF_ONLY = {"adaptation": ("K0", "exploration")}
_NEEDS_ROWS = {"adaptation": ("V",), "reference": ("V",)}


def _dof(data: dict[str, Any]) -> int:
    """The number of axes of a parsed configuration: its environment's (1 if not given)."""
    env = data.get("environment")
    if not isinstance(env, dict):
        return 1
    for key in ("inertia", "stiffness", "damping"):
        if key in env:
            a = np.asarray(env[key], dtype=object)
            return int(a.shape[0]) if a.ndim == 2 else 1
    return 1


def _defaults_for(default: dict[str, Any], data: dict[str, Any], n: int) -> dict[str, Any]:
    """The embedded default, made fit for an n-DOF configuration (see above)."""
    if n == 1:
        return default
    out = {name: dict(sec) for name, sec in default.items()}
    eye = np.eye(n)
    for name, keys in _SQUARE_KEYS.items():
        for key in keys:
            given = data.get(name, {}) if isinstance(data.get(name), dict) else {}
            if key in given and np.ndim(given[key]) == 0 and not isinstance(given[key], str):
                # a given scalar is the 1-DOF case: blame it, not the default beside it
                raise ConfigError(f"is a scalar (1-DOF) but the configuration is {n}-DOF "
                                  f"(from [environment]); give a matrix of {n} x {n}",
                                  parameter=f"{name}.{key}")
            if key in out.get(name, {}) and np.ndim(out[name][key]) == 0:
                out[name][key] = (float(out[name][key]) * eye).tolist()
    for name, keys in _ONE_DOF_ONLY.items():
        for key in keys:
            out.get(name, {}).pop(key, None)
    for name, keys in _NEEDS_ROWS.items():
        for key in keys:
            out.setdefault(name, {})[key] = None
    return out


def config_from_dict(data: dict[str, Any], *, fill_defaults: bool = True) -> Config:
    """Build a :class:`Config` from a parsed TOML mapping.

    Sections and keys left out are filled from the embedded default, except ``[target]``;
    for an n-DOF configuration the default is made n-DOF first (multiples of the identity
    extend, the 1-DOF adaptation experiment is left out, the n x p reference maps must be
    given), so no 1-DOF value leaks into it.

    Parameters
    ----------
    data : a parsed TOML mapping (section → table).
    fill_defaults : fill what is left out from the embedded default (False: everything must be
        given).

    Returns
    -------
    Config
        The validated configuration.
    """
    for name in data:
        if name not in _SECTIONS:
            raise ConfigError(
                f"is not a known section; known sections: {', '.join(_SECTIONS)}",
                parameter=name)
    default = _defaults_for(_default_dict(), data, _dof(data)) if fill_defaults else {}
    sections: dict[str, Any] = {}
    for name in _SECTIONS:
        given = data.get(name)
        if name in _OPTIONAL:
            sections[name] = None if given is None else _build_section(name, given)
            continue
        merged = dict(default.get(name, {}))
        if given is not None:
            if not isinstance(given, dict):
                raise ConfigError(f"must be a table [{name}]", parameter=name)
            merged.update(given)
        sections[name] = _build_section(name, merged)
    return Config(**sections)


# the keys that name a file: a relative path is the configuration file's folder's (as Cargo
# and pyproject read theirs), not the working folder's
PATH_KEYS = (("controller", "parameters"), ("robot", "path"))


def parse_config(text: str, *, folder: str | Path | None = None) -> Config:
    """Parse and validate TOML text.

    Parameters
    ----------
    text : TOML text.
    folder : the folder a relative path in it (:data:`PATH_KEYS`) is relative to (None: the
        working folder).

    Returns
    -------
    Config
        The validated configuration (sections left out: the embedded default).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"is not valid TOML: {exc}", parameter="config") from exc
    if folder is not None:
        for section, key in PATH_KEYS:
            v = data.get(section, {}).get(key) if isinstance(data.get(section), dict) else None
            if isinstance(v, str) and v and not Path(v).is_absolute():
                data[section][key] = str(Path(folder) / v)
    return config_from_dict(data)


def load_config(path: str | Path | None = None) -> Config:
    """Load a TOML file; ``None`` gives the embedded default.

    Parameters
    ----------
    path : a TOML file (None: the embedded default).

    Returns
    -------
    Config
        The validated configuration; every error names the dotted key.
    """
    if path is None:
        return default_config()
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p} is not UTF-8 text (byte {exc.start}); save it as UTF-8 TOML",
                          parameter="config") from exc
    except OSError as exc:
        raise ConfigError(f"cannot read {p}: {exc.strerror}; give an existing TOML file",
                          parameter="config") from exc
    return parse_config(text, folder=p.parent)


# what an optional section's absence means (said by --explain and the report's inputs)
_ABSENT = {"target": "the LQR-optimal target (27) of the environment",
           "robot": "no robot in the loop", "log": "no ROS 2 bag topics",
           "controller": "the paper's HIAC controller",
           "compute": "the cells run in this process",
           "design": "design searches every tunable parameter in its default bounds"}


def default_config() -> Config:
    """The embedded default: the paper's Section 4 simulation (medium environment).

    Returns
    -------
    Config
        The paper's Section 4 simulation, medium environment (examples/default.toml).
    """
    return config_from_dict(_default_dict(), fill_defaults=False)
