"""The sign-off's checks: each with its value, its limit, its status and why it matters.

Checks, in order: the ARE residual and its independent cross-check (11); the consistency of
k_e from (61); the optimality of a fixed target (cost gap to the LQR target); ADP against the
LQR and the Hurwitz transition (17); nominal stability of both modes and of the switched
system over the ``[signoff]`` stiffness range; the LMI certificate of the nominal model over
that range; the sampled implementation model's stability margin at the chosen α over the
range; its discrete Lyapunov certificate; the chosen α against α*; and, with an uncertainty
box, stability over the box, its certificate and the sensitivity of α*. A check that does
not apply to a configuration is listed as *not applicable*, with the reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ..design import Design
from ..stage1.lqr import gain_of_target
from ..stage1.stiffness import environment_stiffness
from ..stage2.implementation import alpha_index
from .figures import time_figure
from .remedies import Remedy

__all__ = ["STIFFNESS_LIMIT"]


# What each verdict covers: stability (the loop is safe to run: nominal, implementation, box,
# robot) and performance (how good the gains are, and the numbers their optimality rests on).
KINDS = ("stability", "performance")


@dataclass(frozen=True)
class Check:
    """One sign-off check: ``passed`` means the value meets the limit (marginal is not).

    Attributes
    ----------
    name : what is checked.
    passed : whether the value meets the limit (marginal is not).
    value : the measured value (None: it does not exist; a bool for a yes-or-no check, shown
        as yes or no).
    limit : the limit, in words.
    why : why the check matters.
    status : "pass", "fail", "marginal" or "not applicable".
    detail : the numbers behind the verdict.
    applicable : whether the check applies to this configuration.
    kind : the verdict it counts for: "stability" or "performance".
    remedy : what to change when it does not pass (computed where it can be); a
        :class:`Remedy` gives its text here and its change and expectation below.
    evidence : a sufficient condition only (a certificate): where it is not found the
        status is "not verified", which is evidence missing, never a failed verdict (the
        check that decides — the grid evaluation — stands beside it).
    alpha : the duty cycle this check alone would choose (None: it names none); the report
        reconciles these into one recommendation (:func:`.remedies.reconcile_alpha`).
    covers : the coverage item it assesses ("nominal model", "sampled implementation
        model", ...); left empty, its provider's (the report fills it in).
    change : the configuration change the remedy names, ``(dotted key, value)`` pairs.
    expect : the check's value after that change, where the remedy computes it.
    """

    name: str
    passed: bool
    value: float | bool | None
    limit: str
    why: str
    status: str = ""  # "pass", "fail", "marginal" or "not applicable"
    detail: str = ""
    applicable: bool = True
    kind: str = "stability"  # the verdict it counts for: "stability" or "performance"
    remedy: str = ""  # what to change when it does not pass (computed where it can be)
    evidence: bool = False  # sufficient only: not found is "not verified", not "fail"
    alpha: float | None = None  # the duty cycle this check alone would choose
    covers: str = ""  # the coverage item it assesses (empty: its provider's)
    change: tuple = ()  # the remedy's change: (dotted key, value) pairs
    expect: float | None = None  # the check's value after that change

    def __post_init__(self) -> None:
        if isinstance(self.remedy, Remedy):  # its text here, its change and expectation
            object.__setattr__(self, "change", tuple(self.remedy.change))
            object.__setattr__(self, "expect", self.remedy.expect)
            object.__setattr__(self, "remedy", self.remedy.text)
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if self.value is not None and not math.isfinite(self.value):
            # a value that does not exist (an infinite gap, a cost that diverges) is None
            # everywhere it is shown: the JSON's null, the table's "-", never "inf"
            object.__setattr__(self, "value", None)
        object.__setattr__(self, "passed", bool(self.passed) and self.applicable)
        if not self.applicable:
            object.__setattr__(self, "status", "not applicable")
        elif not self.status:
            object.__setattr__(self, "status", "pass" if self.passed else
                               "not verified" if self.evidence else "fail")


def not_applicable(name: str, why: str, reason: str, *, kind: str = "stability",
                   covers: str = "") -> Check:
    """A check listed, with the reason it does not apply to this configuration."""
    return Check(name, False, None, "—", why, detail=reason, applicable=False, kind=kind,
                 covers=covers)


# The coverage items of the stage-2 checks (the report's "assessed" reads them).
NOMINAL = "nominal model"
IMPLEMENTATION = "sampled implementation model"

# ARE relative residual accepted (the solver accepts up to 1e-8; a sign-off asks for what a
# well-posed problem reaches: near machine precision).
ARE_LIMIT = 1e-10
# (61) is exact; its round trip through the LQR agrees to near machine precision.
STIFFNESS_LIMIT = 1e-8
# A fixed target may cost at most this much more than the LQR target (relative, J1 of (24)).
TARGET_GAP_LIMIT = 0.10
# ADP with exact data must reproduce the LQR gain (FINDINGS F6 reaches ~1e-11).
ADP_LIMIT = 1e-6
# J2 at the chosen α may exceed the duty-cycle map's optimum by at most this (relative).
ALPHA_J2_LIMIT = 0.10
# Stiffness grid over the [signoff] range: grid verdicts hold at these points; the LMI
# certificate of the nominal model covers the whole interval. (Its size is the design's.)
GRID_POINTS = Design.grids.stiffness_sweep





def robot_cells(design: Design) -> tuple[np.ndarray, np.ndarray]:
    """The environments and duty cycles the robot checks decide at every pose: the signed
    range's ends and the configured stiffness; every α = j/N where the controller switches,
    its own where it does not."""
    axis = design.axes[0]
    lo, hi = (float(v) for v in design.stiffness_range)
    ks = np.unique([lo, float(axis.Gm), hi])
    alphas = (np.arange(axis.N + 1) / axis.N if design.switches
              else np.array([design.alpha_snapped]))
    return ks, alphas


def with_pose(axis, pose):
    """``axis`` with the one-axis m, m̂, b of the robot at ``pose`` (an AxisParameters)."""
    return axis.with_(robot_inertia=pose.robot_inertia, inertia_estimate=pose.inertia_estimate,
                      viscous_friction=pose.viscous_friction)


def stage1_checks(design: Design, figures: list, tables: list) -> list[Check]:
    """Stage 1: the ARE and its cross-check, the target's cost, (61)."""
    cfg = design.config
    lqr = design.lqr
    checks = [
        Check("ARE residual (11)", lqr.are.relative_residual <= ARE_LIMIT,
              lqr.are.relative_residual, f"relative residual <= {ARE_LIMIT:g}",
              "The optimal target (27) is only as good as the Riccati solution behind it.",
              kind="performance", remedy=RESCALE),
        Check("ARE cross-check (independent second algorithm)",
              lqr.are.crosscheck_error <= 1e-8, lqr.are.crosscheck_error,
              "‖K − K₂‖/‖K‖ <= 1e-8",
              "A second, independent algorithm must agree before a gain is trusted.",
              detail=f"K₂ by {lqr.are.crosscheck_method}; K by scipy's Schur method",
              kind="performance", remedy=RESCALE),
    ]
    if cfg.n != 1:
        checks.append(not_applicable(
            "k_e from (61)", "The duty-cycle map reads the environment off the desired "
            "stiffness by (61).", f"(61) is the 1-DOF formula and this configuration has "
            f"{cfg.n} axes; its n-DOF matrix form (F2) is checked in the tests",
            kind="performance"))
    else:
        Q2, R = float(cfg.adaptation.Q2[0, 0]), float(cfg.adaptation.R[0, 0])
        ke = float(cfg.environment.stiffness[0, 0])
        ke61 = environment_stiffness(float(lqr.target.stiffness[0, 0]), Q2=Q2, R=R)
        err = abs(ke61 - ke) / max(abs(ke), 1.0)
        checks.append(Check(
            "k_e from (61)", err <= STIFFNESS_LIMIT, err,
            f"|k_e(61) − k_e| / max(|k_e|, 1) <= {STIFFNESS_LIMIT:g}",
            "The duty-cycle map reads the environment off the desired stiffness by (61).",
            detail=f"k_e(61) = {ke61:.10g}, k_e = {ke:.10g}", kind="performance",
            remedy="(61) is exact, so this is a numerical failure: rescale [adaptation] Q2 "
                   "and R toward one magnitude"))
    if cfg.target is None:
        checks.append(not_applicable(
            "target optimality (cost gap to the LQR target)", "A fixed target that costs "
            "much more than the optimum (24) gives away the trade-off stage 1 exists to find.",
            "the target is the LQR-optimal one (27): there is no gap to measure",
            kind="performance"))
    else:
        m, t, ad = lqr.model, cfg.target, cfg.adaptation
        # (27) inverted: K = [−C_d, −K_d, K'_d V]; J1 from ξ(0) = [0, 0, z0] by a Lyapunov
        # solve, against ξ(0)ᵀ Y ξ(0) of the LQR.
        K = gain_of_target(t, V=ad.required("V"))
        Ac = m.A - m.B @ K
        x0 = np.concatenate([np.zeros(2 * m.n), ad.z0])
        if np.max(np.linalg.eigvals(Ac).real) >= 0:
            gap, detail = float("inf"), "the fixed target does not stabilise the stage-1 model"
        else:
            P = sla.solve_continuous_lyapunov(Ac.T, -(m.Q + K.T @ m.R @ K))
            J, Jstar = float(x0 @ P @ x0), float(x0 @ lqr.Y @ x0)
            gap = J / Jstar - 1
            detail = (f"J1 = {J:.6g} for the fixed target against {Jstar:.6g} for the LQR "
                      f"target (C_d = {lqr.target.damping[0, 0]:.4g}, K_d = "
                      f"{lqr.target.stiffness[0, 0]:.4g}) from ξ(0) = [0, 0, z0]")
        checks.append(Check(
            "target optimality (cost gap to the LQR target)", gap <= TARGET_GAP_LIMIT, gap,
            f"J1(fixed)/J1(LQR) − 1 <= {TARGET_GAP_LIMIT:g}",
            "A fixed target that costs much more than the optimum (24) gives away the "
            "trade-off between tracking and force that stage 1 exists to find.",
            detail=detail, kind="performance",
            remedy=Remedy(f"remove [target] to run the LQR-optimal target (27): C_d = "
                          f"{_fmt(lqr.target.damping)} N·s/m, K_d = "
                          f"{_fmt(lqr.target.stiffness)} N/m, K'_d = "
                          f"{_fmt(lqr.target.reference_stiffness)} N/m",
                          (("target", None),), expect=0.0)))
    return checks


def adp_checks(design: Design, figures: list, tables: list) -> list[Check]:
    """The adaptation: Algorithm 1 against the ARE, the transition (17)."""
    ad = design.adaptation
    if ad.K0 is None or ad.exploration is None:
        why = "The adaptation must find the optimal target without the model."
        reason = "[adaptation] gives no K0 and exploration signal: Algorithm 1 is not run"
        return [not_applicable("ADP against LQR (Algorithm 1)", why, reason,
                               kind="performance"),
                not_applicable("transition (17) stays Hurwitz", why, reason)]
    from ..exceptions import HiacError
    from ..stage1.adp import adapt_impedance

    try:
        res = adapt_impedance(design.environment, ad)
    except HiacError as exc:
        return [Check("ADP against LQR (Algorithm 1)", False, None, f"<= {ADP_LIMIT:g}",
                      "The adaptation must find the optimal target without the model.",
                      detail=str(exc), kind="performance", remedy=ADP_REMEDY)]
    ax = res.plot_convergence()
    figures.append(("adp_convergence.png", "ADP iterations against the ARE (like Fig. 16)",
                    ax.figure))
    return [
        Check("ADP against LQR (Algorithm 1)", res.relative_error <= ADP_LIMIT,
              res.relative_error, f"‖K_ADP − K*‖/‖K*‖ <= {ADP_LIMIT:g} (exact data)",
              "With exact data Algorithm 1 must reproduce the ARE. The data are simulated from "
              "the configured model, so this checks the algorithm, not the robot; on a "
              "robot's log (signoff --samples) noise widens "
              "the gap (see the ADP noise study).",
              detail=f"{len(res.result.iterations) - 1} iterations, rank {res.result.rank}, "
                     f"Kleinman agreement {res.kleinman_error:.2e}", kind="performance",
              remedy=ADP_REMEDY),
        Check("transition (17) stays Hurwitz", res.transition_hurwitz,
              bool(res.transition_hurwitz), "A − B K'(t) Hurwitz for all t",
              "The gain moves from K0 to K_k online; the loop must stay stable all the way.",
              detail="exact test: Kronecker-sum pencil crossings on the gain segment",
              remedy="start from a K0 nearer the learned gain, or a longer transition_time"),
    ]


def stage2_checks(design: Design, figures: list, tables: list) -> list[Check]:
    """Stage 2: the nominal and sampled models' stability, certificates, α against α*."""
    from ..design import NoStableDutyCycleError

    try:
        design.alpha  # noqa: B018 (resolves "optimal"; the error says why there is no α)
    except NoStableDutyCycleError as exc:
        why = "The controller runs at the chosen duty cycle; it must exist."
        from .remedies import no_alpha_remedy

        return [Check("a stable duty cycle exists", False, None, "some α = j/N stable", why,
                      detail=str(exc), remedy=no_alpha_remedy(design), covers=IMPLEMENTATION),
                *[not_applicable(n, why, "no duty cycle to check: none is stable", covers=c)
                  for n, c in (("nominal stability: both modes and the switched system (52)",
                                NOMINAL),
                               ("sampled implementation stability margin", IMPLEMENTATION))],
                not_applicable("chosen α against the duty-cycle map's α*", why,
                               "no duty cycle to check: none is stable", kind="performance",
                               covers=IMPLEMENTATION)]
    return _stage2_at_alpha(design, figures)


def _fmt(a) -> str:
    a = np.asarray(a, dtype=float)
    return f"{float(a.reshape(-1)[0]):.6g}" if a.size == 1 else np.array2string(a, precision=6)


RESCALE = ("rescale [adaptation] Q1, Q2 and R toward one magnitude: the Riccati problem is "
           "ill-conditioned")
ADP_REMEDY = ("give Algorithm 1 richer data: more [adaptation] intervals, or exploration "
              "with more frequencies (the data matrix must have full rank)")
CERT_REMEDY = ("a certificate is sufficient, not necessary: the grid check decides stability; "
               "a narrower [signoff] environment_stiffness may admit one")


def _nominal_remedy(nom, ks) -> Remedy:
    from .remedies import widest_range

    ok = np.asarray(nom.dataset["stable"].values, dtype=bool).reshape(-1)
    w = widest_range(ks, ok)
    if w is None:
        return Remedy("both modes or the switched system are unstable over the whole range: "
                      "change the target or the inner-loop gains (hiac-design tune)")
    return Remedy(f"the nominal model is stable over [{w[0]:.4g}, {w[1]:.4g}] N/m: sign "
                  f"[signoff] environment_stiffness = [{w[0]:.4g}, {w[1]:.4g}] or change the "
                  f"gains", (("signoff.environment_stiffness", [w[0], w[1]]),))


def _decay_check(design: Design, ks, sigma: float, worst: float) -> Check:
    """The user's required decay rate ([signoff] min_decay_rate), when one is given."""
    name = "decay rate at the chosen α ([signoff] min_decay_rate)"
    why = ("ρ < 1 says the loop is stable, not how fast an error dies; a slow loop lets a "
           "disturbance linger for seconds.")
    need = design.config.signoff.min_decay_rate
    if need is None:
        return not_applicable(name, why, "[signoff] gives no min_decay_rate (s⁻¹)",
                              covers="minimum decay rate")
    from .remedies import duty_cycle_remedy

    ok = sigma >= need
    return Check(name, ok, sigma, f"−ln(max ρ)/δ >= {need:g} s⁻¹", why,
                 detail=f"slowest at G_m = {worst:.4g} N/m: time constant "
                        + (f"{1 / sigma:.3g} s" if sigma > 0 else "infinite"),
                 remedy="" if ok else duty_cycle_remedy(design, ks, min_decay=need),
                 covers="minimum decay rate")


def _stage2_at_alpha(design: Design, figures: list) -> list[Check]:
    from ..stage2.implementation import sweep_implementation
    from ..stage2.switched import Verdict
    from .remedies import decay_rate, duty_cycle_remedy

    status = {Verdict.STABLE: "pass", Verdict.MARGINAL: "marginal", Verdict.UNSTABLE: "fail"}
    ks = design.stiffness_grid("stiffness_sweep")
    alpha = design.alpha
    out = _nominal_checks(design, figures, ks) if design.switches else [
        not_applicable(n, "The nominal model (52) is the paper's switched HIAC loop.",
                       design.no_switching, covers=NOMINAL)
        for n in ("nominal stability: both modes and the switched system (52)",
                  "LMI certificate, nominal model")]
    # n-DOF: independent axes, the stiffness swept on every axis, ρ the worst axis.
    imp = sweep_implementation(design.axes, grids={"Gm": ks, "alpha": [alpha]})
    rho = float(imp.spectral_radius.max())
    v = Verdict(int(imp.verdict.min()))
    worst = float(imp.dataset["Gm"][int(imp.spectral_radius.argmax("Gm").values[0])])
    sigma = decay_rate(rho, design.period)
    slow = (f"decay rate −ln ρ/δ = {sigma:.3g} s⁻¹, a time constant of {1 / sigma:.3g} s"
            if sigma > 0 else "no decay: ρ >= 1")
    out.append(Check(
        "sampled implementation stability margin", v is Verdict.STABLE, 1.0 - rho,
        "margin 1 − max ρ > √eps (marginal is not pass)",
        "The controller runs at 1 kHz with a delayed force and an inertia estimate "
        "(the implementation model); this is where α decides stability.",
        status=status[v],
        detail=f"α = {alpha:g}, max ρ = {rho:.6g} per period at G_m = {worst:.4g} N/m"
               + (" (worst axis)" if design.n > 1 else "") + f": {slow}",
        remedy="" if v is Verdict.STABLE else duty_cycle_remedy(design, ks),
        covers=IMPLEMENTATION))
    out.append(_decay_check(design, ks, sigma, worst))
    out.append(_implementation_certificate(design))
    if not design.switches:
        return [*out, not_applicable("chosen α against the duty-cycle map's α*",
                                     "The duty cycle is HIAC's knob.", design.no_switching,
                                     kind="performance", covers=IMPLEMENTATION)]
    reg = sweep_implementation([a.with_(Gm=worst) for a in design.axes],
                               grids={"alpha": design.alpha_grid(),
                                      "delta": design.delta_grid("implementation")})
    ax = reg.plot(x="delta", y="alpha", mark=(design.period, design.alpha_snapped),
                  mark_label="chosen (δ, α)")
    figures.append(("region_implementation.png",
                    f"implementation model: ρ over (α, δ) at the worst environment of the "
                    f"range, G_m = {worst:.4g} N/m" + (" (worst axis)" if design.n > 1 else ""),
                    ax.figure))
    figures.append(("time_response.png", "x − x_ref of the implementation model over the "
                    f"horizon at G_m = {worst:.4g} N/m: impedance (α = 0), admittance (α = 1) "
                    "and the chosen α", time_figure(design, worst)))
    out.append(_alpha_check(design, figures))
    return out


def _implementation_certificate(design: Design) -> Check:
    from ..stage2.certify import certify_implementation

    lo, hi = design.stiffness_range
    icert = certify_implementation(design.axes, alpha=design.alpha, stiffness=(lo, hi),
                                   points=design.grids.certificate)
    return Check(
        "discrete Lyapunov certificate, implementation model", icert.certified,
        icert.margin, "‖P^½ Ψ P^-½‖ < 1 at every grid stiffness, verified",
        "An independent certificate of the sampled loop at the chosen α; it holds at "
        "the grid points (a denser grid is evaluated too).", detail=icert.reason,
        remedy=CERT_REMEDY, evidence=True, covers=IMPLEMENTATION)


def _nominal_checks(design: Design, figures: list, ks) -> list[Check]:
    """The continuous-time switched model (52): its stability and its LMI certificate."""
    from ..stage2.certify import certify_nominal
    from ..stage2.regions import sweep_nominal
    from ..stage2.switched import Verdict

    status = {Verdict.STABLE: "pass", Verdict.MARGINAL: "marginal", Verdict.UNSTABLE: "fail"}
    lo, hi = design.stiffness_range
    target, env, il = design.target, design.environment, design.inner_loop
    alpha = design.alpha
    out = []
    nom = sweep_nominal(target, env, il, grids={"Gm": ks}, alpha=alpha, delta=design.period)
    rho = float(nom.spectral_radius.max())
    v = Verdict(int(nom.verdict.min()))
    out.append(Check(
        "nominal stability: both modes and the switched system (52)", v is Verdict.STABLE,
        1.0 - rho, "margin 1 − max ρ(Φ) > √eps over the stiffness range",
        "A_i (49) and A_a (50) must be Hurwitz and ρ(Φ) < 1; in the continuous-time model "
        "this does not depend on α.", status=status[v],
        detail=f"max ρ = {rho:.6g} over G_m ∈ [{lo:g}, {hi:g}] ({len(ks)} points)",
        remedy="" if v is Verdict.STABLE else _nominal_remedy(nom, ks), covers=NOMINAL))
    cert = certify_nominal(target, env, il, stiffness=(lo, hi))
    out.append(Check(
        "LMI certificate, nominal model", cert.certified, cert.margin,
        "a verified parameter-dependent Lyapunov function over the whole range",
        "Covers every stiffness in the interval (not only grid points) and arbitrary "
        "switching; it does not cover sampling or delay.", detail=cert.reason,
        remedy=CERT_REMEDY, evidence=True, covers=NOMINAL))
    # the figure at the environment that decides the check: the worst of the range
    k_nom = float(nom.dataset["Gm"][int(nom.spectral_radius.argmax("Gm"))])
    nd = sweep_nominal(target, env.with_stiffness(k_nom * np.eye(design.n)), il,
                       grids={"alpha": design.alpha_grid(),
                              "delta": design.delta_grid("nominal_figure")})
    ax = nd.plot(x="delta", y="alpha", mark=(design.period, design.alpha_snapped),
                 mark_label="chosen (δ, α)")
    figures.append(("region_nominal.png", f"nominal model: ρ(Φ) over (α, δ) at the worst "
                    f"environment of the range, G_m = {k_nom:.4g} N/m", ax.figure))
    return out


def _alpha_check(design: Design, figures: list) -> Check:
    import matplotlib.pyplot as plt

    from .remedies import no_alpha_remedy

    choice = design.alpha_choice  # resolved once per design
    grid, a_opt = choice.alpha, choice.alpha_opt
    J2 = choice.J2_raw.sum(axis=0)  # the axes share one schedule: their total cost decides
    stable = choice.stable
    N = len(grid) - 1
    a_snap = design.alpha_snapped
    j = alpha_index(a_snap, N)
    if not np.isfinite(a_opt):
        return Check("chosen α against the duty-cycle map's α*", False, None,
                     f"J2(α)/J2(α*) − 1 <= {ALPHA_J2_LIMIT:g}",
                     "The duty cycle is the knob stage 2 optimises.",
                     detail="no duty cycle is stable for this target and environment: "
                            "there is no α* (and no cost: every J2 diverges)",
                     kind="performance", remedy=no_alpha_remedy(design),
                     covers=IMPLEMENTATION)
    j_opt = alpha_index(a_opt, N)
    gap = float(J2[j] / J2[j_opt] - 1) if stable[j] else None

    def cost(i: int) -> str:
        return f"{J2[i]:.4g}" if stable[i] else "diverges (not stable)"
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    ax.semilogy(grid[stable], J2[stable], "o-", label="stable α")
    for k, a in enumerate(grid[~stable]):  # no cost is drawn for an unstable loop
        ax.axvspan(a - 0.5 / N, a + 0.5 / N, color="0.85",
                   label="not stable (no J2)" if k == 0 else None)
    ax.axvline(a_snap, color="r", ls="--", label=f"chosen α = {a_snap:g}")
    ax.axvline(a_opt, color="g", ls=":", label=f"α* = {a_opt:g}")
    ax.set_xlabel("duty cycle α [1]")
    ax.set_ylabel("J2 (60) [m²·s]" + (", sum over axes" if design.n > 1 else ""))
    ke = ", ".join(f"{k:g}" for k in np.diag(design.environment.stiffness))
    ax.set_title(f"J2 over α, G_m = {ke} N/m, δ = {design.period:g} s", fontsize=9)
    ax.legend(fontsize=8)
    figures.append(("duty_cycle.png", "J2 over α for the configured environment (J2 compares "
                    "duty cycles of one target, not different targets)", fig))
    per_axis = ("" if design.n == 1 else "; per axis α* = " + ", ".join(
        f"{a:g}" for a in choice.alpha_opt_per_axis) + " (the axes share one schedule: "
        "α* is the α stable on every axis with the least total J2)")
    return Check(
        "chosen α against the duty-cycle map's α*", gap is not None and gap <= ALPHA_J2_LIMIT,
        gap,
        f"J2(α)/J2(α*) − 1 <= {ALPHA_J2_LIMIT:g}",
        "The duty cycle is the knob stage 2 optimises; a far-from-optimal α wastes it.",
        detail=f"α = {a_snap:g}, α* = {a_opt:g} (stable α only), J2(α) = {cost(j)}, "
               f"J2(α*) = {cost(j_opt)}{per_axis}", kind="performance",
        remedy=Remedy(f"set [switching] duty_cycle = {a_opt:g} (or \"optimal\"): J2 = "
                      f"{cost(j_opt)} against {cost(j)} m²·s",
                      (("switching.duty_cycle", float(a_opt)),), expect=0.0),
        alpha=float(a_opt), covers=IMPLEMENTATION)

