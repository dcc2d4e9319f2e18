"""test_kinematics3d.py - codegen/derive/kinematics_spatial.py against independent routes: the format's forward
kinematics written in tests/test_spatial_spec.py, numeric_spatial's σ, finite differences, orthonormality."""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import least_squares

from codegen.derive.kinematics_spatial import kinematics3d, output_exprs
from codegen.derive.symbols import lambdify
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.mechanism import PointRef
from codegen.spec.mechanism_spatial import SpatialLoop
from numeric_spatial import delta_sigma, stewart_sigma, HOME_S
from test_spatial_spec import _rot, frames, world

# Rounding only: both routes multiply the same few unit-size 3x3 matrices (chains of at most 5 joints);
# 1e-12 m is about 5000 ulp at 1 m (as in test_spatial_spec).
TOL = 1e-12
ORTHO_TOL = 1e-13        # RᵀR − 1 of a product of ≤ 6 rotations: ~10 ulp each entry
H = 1e-6                 # central differences: truncation h² |f'''| / 6 ~ 1e-13, rounding eps / h ~ 1e-10
FD_TOL = 1e-8            # so 1e-8 leaves a factor 100 above rounding
CLOSE_TOL = 1e-10        # φ at the solved passive coordinates (least_squares drives it to ~1e-15)
# The platform pose from the solved coordinates against numeric_spatial's σ: both are solutions of
# well-conditioned equations solved to ~1e-15; 1e-9 m allows a condition number of 1e5.
POSE_TOL = 1e-9


@pytest.fixture(scope="module", params=["delta", "stewart"])
def case(request):
    mech = mechanism_mod.load(request.param)          # the built-ins (codegen/mechanisms/)
    kin = kinematics3d(mech)
    return mech, kin


_DEFS: dict[int, list] = {}


def _fn(kin, expr, with_qdot: bool = False):
    """expr (matrix or list) evaluated numerically at q' (and q̇'), the parameters at the file's values:
    the intermediate symbols (kin.defs) are evaluated first, in order, one small function each."""
    params, syms = list(kin.params), [s for s, _ in kin.defs]
    vals = [kin.params[p] for p in params]
    if id(kin) not in _DEFS:
        _DEFS[id(kin)] = [lambdify(list(kin.q) + params + syms, e) for _, e in kin.defs]
    defs = _DEFS[id(kin)]
    extra = list(kin.qdot) if with_qdot else []
    f = lambdify(list(kin.q) + extra + params + syms, _lists(expr), "math")

    def evaluate(qp, *rest):
        known = [0.0] * len(syms)
        for i, d in enumerate(defs):
            known[i] = float(d(*qp, *vals, *known))
        return np.array(f(*qp, *[v for r in rest for v in r], *vals, *known), dtype=float)
    return evaluate


def _lists(expr):
    """Matrices as nested lists (lambdify's "math" printer knows lists, not matrices)."""
    if hasattr(expr, "tolist"):
        return expr.tolist()
    return [_lists(e) for e in expr] if isinstance(expr, (list, tuple)) else expr


def _samples(mech, n: int = 50, seed: int = 3) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    ref = np.array(mech.assembly.reference)
    return [ref] + [ref + rng.uniform(-0.3, 0.3, ref.size) for _ in range(n)]


