"""test_spatial_models.py - the generated C of `delta` and `stewart` against independent routes (issue 13 §4).

Routes: tests/numeric_spatial.py (numpy: closed-form / pose-Newton σ, D = JᵀMJ, C = JᵀMJ̇ from
point velocities), tests/pin_spatial.py (Pinocchio's free tree, loops closed by multipliers: the
KKT system's q̈ and D, C q̇, g by projection), and codegen's own SymPy free dynamics evaluated
numerically with ρ and ρ̇ formed here by numpy solves. The C is reached through its binding and
through `ccgen eval` (the issue's done-when). Errors are relmax: per point max|a − b| / max|b|,
the worst over the 200 seeded points (spatial_common). Printed with `pytest -s`.

Tolerance: the issue's 1e-9 relative for every quantity. Both sides are double-precision
evaluations of exactly the same model (rounding ~1e-16 per operation, amplified by ρ's and D's
conditioning to ~1e-14 here; the lead measured 4e-15 and 3e-14), so 1e-9 leaves five orders of
margin and any modelling difference (a wrong mass, a missed term) is still far above it.
"""
from __future__ import annotations

import csv

import numpy as np
import pytest
import sympy as sp

from helpers import ROOT, ccgen, report
from spatial_common import NAMES, lib_of, platform_pose, points, reference, relmax

TOL = 1e-9          # issue 13 §4 (see the module docstring for why it is loose for double vs double)
N_PIN = 200         # Pinocchio is fast (measured ~4 ms a point for Stewart): all 200 points
N_SYMPY = 20        # points for the SymPy route (its lambdified defs cost ~1 ms a point; the compile ~s)


@pytest.fixture(scope="module", params=NAMES)
def name(request):
    return request.param


@pytest.fixture(scope="module")
def c_route(name):
    """The binding's model, Coriolis matrix, forward and inverse dynamics and outputs at the 200 points."""
    lib, p = lib_of(name), points(name)
    m = lib.model(p["q"], p["qd"])
    C, st_c = lib.coriolis(p["q"], p["qd"])
    qdd, st_f = lib.forward_dynamics(p["q"], p["qd"], p["u"])
    u, st_i = lib.inverse_dynamics(p["q"], p["qd"], p["qdd"])
    out, st_o = lib.outputs(p["q"])
    for st in (m["status"], st_c, st_f, st_i, st_o):
        assert np.all(st == 0), f"{name}: non-OK statuses {np.unique(st)} inside the workspace"
    return {"qp": m["qp"], "D": m["D"], "Cqd": m["Cqdot"], "g": m["g"], "C": C, "qdd": qdd, "u": u, "out": out}


def test_c_matches_numpy_model(name, c_route):
    """D, C q̇, g, C's symmetric part and forward-dynamics q̈ at 200 points, against numeric_spatial.

    The C matrix itself is not unique: codegen's C' comes from Jacobian forms (a rigid body's
    ω × Iω term), numpy's is JᵀMJ̇ (the Christoffel form), and both give the same C q̇. Any two C with
    Ḋ − 2C skew differ by a skew matrix, so C + Cᵀ (= Ḋ) is what they must share.
    """
    r, p = reference(name), points(name)
    qdd = np.linalg.solve(r["D"], (p["u"] - r["Cqd"] - r["g"])[..., None])[..., 0]
    sym = lambda C: C + C.transpose(0, 2, 1)  # noqa: E731
    for key, a, ref in (("D", c_route["D"], r["D"]), ("Cqd", c_route["Cqd"], r["Cqd"]), ("g", c_route["g"], r["g"]),
                        ("C + C^T", sym(c_route["C"]), sym(r["C"])), ("qdd", c_route["qdd"], qdd)):
        report(f"{name} numpy", key, relmax(a, ref), TOL)
    print(f"\n  {name} numpy C itself (not unique; for information) differs by {relmax(c_route['C'], r['C']):.2e}", end="")


