"""The sign-off's checks, in one list: every provider returns its checks with the figures and
tables they draw, and declares the coverage item it assesses.

A provider's item is *assessed* when one of its checks applies (not every check of the box
applies without a stable duty cycle; a robot's checks need a ``[robot]`` section); the
report's coverage reads these declarations, never the checks' names. A log (``--samples``)
replaces the adaptation's provider by the checks on the log's data.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from .box import box_checks
from .checks import Check, _adp_checks, _stage1_checks, _stage2_checks
from .passivity import passivity_checks
from .robot import robot_checks

__all__ = ["PROVIDERS", "Provided", "Provider", "log_provider", "markdown"]


@dataclass(frozen=True)
class Provided:
    """What a provider returns: its checks, and the figures and tables they draw."""

    checks: list[Check]
    figures: list = field(default_factory=list)   # (file name, caption, matplotlib figure)
    tables: list[dict] = field(default_factory=list)


@dataclass(frozen=True)
class Provider:
    """One stage of the sign-off: ``run(design)`` → :class:`Provided`; ``covers``: the
    coverage item it assesses (None: the stages every sign-off runs, stated apart)."""

    stage: str
    run: Callable[..., Provided]
    covers: str | None = None
    summary: str = ""  # what its checks judge, for the docs' table


def _drawn(fn, *, tables: bool = False):
    """The provider of a check function that draws into the lists it is given."""
    def run(design) -> Provided:
        figures: list = []
        tabs: list[dict] = []
        checks = fn(design, figures, tabs) if tables else fn(design, figures)
        return Provided(checks, figures, tabs)

    return run


PROVIDERS: tuple[Provider, ...] = (
    Provider("stage 1", _drawn(_stage1_checks),
             summary="the ARE and its cross-check, the target's cost, (61)"),
    Provider("adaptation", _drawn(_adp_checks),
             summary="Algorithm 1 against the ARE, the transition (17)"),
    Provider("stage 2", _drawn(_stage2_checks),
             summary="the nominal and sampled models' stability, certificates, α against α*"),
    Provider("uncertainty box", _drawn(box_checks, tables=True), covers="uncertainty box",
             summary="stability over the box's corners and its worst point"),
    Provider("robot", _drawn(robot_checks, tables=True), covers="robot",
             summary="the per-axis model against the robot's own period map, its runs"),
    Provider("passivity", _drawn(passivity_checks), covers="passivity",
             summary="the port the environment sees ([signoff] passivity)"),
)


def markdown() -> str:
    """The providers as the docs' table (generated into docs/architecture.md)."""
    rows = ["| stage | its checks judge | coverage item |", "|---|---|---|"]
    rows += [f"| {p.stage} | {p.summary} | {p.covers or '(every sign-off)'} |"
             for p in PROVIDERS]
    return "\n".join(rows)


def log_provider(cfg, log) -> Provider:
    """The adaptation's provider for a sign-off from a log: the checks on its data."""
    from .log import log_checks

    return Provider("adaptation (the log)", lambda design: Provided(log_checks(cfg, log)),
                    covers="log")
