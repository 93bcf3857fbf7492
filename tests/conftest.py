"""Shared fixtures and hypothesis strategies.

Every random draw is seeded. Hypothesis runs its "ci" profile: at least 200 examples per
property, drawn from a seed that is printed in the test header and on every failure
(``HIAC_HYPOTHESIS_SEED`` chooses it, default 2023; a failing example is also printed with
the blob that reproduces it). numpy generators take explicit seeds.
"""

from __future__ import annotations

import os

# Under pytest-xdist every worker is a process of its own: one BLAS thread each, set before
# numpy loads, or the workers' BLAS threads oversubscribe the cores (measured on 2 cores:
# the suite takes 6:00 with them, 4:43 without). A run without xdist keeps numpy's default.
if "PYTEST_XDIST_WORKER" in os.environ:
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from hiac_design import Adaptation, Environment, default_config

HYPOTHESIS_SEED = int(os.environ.get("HIAC_HYPOTHESIS_SEED", "2023"))
# derandomize=False: under CI=true hypothesis's own "ci" profile (the parent of this one)
# derandomizes, and the run's one seed below would have no effect there
settings.register_profile(
    "ci", deadline=None, max_examples=200, print_blob=True, database=None,
    suppress_health_check=[HealthCheck.too_slow], derandomize=False,
)
settings.load_profile("ci")


def pytest_configure(config):
    # one seed for every property of the run, so a failure names what reproduces it
    config.option.hypothesis_seed = HYPOTHESIS_SEED


def pytest_report_header(config):
    return (f"hypothesis: profile 'ci', >= 200 examples per property, seed {HYPOTHESIS_SEED} "
            "(set HIAC_HYPOTHESIS_SEED to draw others)")

# The slow set: the long acceptance runs (about 25 s or more each on 2 cores: the designs,
# the Panda, the cluster, the fuzzers, the robot notebooks). The README's test command runs
# the quick set (pyproject's addopts: -m "not slow"); CI runs this set in its second step
# (pytest -m slow), so the whole suite runs on every change. A test marked here or by
# @pytest.mark.slow is in it. An entry that names no collected test is an error (a rename
# must not move a long run into the quick set unnoticed, or silently drop it).
SLOW = (
    "tests/test_cluster.py::test_a_cluster_gives_the_in_process_answer",
    "tests/test_cluster.py::test_a_worker_killed_mid_run_is_retried",
    "tests/test_cluster.py::test_design_on_a_cluster_judges_the_same_candidates",
    "tests/test_cluster.py::test_the_pandas_signoff_on_the_cluster_writes_the_same_report",
    "tests/test_controller_fuzz.py::test_mutated_base_files_are_changed_or_refused_by_the_flag",
    "tests/test_controller_fuzz.py::test_ten_thousand_mutated_controller_files_are_read_or_",
    "tests/test_docs_commands.py::test_a_documented_command_runs[design.md:design ",
    "tests/test_failure_surfaces.py::test_engine_both_in_simulate_runs_both_engines",
    "tests/test_gain_design.py::test_the_cartesian_impedance_stiffness_is_designed_within_",
    "tests/test_gain_design.py::test_the_costly_goals_choose_the_first_shortlisted_candidate",
    "tests/test_kernels.py::test_tune_is_the_same_under_every_kernel",
    "tests/test_logs.py::test_the_signoff_report_names_the_bag",
    "tests/test_mujoco.py::test_the_contact_page_table_panda_native_row",
    "tests/test_notebooks.py::test_notebook_executes[07_arm_in_the_loop]",
    "tests/test_notebooks.py::test_notebook_executes[08_panda_section_5]",
    "tests/test_notebooks.py::test_notebook_executes[11_panda_admittance_design]",
    "tests/test_robots.py::test_algorithm_1_on_the_paper_arm_reports_what_it_could_not_learn",
    "tests/test_urdf.py::test_signoff_with_the_panda_checks_the_model_against_it",
    "tests/test_urdf.py::test_the_apparent_mass_makes_the_model_agree_with_the_panda",
)
# The longest of the slow set, in seconds on 2 cores (a full run's --durations): run first,
# so that xdist's workers, stealing from the end of each other's queues, finish together.
# The Panda's sign-off (conftest panda_signoff) is paid by the cluster test, which leads; the
# progress test that reads it is left to run late, when it is there (not to wait on its lock).
LONGEST = {
    "tests/test_readme.py::test_every_readme_command_runs_in_a_fresh_venv_made_by_": 183,
    "tests/test_cluster.py::test_the_pandas_signoff_on_the_cluster_writes_the_same_report": 157,
    "tests/test_gain_design.py::test_the_default_design_signs_off_and_no_random_": 111,
    "tests/test_gain_design.py::test_a_robot_design_passes_the_robots_own_checks": 99,
    "tests/test_gain_design.py::test_the_optimal_example_is_designed_and_signed_off": 65,
    "tests/test_logs.py::test_the_signoff_report_names_the_bag": 61,
    "tests/test_gain_design.py::test_when_none_passes_it_says_what_to_measure": 61,
    "tests/test_gain_design.py::test_the_admittance_controllers_gains_are_designed_and_": 60,
    "tests/test_gain_design.py::test_the_pandas_admittance_gains_are_designed_and_load": 100,
    "tests/test_gain_design.py::test_the_pandas_cartesian_impedance_says_why_no_franka_": 40,
    "tests/test_notebooks.py::test_notebook_executes[11_panda_admittance_design]": 53,
    "tests/test_notebooks.py::test_notebook_executes[08_panda_section_5]": 46,
}


