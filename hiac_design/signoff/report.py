"""The sign-off report: checks, figures, tables, the signed gains and their exports.

The report is written as ``report.json`` (``passed``, ``gains``, ``checks``, …) and
``report.html`` (a Jinja2 template, figures beside it), with the signed gains exported as
``gains.json`` and ``gains.yaml`` (a ROS 2 parameter file) and the complete configuration as
``config.toml`` (``hiac-design signoff OUT/config.toml`` reproduces the report). It echoes
the inputs, the package versions and a hash of the configuration; two runs give the same
JSON. A check within tolerance of a stability boundary is *marginal*, and marginal is not a
pass; a check that does not apply is listed as *not applicable* and does not count.
"""

from __future__ import annotations

import json
import math
import platform
from dataclasses import asdict, dataclass, field, replace
from importlib import metadata
from pathlib import Path

from jinja2 import Environment as JinjaEnvironment
from jinja2 import PackageLoader

from .._json import to_jsonable
from .._units import GAIN_UNITS
from ..config import Config, toml_lines
from ..params import BOX_FIELDS
from .checks import KINDS, Check

__all__ = []


# How a verdict row names the stages that are not coverage items (the checks' covers).
COVER_LABELS = {"stage 1": "the target and its Riccati solution (stage 1)",
                "adaptation": "Algorithm 1 (stage 1)"}


