"""test_spatial_hostile.py - hostile input to the generated `delta` and `stewart` C, and a spatial file ccgen must refuse.

Every batch entry point of the binding, the controller and the plant refuse a NaN, ±inf or
beyond-INPUT_LIMIT value in any input with a non-zero status and all outputs zero; a q outside the
workspace is NO_ASSEMBLY or NOT_CONVERGED, never OK (where it provably cannot assemble: the Delta's
three spheres do not meet, by numeric_spatial's closed form; two Stewart legs too short to span their
platform points' distance); a spatial file closed by a frame-coincidence loop is refused by `ccgen
generate` and `eval` (exit 2, one line naming the file). Also σ's branch against the numpy closed form
over a wide range of arm angles, and where it is known to leave it (a strict xfail: see its reason).
"""
from __future__ import annotations

import collections

import numpy as np
import pytest

import numeric_spatial as ns
from helpers import binding_of, ccgen, frictionless_plant, vec, write_toml
from spatial_common import NAMES, lib_of, points

BAD = [np.nan, np.inf, -np.inf]
BAD_IDS = ["nan", "inf", "-inf"]
REFUSED = ("NO_ASSEMBLY", "NOT_CONVERGED")    # the brief's "outside the workspace" statuses


@pytest.fixture(scope="module", params=NAMES)
def name(request):
    return request.param


def _status(lib, codes):
    return [binding_of(lib).STATUS[int(c)][0] for c in np.atleast_1d(codes)]


def _good(name):
    """One workspace point (q, q̇, u, q̈) where every entry point is OK, as rows."""
    p = points(name)
    return {k: p[k][:1].copy() for k in ("q", "qd", "u", "qdd")}


# entry point: the inputs it takes, by the keys of _good (sigma_from's guess is handled apart)
ENTRY = {"sigma": ("q",), "model": ("q", "qd"), "coriolis": ("q", "qd"), "gravity": ("q",), "potential": ("q",),
         "det": ("q",), "forward_dynamics": ("q", "qd", "u"), "inverse_dynamics": ("q", "qd", "qdd"), "outputs": ("q",)}


@pytest.mark.parametrize("bad", BAD + [2e6], ids=BAD_IDS + ["2*INPUT_LIMIT"])
def test_every_entry_point_refuses_bad_numbers(name, bad):
    lib = lib_of(name)
    assert binding_of(lib).INPUT_LIMIT == 1e6      # 2e6 is beyond it
    good = _good(name)
    for fn, keys in ENTRY.items():
        outs, st = lib.batch(fn, *[good[k] for k in keys])
        assert st[0] == 0, f"{fn}: the good point must be OK"
        for key in keys:
            for i in range(lib.n):
                args = {k: good[k].copy() for k in keys}
                args[key][0, i] = bad
                outs, st = lib.batch(fn, *[args[k] for k in keys])
                assert _status(lib, st) == ["NONFINITE_INPUT"], (fn, key, i)
                assert all(np.all(o == 0.0) for o in outs), (fn, key, i)
    # sigma_from: a bad q is refused; a bad guess is not an input of σ but a hint, and is ignored
    qp, _ = lib.sigma(good["q"])
    for i in range(lib.n):
        q = good["q"].copy()
        q[0, i] = bad
        out, res, st = lib.sigma_from(q, qp)
        assert _status(lib, st) == ["NONFINITE_INPUT"] and np.all(out == 0.0) and np.all(res == 0.0)
    for i in range(lib.n_full):
        guess = qp.copy()
        guess[0, i] = bad
        out, res, st = lib.sigma_from(good["q"], guess)
        # a non-finite guess falls back to the cold start; a finite wild one is a Newton start like any
        # other and must end OK on the reference's branch (then it is σ(q)) or be refused
        assert _status(lib, st)[0] in ("OK", *REFUSED), (i, _status(lib, st))
        if st[0] == 0:
            assert np.max(np.abs(out - qp)) <= 1e-9 and res[0] <= 1e-12, i
        else:
            assert np.all(out == 0.0) and np.all(res == 0.0)


