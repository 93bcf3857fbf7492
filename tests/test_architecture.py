"""The layout's promises, checked on the source: data flows one way.

- no import cycle inside ``hiac_design`` (the import graph, read from the source with
  :mod:`ast`, is acyclic);
- nothing under ``stage1/``, ``stage2/`` or ``robots/`` imports the configuration or the design;
- no module is over 500 lines (the symbolic derivations aside), no function over 100 and at
  most 8 over 80;
- no file of the product mentions the design notes it was built from (the product states its
  models in docs/models.md);
- the public API offers the engines by name, and every name in ``__all__`` resolves;
- the configuration and the engines do not import each other, and the parameter objects know
  no TOML;
- one definition site each for the snapping of α, the grid sizes, the conventions and their
  rule, the control law and the uncertainty box's fields (read with :mod:`ast`);
- every option of a public function is keyword-only;
- every public name documents its arguments as its signature names them (numpydoc, with
  Returns, and a running Example for the engines).
"""

from __future__ import annotations

import ast
import doctest
import enum
import inspect
import re
from pathlib import Path

import pytest
from griffe import Docstring, DocstringSectionKind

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
    """Modules of ``hiac_design`` that ``path`` imports (at any level, also inside functions,
    also through importlib)."""
    mod = _module_name(path)
    package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
    return _imports_of_source(path.read_text(), package=package)


def _imports_of_source(text: str, *, package: str = "hiac_design") -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(text)):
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
        elif isinstance(node, ast.Call) and _dynamic_target(node, package):
            out.add(_dynamic_target(node, package))
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and _REFERENCE.fullmatch(node.value)):
            out.add(node.value.split(":")[0])  # a registry's "module:attribute", loaded lazily
    return out


_REFERENCE = re.compile(r"hiac_design(\.\w+)*:\w+")


def _dynamic_target(call: ast.Call, package: str) -> str | None:
    """The module of ``importlib.import_module("…"[, package])`` or ``__import__("…")``
    with a literal name (a relative one resolved against ``package``), else None."""
    func = call.func
    name = getattr(func, "attr", None) if isinstance(func, ast.Attribute) else getattr(
        func, "id", None)
    if name not in ("import_module", "__import__") or not call.args:
        return None
    first = call.args[0]
    if not (isinstance(first, ast.Constant) and isinstance(first.value, str)):
        return None
    target = first.value
    if target.startswith("."):
        dots = len(target) - len(target.lstrip("."))
        base = package.split(".")
        target = ".".join([*base[:len(base) - dots + 1], target.lstrip(".")])
    return target if target.startswith("hiac_design") else None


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
    package's ``__init__`` re-exporting its submodules is not a cycle. Imports through
    importlib and a registry's "module:attribute" strings are edges too.

    The root's lazy table is the one door that is not an edge: the public API. One module
    goes through it, the deprecated ``RobotSetup.from_settings`` (it asks the public API for
    the design layer's builder, and goes with the name)."""
    g = _graph()
    g["hiac_design"] = set()
    assert _find_cycle(g) is None, " -> ".join(_find_cycle(g))
    through_the_door = {m for m, p in MODULES.items() for node in ast.walk(ast.parse(
        p.read_text())) if isinstance(node, ast.Import)
        and any(a.name == "hiac_design" for a in node.names)}
    assert through_the_door == {"hiac_design.robots.setup"}


def test_the_import_graph_is_read_and_cycles_are_found():
    """Not vacuous: the reader sees relative imports (also inside functions), and the search
    finds a cycle where there is one."""
    g = _graph()
    assert "hiac_design.design" in g["hiac_design.signoff.checks"]
    assert "hiac_design.stage2.implementation" in g["hiac_design.stage2.duty_map"]
    assert "hiac_design.stage2.certify" in g["hiac_design.signoff.checks"]  # in a function
    # dynamic imports are read too: a literal importlib.import_module / __import__, and a
    # registry's "module:attribute" string
    assert "hiac_design.signoff.controllers" in g["hiac_design.controllers._hiac"]
    assert _imports_of_source('importlib.import_module("hiac_design.design")') == {
        "hiac_design.design"}
    assert _imports_of_source('__import__("hiac_design.stage1")') == {"hiac_design.stage1"}
    assert _imports_of_source('importlib.import_module(".x", __package__)',
                              package="hiac_design.cli") == {"hiac_design.cli.x"}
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


def _functions():
    """(lines, module, qualified name) of every function of the package, docstring included."""
    for m, p in MODULES.items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                yield node.end_lineno - node.lineno + 1, m, node


def test_no_function_over_100_lines_and_at_most_8_over_80():
    """A function a newcomer reads top to bottom: none over 100 lines, at most 8 over 80."""
    sizes = [(n, f"{m}.{f.name}") for n, m, f in _functions()]
    assert not [s for s in sizes if s[0] > 100]
    over = sorted(s for s in sizes if s[0] > 80)
    assert len(over) <= 8, over


def _parameters(f: ast.FunctionDef) -> int:
    """A function's parameters: every named one but self and cls, and ``*args`` and
    ``**kwargs`` one each (a keyword object is one)."""
    a = f.args
    named = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs if x.arg not in ("self", "cls")]
    return len(named) + (a.vararg is not None) + (a.kwarg is not None)


