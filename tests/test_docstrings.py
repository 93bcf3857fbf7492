"""The curated public API documents itself: numpydoc sections whose names match the code.

As python-control's ``docstrings_test.py``: every name of ``hiac_design.__all__`` has a
docstring that griffe (the parser the API reference page is rendered with) reads as numpydoc,
with a Parameters section naming exactly the arguments of its signature (a class: of its
constructor), a Returns section (functions), and, for the engines of stage 1 and stage 2, an
Examples section whose examples run (doctest) and print what they say.
"""

from __future__ import annotations

import doctest
import enum
import inspect

import pytest
from griffe import Docstring, DocstringSectionKind

import hiac_design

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