def test_frames_and_points_match_forward_kinematics(case) -> None:
    """Every link's R and origin, every named point, the outputs and φ equal the test-side FK to 1e-12."""
    mech, kin = case
    links = [lk.name for lk in mech.links]
    rots = _fn(kin, [kin.frames[n].rotation for n in links])
    origins = _fn(kin, [kin.frames[n].origin for n in links])
    refs = [PointRef(lk.name, p) for lk in mech.links for p in lk.point_names]
    pts = _fn(kin, [kin.point(r) for r in refs])
    outs = _fn(kin, output_exprs(kin))
    phi = _fn(kin, kin.residual())
    for qp in _samples(mech):
        fr = frames(mech, qp)
        np.testing.assert_allclose(rots(qp), [fr[n][1] for n in links], atol=TOL, rtol=0)
        np.testing.assert_allclose(origins(qp).reshape(-1, 3), [fr[n][0] for n in links], atol=TOL, rtol=0)
        want = [world(fr, mech, r.link, r.point) for r in refs]
        np.testing.assert_allclose(pts(qp).reshape(-1, 3), want, atol=TOL, rtol=0)
        p0, R0 = fr["platform"]
        np.testing.assert_allclose(outs(qp).ravel(), np.concatenate([p0, R0.ravel()]), atol=TOL, rtol=0)
        res = np.concatenate([world(fr, mech, lp.a.link, lp.a.point) - world(fr, mech, lp.b.link, lp.b.point)
                              for lp in mech.loops])
        np.testing.assert_allclose(phi(qp).ravel(), res, atol=TOL, rtol=0)
    assert len(kin.residual_rows()) == kin.residual().shape[0] == sum(lp.equations for lp in mech.loops)


def test_rotations_orthonormal(case) -> None:
    mech, kin = case
    rots = _fn(kin, [f.rotation for f in kin.frames.values()])
    for qp in _samples(mech, 20):
        for R in rots(qp):
            assert np.max(np.abs(R.T @ R - np.eye(3))) < ORTHO_TOL
            assert abs(np.linalg.det(R) - 1) < ORTHO_TOL


def test_jacobians_and_angular_velocity_against_differences(case) -> None:
    """∂p/∂q' columns and ∂φ/∂q' against central differences of the test-side FK; ω̂ against Ṙ Rᵀ by
    central differences of R along q̇'."""
    mech, kin = case
    refs = [PointRef(lk.name, p) for lk in mech.links for p in lk.point_names]
    jac = _fn(kin, [kin.point_jacobian(r) for r in refs])
    links = [lk.name for lk in mech.links]
    omega = _fn(kin, [kin.frames[n].omega for n in links], with_qdot=True)
    ajac = _fn(kin, [kin.angular_jacobian(n) for n in links])
    phij = _fn(kin, kin.residual_jacobian())
    rng = np.random.default_rng(7)

    def phi_fd(x):
        fr = frames(mech, x)
        return np.concatenate([world(fr, mech, lp.a.link, lp.a.point) - world(fr, mech, lp.b.link, lp.b.point)
                               for lp in mech.loops])

    for qp in _samples(mech, 5):
        n = qp.size
        fd = np.zeros((len(refs), 3, n))
        fd_phi = np.zeros((kin.residual().shape[0], n))
        for k in range(n):
            e = np.zeros(n)
            e[k] = H
            fp, fm = frames(mech, qp + e), frames(mech, qp - e)
            for i, r in enumerate(refs):
                fd[i, :, k] = (world(fp, mech, r.link, r.point) - world(fm, mech, r.link, r.point)) / (2 * H)
            fd_phi[:, k] = (phi_fd(qp + e) - phi_fd(qp - e)) / (2 * H)
        np.testing.assert_allclose(jac(qp), fd, atol=FD_TOL, rtol=0)
        np.testing.assert_allclose(phij(qp), fd_phi, atol=FD_TOL, rtol=0)
        v = rng.uniform(-1, 1, n)
        fp, fm, f0 = frames(mech, qp + H * v), frames(mech, qp - H * v), frames(mech, qp)
        w_all, aj = omega(qp, v), ajac(qp)
        for i, name in enumerate(links):
            W = (fp[name][1] - fm[name][1]) / (2 * H) @ f0[name][1].T
            np.testing.assert_allclose(W, -W.T, atol=2 * FD_TOL)
            w = w_all[i].ravel()
            np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w, atol=FD_TOL, rtol=0)
            np.testing.assert_allclose(aj[i] @ v, w, atol=1e-13, rtol=0)     # the same sum, two groupings