def test_sigma_platform_pose_matches_numpy_sigma(name, c_route):
    """σ's platform pose (the `outputs` columns, and the Delta's x, y, z coordinates of q') against numpy σ."""
    r = reference(name)
    ref = np.array([platform_pose(name, sg) for sg in r["sigma"]])
    # Both σ's stop at a loop residual ≤ 1e-12 m (the C's Newton tolerance; numpy's 1e-14), and
    # Jacobians of condition ≲ 1e3 map that to ≲ 1e-9 m of pose: the 1e-9 holds absolutely.
    report(f"{name} numpy", "outputs (m, R)", float(np.max(np.abs(c_route["out"] - ref))), TOL)
    if name == "delta":     # q' = (θ1, b1_1, b1_2, θ2, ..., x, y, z): the platform is q'[9:12], θ passes through
        report(f"{name} numpy", "q' x, y, z", float(np.max(np.abs(c_route["qp"][:, 9:] - ref[:, :3]))), TOL)
        assert np.array_equal(c_route["qp"][:, [0, 3, 6]], points(name)["q"])
    else:                   # q' holds the leg lengths s_i untouched
        assert np.array_equal(c_route["qp"][:, [2, 5, 8, 11, 14, 17]], points(name)["q"])


def test_inverse_dynamics_matches_numpy_model(name, c_route):
    """u from <m>_inverse_dynamics = D q̈ + C q̇ + g of the numpy model."""
    r, p = reference(name), points(name)
    ref = np.einsum("kij,kj->ki", r["D"], p["qdd"]) + r["Cqd"] + r["g"]
    report(f"{name} numpy", "inverse dynamics u", relmax(c_route["u"], ref), TOL)


def test_c_matches_pinocchio_kkt(name, c_route):
    """Pinocchio's projected free tree (D, C q̇, g) and its KKT q̈, at all 200 points."""
    import pin_spatial as ps
    pm, r, p = ps.PinSpatial(name), reference(name), points(name)
    red = [pm.reduced(sg, qd) for sg, qd in zip(r["sigma"][:N_PIN], p["qd"][:N_PIN])]
    kkt = np.array([pm.kkt_forward(sg, qd, u) for sg, qd, u in zip(r["sigma"][:N_PIN], p["qd"][:N_PIN], p["u"][:N_PIN])])
    for key in ("D", "Cqd", "g"):
        report(f"{name} pin", key, relmax(c_route[key][:N_PIN], np.array([x[key] for x in red])), TOL)
    report(f"{name} pin", "qdd (KKT)", relmax(c_route["qdd"][:N_PIN], kkt), TOL)


# ---- codegen's own SymPy, evaluated numerically ---------------------------------------------------

def _sympy_model(name):
    """A numeric function (q', q̇') -> (D', C', g', φ_q', φ̇_q') of codegen's FreeDynamics3D, and the derivation.

    Every symbol is renamed to a plain identifier; the intermediate symbols (.defs, then .rate_defs,
    in order) become the assignments of one lambdified function (lambdify's `cse` hook given the
    derivation's own definitions, so nothing is re-derived or expanded).
    """
    from codegen.derive.derivation import derivation
    from codegen.spec.mechanism import load
    der = derivation(load(name))
    free, kin = der.free, der.free.kin
    defs = list(free.defs) + list(free.rate_defs)
    params = list(kin.params)
    names = [*kin.q, *kin.qdot, *params, *(s for s, _ in defs)]
    ren = {s: sp.Symbol(f"x{i}") for i, s in enumerate(names)}
    rdefs = [(ren[s], e.xreplace(ren)) for s, e in defs]
    outs = [sp.Matrix(M).xreplace(ren) for M in (free.D, free.C, free.g, free.phi_q, free.phi_q_dot)]
    args = [ren[s] for s in (*kin.q, *kin.qdot, *params)]
    f = sp.lambdify(args, outs, modules="numpy", cse=lambda exprs: (rdefs, exprs))
    values = [kin.params[s] for s in params]
    return der, lambda qp, qpd: [np.array(x, dtype=float) for x in f(*qp, *qpd, *values)]


def _reduce(der, f, qp, qd):
    """Ghorbel's reduction by numpy: ρ = [I; −φ_p⁻¹ φ_q] (rows in q' order), ρ̇ likewise, then D, C, g."""
    mech = der.mech
    names = list(mech.coordinates)
    ind = [names.index(c) for c in mech.independent]
    pas = [names.index(c) for c in mech.passive]
    n, nf = len(ind), len(names)
    _, _, _, phi_q, _ = f(qp, np.zeros(nf))
    rho = np.zeros((nf, n))
    rho[ind] = np.eye(n)
    rho[pas] = -np.linalg.solve(phi_q[:, pas], phi_q[:, ind])
    Dp, Cp, gp, phi_q, phi_qd = f(qp, rho @ qd)
    rho_dot = np.zeros((nf, n))    # d/dt (φ_q ρ) = 0: φ_q ρ̇ = −φ̇_q ρ, with ρ̇'s independent rows 0
    rho_dot[pas] = -np.linalg.solve(phi_q[:, pas], phi_qd @ rho)
    return {"D": rho.T @ Dp @ rho, "C": rho.T @ Cp @ rho + rho.T @ Dp @ rho_dot, "g": rho.T @ gp[:, 0]}


