"""What every command of the command line shares: exit codes, output, the resolved design."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import numpy as np

from .._json import to_jsonable
from ..config import Config

__all__ = ["EXIT_FAILED", "EXIT_INTERNAL", "EXIT_INVALID", "EXIT_OK"]

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERNAL = 0, 1, 2, 3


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
    return np.array2string(np.asarray(a), precision=6, suppress_small=False)


def _design(cfg: Config, **overrides):
    """The one resolved design of a command (:func:`hiac_design.design.resolve`)."""
    from ..design import resolve

    return resolve(cfg, **overrides)


