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

from .._lazy import load
from .checks import Check

__all__ = ["PROVIDERS", "Provided", "Provider", "log_provider", "markdown"]


@dataclass(frozen=True)
class Provided:
    """What a provider returns: its checks, and the figures and tables they draw."""

    checks: list[Check]
    figures: list = field(default_factory=list)   # (file name, caption, matplotlib figure)
    tables: list[dict] = field(default_factory=list)


@dataclass(frozen=True)
class Provider:
    """One stage of the sign-off, an entry of the registry's one shape (the engines' and the
    exports' too): what it runs named by ``"module:function"``, imported when it runs.

    Attributes
    ----------
    stage : its name in the report and its progress.
    check : ``"module:function"`` of ``check(design, figures, tables) -> list[Check]``, which
        appends the figures (file name, caption, matplotlib figure) and tables it draws to
        the lists it is given (a provider built at run time may give the function itself).
    covers : the coverage item it assesses (None: the stages every sign-off runs, stated
        apart).
    summary : what its checks judge, for the docs' table.
    """

    stage: str
    check: str | Callable[..., list[Check]]
    covers: str | None = None
    summary: str = ""

    def run(self, design) -> Provided:
        """Its checks on ``design``, with the figures and tables they draw."""
        fn = load(self.check) if isinstance(self.check, str) else self.check
        figures: list = []
        tables: list[dict] = []
        return Provided(fn(design, figures, tables), figures, tables)


PROVIDERS: tuple[Provider, ...] = (
    Provider("stage 1", "hiac_design.signoff.checks:stage1_checks",
             summary="the ARE and its cross-check, the target's cost, (61)"),
    Provider("adaptation", "hiac_design.signoff.checks:adp_checks",
             summary="Algorithm 1 against the ARE, the transition (17)"),
    Provider("stage 2", "hiac_design.signoff.checks:stage2_checks",
             summary="the nominal and sampled models' stability, certificates, α against α*"),
    Provider("uncertainty box", "hiac_design.signoff.box:box_checks", covers="uncertainty box",
             summary="stability over the box's corners and its worst point"),
    Provider("robot", "hiac_design.signoff.robot:robot_checks", covers="robot",
             summary="the per-axis model against the robot's own period map, its runs"),
    Provider("passivity", "hiac_design.signoff.passivity:passivity_checks",
             covers="passivity", summary="the port the environment sees ([signoff] passivity)"),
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

    return Provider("adaptation (the log)", lambda design, figures, tables: log_checks(cfg, log),
                    covers="log")