def _close(mech, kin, q_ind):
    """The passive coordinates that close the loops at independent q, from the reference (least_squares on φ)."""
    ref = np.array(mech.assembly.reference)
    ind = [mech.coordinates.index(c) for c in mech.independent]
    pas = [mech.coordinates.index(c) for c in mech.passive]
    phi, J = _fn(kin, kin.residual()), _fn(kin, kin.residual_jacobian())

    def full(x):
        qp = ref.copy()
        qp[ind], qp[pas] = q_ind, x
        return qp
    sol = least_squares(lambda x: phi(full(x)).ravel(), ref[pas], jac=lambda x: J(full(x))[:, pas],
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    qp = full(sol.x)
    return qp, float(np.max(np.abs(phi(qp))))


def test_loops_close_at_numeric_sigma(case) -> None:
    """At numeric_spatial's σ(q) the loop equations have a root whose platform pose is σ's: an independent
    check of φ (numeric_spatial closes |C_i − B_i| = L_f and the leg lengths, not these equations)."""
    mech, kin = case
    rng = np.random.default_rng(11)
    origin, rot = _fn(kin, kin.frames["platform"].origin), _fn(kin, kin.frames["platform"].rotation)
    for k in range(6):
        if mech.name == "delta":
            q = np.zeros(3) if k == 0 else rng.uniform(-0.5, 0.5, 3)
            want_p, want_R = delta_sigma(q)["P"], np.eye(3)
        else:
            q = HOME_S if k == 0 else HOME_S + rng.uniform(-0.08, 0.08, 6)
            sg = stewart_sigma(q)
            want_p, want_R = sg["pos"], sg["R"]
        qp, worst = _close(mech, kin, q)
        assert worst < CLOSE_TOL
        p, R = origin(qp), rot(qp)
        np.testing.assert_allclose(p.ravel(), want_p, atol=POSE_TOL, rtol=0)
        np.testing.assert_allclose(R, want_R, atol=POSE_TOL, rtol=0)


def test_frame_loop_orientation_rows() -> None:
    """A frame loop (none in the built-ins): its 3 orientation rows are ½ vee(E − Eᵀ), E = (R_a O)ᵀ R_b,
    against the test-side FK; their Jacobian against central differences."""
    mech = mechanism_mod.load("stewart")
    O = _rot(np.array([1.0, 2.0, 2.0]) / 3, 0.4)
    loop = SpatialLoop(PointRef("piston2", "tip"), PointRef("platform", "a2"), "frame",
                       tuple(map(tuple, O.tolist())))
    mech = dataclasses.replace(mech, loops=mech.loops + (loop,))
    kin = kinematics3d(mech)
    assert kin.residual_rows()[-3:] == ("piston2~platform:rx", "piston2~platform:ry", "piston2~platform:rz")
    phi, J = _fn(kin, kin.residual()), _fn(kin, kin.residual_jacobian())

    def rows(qp):
        fr = frames(mech, qp)
        E = (fr["piston2"][1] @ O).T @ fr["platform"][1]
        return 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])

    for qp in _samples(mech, 5):
        np.testing.assert_allclose(phi(qp).ravel()[-3:], rows(qp), atol=TOL, rtol=0)
        fd = np.stack([(rows(qp + H * e) - rows(qp - H * e)) / (2 * H) for e in np.eye(qp.size)], axis=1)
        np.testing.assert_allclose(J(qp)[-3:], fd, atol=FD_TOL, rtol=0)


def test_parameters_are_symbols(tmp_path: Path) -> None:
    """One derivation serves other values: the Delta's expressions at another file's numbers (L_f and c1
    changed) equal that file's forward kinematics."""
    text = (mechanism_mod.BUILTIN_DIR / "delta.toml").read_text()
    mech = mechanism_mod.load("delta")
    kin = kinematics3d(mech)
    path = tmp_path / "other.toml"
    path.write_text(text.replace("length = 0.55", "length = 0.61").replace("c1 = [0.05,", "c1 = [0.07,"))
    other = mechanism_mod.load(str(path))
    kin2 = kinematics3d(other)
    assert set(kin2.params) == set(kin.params) and kin2.params != kin.params
    refs = [PointRef(lk.name, p) for lk in mech.links for p in lk.point_names]
    params = list(kin.params)
    f = lambdify(list(kin.q) + params, _lists([kin.expand(kin.point(r)) for r in refs]), cse=True)
    for qp in _samples(other, 5):
        got = np.array(f(*qp, *[kin2.params[p] for p in params]), dtype=float).reshape(-1, 3)
        fr = frames(other, qp)
        np.testing.assert_allclose(got, [world(fr, other, r.link, r.point) for r in refs], atol=TOL, rtol=0)
    free = set().union(*(kin.expand(kin.point(r)).free_symbols for r in refs))
    assert free <= set(kin.q) | set(kin.params)