def test_no_function_over_10_parameters():
    """What a caller gives fits in one look: no function takes over 10 parameters; what
    belongs together is one keyword object (TuneSearch, LogBiases, Exploration, a
    RobotSetup), and the executor is the enclosing block's, never an argument. 0.1's
    keywords are folded by ``regrouped`` outside the signature, which stays the new one."""
    over = sorted(f"{m}.{f.name}: {_parameters(f)}" for _, m, f in _functions()
                  if _parameters(f) > 10)
    assert not over, over
    from hiac_design.robots.validate import validate_linear_model
    from hiac_design.stage2.tune import tune_inner_loop

    for fn in (validate_linear_model, tune_inner_loop):  # the reader counts as inspect does
        found = [f for _, m, f in _functions() if m == fn.__module__ and f.name == fn.__name__]
        assert _parameters(found[0]) == len(inspect.signature(fn).parameters) <= 10
    for _, m, f in _functions():  # no engine takes the executor: it travels one way
        names = {x.arg for x in f.args.args + f.args.kwonlyargs}
        assert "executor" not in names or m in ("hiac_design.compute", "hiac_design._dask") \
            or f.name.startswith("_"), f"{m}.{f.name}"


def test_a_quantity_has_one_name_and_its_symbols_one_table():
    """No class of the package has a property that only returns one of its own fields under
    another name (a second name per quantity); the equations' symbols of the axis model are
    one table (``SYMBOLS``), each the field it names."""
    import dataclasses

    from hiac_design.stage2.implementation import model

    aliases = []
    for m, p in MODULES.items():
        for cls in (n for n in ast.walk(ast.parse(p.read_text())) if isinstance(n, ast.ClassDef)):
            fields = {n.target.id for n in cls.body if isinstance(n, ast.AnnAssign)
                      and isinstance(n.target, ast.Name)}
            for f in cls.body:
                if isinstance(f, ast.FunctionDef) and any(
                        ast.unparse(d) == "property" for d in f.decorator_list):
                    body = [n for n in f.body if not (isinstance(n, ast.Expr)
                                                      and isinstance(n.value, ast.Constant))]
                    if (len(body) == 1 and isinstance(body[0], ast.Return)
                            and ast.unparse(body[0].value) in {f"self.{x}" for x in fields}):
                        aliases.append(f"{m}.{cls.name}.{f.name}")
    assert not aliases, aliases
    axis = model.AxisModel
    names = {f.name for f in dataclasses.fields(axis)}
    assert set(model.SYMBOLS.values()) <= names and not set(model.SYMBOLS) & names
    from hiac_design import default_config, resolve

    a = resolve(default_config()).axes[0]
    assert all(getattr(a, s) == getattr(a, f) for s, f in model.SYMBOLS.items())


