"""test_continuation.py - the Newton σ follows its branch or refuses (issue 21 item 2): a 3-RPS whose path folds.

tests/data/rps3.toml is a 3-RPS platform of our own; tests/numeric_rps3.py is its independent model
(the pose as unknowns, the legs' own equations) with a pseudo-arclength continuation, which goes
through a fold instead of jumping it. At the leg lengths TARGETS that continuation shows the
reference's branch turning back before the straight path from home reaches them (a fold at t* < 1,
where the pose Jacobian is singular): no assembly on the reference's branch is reached there. Before
this fix the C's cold start (16 damped-Newton steps from the reference) jumped the gap at one step and
answered OK with the platform upside down (its normal's z −0.70, −0.98, −0.65: another assembly,
closing the loops); the fix's step control must refuse there, NOT_CONVERGED with zero outputs, and
still follow the branch up to near the fold.

The targets were found by a scan of 3,000 leg lengths uniform in [0.15, 1.4]³ m
(np.random.default_rng(2), rows 1172, 1555, 2893) with the old C: of its 284 OK answers these three
were the ones off the continuation's branch (with the fix its 282 OK answers all agree with the
continuation to 1e-8 m). Where the old damped Newton landed after the jump is chaotic: rounded to
six digits the same targets made it refuse, so the cold-start regression holds for these exact
values (and that compiler's rounding). The warm-start jump is robust: from the C's own q' at 9/10 of
the fold's t on the second path, the old C answered OK at every one of 100 targets within 1 mm of it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import codegen as cg
import numeric_rps3 as nr
from helpers import binding_of

DATA = Path(__file__).parent / "data"
TARGETS = np.array([[0.46796256607796083, 0.3047909109291705, 0.6926287303469206],      # m
                    [0.846450489907863, 0.32796056931807566, 0.297134323664599],
                    [0.3397062860252874, 0.6952940034608457, 0.3363943436275386]])


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    return cg.build(cg.load_mechanism(DATA / "rps3.toml"), workdir=tmp_path_factory.mktemp("rps3")).library


@pytest.fixture(scope="module")
def folds():
    """The independent continuation to each target: it must fold (the branch turns back before t = 1)."""
    return [nr.continue_path(s) for s in TARGETS]


def _pose(out_row):
    return out_row[:3], out_row[3:12].reshape(3, 3)


def test_the_reference_branch_folds_before_the_targets(folds):
    """The independent route's facts the C is judged by: a fold of the path at t* < 1, where the pose Jacobian
    of the legs' equations is singular (its condition there is ~1e3 times home's), the platform still upright."""
    home_J = nr._jacobian(np.array([0.0, 0.0, nr.RPS3["home_height"]]), np.eye(3))
    home_cond = np.linalg.cond(home_J)
    for s, c in zip(TARGETS, folds):
        assert not c["reached"], s
        assert 0.4 < c["t_max"] < 0.95, (s, c["t_max"])
        assert nr.legs_residual(c["pos"], c["R"], nr.home_legs() + c["t_max"] * (s - nr.home_legs())) <= 1e-13
        assert np.linalg.cond(nr._jacobian(c["pos"], c["R"])) > 300 * home_cond, s
        assert c["R"][2, 2] > 0.3, s           # upright up to the fold: the gap, not a slow tilt, is the problem


def test_sigma_refuses_where_the_branch_is_not_reached(lib):
    """Every entry point at the targets: NOT_CONVERGED, every output zero (before the fix: OK, upside down)."""
    names = binding_of(lib).STATUS
    q, z = TARGETS.copy(), np.zeros_like(TARGETS)
    for fn, args in (("sigma", (q,)), ("outputs", (q,)), ("model", (q, z)), ("forward_dynamics", (q, z, z)),
                     ("inverse_dynamics", (q, z, z)), ("gravity", (q,)), ("det", (q,))):
        outs, st = lib.batch(fn, *args)
        assert [names[int(c)][0] for c in st] == ["NOT_CONVERGED"] * len(q), (fn, st)
        assert all(np.all(o == 0.0) for o in outs), fn


def test_sigma_follows_the_branch_up_to_near_the_fold(lib, folds):
    """Along each path, at 1/2 and 9/10 of the fold's t: OK, the continuation's pose (to 1e-9 m: both Newton
    solves stop at 1e-13/1e-14 m, the pose Jacobian's condition there below ~1e4)."""
    s0 = nr.home_legs()
    for s, c in zip(TARGETS, folds):
        for frac in (0.5, 0.9):
            q = s0 + frac * c["t_max"] * (s - s0)
            ref = nr.continue_path(q)
            assert ref["reached"], (s, frac)
            out, st = lib.outputs(q[None])
            assert st[0] == 0, (s, frac, st)
            pos, R = _pose(out[0])
            assert np.abs(pos - ref["pos"]).max() <= 1e-9 and np.abs(R - ref["R"]).max() <= 1e-9, (s, frac)
            assert nr.legs_residual(pos, R, q) <= 1e-12


def test_a_warm_start_does_not_jump_either(lib, folds):
    """sigma_from at a target from the C's own q' at 9/10 of the fold (a controller's previous sample, far
    back): refused, not a pose on another branch; from there to a point before the fold, the branch's pose."""
    s0 = nr.home_legs()
    for s, c in zip(TARGETS, folds):
        before = s0 + 0.9 * c["t_max"] * (s - s0)
        guess, st = lib.sigma(before[None])
        assert st[0] == 0
        out, res, st = lib.sigma_from(s[None], guess)
        assert binding_of(lib).STATUS[int(st[0])][0] == "NOT_CONVERGED" and np.all(out == 0.0) and res[0] == 0.0
        nearer = s0 + 0.95 * c["t_max"] * (s - s0)
        qp, res, st = lib.sigma_from(nearer[None], guess)
        cold, st_cold = lib.sigma(nearer[None])
        assert st[0] == 0 and st_cold[0] == 0 and res[0] <= 1e-13
        # two Newton solutions of one system at the same q (1e-13 m each, conditioning ≲ 1e4 here)
        assert np.abs(qp - cold).max() <= 1e-8


def test_a_warm_start_near_a_fold_never_jumps(lib, folds):
    """The second path's robust case: 100 targets within 1 mm of its target, warm-started from the C's q' at
    9/10 of the fold's t (before the fix all 100 came back OK, on another branch): every one refused. Five of
    them, checked by the independent continuation, fold too (their t* within 1e-2 of the target's)."""
    s0, s, c = nr.home_legs(), TARGETS[1], folds[1]
    guess, st = lib.sigma((s0 + 0.9 * c["t_max"] * (s - s0))[None])
    assert st[0] == 0
    P = s + np.random.default_rng(21).uniform(-1e-3, 1e-3, (100, 3))
    out, res, st = lib.sigma_from(P, np.repeat(guess, len(P), axis=0))
    names = binding_of(lib).STATUS
    assert {names[int(k)][0] for k in st} == {"NOT_CONVERGED"}, np.unique(st)
    assert np.all(out == 0.0) and np.all(res == 0.0)
    for p in P[:5]:
        other = nr.continue_path(p)
        assert not other["reached"] and abs(other["t_max"] - c["t_max"]) < 1e-2