def test_c_matches_its_own_sympy(name, c_route):
    """The C against codegen's SymPy D', C', g', φ_q', φ̇_q' evaluated numerically and reduced in numpy, at 20 points."""
    der, f = _sympy_model(name)
    p = points(name)
    idx = np.linspace(0, len(p["q"]) - 1, N_SYMPY).astype(int)
    rows = [_reduce(der, f, c_route["qp"][i], p["qd"][i]) for i in idx]
    # The same expressions in another evaluation order (lambdify's numpy vs CasADi's graph, numpy's LU vs
    # the kernels' unrolled QR): rounding only, ~1e-14 after ρ's conditioning; the 1e-9 bound.
    for key, ck in (("D", "D"), ("C", "C"), ("g", "g")):
        report(f"{name} sympy", key, relmax(c_route[ck][idx], np.array([x[key] for x in rows])), TOL)
    Cqd = np.einsum("kij,kj->ki", np.array([x["C"] for x in rows]), p["qd"][idx])
    report(f"{name} sympy", "Cqd", relmax(c_route["Cqd"][idx], Cqd), TOL)


# ---- ccgen eval (issue 13's done-when) --------------------------------------------------------

def _write_csv(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows([[repr(float(x)) for x in row] for row in rows])


def test_done_when_ccgen_eval_agrees_with_independent_model(name, tmp_path):
    """DONE-WHEN (issue 13): `ccgen eval delta|stewart` from a CSV of q, q̇, q̈ agrees with numeric_spatial to 1e-9.

    D, C q̇, g, u = D q̈ + C q̇ + g and the platform pose, read back from eval's CSV (17 significant
    digits: exact doubles), against the numpy model at the 200 points.
    """
    p, r = points(name), reference(name)
    n = p["q"].shape[1]
    header = [f"q{i}" for i in range(1, n + 1)] + [f"qd{i}" for i in range(1, n + 1)] \
        + [f"qdd{i}" for i in range(1, n + 1)]
    _write_csv(tmp_path / "in.csv", header, np.hstack([p["q"], p["qd"], p["qdd"]]))
    # cwd = the checkout: eval builds into ./build/, where the binding's library is already built
    res = ccgen("eval", name, "--input", tmp_path / "in.csv", "--output", tmp_path / "out.csv", cwd=ROOT,
                timeout=600)
    assert res.returncode == 0, res.stderr
    t = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True)
    col = lambda *ks: np.column_stack([t[k] for k in ks])  # noqa: E731
    assert len(t) == len(p["q"]) and np.all(t["status"] == 0)
    assert np.array_equal(col(*header[:n]), p["q"])       # the rows are the input's, in order
    idx = [(i, j) for i in range(1, n + 1) for j in range(1, n + 1)]
    D = col(*[f"D{i}{j}" for i, j in idx]).reshape(-1, n, n)
    Cqd, g = col(*[f"Cqd{i}" for i in range(1, n + 1)]), col(*[f"g{i}" for i in range(1, n + 1)])
    u = col(*[f"u{i}" for i in range(1, n + 1)])
    u_ref = np.einsum("kij,kj->ki", r["D"], p["qdd"]) + r["Cqd"] + r["g"]
    pose = col("platform_x", "platform_y", "platform_z", *[f"platform_R{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3)])
    pose_ref = np.array([platform_pose(name, sg) for sg in r["sigma"]])
    report(f"{name} eval", "D", relmax(D, r["D"]), TOL)
    report(f"{name} eval", "Cqd", relmax(Cqd, r["Cqd"]), TOL)
    report(f"{name} eval", "g", relmax(g, r["g"]), TOL)
    report(f"{name} eval", "u", relmax(u, u_ref), TOL)
    report(f"{name} eval", "platform pose", float(np.max(np.abs(pose - pose_ref))), TOL)   # see the σ test