@pytest.hookimpl(tryfirst=True)  # marked before -m deselects
def pytest_collection_modifyitems(config, items):
    found = set()
    for item in items:
        for prefix in SLOW:
            if item.nodeid.startswith(prefix):
                item.add_marker(pytest.mark.slow)
                found.add(prefix)
    folders = all(os.path.isdir(a) for a in config.args)  # every file collected whole
    lost = [p for p in SLOW if p not in found]
    if lost and folders and not config.option.keyword:
        raise pytest.UsageError(f"tests/conftest.py SLOW names no collected test: {lost}")

    def seconds(item) -> float:
        return next((s for p, s in LONGEST.items() if item.nodeid.startswith(p)), 0.0)

    items.sort(key=seconds, reverse=True)  # stable: the rest keep their order


# Section 4.1 of the paper: the three environments of (64), X-direction.
PAPER_STIFFNESS = {"soft": 20.0, "medium": 150.0, "stiff": 1000.0}


# A 2-DOF configuration with diagonal (independent-axis) matrices and a fixed target.
TWO_DOF_TOML = """[environment]
inertia = [[0.1, 0.0], [0.0, 0.1]]
damping = [[1.0, 0.0], [0.0, 2.0]]
stiffness = [[150.0, 0.0], [0.0, 1000.0]]
[adaptation]
virtual_inertia = [[1.0, 0.0], [0.0, 1.0]]
Q1 = [[1.0, 0.0], [0.0, 1.0]]
Q2 = [[30000.0, 0.0], [0.0, 30000.0]]
R = [[1.0, 0.0], [0.0, 1.0]]
U = [[-0.5, 0.0], [0.0, -0.5]]
V = [[0.3, 0.0], [0.0, 0.3]]
K0 = [[-1.0, 0.0, -1500.0, 0.0, 1500.0, 0.0], [0.0, -1.0, 0.0, -1500.0, 0.0, 1500.0]]
[adaptation.exploration]
amplitudes = [[-180.0, -90.0], [-60.0, -45.0]]
frequencies = [[1.0, 2.0], [3.0, 4.0]]
[target]
inertia = [[1.0, 0.0], [0.0, 1.0]]
damping = [[4.0, 0.0], [0.0, 4.0]]
stiffness = [[10.0, 0.0], [0.0, 10.0]]
reference_stiffness = [[5.0, 0.0], [0.0, 5.0]]
[inner_loop]
Lp = [[1e6, 0.0], [0.0, 1e6]]
Lv = [[500.0, 0.0], [0.0, 500.0]]
[reference]
V = [[1.0, 1.0, 0.0], [0.5, 0.0, 0.5]]
"""


