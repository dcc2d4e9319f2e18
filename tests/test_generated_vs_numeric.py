"""test_generated_vs_numeric.py - the compiled C model against an independent numpy model, SymPy and CasADi's VM.

Every comparison runs over the `points` fixture (1200 workspace points with
|sin(θ3 − θ4)| ≥ 0.2 and 300 points of the paper's box D). The worst error of
each comparison is printed (visible with `pytest -s`).
Errors are |a − b| / (1 + |b|) unless stated: absolute near zero, relative for
large values; angles are compared after wrapping the difference to (−π, π].
"""
import numpy as np
import pytest
import sympy as sp

import numeric_rpdr as nr
from helpers import angle_err, rel

N_FD_CORIOLIS = 150  # points for the (slow) finite-difference Lagrange route of C q̇
FD_STEP = 2.5e-5     # rad, the stencil step of that route (see the test)


def _report(route, name, err, tol):
    """Print and return the worst error of one comparison."""
    print(f"\n  {route:<12} {name:<10} worst {err:.3e}  (tol {tol:.0e})", end="")
    return err


def _check(route, errors, tols):
    """Report every comparison, then assert each against its tolerance."""
    for name, err in errors.items():
        _report(route, name, err, tols[name])
    bad = {k: v for k, v in errors.items() if not v <= tols[k]}
    assert not bad, f"{route}: worst errors above tolerance: {bad}"


# ---- the four routes -------------------------------------------------------

@pytest.fixture(scope="module")
def torques(points):
    """Random joint torques u (N m), one row per point."""
    return np.random.default_rng(7).uniform(-5.0, 5.0, size=points[0].shape)


@pytest.fixture(scope="module")
def c_route(lib, points):
    """Every batch entry point of the compiled library at the points, with its statuses."""
    q, qd = points
    model = lib.model(q, qd)
    qp, st_sigma = lib.sigma(q)
    C, st_c = lib.coriolis(q, qd)
    g, st_g = lib.gravity(q)
    V, st_v = lib.potential(q)
    det, st_det = lib.det(q)
    return {
        "qp": model["qp"], "D": model["D"], "Cqd": model["Cqdot"], "g": model["g"],
        "sigma_qp": qp, "C": C, "gravity": g, "V": V, "det": det,
        "status": {"model": model["status"], "sigma": st_sigma, "coriolis": st_c, "gravity": st_g,
                   "potential": st_v, "det": st_det},
    }


@pytest.fixture(scope="module")
def independent(points):
    """numeric_rpdr: σ by Newton, ρ by a linear solve, C q̇ by the constraint route, V from the geometry."""
    q, qd = points
    rows = [nr.reduced_model(q[i], qd[i]) for i in range(len(q))]
    out = {k: np.array([r[k] for r in rows]) for k in ("qp", "D", "Cqd", "g", "det")}
    out["V"] = np.array([nr.potential(qp) for qp in out["qp"]])
    return out


def _evaluate(defs, inputs, outputs, params, n):
    """SymPy definitions evaluated in order over arrays (lambdify, numpy), then the outputs; (n, k)."""
    env = dict(inputs)

    def value(expr):
        expr = sp.sympify(expr).subs(params)
        syms = sorted(expr.free_symbols, key=str)
        f = sp.lambdify(syms, expr, modules="numpy")
        return np.broadcast_to(np.asarray(f(*[env[s] for s in syms]), dtype=float), (n,))

    for sym, expr in defs:
        env[sym] = value(expr)
    return np.column_stack([value(e) for e in outputs])


@pytest.fixture(scope="module")
def sympy_route(derived, points):
    """The derivation's SymPy expressions, parameters substituted, evaluated numerically: σ first, then the model."""
    kin, _, red, sig = derived
    q, qd = points
    n = len(q)
    qp = _evaluate(sig.defs, {sig.q[i]: q[:, i] for i in range(2)}, list(sig.qp), kin.params, n)
    inputs = {kin.q[i]: qp[:, i] for i in range(4)}
    inputs.update({red.qdot[i]: qd[:, i] for i in range(2)})
    out = _evaluate(red.defs, inputs, [*red.D, *red.Cqd, *red.g, *red.C, red.V, red.det], kin.params, n)
    return {"qp": qp, "D": out[:, 0:4].reshape(n, 2, 2), "Cqd": out[:, 4:6], "g": out[:, 6:8],
            "C": out[:, 8:12].reshape(n, 2, 2), "V": out[:, 12], "det": out[:, 13]}


