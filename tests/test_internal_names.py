"""test_internal_names.py - no user name reaches the derivation's internal symbols (issue 11, item 1).

The derivation names its own symbols (masses, inertias, point coordinates, pivot
positions, gravity, velocities, ρ, ρ̇, det φ_p, σ's intermediates); a joint's name
is its coordinate's symbol. Before the fix those were plain identifiers such as
`m_crank`, `crank_tip_x` or `a_dot`, so a joint called `m_crank` *was* the crank's
mass, and link `crank` point `p_x` aliased link `crank_p` point `x`.

Each test renames parts of tests/data/mylink.toml and compares the evaluated model
(the CasADi kernels the C is generated from: σ, D, C q̇, g, det ψ_q') with the same
kernels of the unrenamed file; the unrenamed file is itself checked against the
independent numpy model (tests/numeric_generic.py).
"""
from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest
import sympy as sp

import numeric_generic as ng
from codegen.spec import mechanism
from codegen.spec.errors import SpecError
from codegen.derive.derivation import derivation
from codegen.emit.kernels_planar import kernels
from helpers import ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: a derivation per hostile name

MYLINK = ROOT / "tests" / "data" / "mylink.toml"
Q = np.linspace(-3.0, 3.0, 9)       # crank angles, rad: mylink is a crank-rocker, it closes at every one
# Renamed and original kernels evaluate the same formulas with the terms of some sums in another
# order (SymPy orders them by symbol name), so they agree to rounding: outputs are O(1) here, a few
# ulps of them is ~1e-15; 1e-12 leaves room and still catches any changed parameter (1e-3 and up).
TOL_RENAMED = 1e-12
# The independent numpy route: complex-step derivatives and an LU solve, exact to rounding (~1e-15).
TOL_NUMERIC = 1e-10
PYTHON_AND_SYMPY = ["cos", "sin", "atan2", "acos", "sqrt", "pi", "E", "I", "S", "N", "Q", "oo", "nan", "zoo",
                    "Max", "Min", "Abs", "ceiling", "math", "numpy", "mpmath", "builtins", "range", "float",
                    "Dummy", "x", "qp", "cs", "cq", "qdot", "tau"]


def _data() -> dict:
    return tomllib.loads(MYLINK.read_text(encoding="utf-8"))


def legacy_names(data: dict) -> list[str]:
    """The symbol names the derivation gave mylink before issue 11 (its old naming rules, written out)."""
    links = [t["name"] for t in data["link"]]
    joints = [t["name"] for t in data["joint"]]
    names = ["gx", "gy", "det_phi_p", "det_psi"]
    for link in links:
        names += [f"m_{link}", f"I_{link}"]
        names += [f"{link}_{p}_{ax}" for p in ("joint", "tip", "com") for ax in "xy"]
    for joint in joints:
        names += [f"{joint}_dot", f"{joint}_x", f"{joint}_y", f"{joint}_ax", f"{joint}_ay", f"Im_{joint}"]
    for i in range(3):
        names += [f"rho_{i}_0", f"rhodot_{i}_0", f"acc_{i}"]
    names += [f"{base}_0" for base in ("dx", "dy", "A", "B", "C", "reach", "psio", "psi", "root", "r2f", "cpo",
                                       "spo", "wu", "wn", "gap", "s")]
    names += ["c_0o", "s_0o", "c_0r", "s_0r"]
    return names


def internal_symbol_names(der) -> set[str]:
    """Every symbol name in a derivation: parameters, velocities, definitions and whatever they contain."""
    kin, red, sig = der.kin, der.red, der.sig
    exprs = list(kin.params) + list(kin.qdot) + list(kin.q)
    if red is None:     # spatial: no reduced expressions (ρ is solved in the kernels); the free system's
        free = der.free
        defs = (*free.defs, *free.rate_defs)
        exprs += [*free.D, *free.C, *free.g, free.V, *free.phi, *free.phi_q, *free.phi_q_dot]
    else:
        defs = red.defs
        exprs += [*red.D, *red.C, *red.Cqd, *red.g, red.V, *red.phi, *red.free.D, *red.free.C, *red.free.g]
    for sym, expr in (*defs, *sig.defs, *sig.trig_defs):
        exprs += [sym, expr]
    if sig.qp is not None:
        exprs += list(sig.qp)
    return {s.name for e in exprs for s in sp.sympify(e).free_symbols}


def _is_user_name(name: str) -> bool:
    try:
        mechanism.check_identifier(name, "test")
    except SpecError:
        return False
    return True


def evaluate(mech) -> np.ndarray:
    """σ's reach, margin, q' (dependent joint angles from rc), det ψ_q', the assembly rule's side, D, C q̇ and g
    at the crank angles Q,
    q̇ = 1.7 rad/s."""
    kernel = kernels(derivation(mech))["sigma_model"].function
    rows = []
    for q in Q:
        reach, margin, qp, rc, det, side, D, Cqd, g = (np.array(x, dtype=float).ravel()
                                                 for x in kernel([q], [math.cos(q), math.sin(q)], [1.7]))
        angles = [math.atan2(rc[2 * i + 1], rc[2 * i]) for i in (1, 2)]
        rows.append(np.concatenate([reach, margin, [qp[0]], angles, det, side, D, Cqd, g]))
    return np.array(rows)


