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


ENGINES = ("hiac_design.stage1", "hiac_design.stage2", "hiac_design.robots")
CONFIG = "hiac_design.config"


def _in(module: str, packages) -> bool:
    return any(module == p or module.startswith(p + ".") for p in packages)


@pytest.mark.parametrize("engine", ENGINES)
def test_engines_do_not_read_the_configuration(engine):
    """No engine module imports the configuration (its TOML schema included) or the design:
    engines take parameter objects and axis models."""
    for m, p in MODULES.items():
        if _in(m, [engine]):
            bad = {t for t in _imports(p) if _in(t, [CONFIG, "hiac_design.design"])}
            assert not bad, f"{m} imports {bad}"


def test_the_configuration_imports_no_engine():
    """The configuration layer reads TOML into parameter objects; it imports no engine
    package, the design, the sign-off or the command line (data flows one way)."""
    config = [m for m in MODULES if _in(m, [CONFIG])]
    assert len(config) >= 5  # the package, its schema, sections, signoff, robot, loader
    for m in config:
        bad = {t for t in _imports(MODULES[m])
               if _in(t, [*ENGINES, "hiac_design.design", "hiac_design.signoff",
                          "hiac_design.cli"])}
        assert not bad, f"{m} imports {bad}"


def test_the_parameter_objects_know_no_toml():
    """``params`` (what the engines take) has no section names, dotted keys or TOML writing:
    that is the configuration's schema (``config.schema``)."""
    tree = ast.parse(MODULES["hiac_design.params"].read_text())
    names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert not names & {"key", "to_dict", "to_toml"}, names & {"key", "to_dict", "to_toml"}
    assigned = {t.id for n in ast.walk(tree) if isinstance(n, ast.AnnAssign | ast.Assign)
                for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
                if isinstance(t, ast.Name)}
    assert "section" not in assigned
    assert not {t for t in _imports(MODULES["hiac_design.params"]) if _in(t, [CONFIG])}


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

    # the first release's RegionResult is SweepResult, and says so
    from hiac_design.stage2 import regions, sweeps

    for where in (regions, sweeps, hiac_design):
        with pytest.warns(DeprecationWarning, match="RegionResult is deprecated; use SweepResult"):
            assert where.RegionResult is hiac_design.SweepResult
    assert "RegionResult" not in hiac_design.__all__


# --- one place for each decision (read from the source with ast) ---------------------------