@pytest.mark.parametrize("bad", BAD, ids=BAD_IDS)
def test_controller_and_plant_refuse_bad_numbers(name, bad):
    lib = lib_of(name)
    b = binding_of(lib)
    n, good = lib.n, _good(name)
    ccfg = b.ControllerConfig(law=b.LAWS["pd_full_gravity"], velocity=b.VELOCITY_MODES["exact"], rate_hz=1000.0,
                              filter_cutoff_hz=50.0, encoder_counts=0, goal=vec(b, *good["q"][0]),
                              kp=vec(b, *[1.0] * n), kv=vec(b, *[0.1] * n), coulomb_feedforward=vec(b, *[0.0] * n),
                              torque_limit=vec(b, *[np.inf] * n))
    for which in ("q", "qd"):
        for i in range(n):
            q, qd = good["q"][0].copy(), good["qd"][0].copy()
            (q if which == "q" else qd)[i] = bad
            u, st = lib.controller(ccfg).step(q, qd)
            assert st != 0 and np.all(u == 0.0), (which, i, st)
            with pytest.raises(RuntimeError, match="NONFINITE_INPUT"):
                lib.plant(frictionless_plant(b), q, qd)
    plant = lib.plant(frictionless_plant(b), good["q"][0], good["qd"][0])
    before = (plant.q, plant.qdot)
    u = good["u"][0].copy()
    u[0] = bad
    assert _status(lib, plant.step(u)) == ["NONFINITE_INPUT"]
    assert np.array_equal(plant.q, before[0]) and np.array_equal(plant.qdot, before[1])   # state kept


# ---- outside the workspace ---------------------------------------------------------------

def _delta_scan(n=4000, seed=3):
    """θ over the whole circle: (q, numeric verdict per row: 'ok' / 'none' (the spheres do not meet) / 'above')."""
    q = np.random.default_rng(seed).uniform(-np.pi, np.pi, (n, 3))
    verdict, P = [], np.zeros((n, 3))
    for i, th in enumerate(q):
        try:
            P[i] = ns.delta_sigma(th)["P"]
            verdict.append("ok")
        except ns.NoAssembly as e:
            verdict.append("none" if "no assembly" in str(e) else "above")
    return q, np.array(verdict), P


def test_delta_no_assembly_is_refused():
    """Where the three spheres |P + r_p u_i − B_i| = L_f have no common point, the C never says OK."""
    lib = lib_of("delta")
    q, verdict, _ = _delta_scan()
    q = q[verdict == "none"]
    assert len(q) > 100
    q = np.vstack([q, [[0.86, -1.45, -2.88]]])       # test_numeric_spatial's no-assembly point
    for fn in ("sigma", "model", "outputs", "forward_dynamics", "inverse_dynamics"):
        args = {"sigma": (q,), "outputs": (q,), "model": (q, np.zeros_like(q))}.get(fn, (q, np.zeros_like(q),
                                                                                             np.zeros_like(q)))
        outs, st = lib.batch(fn, *args)
        seen = collections.Counter(_status(lib, st))
        print(f"\n  delta {fn} without assembly: {dict(seen)}", end="")
        assert set(seen) <= set(REFUSED), seen
        assert all(np.all(o == 0.0) for o in outs)


def test_stewart_legs_too_short_are_refused():
    lib = lib_of("stewart")
    b_, a_ = ns.stewart_geometry()
    # legs 1 and 2: |W1 − W2| = |a1 − a2| (rigid platform) ≤ s1 + |B1 − B2| + s2; at s1 = s2 = 0.05 m that is
    # 0.359 m < 0.424 m: no configuration at all. The brief's s1 = 0.1 m is not provably impossible, but it
    # is far off home's branch (the platform would have to tip a joint onto the base).
    assert 0.05 + np.linalg.norm(b_[0] - b_[1]) + 0.05 < np.linalg.norm(a_[0] - a_[1])
    q = np.tile(ns.HOME_S, (3, 1))
    q[0, :2] = 0.05
    q[1, 0] = 0.1
    q[2, :] = 0.1
    for fn in ("sigma", "model", "outputs", "forward_dynamics", "inverse_dynamics"):
        args = {"sigma": (q,), "outputs": (q,), "model": (q, np.zeros_like(q))}.get(fn, (q, np.zeros_like(q),
                                                                                             np.zeros_like(q)))
        outs, st = lib.batch(fn, *args)
        assert set(_status(lib, st)) <= set(REFUSED), (fn, _status(lib, st))
        assert all(np.all(o == 0.0) for o in outs)


def test_delta_sigma_is_the_lower_root_for_arm_angles_within_2_rad():
    """θ ∈ [−2, 2]³ (1000 points): σ assembles every one, on numpy's lower root (the platform's working mode).

    Among them θ = −1.5 rad for all three arms (raised almost vertical): still reachable, the forearms
    hanging to P = (0, 0, −0.2744) m, so it is no out-of-workspace example.
    """
    lib = lib_of("delta")
    q = np.vstack([np.random.default_rng(4).uniform(-2.0, 2.0, (1000, 3)), np.full((1, 3), -1.5)])
    out, st = lib.outputs(q)
    assert np.all(st == 0)
    P = np.array([ns.delta_sigma(th)["P"] for th in q])
    # both σ's stop within 1e-12 m of closing the loops; the lower root is well separated (≥ mm) here
    assert np.max(np.abs(out[:, :3] - P)) <= 1e-9


