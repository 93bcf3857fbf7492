"""The HIAC task controller's old home: it lives with its controller now
(:class:`hiac_design.controllers.SwitchingController`); the old name warns and is removed in
0.3.0."""

from __future__ import annotations

from .._deprecation import moved

__all__: list[str] = []

__getattr__ = moved(__name__, ("SwitchingController",), "hiac_design.controllers")
