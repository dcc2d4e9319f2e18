"""test_types.py - one Mechanism protocol over the planar and spatial classes, Options checked once, few Any.

Issue 22 (types): `load` returns a PlanarMechanism or a SpatialMechanism, both of which offer what the protocol
`Mechanism` names; the mechanism modules import one another one way (no circle); Options refuses an unknown
real type or assembly mode itself, with the message the API gave; and the package names `Any` at most
MAX_ANY times, counted from the source (the AST), so that a new one is a decision, not a habit.
"""
from __future__ import annotations

import ast
import dataclasses
import typing

import pytest

from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError
from helpers import ROOT

PACKAGE = ROOT / "codegen"
MAX_ANY = 10      # issue 22 allows 40; 5 are left (ctypes x2, TOML, JSON, lambdify), and the margin stops a creep


def any_uses(tree: ast.AST) -> list[int]:
    """The lines where `Any` (or `typing.Any`) is named: in an annotation, a type alias or anywhere else,
    string annotations included; an import of it is not a use."""
    lines = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Name) and node.id == "Any") or (isinstance(node, ast.Attribute)
                                                                 and node.attr == "Any"):
            lines.append(node.lineno)
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and "Any" in node.value:
            try:
                inner = ast.parse(node.value, mode="eval")
            except SyntaxError:
                continue                  # a docstring or a message, not a type
            lines += [node.lineno] * len(any_uses(inner))
    return lines


def test_at_most_40_any_in_the_package():
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        lines = any_uses(ast.parse(path.read_text(encoding="utf-8")))
        if lines:
            found[str(path.relative_to(ROOT))] = lines
    total = sum(len(v) for v in found.values())
    assert total <= MAX_ANY, f"{total} uses of Any (at most {MAX_ANY}): {found}"


def test_the_counter_sees_annotations_aliases_and_strings():
    tree = ast.parse("from typing import Any\nX = dict[str, Any]\ndef f(a: 'list[Any]', b: typing.Any) -> Any: ...")
    assert len(any_uses(tree)) == 4


@pytest.mark.parametrize("name", mechanism_mod.builtin_names())
def test_every_builtin_is_one_of_the_two_classes(name):
    mech = mechanism_mod.load(name)
    cls = mechanism_mod.SpatialMechanism if mech.dimension == 3 else mechanism_mod.PlanarMechanism
    assert type(mech) is cls
    assert dataclasses.is_dataclass(mech)
    members = [m for m in dir(mechanism_mod.Mechanism) if not m.startswith("_")]
    assert members and all(hasattr(mech, m) for m in members), [m for m in members if not hasattr(mech, m)]


def test_the_digest_is_the_one_before_the_planar_class_was_renamed():
    """digest() still writes the planar class as "Mechanism(...)": every generated tree's digest is unchanged."""
    mech = mechanism_mod.load("rpdr")
    assert repr(mech).startswith("PlanarMechanism(")
    assert mechanism_mod.digest(mech) == "41813d9b6531a1c7"


def _imports(module: str) -> set[str]:
    path = PACKAGE / "spec" / f"{module}.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return out


def test_the_mechanism_modules_import_one_way():
    """mechanism -> mechanism_planar, mechanism_spatial -> mechanism_common -> mechanism_forces; nothing back,
    lazily or not."""
    spec = "codegen.spec."
    common, planar, spatial = (_imports(m) for m in ("mechanism_common", "mechanism_planar", "mechanism_spatial"))
    assert not {i for i in common if i.startswith(spec + "mechanism") and not i.startswith(spec + "mechanism_forces")}
    assert not {i for i in _imports("mechanism_forces") if i.startswith(spec + "mechanism")}
    for kind, other in ((planar, "mechanism_spatial"), (spatial, "mechanism_planar")):
        assert spec + "mechanism_common" in kind
        assert not {i for i in kind if i in (spec + "mechanism", spec + other) or i.startswith(spec + other + ".")}
        assert spec + "mechanism" not in kind
    top = _imports("mechanism")
    assert {spec + "mechanism_planar", spec + "mechanism_spatial"} <= top


@pytest.mark.parametrize("key, value, message", [
    ("real", "long double", "real: 'long double' is not one of 'double', 'float'"),
    ("assembly", "up", "assembly: 'up' is not one of 'default', 'mirror'"),
])
def test_options_refuse_an_unknown_value(key, value, message):
    with pytest.raises(SpecError) as err:
        mechanism_mod.Options(**{key: value})
    assert str(err.value) == message


def test_options_values_are_the_literals():
    hints = typing.get_type_hints(mechanism_mod.Options, vars(mechanism_mod))
    assert typing.get_args(hints["real"]) == ("double", "float")
    assert typing.get_args(hints["assembly"]) == ("default", "mirror")
    assert mechanism_mod.Options() == mechanism_mod.Options("default", "double")
