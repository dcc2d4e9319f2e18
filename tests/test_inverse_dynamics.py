"""test_inverse_dynamics.py - <m>_inverse_dynamics' statuses, float builds and binding, for every built-in.

The values against the independent models are in test_builtins.py (numeric_generic) and
test_generated_vs_numeric.py (numeric_rpdr); here: u's status is the model's wherever q̈ is usable
(every failure with u = 0 exactly), a refused q̈ is NONFINITE_INPUT, and the float build agrees
with the double one and round-trips through its own forward dynamics.
"""
from __future__ import annotations

import numpy as np
import pytest

import codegen as cg
from codegen.pipeline import library_for
from codegen.spec.contract import INPUT_LIMIT
from codegen.spec.mechanism import builtin_names, load
from helpers import binding_of

MECHS = builtin_names()
N = 3000   # q drawn over the whole circle of every coordinate (a slider's too): many fail, in every way


def _draw(mech, rng, k=N):
    n = len(mech.independent)
    q = rng.uniform(-np.pi, np.pi, (k, n))
    ref = mech.assembly.reference
    if ref is not None:   # a Newton σ: half of the points near its reference, where it converges
        # ±0.8 rad about an angle, ±0.08 m about a length (Stewart's legs, ~1 m: its workspace near home)
        kinds = dict(zip(mech.coordinates, mech.coordinate_kinds))
        spread = np.array([0.8 if kinds[c] == "revolute" else 0.08 for c in mech.independent])
        at = [mech.coordinates.index(c) for c in mech.independent]   # q's places in q' (Stewart's s_i: 2, 5, ..)
        q[: k // 2] = np.asarray(ref)[at] + rng.uniform(-1.0, 1.0, (k // 2, n)) * spread
    qd = rng.uniform(-3.0, 3.0, (k, n))
    # a few refused q and q̇, for the mechanisms that assemble everywhere (the four-bar, the slider-crank)
    q[rng.random(k) < 0.02, 0] = 2 * INPUT_LIMIT
    qd[rng.random(k) < 0.02, -1] = np.nan
    return q, qd, rng.uniform(-20.0, 20.0, (k, n))


@pytest.fixture(scope="module", params=MECHS)
def name(request):
    return request.param


@pytest.fixture(scope="module")
def lib(name):
    return library_for(load(name))


def test_status_is_the_models_and_failures_are_zero(name, lib):
    q, qd, qdd = _draw(load(name), np.random.default_rng(21))
    m = lib.model(q, qd)
    u, st = lib.inverse_dynamics(q, qd, qdd)
    names = binding_of(lib).STATUS
    seen = {names[s][0]: int(np.count_nonzero(st == s)) for s in np.unique(st)}
    print(f"\n  {name}: statuses {seen}", end="")
    # Through the model's own checks: the same σ, the same verdict (u cannot overflow for these q̈).
    assert np.array_equal(st, m["status"])
    assert np.all(u[st != 0] == 0.0) and np.all(np.isfinite(u))
    assert seen.get("OK", 0) > 100 and len(seen) >= 2, "the draw must give both successes and failures"
    ok = st == 0
    # The relation itself, computed apart in numpy from the model's outputs: rounding of n + 2 terms, each
    # sum ordered differently on the two sides, so 2 (n + 2) ε of the terms' size (Stewart's reach ~1e3 N
    # and cancel, so relative to |u| it would not be a bound).
    D, Cqd, g = m["D"][ok], m["Cqdot"][ok], m["g"][ok]
    ref = np.einsum("kij,kj->ki", D, qdd[ok]) + Cqd + g
    scale = np.einsum("kij,kj->ki", np.abs(D), np.abs(qdd[ok])) + np.abs(Cqd) + np.abs(g)
    assert np.all(np.abs(u[ok] - ref) <= 2 * (qdd.shape[1] + 2) * np.finfo(float).eps * scale)


def test_refused_qddot(name, lib):
    mech = load(name)
    n = len(mech.independent)
    q, qd, _ = _draw(mech, np.random.default_rng(4), 400)
    _, st0 = lib.sigma(q)
    q, qd = q[st0 == 0][:1], qd[st0 == 0][:1]
    assert len(q) == 1
    for bad in (np.nan, np.inf, -np.inf, np.nextafter(INPUT_LIMIT, np.inf), -2 * INPUT_LIMIT):
        for k in range(n):
            qdd = np.zeros((1, n))
            qdd[0, k] = bad
            u, st = lib.inverse_dynamics(q, qd, qdd)
            assert binding_of(lib).STATUS[int(st[0])][0] == "NONFINITE_INPUT" and np.all(u == 0.0), (bad, k)
    # INPUT_LIMIT itself is accepted, as for every other input
    u, st = lib.inverse_dynamics(q, qd, np.full((1, n), INPUT_LIMIT))
    assert st[0] == 0 and np.all(np.isfinite(u)) and np.any(u != 0.0)
    # a refused q or q̇ with a usable q̈: NONFINITE_INPUT too
    for qq, qqd in ((np.full((1, n), np.nan), qd), (q, np.full((1, n), np.inf))):
        u, st = lib.inverse_dynamics(qq, qqd, np.zeros((1, n)))
        assert binding_of(lib).STATUS[int(st[0])][0] == "NONFINITE_INPUT" and np.all(u == 0.0)


def test_rpdr_named_failures():
    """The RPDR's geometry gives each σ failure on purpose: out of reach, and on a type-2 singularity."""
    lib = library_for(load("rpdr"))
    names = binding_of(lib).STATUS
    zero = np.zeros((1, 2))
    # both cranks pointing away from each other: the distal links (0.28 m + 0.28 m) cannot reach
    u, st = lib.inverse_dynamics(np.array([[np.pi, 0.0]]), zero, np.ones((1, 2)))
    assert names[int(st[0])][0] == "NO_ASSEMBLY" and np.all(u == 0.0)
    # through the model sheet's type-2 singularity (56.944268849146°, 123.055731150854°) along q2: the
    # points whose det ψ_q' (reported even there) is below DET_TOL are NEAR_SINGULAR
    q2 = np.radians(np.linspace(122.0, 124.0, 4001))
    q = np.column_stack([np.full_like(q2, np.radians(56.944268849146)), q2])
    det, st_det = lib.det(q)
    near = np.flatnonzero((st_det == 0) & (np.abs(det) < load("rpdr").singular_det_tol))
    assert len(near) > 0, "the walk must pass a type-2 singularity"
    u, st = lib.inverse_dynamics(q[near], np.zeros((len(near), 2)), np.ones((len(near), 2)))
    assert all(names[int(s)][0] == "NEAR_SINGULAR" for s in st) and np.all(u == 0.0)


def test_binding_and_api_agree(lib, name):
    mech = load(name)
    model = cg.Model(mech, cg.Options(), lib)
    q, qd, qdd = _draw(mech, np.random.default_rng(5), 200)
    a, sa = model.inverse_dynamics(q, qd, qdd)
    b, sb = lib.inverse_dynamics(q, qd, qdd)
    assert np.array_equal(sa, sb) and np.array_equal(a, b)
    with pytest.raises(ValueError):
        lib.inverse_dynamics(q, qd, qdd[:, :-1] if qdd.shape[1] > 1 else np.zeros((200, 2)))


@pytest.mark.slow   # four float builds (generation and compilation)
@pytest.mark.parametrize("m", MECHS)
def test_float_build(m, tmp_path):
    mech = load(m)
    single, double = cg.build(mech, real="float", workdir=tmp_path), library_for(mech)
    q, qd, qdd = _draw(mech, np.random.default_rng(9), 600)
    qd = np.nan_to_num(qd)
    qf, st = single.sigma(q.astype(np.float32))
    det, _ = double.det(q)
    # well inside the workspace of both builds: |det| above 200 DET_TOL (test_builtins' margin), so σ and ρ
    # are well conditioned (near DET_TOL float loses digits as 1/|det|³ in C q̇)
    keep = (st == 0) & (np.abs(det) > 200 * mech.singular_det_tol)
    q, qd, qdd = q[keep], qd[keep], qdd[keep]
    assert len(q) >= 50
    f32 = lambda x: np.ascontiguousarray(x, dtype=np.float32)  # noqa: E731
    q, qd, qdd = f32(q), f32(qd), f32(qdd)    # both builds at the very same points
    uf, sf = single.inverse_dynamics(q, qd, qdd)
    ud, sd = double.inverse_dynamics(q.astype(float), qd.astype(float), qdd.astype(float))
    m_d = double.model(q.astype(float), qd.astype(float))
    assert np.all(sf == 0) and np.all(sd == 0) and uf.dtype == np.float32
    # the relation in float: u against the float model's own D, C q̇, g (summed in double), rounding of
    # n + 2 float terms of at most `scale` each
    m_f = single.eval(q, qd)
    mf = {k: m_f[k].astype(float) for k in ("D", "Cqdot", "g")}
    ref_f = np.einsum("kij,kj->ki", mf["D"], qdd.astype(float)) + mf["Cqdot"] + mf["g"]
    scale = np.einsum("kij,kj->ki", np.abs(mf["D"]), np.abs(qdd.astype(float))) + np.abs(mf["Cqdot"]) + np.abs(mf["g"])
    eps = float(np.finfo(np.float32).eps)
    assert np.all(np.abs(uf - ref_f) <= 2 * (len(mech.independent) + 2) * eps * scale + 1e-30)
    # against double, relative to the size of u's terms: a closed-form σ is float's 6e-8 amplified by σ's and
    # ρ's conditioning, under 1e-5 as test_float's model parts; a Newton σ in float stops at 16 float ulps of
    # the link lengths and its q' is accurate only to ~1e-3 rad (test_float_newton), as then are D, C q̇, g
    err = float(np.max(np.abs(uf - ud) / (1e-6 + scale)))
    tol = 1e-3 if mech.assembly.reference is not None else 1e-5
    print(f"\n  {m} float u vs double: {err:.2e} (tol {tol:.0e})", end="")
    assert err < tol
    back, sb = single.forward_dynamics(q, qd, uf)
    assert np.all(sb == 0)
    # the float round trip: float's rounding of D's factorization and solve, cond(D) eps, relative to
    # |q̈| + |D⁻¹ u| (the solve's right-hand side), with a 100x margin
    Df = mf["D"]
    rhs = np.abs(np.linalg.solve(Df, uf.astype(float)[..., None])[..., 0]).max(axis=1)
    tol_rows = 100 * eps * np.linalg.cond(Df) * (np.abs(qdd).max(axis=1) + rhs)
    worst = float(np.max(np.abs(back - qdd).max(axis=1) / tol_rows))
    print(f", round trip / bound {worst:.2e}", end="")
    assert worst <= 1.0


def test_a_tree_generated_without_it_is_refused_in_one_line(tmp_path):
    """A binding generated before inverse_dynamics existed, by the same ccgen version (so its manifest is
    current): asking for it is a BuildError saying to regenerate, not a KeyError."""
    import shutil

    from codegen.runtime.binding import library
    from codegen.spec.errors import BuildError
    from helpers import ROOT
    gen = tmp_path / "gen"
    shutil.copytree(ROOT / "generated" / "rpdr", gen / "rpdr")
    binding = gen / "rpdr" / "rpdr_binding.py"
    text = binding.read_text()
    line = next(s for s in text.splitlines(keepends=True) if s.lstrip().startswith('"inverse_dynamics":'))
    binding.write_text(text.replace(line, ""))
    old = library("rpdr", gen, tmp_path / "build")
    qdd, st = old.forward_dynamics(np.radians([[30.0, 180.0]]), np.zeros((1, 2)), np.zeros((1, 2)))
    assert st[0] == 0                 # the rest of the binding works as before
    with pytest.raises(BuildError, match=r"generated without inverse_dynamics .*regenerate it with `ccgen generate`"):
        old.inverse_dynamics(np.radians([[30.0, 180.0]]), np.zeros((1, 2)), qdd)