@pytest.fixture(scope="module")
def casadi_route(registry, points, torques):
    """The registry's CasADi functions in the virtual machine, batched with Function.map."""
    q, qd = points
    n = len(q)
    cols = lambda *xs: [np.array(x).T for x in xs]  # noqa: E731 - CasADi maps return one column per point
    cq = np.column_stack([np.cos(q[:, 0]), np.sin(q[:, 0]), np.cos(q[:, 1]), np.sin(q[:, 1])])
    _, _, qp, cs, rc, det, _side = cols(*registry["sigma"].function.map(n)(q.T, cq.T))
    for i in (2, 3):   # the kernel leaves the dependent angles to the C: atan2 of their (cos, sin)
        qp[:, i] = np.arctan2(rc[:, 2 * i + 1], rc[:, 2 * i])
    *_, D, Cqd, g = cols(*registry["sigma_model"].function.map(n)(q.T, cq.T, qd.T))
    (C,) = cols(registry["coriolis"].function.map(n)(qp.T, cs.T, qd.T))
    *_, g2 = cols(*registry["sigma_gravity"].function.map(n)(q.T, cq.T))
    (V,) = cols(registry["potential"].function.map(n)(qp.T, cs.T))
    *_, qdd, _pivots = cols(*registry["sigma_dynamics"].function.map(n)(q.T, cq.T, qd.T, torques.T))
    return {"qp": qp, "det": det[:, 0], "D": D.reshape(n, 2, 2), "Cqd": Cqd, "g": g,
            "C": C.reshape(n, 2, 2), "gravity": g2, "V": V[:, 0], "qddot": qdd}


# ---- tests ------------------------------------------------------------------

def test_points_are_many_and_every_status_is_ok(points, c_route):
    q, _ = points
    assert len(q) >= 1000
    for fn, st in c_route["status"].items():
        assert np.all(st == 0), f"{fn}: non-zero statuses {np.unique(st[st != 0])} at {np.count_nonzero(st)} points"


def test_c_matches_independent_numeric_model(c_route, independent):
    c, r = c_route, independent
    errors = {
        "q1,q2": float(np.max(np.abs(c["qp"][:, :2] - r["qp"][:, :2]))),
        "q3,q4": angle_err(c["qp"][:, 2:], r["qp"][:, 2:]),
        "D": rel(c["D"], r["D"]),
        "Cqd": rel(c["Cqd"], r["Cqd"]),
        "g": rel(c["g"], r["g"]),
        "V": rel(c["V"], r["V"]),
        "det": rel(c["det"], r["det"]),
    }
    tols = {
        "q1,q2": 0.0,    # σ passes the independent coordinates through untouched
        "q3,q4": 1e-12,  # Newton stops at |φ| < 1e-14 m; /(a |sin|) ≥ 0.06 m gives < 2e-13 rad
        "D": 1e-12,      # ρ ~ 1/|sin| ≤ 5 amplifies the rounding of D' (|D| ≤ 0.4 kg m²)
        "Cqd": 1e-10,    # ρ̇ ~ |q̇|/|sin|³ and |C q̇| up to ~70 N m: rounding amplified ~1e3 on both sides
        "g": 1e-11,      # ρᵀg' with |g'| ~ 5 N m and ρ ≤ 5: rounding amplified ~25
        "V": 1e-13,      # a sum of a few m g y terms (|V| ~ 1 J), no division
        "det": 1e-12,    # a3 a4 sin(θ3 − θ4) at two σ's that agree to 1e-12 rad
    }
    _check("independent", errors, tols)


def test_c_cqd_matches_fd_lagrange_route(points, c_route):
    """C q̇ from central differences of the independent reduced D (Lagrange on T = ½ q̇ᵀ D q̇), on a subset."""
    q, qd = points
    idx = np.linspace(0, len(q) - 1, N_FD_CORIOLIS).astype(int)
    fd = np.array([nr.reduced_mass_fd_coriolis(q[i], qd[i], h=FD_STEP) for i in idx])
    # Truncation h⁴|D⁽⁵⁾|/30 (4e-7 N m at h = 1e-4 near |sin| = 0.23, |C q̇| = 40) is 16x smaller
    # per halving; at 2.5e-5 rad it is ~1e-9 N m and rounding ~eps|D||q̇|²/h ~ 2e-10: 1e-9 relative.
    tol = 1e-9
    err = _report("fd-lagrange", "Cqd", rel(c_route["Cqd"][idx], fd), tol)
    assert err <= tol


