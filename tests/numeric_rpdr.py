"""Independent numeric (numpy) model of the Rice Planar Delta Robot, an independent route for checking generated code.

Nothing here comes from the symbolic derivation or the sheet's D'/C'/g' entries.
Every quantity is built from the geometry of the links: each point of interest
(a centre of mass, or a link tip) is a base point plus a sum of segments
``length * (cos th, sin th)``, where ``th`` is a sum of entries of q'. Positions,
velocity Jacobians and velocity-product accelerations follow from that by hand.
Units: SI throughout (m, kg, kg m^2, rad, rad/s, N m).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

Array = np.ndarray


@dataclass(frozen=True)
class RpdrParams:
    """Table 1 parameters: masses (kg), lengths (m), inertias about the COM (kg m^2)."""

    m1: float = 0.2451
    m2: float = 0.2352
    m3: float = 0.2611
    m4: float = 0.2611
    a1: float = 0.2794
    a2: float = 0.2794
    a3: float = 0.3048
    a4: float = 0.3048
    lc1: float = 0.1466
    lc2: float = 0.1410
    lc3: float = 0.1581
    lc4: float = 0.1467
    I1: float = 2.779e-3
    I2: float = 2.607e-3
    I3: float = 3.476e-3
    I4: float = 3.476e-3
    Im: float = 3.3263e-3  # motor/transmission inertia on joints 1 and 2 (kg m^2)
    c: float = 0.3048  # distance from joint 1 (origin) to joint 2 at (c, 0) (m)
    g: float = 9.81  # gravity along -y (m/s^2)


PARAMS = RpdrParams()
P = PARAMS

# A point = (base (x, y) in m, [(segment length in m, indices of q' summed into its angle)]).
_BASE2 = (P.c, 0.0)
_COM = {  # centres of mass of links 1..4
    1: ((0.0, 0.0), [(P.lc1, (0,))]),
    2: (_BASE2, [(P.lc2, (1,))]),
    3: ((0.0, 0.0), [(P.a1, (0,)), (P.lc3, (0, 2))]),
    4: (_BASE2, [(P.a2, (1,)), (P.lc4, (1, 3))]),
}
_OMEGA = {1: (0,), 2: (1,), 3: (0, 2), 4: (1, 3)}  # q' indices summed into each link's angle
_MASS = {1: P.m1, 2: P.m2, 3: P.m3, 4: P.m4}
_INERTIA = {1: P.I1, 2: P.I2, 3: P.I3, 4: P.I4}
_TIP_E = ((0.0, 0.0), [(P.a1, (0,)), (P.a3, (0, 2))])  # tip of chain (q1, q3)
_TIP_F = (_BASE2, [(P.a2, (1,)), (P.a4, (1, 3))])  # tip of chain (q2, q4)


def _pos(pt, qp: Array) -> Array:
    """Position (2,) in m of a point at q' (rad)."""
    base, segs = pt
    out = np.array(base, dtype=float)
    for length, idx in segs:
        th = sum(qp[i] for i in idx)
        out += length * np.array([np.cos(th), np.sin(th)])
    return out


def _jac(pt, qp: Array) -> Array:
    """Velocity Jacobian (2,4) in m/rad of a point: column j = d(position)/d q'_j."""
    jac = np.zeros((2, 4))
    for length, idx in pt[1]:
        th = sum(qp[i] for i in idx)
        for i in idx:
            jac[:, i] += length * np.array([-np.sin(th), np.cos(th)])
    return jac


def _acc_bias(pt, qp: Array, qdp: Array) -> Array:
    """Velocity-product acceleration (2,) in m/s^2 (acceleration with qdd' = 0): -sum l th_dot^2 u(th)."""
    out = np.zeros(2)
    for length, idx in pt[1]:
        th = sum(qp[i] for i in idx)
        thd = sum(qdp[i] for i in idx)
        out -= length * thd**2 * np.array([np.cos(th), np.sin(th)])
    return out


def wrap_angle(x: Array) -> Array:
    """Wrap angles (rad) to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)


def end_effector(qp: Array) -> Array:
    """End-effector position (2,) in m: tip E of chain (q1, q3)."""
    return _pos(_TIP_E, np.asarray(qp, dtype=float))


def phi(qp: Array) -> Array:
    """Loop-closure constraint (2,) in m: tip E of chain (q1,q3) minus tip F of chain (q2,q4)."""
    qp = np.asarray(qp, dtype=float)
    return _pos(_TIP_E, qp) - _pos(_TIP_F, qp)


def phi_jacobian(qp: Array) -> Array:
    """Analytic Jacobian d phi / d q' (2,4) in m/rad."""
    qp = np.asarray(qp, dtype=float)
    return _jac(_TIP_E, qp) - _jac(_TIP_F, qp)


