"""Controller-gain sign-off: every check a reviewer needs before gains go onto a robot.

Each :class:`Check` carries its value, its limit and why it matters. A check within tolerance
of a stability boundary is *marginal*, and marginal is not a pass. The report is written as
``report.json`` (``passed``, ``checks``) and ``report.html`` (a Jinja2 template) and echoes
the inputs, the package versions and a hash of the configuration so it can be reproduced.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np
from jinja2 import Environment as JinjaEnvironment
from jinja2 import PackageLoader, select_autoescape

from ._json import to_jsonable
from .config import Config
from .stage1.lqr import lqr_target
from .stage1.stiffness import environment_stiffness

__all__ = ["Check", "SignoffReport", "run_signoff"]

# ARE relative residual accepted by the sign-off (the solver itself accepts up to 1e-8,
# but a sign-off asks for what a well-posed problem reaches: near machine precision).
ARE_LIMIT = 1e-10
# (61) is exact; its round trip through the LQR agrees to near machine precision.
STIFFNESS_LIMIT = 1e-8


@dataclass(frozen=True)
class Check:
    """One sign-off check: ``passed`` means value satisfies limit (marginal is not passed)."""

    name: str
    passed: bool
    value: float | None
    limit: str
    why: str
    status: str = ""  # "pass", "fail" or "marginal"
    detail: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "passed", bool(self.passed))
        if not self.status:
            object.__setattr__(self, "status", "pass" if self.passed else "fail")


@dataclass(frozen=True)
class SignoffReport:
    """All checks and what is needed to reproduce them."""

    checks: list[Check]
    inputs: dict
    versions: dict[str, str]
    config_sha256: str
    figures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def to_json(self) -> dict:
        return {
            "passed": self.passed,
            "checks": [{"name": c.name, "passed": c.passed, "value": _num(c.value),
                        "limit": c.limit, "status": c.status, "why": c.why,
                        "detail": c.detail} for c in self.checks],
            "config_sha256": self.config_sha256,
            "versions": self.versions,
            "inputs": self.inputs,
        }

    def write(self, directory: str | Path) -> tuple[Path, Path]:
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        pj = d / "report.json"
        pj.write_text(json.dumps(to_jsonable(self.to_json()), indent=2, sort_keys=True) + "\n")
        env = JinjaEnvironment(loader=PackageLoader("hiac_design", "templates"),
                               autoescape=select_autoescape())
        html = env.get_template("report.html.j2").render(
            report=self, checks=[asdict(c) for c in self.checks])
        ph = d / "report.html"
        ph.write_text(html)
        return pj, ph


def _num(v: float | None) -> float | None:
    if v is None:
        return None
    v = float(v)
    return v if np.isfinite(v) else None


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("hiac-design", "numpy", "scipy", "control", "sympy", "cvxpy", "casadi",
                "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:  # pragma: no cover
            out[pkg] = "not installed"
    return out


def _stage1_checks(cfg: Config) -> list[Check]:
    lqr = lqr_target(cfg.environment, cfg.adaptation)
    checks = [
        Check("ARE residual (11)", lqr.are.relative_residual <= ARE_LIMIT,
              lqr.are.relative_residual, f"relative residual <= {ARE_LIMIT:g}",
              "The optimal target (27) is only as good as the Riccati solution behind it."),
        Check("ARE cross-check (python-control)", lqr.are.crosscheck_error <= 1e-8,
              lqr.are.crosscheck_error, "‖K − K_control‖/‖K‖ <= 1e-8",
              "A second solver must agree before a gain is trusted."),
    ]
    if cfg.n == 1:
        Q2, R = float(cfg.adaptation.Q2[0, 0]), float(cfg.adaptation.R[0, 0])
        ke = float(cfg.environment.stiffness[0, 0])
        ke61 = environment_stiffness(float(lqr.target.stiffness[0, 0]), Q2=Q2, R=R)
        err = abs(ke61 - ke) / max(abs(ke), 1.0)
        checks.append(Check(
            "k_e from (61)", err <= STIFFNESS_LIMIT, err,
            f"|k_e(61) − k_e| / max(|k_e|, 1) <= {STIFFNESS_LIMIT:g}",
            "The duty-cycle map reads the environment off the desired stiffness by (61).",
            detail=f"k_e(61) = {ke61:.10g}, k_e = {ke:.10g}"))
    return checks


def _target(cfg: Config):
    if cfg.target is not None:
        return cfg.target
    return lqr_target(cfg.environment, cfg.adaptation).target.as_target()


# Stiffness grid points over the [signoff] range: the verdicts below hold on this grid;
# between grid points they are an interpolation, not a proof (see the LMI certificate issue).
GRID_POINTS = 60


def _alpha(cfg: Config) -> float:
    a = cfg.switching.duty_cycle
    return 0.5 if isinstance(a, str) else float(a)


def _stage2_checks(cfg: Config) -> list[Check]:
    from .stage2.implementation import sweep_implementation
    from .stage2.regions import sweep_nominal
    from .stage2.switched import Verdict

    _STATUS = {Verdict.STABLE: "pass", Verdict.MARGINAL: "marginal", Verdict.UNSTABLE: "fail"}

    lo, hi = cfg.signoff.environment_stiffness
    ks = np.unique(np.geomspace(max(lo, 1e-9), hi, GRID_POINTS)) if lo > 0 else \
        np.linspace(lo, hi, GRID_POINTS)
    target, alpha = _target(cfg), _alpha(cfg)
    out = []
    nom = sweep_nominal(target, cfg.environment, cfg.inner_loop, grids={"Gm": ks},
                        alpha=alpha, delta=cfg.switching.period)
    rho = float(nom.spectral_radius.max())
    v = Verdict(int(nom.verdict.min()))
    out.append(Check(
        "nominal switched stability (52)", v is Verdict.STABLE, 1.0 - rho,
        "margin 1 − max ρ(Φ) > √eps over the stiffness range",
        "Both modes A_i (49), A_a (50) and the switched system must be stable; by F3 this "
        "does not depend on α.", status=_STATUS[v],
        detail=f"max ρ = {rho:.6g} over G_m ∈ [{lo:g}, {hi:g}] ({len(ks)} points)"))
    if cfg.n == 1:
        imp = sweep_implementation(cfg, grids={"ke": ks, "alpha": [alpha]}, target=target)
        rho = float(imp.spectral_radius.max())
        v = Verdict(int(imp.verdict.min()))
        worst = float(imp.dataset["ke"][int(imp.spectral_radius.argmax("ke").values[0])])
        out.append(Check(
            "sampled implementation stability margin", v is Verdict.STABLE, 1.0 - rho,
            "margin 1 − max ρ > √eps (marginal is not pass)",
            "The controller runs at 1 kHz with a delayed force and an inertia estimate "
            "(DESIGN.md 2.3); this is where α decides stability (F4, F5).",
            status=_STATUS[v],
            detail=f"α = {alpha:g}, max ρ = {rho:.6g} at k_e = {worst:.4g} N/m"))
    return out


# Checks from later stages register here; each takes the config and returns checks.
CHECK_PROVIDERS: list[Callable[[Config], list[Check]]] = [_stage1_checks, _stage2_checks]


def run_signoff(cfg: Config, *, progress: bool = False) -> SignoffReport:
    """Run every registered check on ``cfg``."""
    from tqdm import tqdm

    checks: list[Check] = []
    for provider in tqdm(CHECK_PROVIDERS, desc="sign-off", disable=not progress, leave=False):
        checks.extend(provider(cfg))
    return SignoffReport(checks=checks, inputs=cfg.to_dict(), versions=_versions(),
                         config_sha256=cfg.digest())
