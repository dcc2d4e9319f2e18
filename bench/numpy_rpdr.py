"""numpy_rpdr.py - the RPDR reduced model written by hand from the model sheet, in plain numpy (one point per call).

This is the "plain numpy" row of a benchmark: the kind of model a user would
write from the RPDR model sheet (sections 1, 3 and 4) without any code
generation. Nothing is vectorised over points, nothing is cached between
calls, nothing is compiled.

    model(q, qdot) -> (qp, D, Cqdot, g)
    forward_dynamics(q, qdot, tau) -> qddot

- qp = sigma(q): the sheet's closed form (atan2/acos), default assembly mode
  (sin(theta3 - theta4) > 0), q3 and q4 wrapped to (-pi, pi].
- The free system D' (4x4), C' (4x4, the Christoffel form (20)), g' (4) (21).
- psi_q' = [phi_q'; [1 0 0 0]; [0 1 0 0]], rho = psi_q'^-1 [0; I2] (17),
  rho_dot = -psi_q'^-1 psidot_q' rho (18).
- D = rho^T D' rho, C qdot = rho^T (C' qdot' + D' rho_dot qdot), g = rho^T g',
  with qdot' = rho qdot.

Units: SI (m, kg, kg m^2, rad, rad/s, N m). Raises ValueError when the loop
cannot close at q.
"""
from __future__ import annotations

import math

import numpy as np

# ---- parameters: Table 1 and section 4.1 of the sheet ---------------------------------------------------------
M1, M2, M3, M4 = 0.2451, 0.2352, 0.2611, 0.2611          # kg
A1, A2, A3, A4 = 0.2794, 0.2794, 0.3048, 0.3048          # m, link lengths
LC1, LC2, LC3, LC4 = 0.1466, 0.1410, 0.1581, 0.1467      # m, joint to centre of mass
I1, I2, I3, I4 = 2.779e-3, 2.607e-3, 3.476e-3, 3.476e-3  # kg m^2 about the centre of mass
IM = 3.3263e-3                                           # kg m^2, motor + transmission on joints 1 and 2
C_BASE = 0.3048                                          # m, joint 2 at (c, 0)
GRAV = 9.81                                              # m/s^2 along -y

TWO_PI = 2.0 * math.pi

# Constant parts of D' (the entries that do not depend on q').
_D11_0 = M1 * LC1**2 + M3 * (A1**2 + LC3**2) + I1 + I3 + IM
_D22_0 = M2 * LC2**2 + M4 * (A2**2 + LC4**2) + I2 + I4 + IM
_D13_0 = M3 * LC3**2 + I3
_D24_0 = M4 * LC4**2 + I4
_K3 = M3 * A1 * LC3      # cos q3 coefficient (x2 in d11)
_K4 = M4 * A2 * LC4
_G1 = GRAV * (M1 * LC1 + M3 * A1)
_G2 = GRAV * (M2 * LC2 + M4 * A2)
_G3 = GRAV * M3 * LC3
_G4 = GRAV * M4 * LC4

# [0; I2]: the right-hand side of (17).
_E = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])


def _wrap(x: float) -> float:
    """x wrapped to (-pi, pi]."""
    return x - TWO_PI * math.ceil((x - math.pi) / TWO_PI)


def sigma(q: np.ndarray) -> np.ndarray:
    """q' = sigma(q) in closed form (22)-(23), default assembly mode; ValueError if the loop cannot close."""
    q1, q2 = float(q[0]), float(q[1])
    lam = C_BASE + A2 * math.cos(q2) - A1 * math.cos(q1)
    mu = A2 * math.sin(q2) - A1 * math.sin(q1)
    a = 2.0 * A4 * lam
    b = 2.0 * A4 * mu
    cc = A3**2 - A4**2 - lam**2 - mu**2
    r2 = a * a + b * b
    if not (r2 > 0.0) or not (cc * cc <= r2):
        raise ValueError(f"RPDR: the loop cannot close at q = ({q1!r}, {q2!r}) rad")
    r = math.sqrt(r2)
    th4 = math.atan2(b, a) - math.acos(max(-1.0, min(1.0, cc / r)))
    th3 = math.atan2(mu + A4 * math.sin(th4), lam + A4 * math.cos(th4))
    return np.array([q1, q2, _wrap(th3 - q1), _wrap(th4 - q2)])