def sigma_newton(q: Array, mode: str = "default", tol: float = 1e-14, max_iter: int = 200) -> Array:
    """q' (4,) in rad solving phi = 0 for (q3, q4) by Newton iteration, q3, q4 wrapped to (-pi, pi].

    mode "default" has sin(theta3 - theta4) > 0 (end-effector to the right of the
    line from elbow 1 to elbow 2), "mirror" the opposite. Raises ValueError if the
    loop cannot be closed (elbow distance > a3 + a4, or the elbows coincide, where
    sigma is undefined) or if the iteration fails.
    """
    if mode not in ("default", "mirror"):
        raise ValueError(f"unknown assembly mode {mode!r}")
    q1, q2 = float(q[0]), float(q[1])
    e1 = P.a1 * np.array([np.cos(q1), np.sin(q1)])  # elbow of link 1 (m)
    e2 = np.array([P.c + P.a2 * np.cos(q2), P.a2 * np.sin(q2)])  # elbow of link 2 (m)
    d = e2 - e1
    dist = float(np.hypot(*d))
    if dist > P.a3 + P.a4 or dist < abs(P.a3 - P.a4) or dist < 1e-12:
        raise ValueError(f"RPDR cannot be assembled at q={q!r}: elbow distance {dist:.6g} m")
    # Rough geometric guess: the end-effector half a link length off the elbow midpoint
    # along the normal n (left of elbow 1 -> elbow 2). With P = mid + s n one finds
    # sin(th3 - th4) proportional to -s, so the default mode sits on the right (s < 0).
    n = np.array([-d[1], d[0]]) / dist
    side = -1.0 if mode == "default" else 1.0
    guess = 0.5 * (e1 + e2) + side * 0.5 * min(P.a3, P.a4) * n
    th3 = np.arctan2(guess[1] - e1[1], guess[0] - e1[0])
    th4 = np.arctan2(guess[1] - e2[1], guess[0] - e2[0])
    qp = np.array([q1, q2, th3 - q1, th4 - q2])
    for _ in range(max_iter):
        r = phi(qp)
        if np.max(np.abs(r)) < tol:
            break
        step = np.linalg.solve(phi_jacobian(qp)[:, 2:], -r)
        # Backtracking keeps the iteration from jumping to the other assembly mode.
        t = 1.0
        while t > 1e-6 and np.max(np.abs(phi(qp + np.r_[0.0, 0.0, t * step]))) >= np.max(np.abs(r)):
            t *= 0.5
        qp = np.r_[q1, q2, wrap_angle(qp[2:] + t * step)]
    s = np.sin(qp[0] + qp[2] - qp[1] - qp[3])
    if np.max(np.abs(phi(qp))) >= tol or (s > 0) != (mode == "default"):
        raise ValueError(f"Newton solve for sigma failed at q={q!r} (mode {mode})")
    return qp


def free_mass_matrix(qp: Array) -> Array:
    """D'(q') (4,4) in kg m^2 from kinetic energy: sum m Jv^T Jv + I Jw^T Jw, plus Im on joints 1, 2."""
    qp = np.asarray(qp, dtype=float)
    dm = np.diag([P.Im, P.Im, 0.0, 0.0])
    for k in _COM:
        jv = _jac(_COM[k], qp)
        jw = np.zeros((1, 4))
        jw[0, list(_OMEGA[k])] = 1.0
        dm += _MASS[k] * jv.T @ jv + _INERTIA[k] * jw.T @ jw
    return dm


def free_gravity(qp: Array) -> Array:
    """g'(q') = dV/dq' (4,) in N m: sum m g Jv[1, :] over the centres of mass."""
    qp = np.asarray(qp, dtype=float)
    return sum(_MASS[k] * P.g * _jac(_COM[k], qp)[1] for k in _COM)


def free_bias(qp: Array, qdp: Array) -> Array:
    """C'(q',qd') qd' (4,) in N m, analytically: sum m Jv^T (Jv_dot qd').

    From Lagrange with T = 1/2 sum m |v|^2 + 1/2 I w^2: d/dt dT/dqd - dT/dq =
    sum m Jv^T a (the Jv_dot^T v terms cancel, since Jv_dot[:, k] = dv/dq_k), and the
    angular Jacobians are constant, so only the COM velocity-product accelerations remain.
    """
    qp, qdp = np.asarray(qp, dtype=float), np.asarray(qdp, dtype=float)
    return sum(_MASS[k] * _jac(_COM[k], qp).T @ _acc_bias(_COM[k], qp, qdp) for k in _COM)


