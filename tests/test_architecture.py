"""The layout's promises, checked on the source: data flows one way.

- no import cycle inside ``hiac_design`` (the import graph, read from the source with
  :mod:`ast`, is acyclic);
- nothing under ``stage1/`` or ``stage2/`` imports the configuration or the design module;
- no module is over 500 lines (the symbolic derivations aside);
- no file of the product mentions the design notes it was built from (the product states its
  models in docs/models.md);
- the public API offers the engines by name, and every name in ``__all__`` resolves.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import hiac_design

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hiac_design"


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Modules of ``hiac_design`` that ``path`` imports (at any level, also inside functions)."""
    mod = _module_name(path)
    package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("hiac_design")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("hiac_design"):
                continue
            out.add(target)
            for a in node.names:  # ``from . import x`` may import a submodule
                out.add(f"{target}.{a.name}")
    return out


MODULES = {_module_name(p): p for p in PKG.rglob("*.py")}


def _graph() -> dict[str, set[str]]:
    return {m: {t for t in _imports(p) if t in MODULES and t != m} for m, p in MODULES.items()}


def _find_cycle(g: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph by depth-first search (a back edge), or None."""
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for t in sorted(g.get(m, ())):
            if t.startswith(m + "."):  # a package importing its own submodules
                continue
            if state.get(t) == 1:
                return [*path, m, t]
            if t not in state and (found := visit(t, [*path, m])):
                return found
        state[m] = 2
        return None

    for m in sorted(g):
        if m not in state and (found := visit(m, [])):
            return found
    return None


def test_no_import_cycle():
    """The lazy public API in ``__init__`` imports nothing at import time (PEP 562), and a
    package's ``__init__`` re-exporting its submodules is not a cycle."""
    g = _graph()
    g["hiac_design"] = set()
    assert _find_cycle(g) is None, " -> ".join(_find_cycle(g))


def test_the_import_graph_is_read_and_cycles_are_found():
    """Not vacuous: the reader sees relative imports (also inside functions), and the search
    finds a cycle where there is one."""
    g = _graph()
    assert "hiac_design.design" in g["hiac_design.signoff.checks"]
    assert "hiac_design.stage2.implementation" in g["hiac_design.stage2.duty_map"]
    assert "hiac_design.stage2.certify" in g["hiac_design.signoff.checks"]  # in a function
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"a.x"}, "a.x": set()}) is None


@pytest.mark.parametrize("stage", ["stage1", "stage2"])
def test_engines_do_not_read_the_configuration(stage):
    for m, p in MODULES.items():
        if m.startswith(f"hiac_design.{stage}"):
            bad = {"hiac_design.config", "hiac_design.design"} & _imports(p)
            assert not bad, f"{m} imports {bad}"


def test_no_module_over_500_lines():
    long = {m: n for m, p in MODULES.items()
            if (n := len(p.read_text().splitlines())) > 500 and m != "hiac_design.symbolic"}
    assert not long


def test_the_product_does_not_cite_the_design_notes():
    files = [p for p in (*PKG.rglob("*"), *(ROOT / "docs").rglob("*"),
                         *(ROOT / "examples").rglob("*"), *(ROOT / "notebooks").rglob("*"),
                         ROOT / "README.md", ROOT / "benchmarks" / "duty_map.py")
             if p.is_file() and p.suffix in {".py", ".md", ".toml", ".ipynb", ".j2", ".yml"}]
    assert len(files) > 30
    cited = [str(p.relative_to(ROOT)) for p in files if "DESIGN" + ".md" in p.read_text()]
    assert not cited
    assert (ROOT / "docs" / "models.md").exists()


def test_public_api():
    wanted = {"duty_map", "sweep_nominal", "sweep_implementation", "certify_nominal",
              "certify_implementation", "learn", "simulate_data", "lqr_target",
              "environment_stiffness", "resolve", "Design", "run_signoff", "tune_inner_loop",
              "optimal_alpha", "evaluate", "adapt_impedance"}
    assert wanted <= set(hiac_design.__all__)
    for name in hiac_design.__all__:
        assert getattr(hiac_design, name) is not None
    with pytest.raises(AttributeError):
        _ = hiac_design.no_such_name
    # the first release's names stay importable
    from hiac_design.adp import learn, simulate_data  # noqa: F401
    from hiac_design.stage2.regions import RegionResult

    assert RegionResult is hiac_design.SweepResult