def test_delta_sigma_never_leaves_the_lower_root():
    """Over the whole circle of arm angles, the C's σ is OK only on numeric_spatial's root (the lower one,
    below the base): where the closed form's continuous root is not that one, its assembly rule refuses."""
    lib = lib_of("delta")
    q, verdict, P = _delta_scan()
    out, st = lib.outputs(q)
    ok = st == 0
    above = ok & (verdict == "above")         # the C's platform where the only roots are above the base
    other = ok & (verdict == "ok") & (np.abs(out[:, :3] - P).max(axis=1) > 1e-9)
    refused = (~ok) & (verdict == "ok")
    print(f"\n  delta σ over the whole circle: {int(above.sum())} OK above the base, {int(other.sum())} OK on "
          f"another root, {int(refused.sum())} refused where numpy's lower root exists, of {len(q)}", end="")
    assert not above.any() and not other.any()
    # the refusals there are the assembly rule's (WRONG_BRANCH), never a claim that the loops cannot close
    assert set(_status(lib, st[refused])) <= {"WRONG_BRANCH"}


def test_stewart_sigma_matches_numpy_where_both_assemble():
    """Legs home ± 0.15 m (100 points): wherever both σ's converge, the same pose (the branch of home)."""
    lib = lib_of("stewart")
    q = ns.HOME_S + np.random.default_rng(6).uniform(-0.15, 0.15, (100, 6))
    out, st = lib.outputs(q)
    agree = 0
    for i in range(len(q)):
        try:
            sg = ns.stewart_sigma(q[i])
        except ns.NoAssembly:
            continue
        if st[i] == 0:
            # Newton tolerances 1e-12 m (C) and 1e-14 m (numpy), the pose Jacobian's condition ≲ 1e3
            assert np.max(np.abs(out[i] - np.concatenate([sg["pos"], sg["R"].ravel()]))) <= 1e-9, i
            agree += 1
    assert agree >= 80


# ---- a spatial file ccgen cannot derive -----------------------------------------------------

def _frame_loop_mechanism() -> dict:
    """A crank (1 revolute) welded by a frame loop (6 equations) to a body on a free 6-coordinate chain
    (3 prismatic, 3 revolute): 7 coordinates, 6 equations, 1 independent. The reference closes the loop."""
    ex, ey, ez = [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]

    def link(nm, **kw):
        return {"name": nm, "mass": 0.0, **kw}

    def joint(nm, child, parent, axis, kind="revolute", actuated=False):
        return {"name": nm, "kind": kind, "link": child, "parent": parent, "position": [0.0, 0.0, 0.0],
                "axis": axis, "actuated": actuated}

    return {"name": "frameloop", "dimension": 3, "gravity": [0.0, 0.0, -9.81],
            "link": [link("crank", mass=0.5, length=0.2, rod=True), link("fx"), link("fy"), link("fz"), link("g1"),
                     link("g2"), link("body", mass=1.0, inertia=[[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-3]])],
            "joint": [joint("theta", "crank", "base", ez, actuated=True), joint("x", "fx", "base", ex, "prismatic"),
                      joint("y", "fy", "fx", ey, "prismatic"), joint("z", "fz", "fy", ez, "prismatic"),
                      joint("r1", "g1", "fz", ex), joint("r2", "g2", "g1", ey), joint("r3", "body", "g2", ez)],
            "loop": [{"kind": "frame", "a": "crank.tip", "b": "body.joint", "orientation": [ex, ey, ez]}],
            "assembly": {"reference": [0.0, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0]}}


def test_frame_loop_file_is_refused(tmp_path):
    write_toml(_frame_loop_mechanism(), tmp_path / "frameloop.toml")
    (tmp_path / "in.csv").write_text("q1,qd1\n0.0,0.0\n")
    for args in (("generate", "--mechanism", "frameloop.toml"),
                 ("eval", "frameloop.toml", "--input", "in.csv", "--output", "out.csv")):
        r = ccgen(*args, cwd=tmp_path)
        assert r.returncode == 2, (args, r.stderr)
        # one error line (eval says first which tree it is generating: a progress line, not an error)
        errors = [s for s in r.stderr.splitlines() if "error" in s]
        assert len(errors) == 1 and errors[0] == r.stderr.strip().splitlines()[-1], r.stderr
        assert "frameloop.toml" in errors[0] and "frame-coincidence loop" in errors[0], r.stderr
        if args[0] == "generate":
            assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    # the structure was valid (the refusal is the derivation's, not a count), and no file was written
    written = sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*") if p.is_file())
    assert written == ["frameloop.toml", "in.csv"], written
