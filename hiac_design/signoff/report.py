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
import platform
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

from jinja2 import Environment as JinjaEnvironment
from jinja2 import PackageLoader, select_autoescape

from .._json import to_jsonable
from ..config import Config
from .checks import CHECK_PROVIDERS, Check, box_checks, not_applicable
from .robot import robot_checks

__all__ = ["Check", "SignoffReport", "not_applicable", "run_signoff"]


@dataclass(frozen=True, eq=False)
class SignoffReport:
    """All checks, their figures and what is needed to reproduce them."""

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

    @property
    def passed(self) -> bool:
        """Every applicable check passed (and at least one applies)."""
        applicable = [c for c in self.checks if c.applicable]
        return bool(applicable) and all(c.passed for c in applicable)

    def to_json(self) -> dict:
        """The report as JSON-ready data (non-finite numbers become null)."""
        return to_jsonable({
            "passed": self.passed,
            "gains": self.gains,
            "checks": [{"name": c.name, "passed": c.passed if c.applicable else None,
                        "value": c.value, "limit": c.limit, "status": c.status, "why": c.why,
                        "detail": c.detail} for c in self.checks],
            "figures": [f for f, _, _ in self.figures],
            "config_sha256": self.config_sha256,
            "versions": self.versions,
            "inputs": self.inputs,
            "conventions": self.conventions,
            "tables": self.tables,
            "robot": self.robot,
            "uncertainty_box": self.uncertainty_box,
        })

    def files(self, *, node_name: str = "hiac_controller") -> dict[str, bytes]:
        """Every file of the written report: name → content."""
        from .export import ros2_parameters

        out = {fname: png for fname, _, png in self.figures}
        out["gains.json"] = (json.dumps(to_jsonable(self.gains), indent=2, sort_keys=True)
                             + "\n").encode()
        out["gains.yaml"] = ros2_parameters(self.gains, node_name=node_name).encode()
        out["config.toml"] = self.config_toml.encode()
        out["report.json"] = (json.dumps(to_jsonable(self.to_json()), indent=2,
                                         sort_keys=True) + "\n").encode()
        env = JinjaEnvironment(loader=PackageLoader("hiac_design", "templates"),
                               autoescape=select_autoescape())
        out["report.html"] = env.get_template("report.html.j2").render(
            report=self, checks=[asdict(c) for c in self.checks], tables=self.tables,
            gains=self.gains, figures=[(f, cap) for f, cap, _ in self.figures]).encode()
        return out

    def write(self, directory: str | Path, *, node_name: str = "hiac_controller"
              ) -> tuple[Path, Path]:
        """Write the report, its figures and the exports (gains.json, gains.yaml as a ROS 2
        parameter file for node ``node_name``, config.toml) as the folder ``directory``.

        Atomic (:func:`hiac_design._outputs.write_folder`): an interrupted or failed write
        leaves the previous report, never a mix; the user's own files in the folder stay,
        files of a previous report that this one does not write are removed.
        """
        from .._outputs import write_folder

        d = write_folder(directory, self.files(node_name=node_name))
        return d / "report.json", d / "report.html"


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("hiac-design", "numpy", "scipy", "control", "sympy", "cvxpy", "casadi",
                "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:  # pragma: no cover
            out[pkg] = "not installed"
    return out


def run_signoff(cfg: Config, *, progress: bool = False) -> SignoffReport:
    """Run every check on ``cfg`` and collect the figures (written by ``write``)."""
    import matplotlib

    matplotlib.use("Agg")
    from tqdm import tqdm

    from ..design import resolve
    from .export import gains

    checks: list[Check] = []
    figures: list = []
    names = ("stage 1", "adaptation", "stage 2")
    bar = tqdm(list(zip(names, CHECK_PROVIDERS, strict=True)), desc="sign-off",
               disable=not progress, leave=False)
    design = resolve(cfg)  # every decision of the report is taken here, once
    tables: list[dict] = []
    for name, provider in bar:
        bar.set_postfix_str(name)
        checks.extend(provider(design, figures))
    checks.extend(box_checks(design, figures, tables))
    checks.extend(robot_checks(design, figures, tables))
    robot = None
    if design.robot is not None:  # what the robot is, and its axis over the task's poses
        robot = {**design.robot.describe(), "poses": design.robot_poses.to_dict()}
    box = {k: {"range": list(design.box.ranges[k]), "source": src}
           for k, src in design.box_sources.items()}
    return SignoffReport(checks=checks, inputs=cfg.to_dict(), versions=_versions(),
                         robot=robot, uncertainty_box=box,
                         config_sha256=cfg.digest(), figures=[_png(f) for f in figures],
                         conventions=design.conventions, tables=tables,
                         gains=gains(design), config_toml=cfg.to_toml())


def _png(item: tuple[str, str, object]) -> tuple[str, str, bytes]:
    """Render a figure to PNG bytes and close it (figures are not kept open)."""
    import io

    import matplotlib.pyplot as plt

    name, caption, fig = item
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    return name, caption, buf.getvalue()
