"""test_spatial_validation.py - every key of the spatial mechanism format (dimension = 3) refuses bad values, one line naming file and key."""
from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest

from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError
from helpers import toml_of

DATA = Path(__file__).resolve().parent / "data"
BASE = toml_of(mechanism_mod.BUILTIN_DIR / "delta.toml")
S = 0.6 ** 0.5, 0.4 ** 0.5      # a rotation about z (c^2 + s^2 = 1), spoiled below by R33 = 1.0001


def _link(d, name):
    return next(x for x in d["link"] if x["name"] == name)


def _joint(d, name):
    return next(x for x in d["joint"] if x["name"] == name)


def _set(path, value):
    """A mutation: set d[...] along `path` (a link/joint name selects that table)."""
    def f(d):
        kind, name, key = path
        table = _link(d, name) if kind == "link" else _joint(d, name) if kind == "joint" else d
        if value is _DEL:
            del table[key]
        else:
            table[key] = value
    return f


_DEL = object()
BAD = [  # (mutation, words the message must contain)
    (_set(("top", None, "dimension"), 4), "dimension: expected 2"),
    (_set(("top", None, "dimension"), 3.0), "dimension: expected 2"),
    (_set(("top", None, "gravity"), [0.0, -9.81]), "gravity: expected a list of 3"),
    (_set(("top", None, "gravity"), [0.0, 0.0, math.nan]), "gravity: expected finite"),
    (_set(("link", "arm1", "inertia"), [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]]), "rod = true gives the inertia"),
    (_set(("link", "arm1", "com"), [0.1, 0.0, 0.0]), "do not give com"),
    (_set(("link", "arm1", "rod"), 1), "rod: expected true or false"),
    (_set(("link", "arm1", "rod"), _DEL), "give inertia"),
    (_set(("link", "arm1", "mass"), -0.3), "mass: expected a non-negative"),
    (_set(("link", "arm1", "mass"), math.inf), "mass: expected a finite"),
    (_set(("link", "platform", "inertia"), [[1e-3, 0, 0], [0, 1e-3, 0]]), "inertia: expected a 3x3 matrix"),
    (_set(("link", "platform", "inertia"), [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, "a"]]), "inertia[2]: expected"),
    (_set(("link", "platform", "inertia"), [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, math.inf]]), "inertia[2]: expected"),
    (_set(("link", "platform", "inertia"), [[1e-3, 1e-4, 0], [0, 1e-3, 0], [0, 0, 1e-3]]), "not symmetric"),
    (_set(("link", "platform", "inertia"), [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, -1e-4]]), "negative principal"),
    (_set(("link", "platform", "inertia"), [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 3e-3]]), "triangle inequality"),
    (_set(("link", "frame_x", "inertia"), [[1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]]), "massless link (mass 0) cannot"),
    (_set(("link", "frame_x", "rod"), True), "massless link (mass 0) has no rod"),
    (_set(("link", "frame_x", "com"), [0.1, 0.0, 0.0]), "massless link (mass 0) has no com"),
    (_set(("link", "platform", "points"), {"c1": [0.05, 0.0]}), "[points].c1: expected a list of 3"),
    (_set(("link", "platform", "points"), {"tip": [0.05, 0.0, 0.0]}), "built-in point"),
    (_set(("joint", "theta1", "kind"), "ball"),
     "kind: expected one of 'revolute', 'prismatic', 'universal', 'spherical'"),
    (_set(("joint", "theta1", "axis"), [0.0, 0.0, 0.0]), "axis: expected a non-zero direction"),
    (_set(("joint", "theta1", "axis"), [0.0, 1.0]), "axis: expected a list of 3"),
    (_set(("joint", "theta1", "axis"), _DEL), "missing key 'axis'"),
    (_set(("joint", "theta1", "position"), [0.2, 0.0]), "position: expected a list of 3"),
    (_set(("joint", "theta1", "at"), "tip"), "give at"),
    (_set(("joint", "theta1", "orientation"), [[1, 0, 0], [0, 1, 0], [0, 0, -1]]), "det R"),
    (_set(("joint", "theta1", "orientation"), [[S[0], -S[1], 0], [S[1], S[0], 0], [0, 0, 1.0001]]), "not orthonormal"),
    (_set(("joint", "theta1", "orientation"), [[0.707107, -0.707107, 0], [0.707107, 0.707107, 0], [0, 0, 1]]),
     "not orthonormal"),
    (_set(("joint", "theta1", "orientation"), [[1, 0, 0], [0, 1, 0]]), "orientation: expected a 3x3"),
    (_set(("joint", "theta1", "axes"), [[1, 0, 0], [0, 1, 0]]), "revolute joint has one axis"),
    (_set(("joint", "b1", "axes"), [[0, 1, 0], [0, 2, 0]]), "axes: the two axes are parallel"),
    (_set(("joint", "b1", "axes"), [[0, 1, 0]]), "axes: expected two 3-vectors"),
    (_set(("joint", "b1", "axes"), [[0, 1, 0], [0, 0, 0]]), "axes[1]: expected a non-zero direction"),
    (_set(("joint", "b1", "axis"), [0, 1, 0]), "a universal joint has two axes"),
    (_set(("joint", "b1", "motor_inertia"), 1e-4), "universal joint has no motor"),
    (_set(("joint", "b1", "at"), "nowhere"), "has no point 'nowhere'"),
    (_set(("joint", "b1", "child_position"), [0.0, math.nan, 0.0]), "child_position: expected finite"),
    (lambda d: (_joint(d, "x").pop("position"), _set(("joint", "x", "at"), "tip")(d)), "the base has no named points"),
    (_set(("joint", "x", "spin"), 1), "unknown key 'spin'"),
    (_set(("top", None, "independent"), ["theta1", "theta2", "b1_3"]), "no coordinate named 'b1_3'"),
    (_set(("top", None, "independent"), ["theta1", "theta2"]), "leave 3 degrees of freedom, but 2"),
    (_set(("top", None, "outputs"), ["platform.c9"]), "has no point 'c9'"),
]


