"""``hiac-design design`` (DESIGN 2.18): gains that pass the sign-off over the box, or what to
measure.

Independent references: the sign-off itself (the judge's goals are its checks' values, and
every design the tests produce is signed off by ``signoff OUT/config.toml``), a seeded random
sample of the same search space judged one by one (none better than the design beyond a
stated tolerance), and the user's file read back (only the designed keys changed).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiac_design import default_config, load_config, parse_config
from hiac_design.cli import main
from hiac_design.gain_design import TARGET_GAP_LIMIT, design_gains, judge
from hiac_design.tunables import search_space

ROOT = Path(__file__).parents[1]
ROS2 = (ROOT / "examples" / "ros2_admittance.toml").read_text() + "\n"


def test_the_judge_reads_the_signoffs_own_checks():
    """The embedded default at its own α = 0.5 ([design] fixes the duty cycle): each soft goal
    times its limit is the sign-off's check value, and the hard goals' margin is the least of
    the sign-off's three stability margins (the nominal model, the sampled model, the box)."""
    from hiac_design.signoff import run_signoff

    text = (ROOT / "examples" / "default.toml").read_text()
    cfg = parse_config(text + '\n[design]\nfixed = ["switching.duty_cycle"]\n')
    j = judge(cfg)
    assert j.alpha == 0.5 and j.feasible
    report = run_signoff(default_config())
    by = {c.name: c for c in report.checks}
    assert 0.1 * j.goals["target optimality"] == pytest.approx(
        by["target optimality (cost gap to the LQR target)"].value, rel=1e-9)
    assert 0.1 * j.goals["chosen α against α*"] == pytest.approx(
        by["chosen α against the duty-cycle map's α*"].value, rel=1e-9)
    assert 0.1 * j.goals["α* robust over the uncertainty box"] == pytest.approx(
        by["α* robust over the uncertainty box"].value, rel=1e-9)
    margins = [by[n].value for n in ("nominal stability: both modes and the switched system "
                                     "(52)", "sampled implementation stability margin",
                                     "sampled stability over the uncertainty box")]
    assert j.margin == pytest.approx(min(margins), abs=1e-9)
    assert j.binding == "target optimality" and not j.passes


CARTESIAN = ('[controller]\nkind = "cartesian-impedance"\n[switching]\nduty_cycle = 0.0\n'
             '[target]\ninertia = 1.0\ndamping = 20.0\nstiffness = 100.0\n'
             'reference_stiffness = 100.0\n')