def psi_jacobian(qp: Array) -> Array:
    """psi_q' (4,4): phi Jacobian (m/rad) over the selection rows [1 0 0 0], [0 1 0 0]."""
    return np.vstack([phi_jacobian(qp), np.eye(4)[:2]])


def rho(qp: Array) -> Array:
    """rho(q') = psi_q'^{-1} [0; I] (4,2), dimensionless: qd' = rho qd."""
    return np.linalg.solve(psi_jacobian(qp), np.vstack([np.zeros((2, 2)), np.eye(2)]))


def constraint_bias(qp: Array, qdp: Array) -> Array:
    """d^2 phi / dt^2 with qdd' = 0 (2,) in m/s^2: tip E's minus tip F's velocity-product acceleration."""
    qp, qdp = np.asarray(qp, dtype=float), np.asarray(qdp, dtype=float)
    return _acc_bias(_TIP_E, qp, qdp) - _acc_bias(_TIP_F, qp, qdp)


def reduced_model(q: Array, qd: Array, mode: str = "default") -> dict:
    """Reduced model at (q rad, qd rad/s) by the constraint route.

    Returns qp (4,) rad, D (2,2) kg m^2, Cqd (2,) N m, g (2,) N m, det (float, m^2) = det psi_q'.
    qdd' = R qdd + b with b = [0; 0; -Jp^{-1} constraint_bias]; projecting the free
    dynamics with R^T removes the constraint forces (phi_q R = 0).
    """
    qp = sigma_newton(q, mode)
    r = rho(qp)
    qdp = r @ np.asarray(qd, dtype=float)
    jp = phi_jacobian(qp)[:, 2:]
    b = np.r_[0.0, 0.0, -np.linalg.solve(jp, constraint_bias(qp, qdp))]
    dfree = free_mass_matrix(qp)
    return {
        "qp": qp,
        "D": r.T @ dfree @ r,
        "Cqd": r.T @ (dfree @ b + free_bias(qp, qdp)),
        "g": r.T @ free_gravity(qp),
        "det": float(np.linalg.det(psi_jacobian(qp))),
    }


def potential(qp: Array) -> float:
    """V = sum m g y_c (J), y measured from the base line through joints 1 and 2."""
    qp = np.asarray(qp, dtype=float)
    return float(sum(_MASS[k] * P.g * _pos(_COM[k], qp)[1] for k in _COM))


def energy(q: Array, qd: Array, mode: str = "default") -> float:
    """Total energy 1/2 qd^T D qd + V (J) of the closed chain at (q rad, qd rad/s)."""
    red = reduced_model(q, qd, mode)
    qd = np.asarray(qd, dtype=float)
    return float(0.5 * qd @ red["D"] @ qd + potential(red["qp"]))


def reduced_mass_fd_coriolis(q: Array, qd: Array, mode: str = "default", h: float = 2.5e-5) -> Array:
    """C(q,qd) qd (2,) in N m from central differences of the reduced D(q) (Lagrange on T = 1/2 qd^T D qd).

    Cqd = (sum_k dD/dq_k qd_k) qd - 1/2 grad_q(qd^T D qd), with dD/dq_k from the
    fourth-order central stencil [D(-2h) - 8 D(-h) + 8 D(h) - D(2h)] / (12 h).
    Step h = 2.5e-5 rad: truncation ~ h^4 |D^(5)| / 30 and rounding ~ eps |D| / h.
    The derivatives of D grow near the type-2 singularity, so truncation dominates
    there: at h = 1e-4 it measured 3.6e-7 N m (1.6e-8 relative) at |sin| = 0.23,
    |Cqd| = 40 N m, shrinking 16x per halving of h; at 2.5e-5 rounding (~1e-11
    relative) and truncation are about even. Expect ~1e-10 relative to (1 + |Cqd|).
    """
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    zero = np.zeros(2)
    dd = []
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        dm = {s: reduced_model(q + s * e, zero, mode)["D"] for s in (-2, -1, 1, 2)}
        dd.append((dm[-2] - 8.0 * dm[-1] + 8.0 * dm[1] - dm[2]) / (12.0 * h))
    ddot = dd[0] * qd[0] + dd[1] * qd[1]
    grad = np.array([qd @ dd[k] @ qd for k in range(2)])
    return ddot @ qd - 0.5 * grad