@pytest.fixture(scope="session")
def panda_signoff(tmp_path_factory):
    """``signoff examples/panda.toml`` run once for the whole run, as a user runs it in a log:
    a subprocess, stderr to a file, every stage's line asked for (HIAC_DESIGN_LOG_STAGE=0).
    ``(code, report folder, stderr bytes)``. The progress test reads its log and the cluster
    test compares its report; about 80 s on 2 cores, paid once: under xdist the first worker
    that asks runs it and the others wait for it and read it (a file lock in the run's shared
    temporary folder, pytest-xdist's documented pattern)."""
    import subprocess
    import sys
    from pathlib import Path

    from filelock import FileLock

    base = tmp_path_factory.getbasetemp()
    shared = base.parent if "PYTEST_XDIST_WORKER" in os.environ else base  # this run's
    where = shared / "panda-signoff"
    root = Path(__file__).resolve().parents[1]
    with FileLock(str(where) + ".lock"):
        if not (where / "code").exists():
            where.mkdir(exist_ok=True)
            env = {**os.environ, "HIAC_DESIGN_LOG_STAGE": "0"}
            env.pop("TQDM_DISABLE", None)
            with (where / "stderr.log").open("wb") as fh:
                code = subprocess.run(
                    [sys.executable, "-m", "hiac_design.cli", "signoff",
                     "examples/panda.toml", "-o", str(where / "report")],
                    cwd=root, env=env, stdout=subprocess.DEVNULL, stderr=fh).returncode
            (where / "code").write_text(str(code))
    return (int((where / "code").read_text()), where / "report",
            (where / "stderr.log").read_bytes())


@pytest.fixture(scope="session")
def shared_command(tmp_path_factory):
    """``run(argv)`` → (exit code, stdout, output folder) of ``hiac-design ARGV -o DIR
    --quiet``, run once for the whole run whichever tests ask (a long design that a docs
    page shows and a test reads): a subprocess in the repository, under xdist run by the
    first worker that asks while the others wait for it (a file lock, as panda_signoff)."""
    import hashlib
    import subprocess
    import sys
    from pathlib import Path

    from filelock import FileLock

    base = tmp_path_factory.getbasetemp()
    shared = base.parent if "PYTEST_XDIST_WORKER" in os.environ else base  # this run's
    root = Path(__file__).resolve().parents[1]

    def run(argv: list[str]) -> tuple[int, str, Path]:
        where = shared / f"command-{hashlib.sha256(chr(0).join(argv).encode()).hexdigest()[:16]}"
        with FileLock(str(where) + ".lock"):
            if not (where / "code").exists():
                where.mkdir(exist_ok=True)
                r = subprocess.run([sys.executable, "-m", "hiac_design.cli", *argv, "-o",
                                    str(where / "out"), "--quiet"], cwd=root,
                                   capture_output=True, text=True, check=False)
                (where / "stdout").write_text(r.stdout)
                (where / "code").write_text(str(r.returncode))
        return (int((where / "code").read_text()), (where / "stdout").read_text(),
                where / "out")

    return run


@pytest.fixture
def cfg():
    return default_config()


def spd(rng: np.random.Generator, n: int, *, low: float, high: float) -> np.ndarray:
    """A random symmetric positive definite matrix with eigenvalues in [low, high]."""
    Qm, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Qm @ np.diag(rng.uniform(low, high, n)) @ Qm.T