def test_a_legacy_catcher_only_renames():
    """A ``**legacy`` catcher maps old keywords to new ones (``legacy_keywords``) and gives no
    required argument a default to tell an old call by: the first release's robot calls are
    told by ``first_release_call``, their required arguments required."""
    catchers = [(m, f) for _, m, f in _functions() if f.args.kwarg is not None
                and f.args.kwarg.arg == "legacy"]
    assert catchers  # simulate_loop's renames
    for m, f in catchers:
        called = {n.func.id for n in ast.walk(f) if isinstance(n, ast.Call)
                  and isinstance(n.func, ast.Name)}
        assert "legacy_keywords" in called and "old_robot_call" not in called, f"{m}.{f.name}"
    from hiac_design.robots.adaptation import adapt_on_robot
    from hiac_design.robots.simulate import simulate_robot

    for fn, required in ((simulate_robot, ["setup", "axis_model", "runs"]),
                         (adapt_on_robot, ["setup", "axis_model", "adaptation"])):
        params = inspect.signature(fn).parameters.values()
        assert [p.name for p in params if p.default is inspect.Parameter.empty
                and p.kind is p.POSITIONAL_OR_KEYWORD] == required


def test_the_function_reader_sees_every_function():
    """Not vacuous: the reader finds the functions, private ones too, and counts their lines
    as inspect does (a second reader)."""
    from hiac_design.robots import loop
    from hiac_design.stage2 import passivity

    found = {f"{m}.{f.name}": n for n, m, f in _functions()}
    for fn in (loop.run_robot, passivity._lti_required_damping):
        assert found[f"{fn.__module__}.{fn.__name__}"] == len(inspect.getsourcelines(fn)[0])
    assert found["hiac_design.robots.loop.run_robot"] > 80  # one of the long ones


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
        with pytest.warns(DeprecationWarning,
                          match="RegionResult is deprecated and is removed in 0.3.0; use "
                                "SweepResult"):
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
    """The law (28)–(33) is :func:`control_law`'s, in the HIAC controller's module; the exact
    evaluator's per-sample maps and the reference loop call the controller's update
    (``command``), the robots its task controller (the sympy derivations of (49)–(50) in
    ``symbolic`` are the law's independent statement, not a copy)."""
    home = "hiac_design.controllers._hiac"
    found = {m: t for m, p in MODULES.items()
             if m not in (home, "hiac_design.symbolic") and (t := _law_sites(p.read_text()))}
    assert not found, found
    assert _law_sites(MODULES[home].read_text())
    for m in ("stage2.implementation.maps", "stage2.implementation.loop"):
        assert ".command(" in MODULES[f"hiac_design.{m}"].read_text(), m
    assert "task_controller(" in MODULES["hiac_design.robots.simulate"].read_text()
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


# --- the curated public API documents itself ----------------------------------------------
# As python-control's ``docstrings_test.py``: every name of ``hiac_design.__all__`` has a
# docstring that griffe (the parser the API reference page is rendered with) reads as numpydoc,
# with a Parameters section naming exactly the arguments of its signature (a class: of its
# constructor), a Returns section (functions), and, for the engines of stage 1 and stage 2, an
# Examples section whose examples run (doctest) and print what they say.

NAMES = [n for n in hiac_design.__all__ if n != "__version__"]
ENGINES = ("hiac_design.stage1", "hiac_design.stage2")


def _sections(obj) -> dict:
    doc = inspect.getdoc(obj) or ""
    out: dict = {}
    for s in Docstring(doc).parse("numpy", warnings=False):
        out.setdefault(s.kind, []).append(s)
    return out


def _documented_names(sections: dict) -> list[str]:
    """The names of the Parameters sections (a result dataclass may call its constructor's
    arguments Attributes: they are the same names)."""
    names = []
    for kind in (DocstringSectionKind.parameters, DocstringSectionKind.other_parameters,
                 DocstringSectionKind.attributes):
        for s in sections.get(kind, []):
            names += [p.name.lstrip("*") for p in s.value]
    return names


def _signature_names(obj) -> list[str] | None:
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return None
    return [p.name for p in sig.parameters.values() if p.name != "self"]


def _owner_of_init(cls):
    """The public class whose constructor ``cls`` uses (itself, or the base it inherits)."""
    for base in cls.__mro__:
        if "__init__" in vars(base) or "__dataclass_fields__" in vars(base):
            return base
    return cls


def _expand(names: list[str]) -> list[str]:
    """``x, y : ...`` documents both."""
    out = []
    for n in names:
        out += [v.strip() for v in n.split(",")]
    return out


