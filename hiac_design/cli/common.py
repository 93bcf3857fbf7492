"""What every command of the command line shares: exit codes, output, the resolved design."""

from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Any

import numpy as np

from .._json import to_jsonable
from ..config import Config
from ..exceptions import ParameterError

__all__ = ["EXIT_FAILED", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_INVALID", "EXIT_OK"]

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_INTERRUPTED = 130  # Ctrl-C: the shells' 128 + SIGINT


def _emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    if args.json:
        sys.stdout.write(json.dumps(to_jsonable(payload)) + "\n")
    else:
        sys.stdout.write(text.rstrip() + "\n" + _idealised(payload))


def _idealised(payload: dict[str, Any]) -> str:
    """A line naming the measurements read as exact samples, where the implementation model's
    numbers were printed (an idealisation the user must know of)."""
    conv = payload.get("conventions")
    ideal = conv.get("idealised") if isinstance(conv, dict) else None
    if not ideal:
        return ""
    what = " and ".join(k.split("_")[0] for k in ideal)
    keys = ", ".join(f"[implementation] {k}" for k in ideal)
    return (f"measurements: the {what} read as exact samples, an idealisation ({keys}: "
            f"docs/models.md)\n")


def _fmt(a: np.ndarray) -> str:
    """A number as a number (a 1-DOF gain is a 1 x 1 matrix), a matrix as a matrix."""
    a = np.asarray(a)
    if a.size == 1:
        return f"{float(a.reshape(-1)[0]):.6g}"
    # + 0.0: a zero entry computed as −0.0 (an off-diagonal of an n-DOF target) prints as 0
    return np.array2string(np.asarray(a, dtype=float) + 0.0, precision=6, suppress_small=False)


def target_keys(args: argparse.Namespace, design) -> tuple[dict[str, Any], str]:
    """Which target ran and where it came from (every command that runs one says so): the
    JSON block ``target`` and one line of text."""
    cfg = design.config
    c = design.controller
    if c.parameters is not None and design.controller_rule["gains"] is not None:
        source = f"the controller file {c.parameters} (node {c.node or 'admittance_controller'})"
    elif cfg.target is not None:
        where = getattr(args, "config", None)
        source = f"[target] of {where}" if where else "[target] of the embedded default"
    else:
        ke = ", ".join(f"{k:g}" for k in np.diag(cfg.environment.stiffness))
        source = f"LQR-optimal (27) for k_e = {ke} N/m (no [target] given)"
    t = design.target
    values = {k: (float(np.asarray(getattr(t, k)).reshape(-1)[0]) if design.n == 1
                  else np.asarray(getattr(t, k)).tolist())
              for k in ("inertia", "damping", "stiffness", "reference_stiffness")}
    line = (f"target: {source}: H_d = {_fmt(t.inertia)}, C_d = {_fmt(t.damping)}, "
            f"K_d = {_fmt(t.stiffness)}, K'_d = {_fmt(t.reference_stiffness)}")
    return {"target": {"source": source, **values}}, line


def _design(cfg: Config, **overrides):
    """The one resolved design of a command (:func:`hiac_design.design.resolve`)."""
    from ..design import resolve

    return resolve(cfg, **overrides)


def _bars() -> bool:
    """Progress on stderr, not under ``--quiet`` (it sets TQDM_DISABLE): a bar on a
    terminal, a line every so often in a log (:mod:`hiac_design._progress`)."""
    return not os.environ.get("TQDM_DISABLE")


def compute_of(args: argparse.Namespace, cfg: Config):
    """Where the command's cells run: ``--scheduler``, ``--workers``, ``--chunk-size``, each
    over its ``[compute]`` key (the flag wins)."""
    from ..compute import Compute

    names = ("scheduler", "workers", "chunk_size")
    flags = {n: getattr(args, n, None) for n in names}
    keys = {n: getattr(cfg.compute, n, None) for n in names}  # no [compute]: all None
    c = Compute(**{n: keys[n] if flags[n] is None else flags[n] for n in names})
    if flags["workers"] is not None and c.scheduler != "local":  # it would be ignored
        raise ParameterError("sets the processes of a local cluster, and this run has none: "
                             "add --scheduler local (a remote scheduler has its own workers)",
                             parameter="--workers")
    return c


def _check_alpha(alpha: float | None) -> None:
    """``--alpha`` in [0, 1], blamed on the flag (not on the file's duty cycle)."""
    if alpha is not None and not (np.isfinite(alpha) and 0.0 <= alpha <= 1.0):
        raise ParameterError(f"must lie in [0, 1], got {alpha:g}", parameter="--alpha")


# A flag replaces the configuration key it overrides: an error about the key's value is then
# about the flag's (``--approach 1e9,0.05`` is not ``robot.start``'s fault, nor the file's).
FLAG_KEYS = {"robot.approach": "approach", "robot.engine": "engine",
             "environment.contact": "contact", "switching.duty_cycle": "alpha",
             "signoff.environment_stiffness": "environment_stiffness",
             "cost.horizon": "horizon"}


def explain(args: argparse.Namespace, cfg: Config) -> int:
    """``--explain``: each section's source (the file, the file and the embedded default key
    by key, the embedded default, or absent and what that means) and the target the command
    would run; nothing else is computed."""
    from ..config import key_sources, section_sources

    sources = section_sources(args.config)
    tkeys, line = target_keys(args, _design(cfg))
    where = args.config or "the embedded default (no file given)"
    values = {f"{s}.{k}": v for s, sec in cfg.to_dict().items() for k, v in sec.items()}
    keys = []
    for key, source in key_sources(cfg, args.config).items():
        flag, value = FLAG_KEYS.get(key), values[key]
        if flag is not None and getattr(args, flag, None) is not None:  # the flag wins
            source = f"--{flag.replace('_', '-')} (over the {source}'s {value!r})"
            value = getattr(args, flag)
        keys.append({"key": key, "value": value, "source": source})
    rows = []
    for name, s in sources.items():
        if s["source"] == "absent":
            rows.append(f"  [{name}]: absent: {s['meaning']}")
            continue
        rows.append(f"  [{name}]: the file ({', '.join(s['from_file'])}); the embedded default "
                    f"({', '.join(s['from_default'])})"
                    if s["source"] == "file and embedded default" else
                    f"  [{name}]: {s['source']}")
        for k in keys:  # key by key: its value and where it comes from
            if k["key"].split(".", 1)[0] == name:
                shown = repr(k["value"]) if not isinstance(k["value"], str) else k["value"]
                shown = shown if len(shown) <= 60 else shown[:57] + "..."
                rows.append(f"    {k['key'].split('.', 1)[1]} = {shown}  ({k['source']})")
    text = "\n".join([f"configuration: {where}; a file overlays the embedded default key by "
                      "key, its optional sections are its own; each key: its value and "
                      "where it comes from (the file, the embedded default, the section's "
                      "built-in default, or a flag)", *rows, line])
    payload = {"config": args.config, "command": args.command, "sections": sources,
               "keys": keys, **tkeys}
    _emit(args, payload, text)
    return EXIT_OK
