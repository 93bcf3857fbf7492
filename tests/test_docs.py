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
    text = (DOCS / "duty-map.md").read_text()
    for value in ("0.85", "0.55", "0.30"):
        assert value in text


def test_duty_map_table_matches_the_computation(cfg):
    """The α* printed in docs/duty-map.md are what duty_map computes (linear model)."""
    from hiac_design.stage1.stiffness import desired_stiffness
    from hiac_design.stage2.duty_map import duty_map

    rows = {r.split("|")[1].strip(): r for r in (DOCS / "duty-map.md").read_text().splitlines()
            if r.startswith("| soft") or r.startswith("| medium") or r.startswith("| stiff")}
    for name, ke in (("soft", 20.0), ("medium", 150.0), ("stiff", 1000.0)):
        kd = desired_stiffness(ke, Q2=30000.0, R=1.0)
        a = float(duty_map(cfg, desired_stiffness=[kd]).alpha_opt[0])
        cells = [c.strip() for c in rows[name].split("|")]
        assert cells[3] == f"{kd:.2f}"
        assert cells[4] == f"{a:.2f}"