@pytest.fixture(scope="module")
def original() -> np.ndarray:
    """The unrenamed file's kernels, checked against the independent numpy model first."""
    mech = mechanism.parse(_data(), "mylink.toml")
    out = evaluate(mech)
    for q, row in zip(Q, out):
        qp = ng.sigma(mech, [q], row[2:5])          # q' = (a, b, c), polished: it must already be closed
        assert max(abs(math.remainder(x, 2 * math.pi)) for x in qp - row[2:5]) < 1e-9
        assert ng.point_position(mech, qp, "rocker", "tip")[1] > 0       # the file's assembly rule
        ref = ng.reduced(mech, [q], [1.7], qp)
        got = {"D": row[7], "Cqd": row[8], "g": row[9]}
        for key, value in got.items():
            assert abs(value - ref[key].ravel()[0]) <= TOL_NUMERIC * (1 + abs(ref[key].ravel()[0])), key
        assert np.sign(row[5]) == np.sign(ng.psi_det(mech, qp))
    return out


def _renamed(joint: str | None = None, link: str | None = None, point: str | None = None):
    """mylink with joint `b`, link `coupler` and/or the crank point `b` sits at renamed (the point at the tip)."""
    data = copy.deepcopy(_data())
    if joint is not None:
        next(t for t in data["joint"] if t["name"] == "b")["name"] = joint
    if point is not None:
        crank = next(t for t in data["link"] if t["name"] == "crank")
        crank["points"] = {point: [crank["length"], 0.0]}
        next(t for t in data["joint"] if t["link"] == "coupler")["at"] = point
    if link is not None:
        next(t for t in data["link"] if t["name"] == "coupler")["name"] = link
        next(t for t in data["joint"] if t["link"] == "coupler")["link"] = link
        data["loop"][0]["a"] = link
    return mechanism.parse(data, "renamed.toml")


def _candidates() -> list[str]:
    """Every name that was or is internal and is a valid user name, and names of the evaluators' namespaces."""
    mech = mechanism.parse(_data(), "mylink.toml")
    current = internal_symbol_names(derivation(mech)) - set(mech.coordinates)
    names = legacy_names(_data()) + sorted(current) + PYTHON_AND_SYMPY
    taken = {"a", "b", "c", "crank", "coupler", "rocker", "mylink", "joint", "tip", "com"}
    return [n for n in dict.fromkeys(names) if _is_user_name(n) and n not in taken]


CANDIDATES = _candidates()


def test_every_internal_symbol_is_out_of_the_users_reach():
    """In every built-in and in mylink, the only symbol names that are C identifiers are the coordinates."""
    for spec in [*mechanism.builtin_names(), str(MYLINK)]:
        mech = mechanism.load(spec)
        names = internal_symbol_names(derivation(mech))
        assert set(mech.coordinates) <= names
        reachable = sorted(n for n in names - set(mech.coordinates) if _is_user_name(n))
        assert reachable == [], f"{spec}: internal symbols a user could name: {reachable}"


def test_candidates_cover_the_issue():
    """The renaming test below does try the names the issue found harmful."""
    for name in ("I_rocker", "gy", "m_crank", "a_dot", "c_x", "crank_tip_x", "det_phi_p", "rho_1_0", "dx_0"):
        assert name in CANDIDATES
    assert len(CANDIDATES) > 60


@pytest.mark.parametrize("name", CANDIDATES)
def test_a_joint_named_like_an_internal_symbol_leaves_the_model_unchanged(original, name):
    """Joint b renamed, everything else as in mylink: a coordinate's symbol is the joint's name."""
    got = evaluate(_renamed(joint=name))
    err = np.max(np.abs(got - original) / (1 + np.abs(original)))
    assert err <= TOL_RENAMED, f"joint {name!r}: worst {err:.3g}"


@pytest.mark.parametrize("k", range(0, len(CANDIDATES), 2), ids=lambda k: CANDIDATES[k])
def test_a_link_or_point_named_like_an_internal_symbol_leaves_the_model_unchanged(original, k):
    """Link coupler and the crank point b sits at, named after two consecutive candidates."""
    link, point = CANDIDATES[k], CANDIDATES[(k + 1) % len(CANDIDATES)]
    got = evaluate(_renamed(link=link, point=point))
    err = np.max(np.abs(got - original) / (1 + np.abs(original)))
    assert err <= TOL_RENAMED, f"link {link!r}, point {point!r}: worst {err:.3g}"


def test_link_point_pairs_that_once_aliased(original):
    """Link crank with point p_x and link crank_p with point x once both made `crank_p_x_x`.

    The same four-bar as mylink: the coupler hangs from crank.p_x (the crank's tip) and
    meets crank_p.x (the rocker's tip). It must load, close and evaluate like mylink.
    """
    data = copy.deepcopy(_data())
    crank = next(t for t in data["link"] if t["name"] == "crank")
    crank["points"] = {"p_x": [crank["length"], 0.0]}
    rocker = next(t for t in data["link"] if t["name"] == "rocker")
    rocker["name"] = "crank_p"
    rocker["points"] = {"x": [rocker["length"], 0.0]}
    for t in data["joint"]:
        if t["link"] == "rocker":
            t["link"] = "crank_p"
        if t["link"] == "coupler":
            t["at"] = "p_x"
    data["loop"][0]["b"] = "crank_p.x"
    data["assembly"]["point"] = "crank_p.tip"
    got = evaluate(mechanism.parse(data, "aliased.toml"))
    err = np.max(np.abs(got - original) / (1 + np.abs(original)))
    assert err <= TOL_RENAMED, f"worst {err:.3g}"