@pytest.mark.parametrize(("extra", "key"), [
    ('[design]\nfixed = ["inner_loop.Kp"]\n', "design.fixed"),
    ('[design]\nbounds = { "inner_loop.Lp" = [-1.0, 10.0] }\n', "design.bounds.inner_loop.Lp"),
    ('[design]\nbounds = { "switching.period" = [0.0105, 0.02] }\n',
     "design.bounds.switching.period"),
    ('[design]\nbounds = { "switching.duty_cycle" = [0.2, 1.5] }\n',
     "design.bounds.switching.duty_cycle"),
    ('[design]\nfixed = ["switching.duty_cycle", "switching.period", "inner_loop.Lp", '
     '"inner_loop.Lv"]\n', "design.fixed"),
    ('[design]\nbounds = { "target.stiffness" = [1.0, 10.0] }\n', "design.bounds"),
    ('[signoff]\nbox = "robot"\n', "signoff.box"),
    ('[controller]\nkind = "cartesian-impedance"\n[switching]\nduty_cycle = 0.0\n',
     "target"),
    (CARTESIAN + '[design]\nbounds = { "translational_stiffness" = [10.0, 500.0] }\n',
     "design.bounds.translational_stiffness"),
    (CARTESIAN + '[design]\nfixed = ["admittance.mass"]\n', "design.fixed"),
    ('[implementation]\nforce_filter_cutoff = 100.0\n[design]\nbounds = '
     '{ "implementation.force_filter_cutoff" = [10.0, 2000.0] }\n',
     "design.bounds.implementation.force_filter_cutoff"),
    ('[design]\nbounds = { "implementation.force_filter" = [0.01, 0.5] }\n', "design.bounds"),
    (ROS2 + '[design]\nbounds = { "admittance.mass" = [0.0, 10.0] }\n',
     "design.bounds.admittance.mass"),
    (ROS2 + '[design]\nfixed = ["inner_loop.Lp"]\n', "design.fixed"),
    ('[controller]\nkind = "ros2-admittance"\n[switching]\nduty_cycle = 1.0\n', "target"),
])
def test_bad_design_input_is_refused_by_its_key_before_any_work(extra, key, tmp_path, capsys,
                                                                monkeypatch):
    """Bounds outside what the controller accepts, a fixed key that is not tunable, an empty
    search space, a target bound without a [target], a box that cannot be assessed, a
    controller design does not search yet, bounds the admittance controller's own
    definitions refuse (a mass of 0), a key that is not that controller's: exit 2, one line
    naming the key, nothing written and no candidate judged."""
    import hiac_design.gain_design as gd

    def never(*a, **k):
        raise AssertionError("a candidate was judged")

    monkeypatch.setattr(gd, "judge", never)
    p = tmp_path / "c.toml"
    p.write_text(extra)
    out = tmp_path / "out"
    assert main(["design", str(p), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert key in err and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.slow
def test_the_default_design_signs_off_and_no_random_candidate_beats_it(tmp_path, capsys):
    """The embedded default with its default box: ``design`` finds gains that pass both
    verdicts; ``signoff OUT/config.toml`` passes (exit 0); the file is the embedded default's
    text with only the designed keys changed, comments kept. The independent check: a seeded
    random sample of 2 000 candidates of the same space, judged by the sign-off's goals
    (:func:`judge`), has none with a better objective than the design's beyond 0.02 of
    margin (the design's tie-break once every goal passes: the most stable; 0.02 is a
    tolerance on the search, not on round-off). A candidate whose target-optimality goal
    alone is over its limit cannot pass, so its objective is a soft goal > 1 or a missed hard
    goal, worse than any passing design's: those are judged on a seeded 100 of them, each
    found not passing (the screen is the judge's own goal: the next tests), the rest
    (about 1 700) by that goal; every other candidate is judged."""
    import tomllib

    from hiac_design._search import target_screen

    out = tmp_path / "out"
    assert main(["design", "-o", str(out), "--json", "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["passed"] and payload["signed_off"] and payload["designed"]
    assert main(["signoff", str(out / "config.toml"), "-o", str(tmp_path / "s"),
                 "--quiet"]) == 0
    capsys.readouterr()
    text = (out / "config.toml").read_text()
    base = (ROOT / "hiac_design" / "data" / "default.toml").read_text()
    a, b = tomllib.loads(base), tomllib.loads(text)
    changed = {f"{s}.{k}" for s in b for k in b[s] if a.get(s, {}).get(k) != b[s][k]}
    assert changed == set(payload["change"])
    assert "# alpha" in text and "# C_d" in text  # the user's comments kept
    s = payload["search"]
    assert s["candidates"] == len(payload["candidates"]) and s["passing"] >= 1
    assert (out / "design_tradeoff.png").stat().st_size > 1000
    # the independent check: random candidates, each judged by the sign-off's goals
    cfg = default_config()
    space = search_space(cfg)
    screen = target_screen(cfg, space, limit=TARGET_GAP_LIMIT)
    rng = np.random.default_rng(20261224)
    best, passing, beaten, judged = payload["margin"], [], [], 0
    sample = [{t.key: t.value(x) for t, x in zip(space, u, strict=True)}
              for u in rng.random((2000, len(space)))]
    over = [screen(v) > 1.0 for v in sample]
    spot = set(rng.choice(np.flatnonzero(over), size=100, replace=False).tolist())
    for i, values in enumerate(sample):
        if over[i] and i not in spot:
            continue  # cannot pass: its objective is > 1, the design's −margin < 0
        j = judge(cfg, values)
        judged += 1
        if over[i]:
            assert not j.passes and j.objective > 1.0, values
        if j.passes:
            passing.append(j.margin)
            if j.margin > best + 0.02:
                beaten.append((j.values, j.margin))
    print(f"the design's margin {best:.4f}; {len(passing)} of 2000 random candidates pass "
          f"({judged} judged, {sum(over)} over the target goal alone), the best at "
          f"{max(passing, default=float('nan')):.4f}")
    assert sum(over) >= 1500  # the screen leaves most of the cube out: the spot check is real
    assert passing, "no random candidate passes: the check has nothing to compare"
    assert not beaten, (best, beaten)


@pytest.mark.slow
def test_when_none_passes_it_says_what_to_measure(tmp_path, capsys):
    """examples/optimal.toml held at α = 0.5 over a friction box b in [0.1, 1.6] alone
    (box = "none": exactly that key): α* moves with the friction, so no inner loop or period
    passes (exit 1, the binding goal named); narrowing the friction (bisection on its
    half-width) lets a design pass, and that design, applied to the file with the narrowed
    range, signs off (exit 0)."""
    from hiac_design.config import apply_change

    text = (ROOT / "examples" / "optimal.toml").read_text().replace(
        'duty_cycle = "optimal"', "duty_cycle = 0.5")
    text += ('\n[signoff]\nbox = "none"\nviscous_friction = [0.1, 1.6]\n'
             '[design]\nfixed = ["switching.duty_cycle"]\n')
    p = tmp_path / "c.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["design", str(p), "-o", str(out), "--json", "--quiet"]) == 1
    payload = json.loads(capsys.readouterr().out)
    assert not payload["passed"] and payload["binding"] == "α* robust over the uncertainty box"
    by = {n["key"]: n for n in payload["narrowing"]}
    assert set(by) == {"viscous_friction"}
    fr = by["viscous_friction"]
    assert fr["range"] is not None and fr["today"] == [0.1, 1.6]
    assert 0.1 < fr["range"][0] < fr["range"][1] < 1.6
    # the narrowest narrowing that works, applied: a design passes and signs off
    fixed = apply_change(text, {"signoff.viscous_friction": fr["range"], **fr["design"]})
    q = tmp_path / "narrowed.toml"
    q.write_text(fixed)
    assert main(["signoff", str(q), "-o", str(tmp_path / "s"), "--quiet"]) == 0
    cfg = load_config(q)
    assert judge(cfg).passes
    capsys.readouterr()


def test_the_search_is_seeded_and_honest():
    """Two runs with one seed judge the same candidates and find the same design; the
    summary counts what was judged."""
    cfg = load_config(ROOT / "examples" / "optimal.toml")
    a = design_gains(cfg, candidates=8, refine=5, seed=3)
    b = design_gains(cfg, candidates=8, refine=5, seed=3)
    assert [c.values for c in a.candidates] == [c.values for c in b.candidates]
    assert a.best.values == b.best.values
    s = a.summary()
    assert s["candidates"] == len(a.candidates) and s["feasible"] == a.feasible
    assert s["passing"] == sum(c.passes for c in a.candidates)


@pytest.mark.slow
def test_the_optimal_example_is_designed_and_signed_off(tmp_path, capsys):
    """examples/optimal.toml (the LQR target, kept: the file has no [target]): the design
    changes only the duty cycle, the period and the inner loop, and ``signoff`` of the file it
    writes passes; the search's best passes with the largest stability margin of every passing
    candidate it judged."""
    out = tmp_path / "out"
    assert main(["design", str(ROOT / "examples" / "optimal.toml"), "-o", str(out), "--json",
                 "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert set(payload["change"]) <= {"switching.duty_cycle", "switching.period",
                                      "inner_loop.Lp", "inner_loop.Lv"}
    import tomllib

    assert "target" not in tomllib.loads((out / "config.toml").read_text())
    assert main(["signoff", str(out / "config.toml"), "-o", str(tmp_path / "s"),
                 "--quiet"]) == 0
    passing = [c["margin"] for c in payload["candidates"] if c["feasible"] and c["soft"] <= 1]
    assert payload["margin"] == pytest.approx(max(passing))


@pytest.mark.slow
def test_the_admittance_controllers_gains_are_designed_and_load(tmp_path, capsys,
                                                                shared_command):
    """examples/ros2_admittance.toml, the stiffness kept at the user's 200 N/m: a mass,
    damping ratio, filter coefficient and joint damping that sign off (exit 0, and
    ``signoff OUT/config.toml`` exits 0); written into [target] as the rule reads it
    (C_d = 2 ζ √(M K), K_d = K'_d = K), and the file exported with --base from it has 0
    failures against the controller's shipped parameter definitions."""
    import tomllib

    from hiac_design.ros2_params import check, read_node

    # docs/design.md's command, run once for this test and that page's (its design.json is
    # the --json payload)
    code, _, out = shared_command(["design", "examples/ros2_admittance.toml"])
    assert code == 0
    payload = json.loads((out / "design.json").read_text())
    assert payload["passed"] and payload["alpha"] == 1.0
    assert set(payload["change"]) <= {"target.inertia", "target.damping",
                                      "implementation.force_filter",
                                      "controller.joint_damping"}
    t = tomllib.loads((out / "config.toml").read_text())["target"]
    assert t["stiffness"] == t["reference_stiffness"] == 200.0
    zeta = t["damping"] / (2 * np.sqrt(t["inertia"] * t["stiffness"]))
    assert 0.05 - 1e-9 <= zeta <= 5.0 + 1e-9
    assert main(["signoff", str(out / "config.toml"), "-o", str(tmp_path / "s"),
                 "--quiet"]) == 0
    capsys.readouterr()
    adm = tmp_path / "adm.yaml"
    assert main(["export", str(out / "config.toml"), "--to", "ros2-admittance", "--base",
                 str(ROOT / "examples" / "my_controllers.yaml"), "--ros-node",
                 "test_admittance_controller", "-o", str(adm), "--quiet"]) == 0
    capsys.readouterr()
    params = read_node(adm, "test_admittance_controller", parameter="test")
    assert check(params) == []
    assert params["admittance.mass"][2] == pytest.approx(t["inertia"])
    assert params["admittance.stiffness"][2] == pytest.approx(200.0)


def test_the_cartesian_impedance_stiffness_is_designed_within_franka_ros(tmp_path, capsys):
    """Franka's Cartesian impedance example on the axis model: a translational stiffness
    inside franka_ros's [0, 400] N/m that signs off (exit 0, and ``signoff OUT/config.toml``
    exits 0), written as K_d = K'_d; its franka_ros file is signed off (the sign-off judged
    that controller's own loop). Independently, a log grid of 64 stiffnesses over the same
    bounds, each judged by the sign-off's goals, has none that passes with a larger
    stability margin than the design's beyond 0.02."""
    import tomllib
    import yaml

    cfg_path = tmp_path / "cart.toml"
    cfg_path.write_text(CARTESIAN)
    out = tmp_path / "out"
    assert main(["design", str(cfg_path), "-o", str(out), "--json", "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["passed"] and payload["alpha"] == 0.0
    t = tomllib.loads((out / "config.toml").read_text())["target"]
    k = t["stiffness"]
    assert 0.0 <= k <= 400.0 and t["reference_stiffness"] == k
    assert main(["signoff", str(out / "config.toml"), "-o", str(tmp_path / "s"),
                 "--quiet"]) == 0
    capsys.readouterr()
    f = tmp_path / "cart.yaml"
    assert main(["export", str(out / "config.toml"), "--to", "cartesian-impedance", "--target",
                 "franka_ros", "-o", str(f), "--json", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["signed_off"] is True
    doc = yaml.safe_load(f.read_text())
    node = doc["cartesian_impedance_example_controller"]
    assert node["dynamic_reconfigure_compliance_param_node"]["translational_stiffness"] == k
    assert "hiac_design_signoff.signed_off: True" in f.read_text()
    cfg = parse_config(CARTESIAN)
    for kk in np.geomspace(1.0, 400.0, 64):
        j = judge(cfg, {"translational_stiffness": float(kk)})
        if j.passes:
            assert j.margin <= payload["margin"] + 0.02, (kk, j.margin, payload["margin"])


@pytest.mark.slow
def test_the_pandas_cartesian_impedance_says_why_no_franka_ros_stiffness_passes(tmp_path,
                                                                              capsys):
    """Franka's Cartesian impedance on the Panda (examples/panda.toml, 20–1 500 N/m, the
    Panda's box and poses): no translational stiffness inside franka_ros's [0, 400] N/m
    signs off, and the design says why — the goal that binds is target optimality (the
    Panda's LQR target wants K'_d ≠ K_d, the example pulls to its reference with K itself),
    which measuring the box better does not help (exit 1). Its best stiffness meets every
    hard goal, the robot's own checks included: the Panda runs the impedance law and its
    period map at every pose passes. Independently, 16 stiffnesses over the bounds, each
    judged by the sign-off's goals, all miss target optimality."""
    text = (ROOT / "examples" / "panda.toml").read_text().replace(
        'duty_cycle = "optimal"', "duty_cycle = 0.0")
    k = 200.0
    text = (f'[controller]\nkind = "cartesian-impedance"\n\n[target]\ninertia = 1.0\n'
            f"damping = {float(2.0 * np.sqrt(k))!r}\nstiffness = {k!r}\n"
            f"reference_stiffness = {k!r}\n\n"
            + text + "\n[design]\ncandidates = 8\nrefine = 8\n")
    p = tmp_path / "panda_cartesian.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["design", str(p), "-o", str(out), "--json", "--quiet"]) == 1
    payload = json.loads(capsys.readouterr().out)
    assert not payload["passed"] and payload["binding"] == "target optimality"
    assert "robot" not in payload["not_assessed"]
    assert all(n["range"] is None and "does not depend on the box" in n["why"]
               for n in payload["narrowing"])
    best = payload["change"]["target.stiffness"]
    assert 0.0 <= best <= 400.0
    report = json.loads((out / "report.json").read_text())
    robot = {c["name"]: c["status"] for c in report["checks"] if c["name"].startswith("robot")}
    assert robot["robot: the linear model's stability verdicts hold on it"] == "pass"
    cfg = parse_config(text)
    for kk in np.geomspace(1.0, 400.0, 16):
        j = judge(cfg, {"translational_stiffness": float(kk)})
        assert not j.passes and j.goals["target optimality"] > 1.0, (kk, j.goals)


def test_the_force_filters_cutoff_is_designed_where_the_file_runs_one():
    """[implementation] force_filter_cutoff (libfranka's low-pass) is a tunable parameter of
    the HIAC design where the file runs that filter: searched from a tenth of the configured
    cutoff to libfranka's kMaxCutoffFrequency (1/t_s); the design's value lies in it and the
    sign-off's own evaluator, run alone on the designed values, gives the design's verdict and
    margin (the filter reaches the judged model). A file without a filter has none to design."""
    cfg = parse_config("[implementation]\nforce_filter_cutoff = 100.0\n")
    space = {t.key: t for t in search_space(cfg)}
    t = space["implementation.force_filter_cutoff"]
    assert (t.low, t.high) == (10.0, 1000.0) and t.log
    assert "implementation.force_filter_cutoff" not in {x.key for x in
                                                        search_space(default_config())}
    found = design_gains(cfg, candidates=8, refine=8, seed=1)
    v = found.change["implementation.force_filter_cutoff"]
    assert 10.0 <= v <= 1000.0
    again = judge(cfg, dict(found.change))
    assert again.passes == found.passed
    assert again.margin == pytest.approx(found.best.margin, abs=1e-12)
    # the filter reaches the judged model: the designed file's axis runs libfranka's
    # first-order filter of that cutoff, a = 2π t_s f_c / (2π t_s f_c + 1) (franka's lowpass)
    from hiac_design import resolve
    from hiac_design.tunables import config_change

    designed = cfg.with_keys(config_change(cfg, found.change))
    w = 2 * np.pi * 1e-3 * v
    assert resolve(designed).axes[0].force_filter == pytest.approx(w / (w + 1), rel=1e-12)


def test_the_costly_goals_choose_the_first_shortlisted_candidate_that_meets_them():
    """The robot's checks and passivity run on the best candidates only, in the search's
    order, each distinct: with a costly goal that refuses the first two it is tried on, the
    design is the third distinct passing candidate of the ranking, found here by sorting
    every candidate judged; the two refused carry the goal they missed."""
    cfg = load_config(ROOT / "examples" / "optimal.toml")
    tried = []

    def costly(c, values):
        tried.append(dict(values))
        return (len(tried) > 2, "robot: a toy check (fail)" if len(tried) <= 2 else "")

    got = design_gains(cfg, candidates=32, refine=5, seed=1, costly=costly)
    ranked = sorted(got.candidates, key=lambda j: (j.objective, j.soft))
    distinct = []
    for j in ranked:
        if j.passes and all(j.values != d.values for d in distinct):
            distinct.append(j)
    assert len(distinct) >= 3  # not vacuous: the default has passing candidates to spare
    assert got.best.values == distinct[2].values and got.best.passes
    assert [s.values for s in got.shortlist] == [d.values for d in distinct[:3]] == tried
    assert [bool(s.costly) for s in got.shortlist] == [True, True, False]
    assert got.summary()["costly_goals"][0]["missed"] == "robot: a toy check (fail)"
    # none meets them: the best is kept, marked, and does not pass
    none = design_gains(cfg, candidates=32, refine=5, seed=1,
                        costly=lambda c, v: (False, "passivity: a toy check (fail)"))
    assert len(none.shortlist) == min(4, len(distinct)) and not none.passed
    assert none.best.values == distinct[0].values and none.best.costly.startswith("passivity")


def test_without_a_robot_or_passivity_no_costly_goal_runs(monkeypatch):
    """The embedded default has no [robot] and no passivity: the shortlist is empty and the
    design is the ranking's first (the costly goals are never called)."""
    import hiac_design.gain_design as gd

    monkeypatch.setattr(gd, "costly_goals", lambda *a: pytest.fail("a costly goal ran"))
    got = design_gains(default_config(), candidates=4, refine=3, seed=2)
    assert got.shortlist == () and got.best == min(got.candidates,
                                                   key=lambda j: (j.objective, j.soft))


@pytest.mark.slow
def test_a_robot_design_passes_the_robots_own_checks(tmp_path, capsys):
    """examples/two_link.toml has a [robot]: the design's shortlist runs the sign-off's robot
    checks (the arm's own period map at its poses) and the design is one that passes them;
    ``signoff OUT/config.toml`` then passes, its robot checks among its passes."""
    out = tmp_path / "d"
    assert main(["design", str(ROOT / "examples" / "two_link.toml"), "-o", str(out),
                 "--candidates", "4", "--refine", "16", "--json", "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    shortlist = payload["search"]["costly_goals"]
    assert shortlist and shortlist[-1]["passed"] and payload["passed"]
    written = load_config(out / "config.toml").to_dict()  # the file holds the shortlisted one
    for key, value in shortlist[-1]["values"].items():
        section, name = key.split(".", 1)
        assert written[section][name] == pytest.approx(value, rel=1e-12), key
    assert main(["signoff", str(out / "config.toml"), "-o", str(tmp_path / "s"),
                 "--json", "--quiet"]) == 0
    report = json.loads((tmp_path / "s" / "report.json").read_text())
    robot = [c for c in report["checks"] if c["name"].startswith("robot:")
             and c["status"] != "not applicable"]
    assert robot and all(c["status"] in ("pass", "not verified") for c in robot)


def test_a_box_range_the_signoff_refuses_is_said_not_narrowable():
    """A negative nominal viscous friction (the Panda's projected joint damping) derives a
    box interval below 0, which ``[signoff] viscous_friction`` refuses as a range: the
    narrowing says that quantity cannot be narrowed and why, and goes on with the others
    (before: exit 2 blaming a key the user never wrote)."""
    from hiac_design.gain_design import Judgement
    from hiac_design.narrowing import narrowing

    cfg = parse_config("[implementation]\nviscous_friction = -0.05\n")
    none = design_gains(cfg, candidates=1, refine=0,
                        evaluate=lambda c, v: Judgement(dict(v), None, False, -1.0, np.inf))
    got = {n["key"]: n for n in narrowing(
        cfg, none, steps=1, refine=0,
        evaluate=lambda c, v: Judgement(dict(v), None, False, -1.0, np.inf))}
    assert got["viscous_friction"]["range"] is None
    assert "must be >= 0" in got["viscous_friction"]["why"]
    assert len(got) > 1 and all(n["range"] is None for n in got.values())


def _panda_admittance_text(*, mass: float = 5.0, stiffness: float = 200.0) -> str:
    """examples/panda.toml with ros2_controllers' admittance controller (as
    examples/ros2_admittance.toml sets it: M = 5 kg, ζ = 1, K = 200 N/m, the joint PD
    downstream, the semi-implicit Euler of its update, its force filter)."""
    import re

    text = (ROOT / "examples" / "panda.toml").read_text()
    text = re.sub(r'duty_cycle = "optimal"', "duty_cycle = 1.0", text)
    text = text.replace("[implementation]", '[implementation]\ndesired_integrator = '
                        '"semi-implicit-euler"\nforce_filter = 0.05', 1)
    damping = 2.0 * float(np.sqrt(mass * stiffness))  # ζ = 1
    return ('[controller]\nkind = "ros2-admittance"\ndownstream = "pd"\n\n[target]\n'
            f"inertia = {mass!r}\ndamping = {damping!r}\nstiffness = {stiffness!r}\n"
            f"reference_stiffness = {stiffness!r}\n\n" + text)


@pytest.mark.slow
def test_the_pandas_admittance_gains_are_designed_and_load(tmp_path, capsys):
    """examples/panda.toml with [controller] kind = "ros2-admittance" (environments
    20–1500 N/m, the Panda's box), the stiffness fixed at the user's 1500 N/m: a mass,
    damping ratio, filter coefficient and joint damping that sign off (exit 0; ``signoff
    OUT/config.toml`` exits 0); the complete controller file the sign-off writes for the
    Panda has 0 failures against the shipped definitions and carries the designed gains on
    the task axis (z) alone; the Panda runs the rule itself, so the robot's checks (its own
    period map at every pose, the run, the approach) are goals of the design and pass."""
    import tomllib

    from hiac_design.ros2_params import check, read_node

    p = tmp_path / "panda.toml"
    p.write_text(_panda_admittance_text(mass=2.5, stiffness=1500.0)
                 + '\n[design]\nfixed = ["admittance.stiffness"]\ncandidates = 16\nrefine = 16\n')
    out = tmp_path / "out"
    assert main(["design", str(p), "-o", str(out), "--json", "--quiet"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["passed"] and payload["signed_off"] and payload["alpha"] == 1.0
    assert "robot" not in payload["not_assessed"]  # the robot runs the rule: assessed
    assert set(payload["change"]) <= {"target.inertia", "target.damping",
                                      "implementation.force_filter",
                                      "controller.joint_damping"}
    t = tomllib.loads((out / "config.toml").read_text())["target"]
    assert t["stiffness"] == t["reference_stiffness"] == 1500.0
    assert main(["signoff", str(out / "config.toml"), "-o", str(tmp_path / "s"),
                 "--quiet"]) == 0
    capsys.readouterr()
    params = read_node(tmp_path / "s" / "ros2_admittance.yaml", "admittance_controller",
                       parameter="test")
    assert check(params) == []
    assert params["admittance.selected_axes"] == [False, False, True, False, False, False]
    mass, zeta, k = (params[f"admittance.{n}"][2] for n in ("mass", "damping_ratio",
                                                             "stiffness"))
    assert mass == pytest.approx(t["inertia"]) and k == 1500.0
    assert 2.0 * zeta * np.sqrt(mass * k) == pytest.approx(t["damping"], rel=1e-9)
    assert params["joints"] == [f"panda_joint{i}" for i in range(1, 8)]


def test_a_controller_that_does_not_switch_is_judged_at_its_own_duty_cycle():
    """A ros2-admittance candidate on the Panda that misses stability over the box by 10⁻⁴
    at its one duty cycle: it was given the α of least ρ (0.15), which the design then wrote
    into switching.duty_cycle and the sign-off refused (exit 2 after a 3-minute design).
    Judged at α = 1 only, and the file written from it is one the controller accepts."""
    from hiac_design.config import apply_change
    from hiac_design.tunables import DUTY_CYCLE, config_change

    text = _panda_admittance_text()
    cfg = parse_config(text)
    values = {"admittance.mass": 0.0919, "admittance.damping_ratio": 0.678,
              "ft_sensor.filter_coefficient": 0.00367, "admittance.joint_damping": 8.09}
    j = judge(cfg, values)
    assert not j.feasible and j.alpha is None
    assert j.values[DUTY_CYCLE] == 1.0
    parse_config(apply_change(text, config_change(cfg, j.values)))  # accepted, not refused


@pytest.mark.parametrize("soft", [0.0, 0.5, 1.0, 1.5, 14.4, 1e3, 1e9, float("inf")])
@pytest.mark.parametrize("missed", [1e-9, 1e-4, 0.5, 1.0, 50.0, float("-inf")])
def test_no_soft_goal_is_traded_for_a_hard_one(soft, missed):
    """The search's objective ranks every candidate that meets the hard goals before every
    one that misses them, however far over its performance limit (the Panda's admittance
    design ranked a candidate missing stability by 10⁻⁴ before feasible ones 14.4× over the
    limit, and reported it as the best), and every passing one before both."""
    from hiac_design.gain_design import Judgement

    feasible = Judgement({}, 1.0, True, 0.05, soft)
    infeasible = Judgement({}, None, False, -missed, float("inf"))
    passing = Judgement({}, 1.0, True, 0.05, 0.5)
    assert passing.objective < infeasible.objective
    assert feasible.objective < infeasible.objective
    if not feasible.passes:
        assert passing.objective < feasible.objective


def test_a_goal_the_box_does_not_enter_is_not_bisected():
    """Where the goal that binds does not depend on the uncertainty box (target optimality:
    the Panda's admittance rule ties K'_d to K_d, 3.2x the limit at the LQR's own K_d), no
    narrowing of the box can help: each quantity says so, and nothing is judged (the
    bisection would have run 5 refinements per quantity, minutes, to find nothing); where a
    box goal binds, the bisection runs."""
    from hiac_design.gain_design import GainDesign, Judgement
    from hiac_design.narrowing import BOX_GOALS, NOT_THE_BOX, narrowing

    cfg = load_config(ROOT / "examples" / "optimal.toml")
    calls = []

    def counting(c, values):
        calls.append(values)
        return Judgement(dict(values), None, False, -1.0, float("inf"),
                         binding="sampled stability over the uncertainty box")

    for binding, judged in (("target optimality", False),
                            ("α* robust over the uncertainty box", True)):
        best = Judgement({}, 0.5, True, 0.1, 3.2, {binding: 3.2}, binding)
        calls.clear()
        got = narrowing(cfg, GainDesign(best, (best,), (), {}, 0), evaluate=counting)
        assert got and all(n["range"] is None for n in got)
        assert bool(calls) is judged, binding
        if not judged:
            assert all("does not depend on the box" in n["why"] for n in got)
    assert "target optimality" not in BOX_GOALS and "target optimality" in NOT_THE_BOX
    assert not BOX_GOALS & NOT_THE_BOX


def test_the_pattern_search_finds_a_known_minimum_and_skips_what_cannot_improve():
    """Hooke–Jeeves on a shifted quadratic with a hole (a ball around a point on the way
    where the function jumps up, as the design's objective does where α* moves) reaches the
    analytic minimiser to within its last step; a point ``skip`` names is not evaluated; the
    budget bounds the evaluations; a start outside the cube is clipped into it."""
    from hiac_design._search import pattern_search

    target = np.array([0.83, 0.21, 0.64])
    hole = np.array([0.5, 0.35, 0.5])
    calls = []

    def f(u):
        calls.append(u.copy())
        q = float(np.sum((u - target) ** 2))
        return q + (10.0 if np.linalg.norm(u - hole) < 0.08 else 0.0)

    u, fu, spent = pattern_search(f, [0.1, 0.9, 0.1], budget=400, min_step=1e-3)
    assert spent == len(calls) <= 400
    assert np.max(np.abs(u - target)) <= 2e-3, u
    assert fu == pytest.approx(float(np.sum((u - target) ** 2)))
    # skip: the half x0 < 0.5 cannot improve; none of it is evaluated after the start
    calls.clear()
    u, _, _ = pattern_search(f, [0.6, 0.5, 0.5], budget=400, min_step=1e-3,
                             skip=lambda v, current: v[0] < 0.5)
    assert all(c[0] >= 0.5 for c in calls[1:]) and np.max(np.abs(u - target)) <= 2e-3
    calls.clear()
    _, _, spent = pattern_search(f, [2.0, -1.0, 0.5], budget=7)
    assert spent == len(calls) == 7 and np.all((calls[0] >= 0) & (calls[0] <= 1))
    with pytest.raises(ValueError, match="budget"):
        pattern_search(f, [0.5, 0.5, 0.5], budget=0)


def test_the_target_screen_is_the_judges_target_goal():
    """The screen computes the target-optimality goal from the target keys alone; the judge
    computes it from the resolved candidate (:func:`judge`'s goals, the sign-off's check):
    equal to 1e-9 where the judge reaches the soft goals; a candidate the screen puts over 1
    never passes. None where the target is not searched."""
    from hiac_design._search import target_screen

    cfg = default_config()
    space = search_space(cfg)
    screen = target_screen(cfg, space, limit=TARGET_GAP_LIMIT)
    rng = np.random.default_rng(7)
    compared = 0
    for u in rng.random((24, len(space))):
        values = {t.key: t.value(x) for t, x in zip(space, u, strict=True)}
        j = judge(cfg, values)
        g = screen(values)
        if "target optimality" in j.goals:
            assert g == pytest.approx(j.goals["target optimality"], rel=1e-9)
            compared += 1
        if g > 1.0:
            assert not j.passes
    assert compared >= 5
    fixed = parse_config((ROOT / "hiac_design" / "data" / "default.toml").read_text()
                         + '[design]\nfixed = ["target.damping", "target.stiffness", '
                         '"target.reference_stiffness"]\n')
    assert target_screen(fixed, search_space(fixed), limit=TARGET_GAP_LIMIT) is None