@pytest.mark.parametrize("name", NAMES)
def test_the_public_name_documents_its_arguments(name):
    obj = getattr(hiac_design, name)
    if inspect.isclass(obj) and issubclass(obj, enum.Enum):
        assert inspect.getdoc(obj), name  # an enumeration has no arguments to document
        return
    owner = _owner_of_init(obj) if inspect.isclass(obj) else obj
    sections = _sections(owner)
    wanted = _signature_names(obj)
    assert wanted is not None, name
    documented = _expand(_documented_names(sections))
    assert documented == wanted, (f"{name}: the docstring of {owner.__qualname__} documents "
                                  f"{documented}, the signature has {wanted}")
    if not inspect.isclass(obj):
        assert DocstringSectionKind.returns in sections, f"{name}: no Returns section"
        if obj.__module__.startswith(ENGINES):
            assert DocstringSectionKind.examples in sections, f"{name}: no Examples section"


ENGINE_FUNCTIONS = [n for n in NAMES if not inspect.isclass(getattr(hiac_design, n))
                    and getattr(hiac_design, n).__module__.startswith(ENGINES)]


@pytest.mark.parametrize("name", ENGINE_FUNCTIONS)
def test_the_examples_run(name):
    """Each engine's example runs and prints what its docstring says (doctest, seeded)."""
    obj = getattr(hiac_design, name)
    finder = doctest.DocTestFinder(recurse=False)
    globs = {"np": __import__("numpy"), **{n: getattr(hiac_design, n) for n in NAMES}}
    tests = finder.find(obj, name, globs=globs)
    assert tests and tests[0].examples, f"{name}: no example"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    assert runner.failures == 0, f"{name}: {runner.failures} example(s) failed"


_NUMBER = __import__("re").compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)[eE][-+]?\d+|[-+]?\d*\.\d+")


def _roundoff_examples(examples) -> list[str]:
    """Examples whose expected output holds a float below 1e-10 in magnitude (round-off,
    whose digits are the BLAS kernel's) or that print a certificate's P (not unique)."""
    out = []
    for ex in examples:
        small = [x for x in _NUMBER.findall(ex.want) if abs(float(x)) < 1e-10]
        if small or ("certif" in ex.source and ".P" in ex.source):
            out.append(f"{ex.source.strip()} -> {ex.want.strip()}")
    return out


def test_no_example_prints_roundoff_or_a_certificate():
    """Every docstring example of the package prints round-off as a bound (``< 1e-12:
    True``), never its digits, and no certificate's P (count printed: zero)."""
    import pkgutil

    finder, listed, scanned = doctest.DocTestFinder(), [], 0
    for m in pkgutil.walk_packages(hiac_design.__path__, "hiac_design."):
        if m.name.endswith("__main__"):  # runs the command line on import
            continue
        module = __import__(m.name, fromlist=["_"])
        for t in finder.find(module, m.name):
            scanned += len(t.examples)
            listed += [f"{t.name}: {x}" for x in _roundoff_examples(t.examples)]
    print(f"examples printing round-off or a certificate's P: {len(listed)} of {scanned}")
    assert scanned >= 3 * len(ENGINE_FUNCTIONS)  # every engine's example was read
    assert listed == []
    parsed = doctest.DocTestParser().get_examples(
        ">>> print(f'{err:.1e}')\n1.4e-14\n>>> print(err < 1e-12)\nTrue\n")
    assert len(_roundoff_examples(parsed)) == 1  # the check catches the old form


def test_the_check_reads_what_it_checks():
    """Not vacuous: a mismatched name, a missing Returns and a failing example are caught."""
    def f(a, *, b):
        """Do.

        Parameters
        ----------
        a : one.
        c : not an argument.
        """

    assert _expand(_documented_names(_sections(f))) == ["a", "c"] != _signature_names(f)
    assert DocstringSectionKind.returns not in _sections(f)


def _gain_target_maps(source: str) -> list[str]:
    """Expressions that map a gain's K3 to K'_d or back through V: (VᵀV)⁻¹Vᵀ or a pinv."""
    out = []
    for name, n in _calls(ast.parse(source)):
        text = ast.unparse(n)
        if (name == "solve" and "V.T @ V" in text) or (name == "pinv" and "V" in text):
            out.append(text)
    return out