@dataclass(frozen=True, eq=False)
class SignoffReport:
    """All checks, their figures and what is needed to reproduce them.

    Attributes
    ----------
    checks : every check.
    inputs : the configuration as a dict.
    versions : the versions of the libraries that computed it.
    config_sha256 : SHA-256 of the canonical TOML.
    figures : (file, caption, PNG bytes) per figure.
    conventions : the implementation model's conventions.
    tables : {"title", "columns", "rows"} per table.
    gains : what is signed (see export.gains).
    config_toml : the complete configuration, which reproduces the report.
    robot : the robot in the loop and its per-axis model over the poses (None: none).
    uncertainty_box : key → {range, source} of the uncertainty box.
    coverage : {item, assessed, detail}: what the sign-off covers and what it does not.
    log : the log the target was learned from (path, SHA-256, span, …), or None.
    controller : what the controller exports need.
    recommendation : the one recommended duty cycle where checks name one, with the checks it
        reconciles (None: no check names one).
    sources : where each section of the configuration came from
        (:func:`hiac_design.config.section_sources`; None: not said).
    compute : where the robot checks' cells ran (``--scheduler``: scheduler, workers,
        chunk size, wall time; None: not said).
    """

    checks: list[Check]
    inputs: dict
    versions: dict[str, str]
    config_sha256: str
    figures: list[tuple[str, str, bytes]] = field(default_factory=list)  # (file, caption, PNG)
    conventions: dict = field(default_factory=dict)  # of the implementation model
    tables: list[dict] = field(default_factory=list)  # {"title", "columns", "rows"}
    gains: dict = field(default_factory=dict)  # what is signed (see export.gains)
    config_toml: str = ""  # the complete configuration, reproduces the report
    robot: dict | None = None  # the robot in the loop and its per-axis model over the poses
    uncertainty_box: dict = field(default_factory=dict)  # key → {range, source}
    coverage: list[dict] = field(default_factory=list)  # {item, assessed, detail}
    log: dict | None = None  # the log the target was learned from (path, SHA-256, span, …)
    controller: dict = field(default_factory=dict)  # what the exports need (controllers.py)
    recommendation: dict | None = None  # the one duty cycle to set (remedies.reconcile_alpha)
    sources: dict | None = None  # where each section came from (config.section_sources)
    compute: dict | None = None  # where its cells ran (compute.ClusterRun.to_dict)

    @property
    def verdict(self) -> dict[str, str]:
        """{"stability", "performance"}: each "pass", "fail", "marginal" (not a pass) or
        "not assessed" (no check of that kind applies)."""
        out = {}
        for kind in KINDS:
            st = [c.status for c in self.checks if c.applicable and c.kind == kind]
            # "not verified" (a sufficient certificate not found) is evidence missing: the
            # check that decides stands beside it
            st = [x for x in st if x != "not verified"]
            out[kind] = ("not assessed" if not st else "fail" if "fail" in st
                         else "marginal" if "marginal" in st else "pass")
        return out

    @property
    def verdict_covers(self) -> dict[str, list[str]]:
        """{"stability", "performance"}: what each verdict covers — the coverage items (and
        stage-1 parts) of its applicable checks, in the report's order; empty where none
        applies."""
        out = {}
        for kind in KINDS:
            items = dict.fromkeys(c.covers for c in self.checks
                                  if c.applicable and c.kind == kind and c.covers)
            out[kind] = [COVER_LABELS.get(i, i) for i in items]
        return out

    @property
    def passed(self) -> bool:
        """Both verdicts pass: the gains are signed off."""
        return all(v == "pass" for v in self.verdict.values())

    @property
    def headline(self) -> str:
        """The report's first line: the verdicts and what they cover."""
        v = self.verdict
        assessed = [c["item"] for c in self.coverage if c["assessed"]]
        missing = [c["item"] for c in self.coverage if not c["assessed"]]
        scope = "assessed: " + ", ".join(assessed)
        if not set(assessed) & {"uncertainty box", "robot", "log"}:
            # "nominal model only" where (52) was assessed; otherwise what was, by name
            scope = ("nominal model" if "nominal model" in assessed else
                     " and ".join(assessed) or "nothing") + \
                " only (no uncertainty box, robot or log)"
        return (f"{scope} — stability {v['stability'].upper()}, performance "
                f"{v['performance'].upper()}; not assessed: {', '.join(missing) or 'nothing'}")

    @property
    def signed_gains(self) -> dict:
        """The gains with the verdicts they were assessed under (what every export holds)."""
        from .export import signed_line

        out = {**self.gains, "signed_off": self.passed, "passed": self.passed,
               "verdict": self.verdict}
        return {**out, "status": signed_line(out)}

    def to_json(self) -> dict:
        """The report as JSON-ready data (non-finite numbers become null)."""
        return to_jsonable({
            "passed": self.passed,
            "verdict": self.verdict,
            "verdict_covers": self.verdict_covers,
            "coverage": self.coverage,
            "headline": self.headline,
            "log": self.log,
            "gains": self.signed_gains,
            "checks": [{"name": c.name, "passed": c.passed if c.applicable else None,
                        "value": c.value, "limit": c.limit, "status": c.status, "why": c.why,
                        "detail": c.detail, "kind": c.kind,
                        "remedy": c.remedy if c.applicable and not c.passed else None,
                        # the remedy's change (dotted key → value, null: remove), its TOML
                        # lines and the check's value it expects after the change
                        **({"change": dict(c.change), "toml": toml_lines(c.change),
                            "expect": c.expect}
                           if c.applicable and not c.passed and c.change else
                           {"change": None, "toml": None, "expect": None})}
                       for c in self.checks],
            "recommendation": self.recommendation,
            "figures": [f for f, _, _ in self.figures],
            "config_sha256": self.config_sha256,
            "versions": self.versions,
            "inputs": self.inputs,
            "sources": self.sources,
            "compute": self.compute,
            "conventions": self.conventions,
            "tables": self.tables,
            "robot": self.robot,
            "uncertainty_box": self.uncertainty_box,
            "controller": self.controller,
            "exports": self.exports(),
        })

    def exports(self, *, node_name: str | None = None) -> list[dict]:
        """The controller files beside the report: {kind, file, written, reason}."""
        from .controllers import export_files

        return [{"kind": k, "file": f, "written": text is not None, "reason": why or None}
                for k, (f, text, why) in export_files(self.signed_gains, self.controller,
                                                       node_name=node_name).items()]

    def files(self, *, node_name: str = "hiac_controller") -> dict[str, bytes]:
        """Every file of the written report: name → content."""
        from .controllers import export_files

        out = {fname: png for fname, _, png in self.figures}
        signed = self.signed_gains
        out["gains.json"] = (json.dumps(to_jsonable(signed), indent=2, sort_keys=True)
                             + "\n").encode()
        for fname, text, _ in export_files(signed, self.controller,
                                           node_name=node_name).values():
            if text is not None:  # a controller that cannot carry the gains: see "exports"
                out[fname] = text.encode()
        out["config.toml"] = self.config_toml.encode()
        data = self.to_json()  # the HTML shows the JSON's values: null, never nan
        out["report.json"] = (json.dumps(data, indent=2, sort_keys=True) + "\n").encode()
        env = JinjaEnvironment(loader=PackageLoader("hiac_design", "templates"),
                               autoescape=True)  # every value is escaped (the
        # template's name ends in .j2, which select_autoescape would leave unescaped)
        env.filters["num"] = _num
        env.filters["toml"] = toml_lines
        out["report.html"] = env.get_template("report.html.j2").render(
            report=data, checks=[_finite(asdict(c)) for c in self.checks],
            tables=data["tables"], gains=data["gains"], units=GAIN_UNITS,
            box_units={k: f[1] for k, f in BOX_FIELDS.items()},
            exports=to_jsonable(self.exports(node_name=node_name)),
            controller=data["controller"],
            figures=[(f, cap) for f, cap, _ in self.figures]).encode()
        return out

    def write(self, directory: str | Path, *, node_name: str = "hiac_controller"
              ) -> tuple[Path, Path]:
        """Write the report, its figures and the exports (gains.json, config.toml and the
        controller files of :mod:`.controllers`: gains.yaml for the HIAC node ``node_name``,
        ros2_admittance.yaml, cartesian_impedance.yaml) as the folder ``directory``.

        Atomic (:func:`hiac_design._outputs.write_folder`): an interrupted or failed write
        leaves the previous report, never a mix; the user's own files in the folder stay,
        files of a previous report that this one does not write are removed.
        """
        from .._outputs import write_folder

        d = write_folder(directory, self.files(node_name=node_name))
        return d / "report.json", d / "report.html"




