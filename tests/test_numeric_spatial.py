"""The spatial reference models of `delta` and `stewart` (tests/numeric_spatial.py, tests/pin_spatial.py) against physics facts and each other.

These are the independent routes the generated C of issue 13 will be checked against, so each
claim here rests on something other than the model under test: the issue's stated numbers, a
second model built another way (Pinocchio's free tree closed by multipliers), finite differences,
energy conservation.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

import numeric_spatial as ns
import pin_spatial as ps

NAMES = ["delta", "stewart"]
N_POINTS = 200   # issue 13 §4 compares at 200 random points per mechanism


@pytest.fixture(scope="module", params=NAMES)
def pair(request):
    """(numpy model, pin model, 200 random (q, q̇, u)) for one mechanism, seeded."""
    m, p = ns.Spatial(request.param), ps.PinSpatial(request.param)
    rng = np.random.default_rng(13)
    pts = [(m.random_q(rng), rng.normal(size=m.n), rng.normal(size=m.n) * (1.0 if m.n == 3 else 50.0))
           for _ in range(N_POINTS)]
    return m, p, pts


def test_delta_home_platform_is_the_issues():
    # issue 13 §2: at q = 0, P = (0, 0, −0.377492) m, stated to 6 decimals, so 1e-6 m.
    s = ns.delta_sigma(np.zeros(3))
    assert np.allclose(s["P"], [0.0, 0.0, -0.377492], atol=1e-6, rtol=0)
    # and by hand: |(r_p − R_b − L_a) u + z e_z| = L_f, z < 0
    assert s["P"][2] == pytest.approx(-np.sqrt(0.55 ** 2 - 0.40 ** 2), abs=1e-15)


def test_delta_sigma_refuses_no_assembly():
    # θ = (0.86, −1.45, −2.88): the three spheres have no common point (found by a random search);
    # (−2.04, 2.28, 0.26): they meet only above the base. Both are refused, never a plausible P.
    with pytest.raises(ns.NoAssembly, match="no assembly"):
        ns.delta_sigma([0.86, -1.45, -2.88])
    with pytest.raises(ns.NoAssembly, match="not below the base"):
        ns.delta_sigma([-2.04, 2.28, 0.26])


def test_stewart_home_lengths_reproduce_home():
    # the home leg lengths by hand (|(0, 0, 0.9) + a_i − b_i|, no code of the model) give back home.
    ang_b, ang_a = np.radians(ns.STEWART["base_angles_deg"]), np.radians(ns.STEWART["platform_angles_deg"])
    s = np.sqrt((0.3 * np.cos(ang_a) - 0.5 * np.cos(ang_b)) ** 2
                + (0.3 * np.sin(ang_a) - 0.5 * np.sin(ang_b)) ** 2 + 0.9 ** 2)
    sg = ns.stewart_sigma(s)
    # Newton stops at a 1e-14 m residual; J is well conditioned at home (cond < 10), so 1e-12.
    assert np.allclose(sg["pos"], [0.0, 0.0, 0.9], atol=1e-12, rtol=0)
    assert np.allclose(sg["R"], np.eye(3), atol=1e-12, rtol=0)


def test_loops_close_at_random_points(pair):
    # ≤ 1e-12 m, by the model's own residual and by pin's independent kinematics of the same pose.
    m, p, pts = pair
    for q, _, _ in pts:
        sg = m.sigma(q)
        assert m.residual(sg) <= 1e-12
        assert p.residual(p.config(sg)) <= 1e-12


def test_D_symmetric_positive_definite(pair):
    m, _, pts = pair
    for q, qd, _ in pts[:50]:
        D = m.model(q, qd)["D"]
        assert np.max(np.abs(D - D.T)) <= 1e-14 * np.max(np.abs(D))   # JᵀMJ: symmetric to rounding
        assert np.linalg.eigvalsh(D)[0] > 0


def test_two_routes_agree(pair):
    # numpy point form vs Pinocchio's projected free tree: 1e-11 relative to each quantity's
    # largest entry (measured at these 200 points: the Delta's Cq̇ 3.5e-13, everything else
    # ≤ 1.4e-14; the margin covers ρ's conditioning elsewhere, and stays 100× under issue 13's 1e-9).
    m, p, pts = pair
    worst = {k: 0.0 for k in ("D", "Cqd", "g", "qdd")}
    for q, qd, u in pts:
        a = m.model(q, qd)
        b = p.reduced(a["sigma"], qd)
        for k in ("D", "Cqd", "g"):
            worst[k] = max(worst[k], np.max(np.abs(a[k] - b[k])) / np.max(np.abs(a[k])))
        qdd = np.linalg.solve(a["D"], u - a["Cqd"] - a["g"])
        kkt = p.kkt_forward(a["sigma"], qd, u)
        worst["qdd"] = max(worst["qdd"], np.max(np.abs(qdd - kkt)) / np.max(np.abs(qdd)))
    assert max(worst.values()) <= 1e-11, worst


def test_pin_reduced_matches_pin_kkt(pair):
    # within the pin route: D⁻¹(u − Cq̇ − g) from the projection = the KKT system's q̈ (1e-12 relative).
    _, p, pts = pair
    m = ns.Spatial(p.name)
    for q, qd, u in pts[:30]:
        sg = m.sigma(q)
        r = p.reduced(sg, qd)
        qdd = np.linalg.solve(r["D"], u - r["Cqd"] - r["g"])
        assert np.allclose(qdd, p.kkt_forward(sg, qd, u), rtol=0, atol=1e-12 * np.max(np.abs(qdd)))


def test_Ddot_minus_2C_is_skew(pair):
    # Ḋ by central differences of D(σ(q ± ε q̇)), ε = 1e-6: truncation O(ε²) and rounding
    # ~1e-16/ε relative, so (Ḋ − 2C) + (Ḋ − 2C)ᵀ ≤ 1e-7 of max|Ḋ| (measured ≤ 1e-9).
    m, _, pts = pair
    eps = 1e-6
    for q, qd, _ in pts[:20]:
        a = m.model(q, qd)
        Dd = (m.model(q + eps * qd, qd)["D"] - m.model(q - eps * qd, qd)["D"]) / (2 * eps)
        S = Dd - 2 * a["C"]
        assert np.max(np.abs(S + S.T)) <= 1e-7 * np.max(np.abs(Dd))
        assert np.allclose(a["C"] @ qd, a["Cqd"])


def _run(m, q0, qd0, u0):
    n = m.n
    f = lambda t, x: np.concatenate([x[n:], m.forward(x[:n], x[n:], u0)])  # noqa: E731
    sol = solve_ivp(f, (0.0, 1.0), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-11, atol=1e-12,
                    t_eval=np.linspace(0.0, 1.0, 21))
    assert sol.status == 0, sol.message
    # a constant u is the force of the potential −uᵀq, so E = T + V − uᵀq is conserved
    E = [m.energy(x[:n], x[n:]) - u0 @ x[:n] for x in sol.y.T]
    loops = max(m.residual(m.sigma(x[:n])) for x in sol.y.T)
    return np.max(np.abs(np.array(E) - E[0])), abs(E[0]), loops


@pytest.mark.slow  # slow: integrates 1 s at rtol 1e-11 through the numpy model (about 3 s)
def test_delta_energy_conserved_with_u_zero():
    # u = 0 about the hanging equilibrium (θ_i equal, V minimal): a 1 s swing of ±0.25 rad.
    m = ns.Spatial("delta")
    th = minimize_scalar(lambda t: m.potential(m.sigma([t] * 3)), bounds=(0, 3), method="bounded",
                         options={"xatol": 1e-10}).x
    rng = np.random.default_rng(5)
    drift, scale, loops = _run(m, th + rng.uniform(-0.2, 0.2, 3), 0.5 * rng.normal(size=3), np.zeros(3))
    # DOP853 at rtol 1e-11 over ~1,400 steps: measured 1.8e-13 J of |E| = 6.4 J; bound 1e-10 relative
    assert drift <= 1e-10 * scale
    assert loops <= 1e-12


@pytest.mark.slow  # slow: integrates 1 s at rtol 1e-11 through the numpy model (about 3 s)
def test_stewart_energy_conserved_with_constant_forces():
    # With u = 0 the platform would fall through the base within the second; the constant leg forces
    # that hold it at home are conservative (potential −uᵀq), so energy is still an exact invariant.
    m = ns.Spatial("stewart")
    u0 = m.model(ns.HOME_S, np.zeros(6))["g"]
    rng = np.random.default_rng(5)
    drift, scale, loops = _run(m, ns.HOME_S + rng.uniform(-0.02, 0.02, 6), 0.02 * rng.normal(size=6), u0)
    # measured 3.3e-9 J of |E| = 5.9 J (the legs move up to 0.23 m); bound 1e-8 relative
    assert drift <= 1e-8 * scale
    assert loops <= 1e-12


def test_pin_constraint_dynamics_agrees(pair):
    # third route: Pinocchio's own constraintDynamics (CONTACT_3D per loop, mu = 0: its contact
    # Cholesky solves the KKT system exactly) against the numpy model and the own KKT solve, at the
    # 200 points. Both differences are rounding only: 1e-11 relative to max|q̈|, the same margin as
    # test_two_routes_agree (measured vs numpy: the Delta 2.2e-15, Stewart 1.4e-14).
    m, p, pts = pair
    worst_np, worst_kkt = 0.0, 0.0
    for q, qd, u in pts:
        sg = m.sigma(q)
        cd = p.constraint_forward(sg, qd, u)
        ref = m.forward(q, qd, u)
        scale = np.max(np.abs(ref))
        worst_np = max(worst_np, np.max(np.abs(cd - ref)) / scale)
        worst_kkt = max(worst_kkt, np.max(np.abs(cd - p.kkt_forward(sg, qd, u))) / scale)
    assert worst_np <= 1e-11 and worst_kkt <= 1e-11, (worst_np, worst_kkt)


def test_pin_constraint_dynamics_refuses_unconverged():
    # one proximal iterate leaves pin's relative residual (the change between iterates) nonzero:
    # pin does not report convergence, so the route raises rather than return that iterate (with
    # mu = 0 it happens to be exact already; with mu > 0 it would not be).
    m, p = ns.Spatial("delta"), ps.PinSpatial("delta")
    qp, vp, tau = p.full_state(m.sigma([0.1, -0.2, 0.3]), np.ones(3), np.ones(3))
    with pytest.raises(ps.ConstraintSolveFailed, match="constraintDynamics"):
        p.constraint_forward_full(qp, vp, tau, prox=(1e-14, 1e-14, 0.0, 1))
    assert np.all(np.isfinite(p.constraint_forward_full(qp, vp, tau)))