def test_the_gain_target_map_is_written_once():
    """Gain ↔ target (27) is ``stage1.lqr.impedance_of_gain`` (and its inverse
    ``gain_of_target``): the LQR, ADP, the robots' online learning and the sign-off call it."""
    found = {m: t for m, p in MODULES.items() if m != "hiac_design.stage1.lqr"
             and (t := _gain_target_maps(p.read_text()))}
    assert not found, found
    assert _gain_target_maps(MODULES["hiac_design.stage1.lqr"].read_text())
    assert _gain_target_maps("K3 @ np.linalg.pinv(V.reshape(1, -1))")  # not vacuous


_UNIT_ENTRY = re.compile(r"""["'](?:damping|Cd|Cm)["']\s*:\s*["']N[·*]s/m["']""")


def test_the_units_are_stated_once():
    """The unit of a signed quantity is ``_units.GAIN_UNITS``: no other module writes a
    damping's unit into a table; the parameter files carry its ASCII form (what they
    carried before: N*s/m, 1/s^2, 1/s)."""
    from hiac_design._units import GAIN_UNITS, ascii_unit
    from hiac_design.signoff.controllers import UNITS
    from hiac_design.stage2.sweeps import UNITS as SWEEP_UNITS

    found = [m for m, p in MODULES.items() if m != "hiac_design._units"
             and _UNIT_ENTRY.search(p.read_text())]
    assert not found, found
    assert _UNIT_ENTRY.search('X = {"damping": "N·s/m"}')  # not vacuous
    assert UNITS["damping"] == "N*s/m" and UNITS["Lp"] == "1/s^2" and UNITS["Lv"] == "1/s"
    assert {k: ascii_unit(v) for k, v in GAIN_UNITS.items()} == UNITS
    assert SWEEP_UNITS["Cd"] == GAIN_UNITS["damping"] and SWEEP_UNITS["Lp"] == "s⁻²"


def test_a_file_is_replaced_atomically_in_one_place():
    """Every output is written through ``_outputs`` (a folder's swap, a file's rename): no
    other module makes its own temporary file to rename over a target."""
    found = [m for m, p in MODULES.items() if m != "hiac_design._outputs"
             and re.search(r"\bmkstemp\(|\bos\.replace\(", p.read_text())]
    assert not found, found


def test_no_reason_is_read_by_its_text():
    """What a failure is, code reads from a structured value (``LearningFailure``), never by
    matching words in the reason written for people."""
    pattern = re.compile(r"""["'](?:diverged|rank|not positive definite)["']\s+(?:not\s+)?in\b""")
    found = [m for m, p in MODULES.items() if pattern.search(p.read_text())]
    assert not found, found
    assert pattern.search('ok = "diverged" not in reason')  # not vacuous


def test_the_coverage_reads_the_providers_declarations():
    """One list of sign-off checks: the report runs ``PROVIDERS`` and its coverage reads
    each provider's ``covers``, not the checks' names (no ``startswith`` on a name)."""
    from hiac_design.signoff.providers import PROVIDERS

    src = MODULES["hiac_design.signoff.report"].read_text()
    assert "startswith(" not in src and "PROVIDERS" in src
    covers = {p.covers for p in PROVIDERS} - {None}
    assert covers == {"uncertainty box", "robot", "passivity"}
    stages = [p.stage for p in PROVIDERS]
    assert len(stages) == len(set(stages))


_SETTINGS_NAMES = {"settings", "config", "cfg"}


def _reads_settings(tree: ast.AST) -> list[str]:
    """Functions taking a settings/configuration object, or reading ``.settings``/``.config``
    (a deprecated shim that warns and delegates is named by the caller)."""
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            names = {a.arg for a in [*node.args.args, *node.args.kwonlyargs]}
            if names & _SETTINGS_NAMES:
                out.append(node.name)
        elif isinstance(node, ast.Attribute) and node.attr in ("settings", "config") \
                and isinstance(node.ctx, ast.Load):
            out.append(ast.unparse(node))
    return out