def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            yield (f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")), node


def _definitions(name: str) -> list[str]:
    return [m for m, p in MODULES.items()
            for n in ast.walk(ast.parse(p.read_text()))
            if isinstance(n, ast.FunctionDef | ast.ClassDef) and n.name == name]


_ALPHA = ("alpha", "a_snap", "a_opt", "a_nom", "a_corner")


def _snaps_alpha(node: ast.Call) -> bool:
    """``round(α N)``-like: rounding a product in which a duty cycle takes part."""
    if not node.args or not isinstance(node.args[0], ast.BinOp):
        return False
    text = ast.unparse(node.args[0])
    return isinstance(node.args[0].op, ast.Mult) and any(a in text for a in _ALPHA)


def _snapping_sites(source: str) -> list[str]:
    return [ast.unparse(n) for name, n in _calls(ast.parse(source))
            if name in ("round", "floor", "rint", "int") and _snaps_alpha(n)]


def test_alpha_is_snapped_in_one_place():
    """The schedule's rounding of α onto j/N is :func:`snap_alpha`'s (and ``alpha_index``
    built on it): no other module rounds a product of α."""
    assert _definitions("snap_alpha") == ["hiac_design.stage2.implementation.model"]
    found = {m: sites for m, p in MODULES.items()
             if m != "hiac_design.stage2.implementation.model"
             and (sites := _snapping_sites(p.read_text()))}
    assert not found, found
    assert _snapping_sites("j = round(a_snap * N)") == ["round(a_snap * N)"]  # not vacuous


def _literal_grid_sites(source: str) -> list[str]:
    """Grid sizes written as numbers: ``points=21``, ``stiffness_grid(lo, hi, 60)``,
    ``np.linspace(0, 1, 21)``, ``np.arange(2, 41) * ts``."""
    out = []
    for name, n in _calls(ast.parse(source)):
        kw = [k for k in n.keywords if k.arg and k.arg.endswith("points")
              and isinstance(k.value, ast.Constant) and isinstance(k.value.value, int)]
        third = (name in ("linspace", "stiffness_grid") and len(n.args) >= 3
                 and isinstance(n.args[2], ast.Constant))
        whole = (name == "arange" and len(n.args) >= 2
                 and all(isinstance(a, ast.Constant) for a in n.args[:2]))
        if kw or third or whole:
            out.append(ast.unparse(n))
    return out


def test_the_grid_sizes_are_named_in_one_place():
    """Every grid the commands and the sign-off use takes its size from ``Design.grids``
    (``hiac_design/grids.py``); the engines size their own inner grids from arguments."""
    outside = [m for m in MODULES if not _in(m, [*ENGINES, "hiac_design.grids",
                                                 "hiac_design.symbolic"])]
    found = {m: sites for m in outside if (sites := _literal_grid_sites(MODULES[m].read_text()))}
    assert not found, found
    assert _literal_grid_sites("f(points=21); np.linspace(0, 1, 21)") == [
        "f(points=21)", "np.linspace(0, 1, 21)"]


def _convention_tuples(source: str) -> list[str]:
    return [ast.unparse(n) for n in ast.walk(ast.parse(source))
            if isinstance(n, ast.Tuple | ast.List | ast.Set)
            and any(isinstance(e, ast.Constant) and e.value in ("after-command", "rk4",
                                                                 "explicit-euler")
                    for e in n.elts)]


def test_the_conventions_and_their_rule_are_stated_once():
    """The conventions' values are listed in ``params.CONVENTIONS`` only, and the rule
    "after-command needs a delay" is ``params.check_conventions``'s only."""
    found = {m: t for m, p in MODULES.items() if m != "hiac_design.params"
             and (t := _convention_tuples(p.read_text()))}
    assert not found, found
    rule = {m for m, p in MODULES.items() if "algebraic" in p.read_text()
            and "after-command" in p.read_text() and "force_delay_samples >= 1" in p.read_text()}
    assert rule == {"hiac_design.params"}, rule
    assert _definitions("check_conventions") == ["hiac_design.params"]
    assert _convention_tuples('X = ("before-command", "after-command")')  # not vacuous


def _law_sites(source: str) -> list[str]:
    """Expressions of the HIAC law: K'_d times the reference x0 (in (30) and (31))."""
    def names(e):
        if isinstance(e, ast.Subscript) and isinstance(e.slice, ast.Constant):
            return str(e.slice.value)
        return getattr(e, "attr", None) or getattr(e, "id", None) or ""

    return [ast.unparse(n) for n in ast.walk(ast.parse(source))
            if isinstance(n, ast.BinOp) and isinstance(n.op, ast.Mult)
            and {names(n.left), names(n.right)} & {"Kd_ref", "kdr", "kd_ref"}
            and {names(n.left), names(n.right)} & {"x0"}]


def test_the_control_law_is_written_once():
    """The law (28)–(33) is :func:`control_law`'s; the exact evaluator's per-sample maps,
    the reference loop and the robots call it (the sympy derivations of (49)–(50) in
    ``symbolic`` are the law's independent statement, not a copy)."""
    found = {m: t for m, p in MODULES.items()
             if m not in ("hiac_design.stage2.implementation.law", "hiac_design.symbolic")
             and (t := _law_sites(p.read_text()))}
    assert not found, found
    assert _law_sites(MODULES["hiac_design.stage2.implementation.law"].read_text())
    for m in ("stage2.implementation.model", "stage2.implementation.loop", "robots.simulate"):
        assert "control_law" in MODULES[f"hiac_design.{m}"].read_text(), m
    assert _law_sites('v = (F - g["Kd"] * x + g["Kd_ref"] * x0) / g["Hd"]')  # not vacuous



def test_options_are_keyword_only():
    """Every option of a public function (a parameter with a default) is keyword-only; what
    stays positional is the objects the function is about (the model's matrices, the axes,
    the environment and weights), never a number a reader has to look up the place of."""
    import inspect

    loose = {}
    for name in hiac_design.__all__:
        obj = getattr(hiac_design, name)
        if not inspect.isfunction(obj):
            continue
        params = list(inspect.signature(obj).parameters.values())
        # the first may be optional (load_config's path: None is the embedded default)
        bad = [p.name for p in params[1:] if p.kind is p.POSITIONAL_OR_KEYWORD
               and (p.default is not p.empty or p.name in ("horizon", "tol"))]
        if bad:
            loose[name] = bad
    assert not loose, loose


def _box_declarations(source: str) -> list[str]:
    """Classes that declare the box's quantities as their fields."""
    return [n.name for n in ast.walk(ast.parse(source)) if isinstance(n, ast.ClassDef)
            and {s.target.id for s in n.body if isinstance(s, ast.AnnAssign)
                 and isinstance(s.target, ast.Name)} >= {"force_delay_samples",
                                                         "inertia_estimate_ratio"}]


def test_the_box_fields_are_declared_once():
    """The uncertainty box's quantities are ``params.UncertaintyBox``'s fields and
    ``params.BOX_FIELDS``'s keys; ``[signoff]`` holds one UncertaintyBox, the sign-off's
    box engine reads the same."""
    found = {m: c for m, p in MODULES.items() if (c := _box_declarations(p.read_text()))}
    assert found == {"hiac_design.params": ["UncertaintyBox"]}, found
    from dataclasses import fields

    from hiac_design.params import BOX_FIELDS, UncertaintyBox

    assert list(BOX_FIELDS) == [f.name for f in fields(UncertaintyBox)]
    assert _box_declarations("class B:\n    force_delay_samples: int\n"
                             "    inertia_estimate_ratio: float\n") == ["B"]