def _finite(check: dict) -> dict:
    """A check for the HTML: a value that is not a number shows as "—", as in the JSON."""
    v = check["value"]
    return {**check, "value": v if v is None or math.isfinite(v) else None}


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("hiac-design", "numpy", "scipy", "control", "sympy", "cvxpy", "casadi",
                "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:  # pragma: no cover
            out[pkg] = "not installed"
    return out


def run_signoff(cfg: Config, *, log: str | Path | None = None,
                progress: bool = False) -> SignoffReport:
    """Run every check on ``cfg`` and collect the figures (written by ``write``).

    ``log``: a robot log (:mod:`.log`): the target is learned from it, the environment read
    off it by (61), α chosen optimal, and the ADP checks run on its data. ``progress``: a
    bar on stderr over the stages (the robot's runs have their own).

    Parameters
    ----------
    cfg : the configuration to sign off.
    log : a robot log the target is learned from (None: the configured target).
    progress : a bar on stderr over the stages.

    Returns
    -------
    SignoffReport
        Every check with its figures, the verdicts and what reproduces them; SignoffReport.write
        writes the report.
    """
    import matplotlib

    matplotlib.use("Agg")
    from .._progress import bar as tqdm
    from .._progress import stage
    from ..design import resolve
    from .controllers import controller_context
    from .export import gains
    from .providers import PROVIDERS, log_provider

    checks: list[Check] = []
    figures: list = []
    tables: list[dict] = []
    providers = list(PROVIDERS)
    info = None
    if log is not None:
        from .log import signoff_config_from_log

        cfg, info, lg = signoff_config_from_log(cfg, log)
        providers = [log_provider(cfg, lg) if p.stage == "adaptation" else p
                     for p in providers]
    design = resolve(cfg)  # every decision of the report is taken here, once
    assessed: set[str] = set()  # the coverage items whose provider had a check that applies
    bar = tqdm(providers, desc="sign-off", disable=not progress, leave=False)
    for provider in bar:
        stage(bar, provider.stage)
        out = provider.run(design)
        # each check's coverage item: its own, else its provider's, else the stage's
        checks.extend(c if c.covers else replace(c, covers=provider.covers or provider.stage)
                      for c in out.checks)
        figures.extend(out.figures)
        tables.extend(out.tables)
    # an item is assessed when a check of it applies (never by the provider having run)
    assessed.update(c.covers for c in checks if c.applicable)
    from .remedies import reconcile_alpha

    checks, rec = reconcile_alpha(checks, design.alpha_snapped if design.has_stable_alpha
                                  else None)
    robot = None
    if design.robot is not None:  # what the robot is, and its axis over the task's poses
        robot = {**design.robot.describe(), "poses": design.robot_poses.to_dict()}
    # every quantity a box can hold, with its range and source ("not assessed" where it is
    # not in the box; every one of them when the box's checks did not run)
    box_ran = "uncertainty box" in assessed
    box = {k: (e if box_ran or e["range"] is None
               else {**e, "source": f"not assessed ({e['source']}: the box was not run)"})
           for k, e in design.box_table.items()}
    return SignoffReport(checks=checks, inputs=cfg.to_dict(), versions=_versions(),
                         robot=robot, uncertainty_box=box, log=info,
                         coverage=coverage(design, assessed, info, providers=providers),
                         config_sha256=cfg.digest(), figures=[_png(f) for f in figures],
                         conventions=design.conventions, tables=tables,
                         gains=gains(design), config_toml=cfg.to_toml(),
                         controller=controller_context(design), recommendation=rec)


def coverage(design, assessed: set[str], log: dict | None, *,
             providers=()) -> list[dict]:
    """What the verdicts cover, and what they do not: {item, assessed, detail} per item.
    ``assessed``: the items whose provider ran a check that applies (their declarations in
    :data:`~.providers.PROVIDERS`); a provider's item this list does not describe is listed
    with its stage."""
    lo, hi = design.stiffness_range
    conv = ", ".join(f"{k} = {v}" for k, v in design.conventions.items())
    a = design.axes[0]
    box_ran = "uncertainty box" in assessed
    so = design.config.signoff
    box_why = ('[signoff] box = "none"' if so.box_source == "none"
               else "no stable duty cycle to assess it at")
    srcs = sorted(set(design.box_sources.values()))
    items = [
        ("nominal model", "nominal model" in assessed,
         f"the switched model (52) over k_e in [{lo:g}, {hi:g}] N/m"
         if "nominal model" in assessed else
         design.no_switching if not design.switches else "no stable duty cycle"),
        ("sampled implementation model", "sampled implementation model" in assessed,
         f"t_s = {a.ts:g} s, force delay {a.d} samples, m = {a.m:g} kg, m̂ = {a.mhat:g} kg, "
         f"b = {a.b:g} N·s/m ({conv})" if "sampled implementation model" in assessed
         else "no stable duty cycle"),
        ("uncertainty box", box_ran,
         (", ".join(f"{k} in {list(design.box.ranges[k])} ({s})"
                    for k, s in design.box_sources.items()) + f"; source: {', '.join(srcs)}"
          + "".join(f"; not assessed: {', '.join(out)}" for out in
                    [[k for k, e in design.box_table.items() if e["range"] is None]] if out))
         if box_ran else box_why),
        ("robot", "robot" in assessed,
         (f"the {design.robot.name}, {design.robot.frame} along {design.robot.task_axis} "
          f"(gravity: {design.robot.gravity}) at {len(design.robot_poses.poses)} poses: "
          f"{design.robot_poses.source}") if design.robot is not None
         else "no [robot] section: the per-axis model is not checked against a robot"),
        ("log", log is not None,
         f"{log['path']} (SHA-256 {log['sha256']}, {log['samples']} samples, "
         f"{log['span'][0]:g}–{log['span'][1]:g} s)" if log is not None
         else "the target is the configured one, not learned from a robot's log"),
        ("minimum decay rate", "minimum decay rate" in assessed,
         f"{so.min_decay_rate:g} s⁻¹" if so.min_decay_rate is not None
         else "[signoff] gives no min_decay_rate"),
        ("measurements", (box_ran and "measurement" in design.box.ranges)
         or (not a.idealised and "sampled implementation model" in assessed),
         _measurement_coverage(design, box_ran)),
        ("passivity", "passivity" in assessed,
         "assessed ([signoff] passivity = true): see its check" if so.passivity else
         "not checked ([signoff] passivity = false): stability holds for the environment "
         "family (mass, damper, spring of the stiffness range), not for every passive "
         "contact"),
    ]
    known = {i for i, _, _ in items}
    items += [(p.covers, p.covers in assessed,
               f"{p.stage}: " + ("its checks apply" if p.covers in assessed
                                 else "none of its checks applies"))
              for p in providers if p.covers and p.covers not in known]
    return [{"item": i, "assessed": bool(ok), "detail": d} for i, ok, d in items]


def _measurement_coverage(design, box_ran: bool) -> str:
    """What the verdicts assume the controller reads (coverage's "measurements" item)."""
    from ..params import REALISTIC_SENSOR_CUTOFF

    a = design.axes[0]
    said = ", ".join(f"{k} = {v}" for k, v in a.measurement.items() if k != "idealised")
    if not a.idealised:
        return f"as configured: {said}"
    text = (f"configured: {said}, read as exact samples (an idealisation: "
            f"{', '.join(a.idealised)})")
    if box_ran and "measurement" in design.box.ranges:
        cutoff = a.force_antialias_cutoff or REALISTIC_SENSOR_CUTOFF
        return (text + "; the box adds the realistic measurement: backward-difference "
                f"velocity and a second-order {cutoff:g} Hz anti-aliasing filter on the force")
    return text + "; nothing checks the measurement a robot has"


def _png(item: tuple[str, str, object]) -> tuple[str, str, bytes]:
    """Render a figure to PNG bytes and close it (figures are not kept open)."""
    import io

    import matplotlib.pyplot as plt

    name, caption, fig = item
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    return name, caption, buf.getvalue()


def _num(value, spec: str = ".6g") -> str:
    """A number as the page shows it: ``spec``-formatted, "—" where it does not exist (null
    in report.json), anything else as text (a matrix of an n-DOF log)."""
    if value is None:
        return "—"
    if isinstance(value, bool):  # a yes-or-no check
        return "yes" if value else "no"
    if not isinstance(value, int | float):
        return str(value)
    return format(value, spec) if math.isfinite(value) else "—"