def test_the_robot_wing_and_the_stages_read_no_settings():
    """No function under ``robots/`` or ``stage*/`` takes a settings or configuration object
    or reads one by attribute: the design (``Design.robot``, through the private
    ``_robot_build``) reads ``[robot]`` and hands the robot wing a built robot. The one
    exception is the deprecated
    ``RobotSetup.from_settings``, which warns and calls the builder."""
    found = {}
    for m, p in MODULES.items():
        if _in(m, ["hiac_design.robots", "hiac_design.stage1", "hiac_design.stage2"]):
            hits = [h for h in _reads_settings(ast.parse(p.read_text())) if h != "from_settings"]
            if hits:
                found[m] = hits
    assert not found, found
    assert _reads_settings(ast.parse("def f(settings): return settings.kind"))  # not vacuous
    import warnings

    from hiac_design.config import RobotSettings
    from hiac_design.robots.setup import RobotSetup

    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        setup = RobotSetup.from_settings(RobotSettings())
    assert setup.kind == "two-link" and any(
        issubclass(x.category, FutureWarning) and "robot_of" in str(x.message) for x in w)


def _calls_of(tree: ast.AST, name: str) -> int:
    return sum(isinstance(n, ast.Call) and (getattr(n.func, "id", None) == name
                                            or getattr(n.func, "attr", None) == name)
               for n in ast.walk(tree))


def test_the_design_is_the_only_place_a_robot_is_built():
    """``build_robot`` is called by ``Design.robot`` only, and a ``RobotSetup`` is made by
    the builder and by the setup itself (``of``, ``with_``) only: every command's robot is its
    design's, with the flags through ``resolve(..., overrides=...)``."""
    builders = {m for m, p in MODULES.items() if _calls_of(ast.parse(p.read_text()), "build_robot")}
    assert builders == {"hiac_design.design"}, builders
    setups = {m for m, p in MODULES.items() if _calls_of(ast.parse(p.read_text()), "RobotSetup")}
    assert setups == {"hiac_design._robot_build"}, setups
    assert _calls_of(ast.parse("x = RobotSetup(1); build_robot(s)"), "RobotSetup") == 1


def test_the_configuration_keys_are_the_engines_argument_names():
    """An ``[implementation]`` key reaches the engines under its own name: the axis model's
    fields are the keys (``force_delay_samples``, not ``d``), the design passes them by name
    and an engine's error names the key by its section (no table of engine names)."""
    import dataclasses

    from hiac_design import default_config, resolve
    from hiac_design.config import Implementation, config_key
    from hiac_design.stage2.implementation import AxisModel, simulate_loop

    cfg = default_config()
    keys = cfg.implementation.axis_arguments
    axis_fields = {f.name for f in dataclasses.fields(AxisModel)}
    section = {f.name for f in dataclasses.fields(Implementation)}
    assert set(keys) <= axis_fields & section
    axis = resolve(cfg).axes[0]
    for k, v in keys.items():
        assert getattr(axis, k) == v, k
    # the rest reach the nonlinear loop by name, or are folded into a key above (the
    # filter's cutoff into force_filter) or into the reference (a constant force state)
    loop = set(inspect.signature(simulate_loop).parameters)
    assert section - set(keys) == {"coulomb_friction", "force_noise_std", "force_filter_cutoff",
                                   "disturbance_force"}
    assert set(resolve(cfg).loop_disturbances) == {"coulomb_friction", "force_noise_std"} \
        <= loop
    src = MODULES["hiac_design.design"].read_text()
    assert "ARGUMENT_KEYS" not in src and "blame" not in src
    for k in keys:
        assert config_key(k) == f"implementation.{k}"
    assert config_key("d") is None  # the symbol is a property, not a key


