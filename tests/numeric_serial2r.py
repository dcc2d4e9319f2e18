"""numeric_serial2r.py - an independent closed-form model of a planar 2R serial arm, linear in its inertial parameters.

Test helper for codegen/identification/inertial_fit.py and excitation.py (issue 25): nothing here comes from ccgen.
Link 1 turns about the base origin by q1, link 2 about link 1's tip (l1 along link 1's x) by q2 relative to link 1;
gravity g0 along -y. Per link the standard parameters π = (m, h_x, h_y, I_zz) with h = m c the first moment in the
link frame and I_zz about the link's origin (its joint), then one motor inertia per joint. With
s = h2x cos q2 - h2y sin q2 and a = ∂s/∂q2 · l1 = -l1 (h2x sin q2 + h2y cos q2), Lagrange gives

    M11 = I1 + m2 l1² + 2 l1 s + I2 + Im1,  M12 = l1 s + I2,  M22 = I2 + Im2,
    c1 = 2a q̇1 q̇2 + a q̇2²,  c2 = -a q̇1²,
    g1 = g0 (h1x cos q1 - h1y sin q1 + m2 l1 cos q1 + h2x cos θ2 - h2y sin θ2),  g2 = g0 (h2x cos θ2 - h2y sin θ2),

θ2 = q1 + q2; u = M q̈ + c + g. The regressor is that evaluated at unit parameter vectors (it is linear in π).
m1 never appears, and I1 and Im1 only as their sum: 8 base parameters of 10.
"""
from __future__ import annotations

import numpy as np

L1 = 0.3            # m
G0 = 9.81           # m/s²
NAMES = ["m", "mcx", "mcy", "Izz"] * 2 + ["Im", "Im"]
LINKS = ["link1"] * 4 + ["link2"] * 4 + ["q1", "q2"]
# nominal: link1 0.8 kg, com (0.15, 0.01), I_c 6e-3; link2 0.5 kg, com (0.12, -0.005), I_c 2.5e-3; motors 2e-3, 1e-3
NOMINAL_FILE = {"link1": (0.8, (0.15, 0.01), 6e-3), "link2": (0.5, (0.12, -0.005), 2.5e-3)}
NOMINAL_MOTOR = {"q1": 2e-3, "q2": 1e-3}


def standard(links: dict[str, tuple[float, tuple[float, float], float]], motors: dict[str, float]) -> np.ndarray:
    """π from per-link (mass, com, inertia about the com), by the parallel-axis theorem."""
    out = []
    for name in ("link1", "link2"):
        m, (cx, cy), ic = links[name]
        out += [m, m * cx, m * cy, ic + m * (cx * cx + cy * cy)]
    return np.array(out + [motors["q1"], motors["q2"]])


def inverse_dynamics(pi: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    """u (N, 2) = M q̈ + c + g for standard parameters pi (10,) at states (N, 2)."""
    _, h1x, h1y, I1, m2, h2x, h2y, I2, im1, im2 = pi
    q1, q2 = q[:, 0], q[:, 1]
    th2 = q1 + q2
    s = h2x * np.cos(q2) - h2y * np.sin(q2)
    a = -L1 * (h2x * np.sin(q2) + h2y * np.cos(q2))
    M11 = I1 + m2 * L1**2 + 2 * L1 * s + I2 + im1
    M12 = L1 * s + I2
    M22 = I2 + im2
    c1 = 2 * a * qd[:, 0] * qd[:, 1] + a * qd[:, 1] ** 2
    c2 = -a * qd[:, 0] ** 2
    g2 = G0 * (h2x * np.cos(th2) - h2y * np.sin(th2))
    g1 = G0 * (h1x * np.cos(q1) - h1y * np.sin(q1) + m2 * L1 * np.cos(q1)) + g2
    u1 = M11 * qdd[:, 0] + M12 * qdd[:, 1] + c1 + g1
    u2 = M12 * qdd[:, 0] + M22 * qdd[:, 1] + c2 + g2
    return np.stack([u1, u2], axis=1)


def energy(pi: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Kinetic + potential energy (N,), from the link velocities directly (not from M): the check of the model."""
    _, h1x, h1y, I1, m2, h2x, h2y, I2, im1, im2 = pi
    q1, q2 = q[:, 0], q[:, 1]
    w1, w2 = qd[:, 0], qd[:, 0] + qd[:, 1]
    # link 2's origin moves with v = l1 w1 (-sin q1, cos q1); its ω x R h term, written in world axes
    vx, vy = -L1 * w1 * np.sin(q1), L1 * w1 * np.cos(q1)
    th2 = q1 + q2
    hx = np.cos(th2) * h2x - np.sin(th2) * h2y
    hy = np.sin(th2) * h2x + np.cos(th2) * h2y
    T = (0.5 * I1 * w1**2 + 0.5 * m2 * (vx**2 + vy**2) + w2 * (vx * -hy + vy * hx) + 0.5 * I2 * w2**2
         + 0.5 * im1 * qd[:, 0] ** 2 + 0.5 * im2 * qd[:, 1] ** 2)
    V = G0 * (np.sin(q1) * h1x + np.cos(q1) * h1y + m2 * L1 * np.sin(q1) + hy)
    return T + V


class Serial2R:
    """The test regressor: names, links, __call__(q, qd, qdd) -> (N, 2, 10)."""

    names = NAMES
    links = LINKS

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
        return np.stack([inverse_dynamics(e, q, qd, qdd) for e in np.eye(10)], axis=2)


def base_map(reg: Serial2R, seed: int = 0, samples: int = 200) -> np.ndarray:
    """K (r x p) by QR with column pivoting of Y at random states: π_b = π_indep + R1⁻¹ R2 π_dep."""
    import scipy.linalg

    rng = np.random.default_rng(seed)
    q, qd, qdd = (rng.uniform(-3, 3, (samples, 2)) for _ in range(3))
    A = reg(q, qd, qdd).reshape(-1, 10)
    _, R, P = scipy.linalg.qr(A, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > 1e-10 * d[0]))       # a dependent column's diagonal is rounding-level (~1e-15 d[0])
    K = np.zeros((r, 10))
    K[:, P[:r]] = np.eye(r)
    K[:, P[r:]] = np.linalg.solve(R[:r, :r], R[:r, r:])
    return K