def test_c_matches_sympy_evaluated_numerically(c_route, sympy_route):
    c, s = c_route, sympy_route
    errors = {
        "q3,q4": angle_err(c["qp"][:, 2:], s["qp"][:, 2:]),
        "D": rel(c["D"], s["D"]),
        "Cqd": rel(c["Cqd"], s["Cqd"]),
        "g": rel(c["g"], s["g"]),
        "C": rel(c["C"], s["C"]),
        "V": rel(c["V"], s["V"]),
        "det": rel(c["det"], s["det"]),
    }
    # Same expressions, evaluated in a different order (CasADi CSE vs lambdify per definition):
    # only rounding differs, amplified by ρ ≤ 5 and ρ̇ up to ~1e3 near |sin| = 0.2.
    tols = {"q3,q4": 1e-13, "D": 1e-13, "Cqd": 1e-12, "g": 1e-13, "C": 1e-12, "V": 1e-14, "det": 1e-14}
    _check("sympy", errors, tols)


def test_c_matches_casadi_virtual_machine(lib, points, torques, c_route, casadi_route):
    c, v = c_route, casadi_route
    q, qd = points
    qdd, st = lib.forward_dynamics(q, qd, torques)
    assert np.all(st == 0)
    errors = {
        "qp": float(np.max(np.abs(c["qp"] - v["qp"]))),
        "sigma()": float(np.max(np.abs(c["sigma_qp"] - v["qp"]))),
        "det": rel(c["det"], v["det"]),
        "D": rel(c["D"], v["D"]),
        "Cqd": rel(c["Cqd"], v["Cqd"]),
        "g": rel(c["g"], v["g"]),
        "C": rel(c["C"], v["C"]),
        "gravity": rel(c["gravity"], v["gravity"]),
        "V": rel(c["V"], v["V"]),
        "qddot": rel(qdd, v["qddot"]),
    }
    # The very same expression graph; only the C compiler's rounding (FMA contraction, libm) can differ.
    tols = dict.fromkeys(errors, 1e-13)
    _check("casadi-vm", errors, tols)


def test_forward_dynamics_matches_linear_solve_of_independent_model(lib, points, torques, independent):
    q, qd = points
    u = torques
    qdd, st = lib.forward_dynamics(q, qd, u)
    assert np.all(st == 0)
    r = independent
    ref = np.linalg.solve(r["D"], (u - r["Cqd"] - r["g"])[..., None])[..., 0]
    # cond(D) ≤ ~25 and |q̈| up to ~500 rad/s²: the 1e-12 agreement of Cqd, g, D grows to ~1e-11.
    tol = 1e-10
    err = _report("independent", "qddot", rel(qdd, ref), tol)
    assert err <= tol


def test_coriolis_matrix_times_qdot_is_cqdot(points, c_route):
    _, qd = points
    cqd = np.einsum("nij,nj->ni", c_route["C"], qd)
    # C and C q̇ are different expressions of the same quantity (C q̇ is formed without C): rounding only.
    tol = 1e-13
    err = _report("C vs Cqd", "C qdot", rel(cqd, c_route["Cqd"]), tol)
    assert err <= tol


def test_det_is_a3_a4_sin_theta3_minus_theta4(c_route, independent):
    qp = independent["qp"]  # the independent σ, so this does not reuse the C σ
    expected = nr.P.a3 * nr.P.a4 * np.sin(qp[:, 0] + qp[:, 2] - qp[:, 1] - qp[:, 3])
    # det ~ 0.093 m² |sin|; σ's agree to ~1e-13 rad, and the formula is rounding-level accurate.
    tol = 1e-13
    err = _report("formula", "det", float(np.max(np.abs(c_route["det"] - expected))), tol)
    assert err <= tol
    assert np.all(c_route["det"] > 0)  # the default assembly mode has sin(θ3 − θ4) > 0


def test_inverse_dynamics_matches_independent_model(lib, points, independent):
    """u = D q̈ + C q̇ + g from numeric_rpdr's D, C q̇ and g (its own σ, ρ and constraint route)."""
    q, qd = points
    qdd = np.random.default_rng(17).uniform(-20.0, 20.0, size=q.shape)   # rad/s², brisk for the RPDR
    u, st = lib.inverse_dynamics(q, qd, qdd)
    assert np.all(st == 0)
    r = independent
    ref = np.einsum("nij,nj->ni", r["D"], qdd) + r["Cqd"] + r["g"]
    # Each part agrees within the tolerance t of test_c_matches_independent_numeric_model (|a − b| ≤ t (1 + |b|));
    # u's bound is their propagation, entry by entry, plus rounding of the sum.
    bound = 1e-12 * np.einsum("nij,nj->ni", 1.0 + np.abs(r["D"]), np.abs(qdd)) + 1e-10 * (1.0 + np.abs(r["Cqd"])) \
        + 1e-11 * (1.0 + np.abs(r["g"])) + 1e-15 * (1.0 + np.abs(ref))
    _report("independent", "u (rel)", rel(u, ref), 1e-10)
    err = _report("independent", "u / bound", float(np.max(np.abs(u - ref) / bound)), 1.0)
    assert err <= 1.0