@st.composite
def coupled_systems(draw, *, n_max: int = 3, p_max: int = 2):
    """A random coupled n-DOF environment and stage-1 settings (n = 1..3, p = 1..min(2, n)).

    p <= n because (27) needs VᵀV invertible (n = 1, p = 2 is refused on construction).
    """
    n = draw(st.integers(1, n_max))
    p = draw(st.integers(1, min(p_max, n)))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    Hm = spd(rng, n, low=0.01, high=1.0)
    Cm = spd(rng, n, low=0.1, high=5.0) + 0.3 * rng.standard_normal((n, n))
    Gm = spd(rng, n, low=1.0, high=1500.0)
    env = Environment(Hm, Cm, Gm)
    Hd = spd(rng, n, low=0.5, high=2.0)
    U = -spd(rng, p, low=0.1, high=2.0) + 0.5 * (lambda S: S - S.T)(rng.standard_normal((p, p)))
    V = rng.standard_normal((n, p)) + np.eye(n, p)
    ad = Adaptation(
        virtual_inertia=Hd, Q1=spd(rng, n, low=0.1, high=10.0),
        Q2=spd(rng, n, low=10.0, high=3e4), R=spd(rng, n, low=0.01, high=10.0), U=U, V=V,
    )
    return env, ad


def robot_axis(*, reference=None, **fields):
    """An axis model for a robot run: the default configuration's, with ``fields`` changed
    (its m, m̂ and b are the linear model's; a robot's own dynamics stand in their place) and
    ``reference`` = (U_r, V_r row, z0) replacing the stage-2 reference."""
    from hiac_design import default_config, resolve

    if reference is not None:
        U, V, z0 = (np.asarray(v, dtype=float) for v in reference)
        fields.update(Ur=U, Vr=V, z0=z0)
    return resolve(default_config()).axes[0].with_(**fields)


def assert_headlines_match(report: dict) -> None:
    """Every headline of a sign-off's report.json read against its checks' statuses (DESIGN
    2.17): "assessed" lists exactly the coverage items one applicable check assessed (the
    box, robot and log items, and the models, by the checks' own ``covers``); each verdict is
    the worst status of its applicable checks and its row names only what they cover; the
    box table lists every quantity with a range and a source, or "not assessed"."""
    from hiac_design.params import BOX_FIELDS

    checks = report["checks"]
    applicable = [c for c in checks if c["status"] != "not applicable"]
    cov = {c["item"]: c["assessed"] for c in report["coverage"]}
    # a model item is assessed iff one of its checks applies (the names say which model)
    nominal = [c for c in applicable if "nominal model" in c["name"] or "(52)" in c["name"]]
    implementation = [c for c in applicable if "implementation" in c["name"]
                      or c["name"].startswith("chosen α")]
    assert cov["nominal model"] == bool(nominal), report["headline"]
    assert cov["sampled implementation model"] == bool(implementation), report["headline"]
    box = [c for c in applicable if "uncertainty box" in c["name"] or "box's" in c["name"]]
    assert cov["uncertainty box"] == bool(box)
    robot = [c for c in applicable if c["name"].startswith("robot:")]
    assert cov["robot"] == bool(robot)
    head = report["headline"]
    said = head.split(" — ")[0]
    for item, ok in cov.items():
        if said.startswith("assessed: "):
            listed = said[len("assessed: "):].split(", ")
            assert (item in listed) == ok, (item, head)
    missing = head.split("not assessed: ")[1].split(", ")
    assert {i for i, ok in cov.items() if not ok} == set(missing) - {"nothing"}, head
    for kind in ("stability", "performance"):
        st = [c["status"] for c in applicable if c["kind"] == kind
              and c["status"] != "not verified"]
        want = ("not assessed" if not st else "fail" if "fail" in st else
                "marginal" if "marginal" in st else "pass")
        assert report["verdict"][kind] == want, kind
        assert f"{kind} {want.upper()}" in head
        covers = report["verdict_covers"][kind]
        # the verdict's row names nothing no applicable check of that kind covers
        assert ("nominal model" in covers) == any(c in nominal for c in applicable
                                                  if c["kind"] == kind)
        assert ("robot" in covers) == any(c in robot for c in applicable if c["kind"] == kind)
        assert ("uncertainty box" in covers) == any(c in box for c in applicable
                                                    if c["kind"] == kind)
    assert set(report["uncertainty_box"]) == set(BOX_FIELDS)
    for k, e in report["uncertainty_box"].items():
        assert (e["range"] is None) == (e["source"] == "not assessed"), (k, e)
