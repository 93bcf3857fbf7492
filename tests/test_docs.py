"""The generated theory page is up to date, and the docs cite what they must."""

from pathlib import Path

from hiac_design.symbolic import theory_markdown

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_theory_page_is_generated_from_the_derivations():
    assert (DOCS / "theory.md").read_text() == theory_markdown(), \
        "regenerate: python -c 'from hiac_design.symbolic import theory_markdown as t; " \
        "open(\"docs/theory.md\", \"w\").write(t())'"


def test_theory_page_cites_the_equations_and_F3():
    text = (DOCS / "theory.md").read_text()
    for ref in ("(49)", "(50)", "(61)", "FINDINGS F3", "FINDINGS F1"):
        assert ref in text
    assert "for every } \\alpha" in text


def test_duty_map_page_compares_with_the_paper():
    """The page's α* table carries the paper's values of Section 4.3 in its paper column
    (0.85 / 0.55 / 0.3 for soft / medium / stiff), row by row."""
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.split("|")]
            for r in (DOCS / "duty-map.md").read_text().splitlines()
            if r.startswith(("| soft", "| medium", "| stiff"))}
    paper = {"soft": 0.85, "medium": 0.55, "stiff": 0.30}
    for name, value in paper.items():
        assert float(rows[name][-2]) == value


def test_duty_map_table_matches_the_computation(cfg):
    """The α* printed in docs/duty-map.md are what duty_map computes (linear model)."""
    from hiac_design import desired_stiffness, resolve

    rows = {r.split("|")[1].strip(): r for r in (DOCS / "duty-map.md").read_text().splitlines()
            if r.startswith("| soft") or r.startswith("| medium") or r.startswith("| stiff")}
    for name, ke in (("soft", 20.0), ("medium", 150.0), ("stiff", 1000.0)):
        kd = desired_stiffness(ke, Q2=30000.0, R=1.0)
        a = float(resolve(cfg).duty_map(desired_stiffness=[kd]).alpha_opt[0])
        cells = [c.strip() for c in rows[name].split("|")]
        assert cells[3] == f"{kd:.2f}"
        assert cells[4] == f"{a:.2f}"


def test_adp_table_matches_the_study(cfg):
    """docs/adp.md's table is what adp_error_study computes (seeded)."""
    import numpy as np

    from hiac_design import adp_error_study

    rows = [r for r in (DOCS / "adp.md").read_text().splitlines() if r.startswith("| 1 kHz")
            or r.startswith("| 2 kHz") or r.startswith("| 500 Hz")]
    rate = {"1 kHz": 1e-3, "2 kHz": 5e-4, "500 Hz": 2e-3}
    for row in rows:
        c = [x.strip() for x in row.split("|")[1:-1]]
        err = adp_error_study(cfg.environment, cfg.adaptation, sample_times=(rate[c[0]],),
                              force_noise=(float(c[1]),),
                              velocity_noise=(float(c[2]),), intervals=(60, 200),
                              seeds=(0, 1, 2))
        for cell, values in zip(c[3:], err.values.reshape(2, 3), strict=True):
            ok = values[np.isfinite(values)]  # a failed seed is NaN and is counted, not hidden
            want = ("—" if not ok.size else f"{np.median(ok):.1e}"
                    + ("" if ok.size == 3 else f" ({ok.size} of 3 seeds)"))
            assert cell == want


def test_user_guide_code_runs():
    """Every Python block of docs/user-guide.md runs, in order, on the public API."""
    import re

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    text = (DOCS / "user-guide.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) >= 6
    scope: dict = {}
    for block in blocks:
        exec(compile(block, "user-guide.md", "exec"), scope)
    plt.close("all")


def test_duty_map_page_tables_are_generated():
    """Every generated table of docs/duty-map.md is what hiac_design.stage2.studies computes
    now (the page is rewritten by docs/figures/make_duty_map_tables.py)."""
    import importlib.util
    import re

    spec = importlib.util.spec_from_file_location(
        "make_duty_map_tables", DOCS / "figures" / "make_duty_map_tables.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = (DOCS / "duty-map.md").read_text()
    tables = mod.generated_tables()
    assert set(tables) == {"conventions", "parameters", "targets"}
    for name, table in tables.items():
        m = re.search(rf"<!-- generated: {name} -->\n(.*?)\n<!-- end: {name} -->", text, re.S)
        assert m, name
        assert m.group(1) == table, name
    # the claims the page makes in words, against the same numbers
    conv = {r.split("|")[1].strip(): r for r in tables["conventions"].splitlines()[2:]}
    default = [float(c) for c in conv["before-command, M = 1, plant = zoh"].split("|")[5:8]]
    assert min(default) > 1.5  # pure admittance diverges in all three environments
    for label in ("after-command, M = 1, plant = zoh", "before-command, M = 10, plant = zoh",
                  "before-command, M = 1, plant = semi-implicit-euler",
                  "before-command, M = 1, plant = rk4"):
        rho = [float(c) for c in conv[label].split("|")[5:8]]
        assert rho[0] < 0.9 and rho[1] < 0.9 and abs(rho[2] - 1) < 0.01
    targets = [r.split("|")[2:5] for r in tables["targets"].splitlines()[2:]]
    assert targets[0] == targets[1] == targets[2]  # K'_d and the ADP targets do not move α*


def test_the_cli_reference_lists_every_flag_of_the_parser():
    """docs/reference/cli.md names every flag of every sub-command (read from the argument
    parser itself), so the reference cannot fall behind the command line."""
    import argparse
    from pathlib import Path

    from hiac_design.cli.arguments import build_parser

    text = (Path(__file__).resolve().parents[1] / "docs" / "reference" / "cli.md").read_text()
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    common = {"-h", "--help", "--json", "--debug", "--quiet", "--explain", "--version"}
    missing = {}
    for name, p in sub.choices.items():
        flags = {o for a in p._actions for o in a.option_strings if o.startswith("--")}
        lost = sorted(f for f in flags - common if f not in text)
        if lost:
            missing[name] = lost
    assert not missing, missing