def test_the_robot_runs_take_a_handful_of_objects():
    """A robot run takes the robot (its setup), the axis model, the runs and a few options,
    not thirty keywords: every run, linearisation and adaptation goes through the one loop
    carrier (``RobotLoop``) that ``run_robot`` reads."""
    from hiac_design.robots.adaptation import adapt_on_robot
    from hiac_design.robots.floquet import RobotLoop
    from hiac_design.robots.loop import run_robot
    from hiac_design.robots.simulate import simulate_robot

    counts = {f.__name__: len(inspect.signature(f).parameters)
              for f in (simulate_robot, run_robot, adapt_on_robot)}
    assert max(counts.values()) <= 8, counts
    src = {m: MODULES[m].read_text() for m in ("hiac_design.robots.simulate",
                                               "hiac_design.robots.adaptation",
                                               "hiac_design.robots.floquet")}
    assert all("RobotLoop" in s for s in src.values())
    # it holds its setup, its axis model and its run options by reference (no field copied):
    # what it reads is read where it is kept
    assert set(RobotLoop.__dataclass_fields__) == {"setup", "axis_model", "options"}
    from hiac_design import default_config
    from hiac_design.design import resolve
    from hiac_design.robots import TwoLinkArm
    from hiac_design.robots.setup import RobotSetup

    setup = RobotSetup.of(TwoLinkArm())
    axis = resolve(default_config()).axes[0]
    loop = RobotLoop.of(setup, axis, coulomb=True, noise=True, seed=7, side=-1.0)
    assert loop.setup is setup and loop.axis_model is axis
    assert (loop.ts, loop.N, loop.d, loop.M, loop.Lp) == (axis.ts, axis.N, axis.d,
                                                          axis.substeps, axis.Lp)
    assert (loop.seed, loop.side, loop.robot) == (7, -1.0, setup.robot)
    linear = loop.attached()  # the period map's: attached, no approach, + side, no noise
    assert (linear.contact, linear.approach, linear.side, linear.noise_std) == (
        "attached", None, 1.0, 0.0)


def _public_modules() -> list[str]:
    import pkgutil

    return ["hiac_design", *(m.name for m in pkgutil.walk_packages(hiac_design.__path__,
                                                                   "hiac_design.")
                             if not any(p.startswith("_") for p in m.name.split(".")[1:]))]


def test_every_public_name_is_listed_in_one_public_module():
    """One import path per public name: no object is in the ``__all__`` of two public modules
    (the flat API ``hiac_design`` lists its names; a package namespace its own; an
    implementation module what neither lists), and every listed name resolves."""
    import importlib
    from collections import defaultdict

    homes = defaultdict(list)
    for name in _public_modules():
        mod = importlib.import_module(name)
        for n in getattr(mod, "__all__", ()):
            homes[(n, id(getattr(mod, n)))].append(name)
    twice = {n: ms for (n, _), ms in homes.items() if len(ms) > 1}
    assert not twice, twice
    # the walk saw the flat API, a package namespace and an implementation module
    listed = {n for n, _ in homes}
    assert {"lqr_target", "TwoLinkArm", "simulate_robot", "RobotLoop"} <= listed


def test_every_deprecated_name_says_when_it_goes():
    """A deprecated alias warns with the release that removes it (REMOVED_IN), in one
    helper or naming it; an old keyword beside its new one is an error (``keyword``)."""
    from hiac_design._deprecation import REMOVED_IN, keyword

    warned = set()
    for m, p in MODULES.items():
        if m == "hiac_design._deprecation":
            continue
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.Call) and ast.unparse(node.func) == "warnings.warn":
                text = ast.unparse(node)
                if "DeprecationWarning" in text or "FutureWarning" in text:
                    assert "REMOVED_IN" in text, (m, text)
                    warned.add(m)
    # not vacuous: the two hand-written warnings (RegionResult, RobotSetup.from_settings)
    assert warned == {"hiac_design", "hiac_design.robots.setup"}, warned
    with pytest.raises(TypeError, match="give new only"):
        keyword(1, 2, old="old", new="new", where="f", default=0)
    assert REMOVED_IN == "0.3.0"


def test_the_architecture_page_lists_every_module():
    """docs/architecture.md is drawn from the code: every module of the package appears in
    its table (by its path), and no path it names is gone."""
    doc = (ROOT / "docs" / "architecture.md").read_text()
    listed = set(re.findall(r"`([\w/]+\.(?:py|j2))`", doc))
    modules = {str(p.relative_to(PKG)) for p in PKG.rglob("*.py")
               if p.name != "__init__.py" or p.parent == PKG}
    assert modules <= listed, sorted(modules - listed)
    gone = {m for m in listed if m.endswith(".py") and not m.startswith(("tests/", "figures/"))
            and not (PKG / m).exists()}
    assert not gone, gone