@pytest.mark.slow      # expands the Stewart platform's full symbolic kinematics (~10 s): make test, not the quick tier
def test_expand_matches_intermediate_evaluation() -> None:
    """expand() (everything in q' and parameters) gives the values the intermediate symbols give: the
    platform's pose and φ of Stewart at a few points, and is free of intermediate symbols."""
    mech = mechanism_mod.load("stewart")
    kin = kinematics3d(mech)
    exprs = [kin.frames["platform"].rotation, kin.frames["platform"].origin, kin.residual()]
    full = [kin.expand(e) for e in exprs]
    assert set().union(*(e.free_symbols for e in full)) <= set(kin.q) | set(kin.params)
    params = list(kin.params)
    f = lambdify(list(kin.q) + params, _lists(full), cse=True)
    parts = [_fn(kin, e) for e in exprs]
    for qp in _samples(mech, 3):
        got = f(*qp, *[kin.params[p] for p in params])
        for g, part in zip(got, parts):
            np.testing.assert_allclose(np.array(g, dtype=float), part(qp), atol=TOL, rtol=0)


def test_stewart_build_time() -> None:
    """Building every frame, point Jacobian, φ and ∂φ/∂q' of Stewart takes seconds (measured: ~0.3 s alone),
    and they stay small (operation count below, with the intermediate symbols' definitions); the bound,
    20 s, leaves room for two shared cores."""
    mech = mechanism_mod.load("stewart")
    t0 = time.perf_counter()
    kin = kinematics3d(mech)
    jac = [kin.point_jacobian(PointRef(lk.name, p)) for lk in mech.links for p in lk.point_names]
    phi, J = kin.residual(), kin.residual_jacobian()
    seconds = time.perf_counter() - t0
    ops = sum(sp.count_ops(e) for _, e in kin.defs), sp.count_ops(J), sum(sp.count_ops(j) for j in jac)
    print(f"stewart kinematics3d: {seconds:.3f} s, {len(kin.q)} coordinates, {len(jac)} point Jacobians, "
          f"phi {phi.shape}, dphi/dq' {J.shape}; operations: {len(kin.defs)} definitions {ops[0]}, "
          f"dphi/dq' {ops[1]}, point Jacobians {ops[2]}")
    assert seconds < 20.0
    assert ops[1] < 20000     # measured ~5,000 (fully substituted: ~520,000)


def test_intermediate_symbols_reach_casadi() -> None:
    """The emitter's Translator takes kin.defs as they are: Stewart's φ and ∂φ/∂q' become one small CasADi
    graph (measured ~2,100 instructions, 0.06 s) whose φ equals the test-side FK's loop gaps (1e-12)."""
    import casadi as ca
    from codegen.emit.to_casadi import Translator
    mech = mechanism_mod.load("stewart")
    kin = kinematics3d(mech)
    x = ca.SX.sym("q", len(kin.q))
    tr = Translator({s: x[i] for i, s in enumerate(kin.q)}, kin.params, kin.defs)
    f = ca.Function("f", [x], [tr.matrix(list(kin.residual())), tr.matrix(list(kin.residual_jacobian()))])
    assert f.n_instructions() < 10000
    for qp in _samples(mech, 5):
        fr = frames(mech, qp)
        want = np.concatenate([world(fr, mech, lp.a.link, lp.a.point) - world(fr, mech, lp.b.link, lp.b.point)
                               for lp in mech.loops])
        np.testing.assert_allclose(np.array(f(qp)[0]).ravel(), want, atol=TOL, rtol=0)