def model(q: np.ndarray, qdot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(qp (4,), D (2, 2), C qdot (2,), g (2,)) at one point (q, qdot), each of shape (2,)."""
    qp = sigma(q)
    q1, q2, q3, q4 = qp
    th3, th4 = q1 + q3, q2 + q4
    c1, s1, c2, s2 = math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)
    c3, s3, c4, s4 = math.cos(th3), math.sin(th3), math.cos(th4), math.sin(th4)   # of theta3, theta4
    cq3, sq3, cq4, sq4 = math.cos(q3), math.sin(q3), math.cos(q4), math.sin(q4)   # of the relative angles

    # psi_q' = [phi_q'; alpha_q'] (16) and rho = psi_q'^-1 [0; I2] (17).
    psi = np.array([
        [-A1 * s1 - A3 * s3, A2 * s2 + A4 * s4, -A3 * s3, A4 * s4],
        [A1 * c1 + A3 * c3, -A2 * c2 - A4 * c4, A3 * c3, -A4 * c4],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
    ])
    rho = np.linalg.solve(psi, _E)
    qdp = rho @ np.asarray(qdot, dtype=float)          # qdot' = rho qdot
    w1, w2, w3, w4 = qdp
    w13, w24 = w1 + w3, w2 + w4                          # d theta3/dt, d theta4/dt

    # psidot_q' = sum_k d(psi_q')/dq'_k qdot'_k, from differentiating the rows of phi_q' above
    # (the alpha rows are constant). Each entry depends on q' only through q1, q2, theta3, theta4.
    psidot = np.array([
        [-A1 * c1 * w1 - A3 * c3 * w13, A2 * c2 * w2 + A4 * c4 * w24, -A3 * c3 * w13, A4 * c4 * w24],
        [-A1 * s1 * w1 - A3 * s3 * w13, A2 * s2 * w2 + A4 * s4 * w24, -A3 * s3 * w13, A4 * s4 * w24],
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0],
    ])
    rho_dot = -np.linalg.solve(psi, psidot @ rho)      # (18)

    # Free system (section 3): D', C' (20), g' (21).
    d11 = _D11_0 + 2.0 * _K3 * cq3
    d13 = _D13_0 + _K3 * cq3
    d22 = _D22_0 + 2.0 * _K4 * cq4
    d24 = _D24_0 + _K4 * cq4
    Dp = np.array([
        [d11, 0.0, d13, 0.0],
        [0.0, d22, 0.0, d24],
        [d13, 0.0, _D13_0, 0.0],
        [0.0, d24, 0.0, _D24_0],
    ])
    h1 = -_K3 * sq3
    h2 = -_K4 * sq4
    Cp = np.array([
        [h1 * w3, 0.0, h1 * w13, 0.0],
        [0.0, h2 * w4, 0.0, h2 * w24],
        [-h1 * w1, 0.0, 0.0, 0.0],
        [0.0, -h2 * w2, 0.0, 0.0],
    ])
    gp = np.array([_G1 * c1 + _G3 * c3, _G2 * c2 + _G4 * c4, _G3 * c3, _G4 * c4])

    # Reduced model (8)-(11).
    D = rho.T @ Dp @ rho
    Cqdot = rho.T @ (Cp @ qdp + Dp @ (rho_dot @ qdot))
    g = rho.T @ gp
    return qp, D, Cqdot, g


def forward_dynamics(q: np.ndarray, qdot: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """qddot solving D qddot = tau - C qdot - g (rad/s^2); ValueError if the loop cannot close."""
    _, D, Cqdot, g = model(q, qdot)
    return np.linalg.solve(D, np.asarray(tau, dtype=float) - Cqdot - g)


if __name__ == "__main__":
    import time

    q0 = np.radians([-26.0, 122.0])
    qp, D, Cqdot, g = model(q0, np.array([0.5, -0.3]))
    print("sigma(-26, 122 deg): q3, q4 =", np.degrees(qp[2:]), "deg (sheet: 78.2737, -144.8472)")
    print("D =", D.ravel(), " C qdot =", Cqdot, " g =", g)
    rng = np.random.default_rng(0)
    qs = np.radians(np.column_stack([rng.uniform(-30, 30, 10000), rng.uniform(120, 180, 10000)]))
    qds = rng.uniform(-5, 5, (10000, 2))
    times = np.empty(len(qs))
    for i in range(len(qs)):
        t0 = time.perf_counter()
        model(qs[i], qds[i])
        times[i] = time.perf_counter() - t0
    print(f"model(): median {np.median(times) * 1e6:.1f} us per call over {len(qs)} calls")