def _loop_mut(key, value):
    def f(d):
        d["loop"][0][key] = value
    return f


BAD += [
    (_loop_mut("kind", "line"), "kind: expected one of 'point', 'frame'"),
    (_loop_mut("orientation", [[1, 0, 0], [0, 1, 0], [0, 0, 1]]), "only a frame loop"),
    (_loop_mut("b", "forearm1.joint"), "a loop must join two different links"),
    (_loop_mut("kind", "frame"), "leave 0 degrees of freedom, but 3"),   # 3 more equations: over-constrained
]


@pytest.mark.parametrize("mutate,words", BAD, ids=[w for _, w in BAD])
def test_refused(mutate, words: str) -> None:
    data = copy.deepcopy(BASE)
    mutate(data)
    with pytest.raises(SpecError) as exc:
        mechanism_mod.parse(data, "t.toml")
    msg = str(exc.value)
    assert msg.startswith("t.toml") and "\n" not in msg and words in msg, msg


def test_unmutated_loads() -> None:
    """The base of the mutations is valid, so each refusal above is the mutation's."""
    assert mechanism_mod.parse(copy.deepcopy(BASE), "t.toml").dimension == 3


def test_axes_normalised_and_defaults() -> None:
    data = copy.deepcopy(BASE)
    _joint(data, "x")["axis"] = [2.0, 0.0, 0.0]
    mech = mechanism_mod.parse(data, "t.toml")
    assert mech.joint_of("frame_x").axes == ((1.0, 0.0, 0.0),)
    plat = mech.link("platform")
    assert plat.point("joint") == (0.0, 0.0, 0.0) and plat.point("tip") == (0.0, 0.0, 0.0)
    arm = mech.link("arm1")                     # rod: m L^2/12 about the two axes normal to x
    assert arm.com == (0.125, 0.0, 0.0)
    assert arm.inertia == ((0.0, 0.0, 0.0), (0.0, 0.3 * 0.25**2 / 12, 0.0), (0.0, 0.0, 0.3 * 0.25**2 / 12))


def test_frame_loop_counts_six() -> None:
    """A frame loop is 6 equations: replacing one point loop by a frame loop needs 3 more coordinates freed."""
    data = copy.deepcopy(BASE)
    data["loop"][0]["kind"] = "frame"
    data["loop"][0]["orientation"] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    del data["loop"][2]                              # 3 + 6 = 9 equations again, 3 DOF
    mech = mechanism_mod.parse(data, "t.toml")
    assert [lp.equations for lp in mech.loops] == [6, 3]


def test_planar_gravity_3vector_hints_dimension() -> None:
    data = toml_of(DATA / "mylink.toml")
    data["gravity"] = [0.0, -9.81, 0.0]
    with pytest.raises(SpecError, match=r"mylink.toml: gravity: a 3-vector in a planar file; write `dimension = 3`"):
        mechanism_mod.parse(data, "mylink.toml")
    data["gravity"] = [0.0, -9.81]
    data["dimension"] = 2
    assert mechanism_mod.digest(mechanism_mod.parse(data, "mylink.toml")) == \
        mechanism_mod.digest(mechanism_mod.load(str(DATA / "mylink.toml")))
