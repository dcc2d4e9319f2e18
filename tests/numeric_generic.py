"""Independent numeric (numpy) model of ANY ccgen mechanism, for checking generated code.

Only the frozen dataclasses of codegen.spec.mechanism are used, as data; nothing comes
from codegen's symbolic derivation. Each link frame is found by walking its chain
of joints from the base (revolute: rotate by the joint angle about the parent's
attachment point, by -angle for a joint with sense -1; prismatic: translate along the
axis, no rotation). Velocities
are propagated along the same walk analytically (rigid-body rule v_P = v_O + w x r),
so velocity Jacobians are exact; second derivatives (the constraint acceleration
bias, the free velocity terms, g') use the complex step d f / dx = Im f(x + i h) / h,
h = 1e-30, which has no subtractive cancellation and is exact to rounding. Every
function accepts complex q' for that purpose. SI units throughout.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import root

Array = np.ndarray
H_CS = 1e-30  # complex step: truncation O(h^2) = 1e-60 relative, no rounding penalty


def _rot(th, v) -> Array:
    """R(th) v for a planar vector v (works for complex th)."""
    c, s = np.cos(th), np.sin(th)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _perp(v) -> Array:
    """k x v (rotation by +90 deg); v may be (2,) or (2, k)."""
    return np.array([-v[1], v[0]])


def _col(v, nd: int) -> Array:
    """A (2,) vector shaped to broadcast against (k,) rates when nd = 1."""
    return np.asarray(v).reshape((2,) + (1,) * nd)


def _order(mech) -> list:
    """Joints sorted so that every parent comes before its children."""
    done, out = {"base"}, []
    while len(out) < len(mech.joints):
        for j in mech.joints:
            if j.link not in done and j.parent in done:
                out.append(j)
                done.add(j.link)
    return out


def frames(mech, qp) -> dict:
    """{link: (origin (2,) m in the base frame, angle rad)} at q' (real or complex)."""
    qp = np.asarray(qp)
    idx = {c: i for i, c in enumerate(mech.coordinates)}
    out = {}
    for j in _order(mech):
        x = qp[idx[j.name]]
        if j.parent == "base":
            attach, th_p = np.array(j.position, dtype=float), 0.0 * x
        else:
            o, th_p = out[j.parent]
            attach = o + _rot(th_p, mech.link(j.parent).point(j.at))
        if j.kind == "revolute":
            out[j.link] = (attach, th_p + j.sense * x)
        else:
            out[j.link] = (attach + x * _rot(th_p, j.axis), th_p)
    return out


def frame_rates(mech, qp, qdp) -> dict:
    """{link: (origin velocity (2,) or (2,k) m/s, angular rate rad/s)}; qdp may be (n',) or (n', k)."""
    qp, qdp = np.asarray(qp), np.asarray(qdp)
    idx = {c: i for i, c in enumerate(mech.coordinates)}
    fr = frames(mech, qp)
    out = {}
    zero = 0.0 * qdp[0]
    for j in _order(mech):
        x, xd = qp[idx[j.name]], qdp[idx[j.name]]
        if j.parent == "base":
            v_att, w_p, th_p = np.array([zero, zero]), zero, 0.0
        else:
            o, th_p = fr[j.parent]
            v_o, w_p = out[j.parent]
            v_att = v_o + w_p * _col(_perp(_rot(th_p, mech.link(j.parent).point(j.at))), np.ndim(w_p))
        if j.kind == "revolute":
            out[j.link] = (v_att, w_p + j.sense * xd)
        else:
            u = _col(_rot(th_p, j.axis), np.ndim(xd))
            out[j.link] = (v_att + xd * u + x * w_p * _perp(u), w_p)
    return out


def point_position(mech, qp, link: str, point: str = "tip") -> Array:
    """Base-frame position (2,) m of link.point at q'."""
    o, th = frames(mech, qp)[link]
    return o + _rot(th, mech.link(link).point(point))


def point_velocity(mech, qp, qdp, link: str, point: str = "tip") -> Array:
    """Base-frame velocity (2,) or (2, k) m/s of link.point: v_O + w k x (R r)."""
    fr = frames(mech, qp)
    v_o, w = frame_rates(mech, qp, qdp)[link]
    r = _col(_rot(fr[link][1], mech.link(link).point(point)), np.ndim(w))
    return v_o + w * _perp(r)


def point_jacobian(mech, qp, link: str, point: str = "tip") -> Array:
    """d position / d q' (2, n'), analytic (velocities for unit rates)."""
    return point_velocity(mech, qp, np.eye(len(mech.coordinates)), link, point)


def angle_jacobian(mech, qp, link: str) -> Array:
    """d angle / d q' (n',)."""
    return frame_rates(mech, qp, np.eye(len(mech.coordinates)))[link][1]


def complex_step_jacobian(f, x, h: float = H_CS) -> Array:
    """Columns Im f(x + i h e_j) / h: the Jacobian of a real-analytic f, exact to rounding."""
    x = np.asarray(x, dtype=float)
    cols = [np.imag(f(x + 1j * h * e)) / h for e in np.eye(len(x))]
    return np.stack(cols, axis=-1)


def _coupling_parts(mech, qp, qdp=None):
    """Per [[coupling]] (MuJoCo's joint equality y - y0 = sum_k c_k (x - x0)^k): its residual, its
    Jacobian row (1 at y, -sum_k k c_k dx^(k-1) at x) and, given qd', its velocity row . qd'."""
    qp = np.asarray(qp)
    idx = {c: i for i, c in enumerate(mech.coordinates)}
    out = []
    for c in getattr(mech, "couplings", ()):
        iy, ix = idx[c.joint], idx[c.of]
        dx = qp[ix] - c.of_ref
        value = sum(ck * dx ** k for k, ck in enumerate(c.polycoef))
        slope = sum(k * ck * dx ** (k - 1) for k, ck in enumerate(c.polycoef) if k)
        row = np.zeros(len(qp), dtype=np.result_type(qp, float))
        row[iy], row[ix] = 1.0, -slope
        out.append((qp[iy] - c.ref - value, row, None if qdp is None else row @ np.asarray(qdp)))
    return out


def phi(mech, qp) -> Array:
    """Loop closures (2 per loop) m: point a minus point b; then one row per coupling (rad or m)."""
    return np.concatenate([point_position(mech, qp, lp.a.link, lp.a.point)
                           - point_position(mech, qp, lp.b.link, lp.b.point) for lp in mech.loops]
                          + [np.atleast_1d(r) for r, _, _ in _coupling_parts(mech, qp)])


def phi_jacobian(mech, qp, method: str = "analytic") -> Array:
    """d phi / d q' (2L + couplings, n'): "analytic" (velocity walk) or "complex" (complex step of phi)."""
    if method == "complex":
        return complex_step_jacobian(lambda x: phi(mech, x), qp)
    return np.vstack([point_jacobian(mech, qp, lp.a.link, lp.a.point)
                      - point_jacobian(mech, qp, lp.b.link, lp.b.point) for lp in mech.loops]
                     + [row[None, :] for _, row, _ in _coupling_parts(mech, qp)])


def _split(mech):
    c = list(mech.coordinates)
    return [c.index(n) for n in mech.independent], [c.index(n) for n in mech.passive]


def full(mech, q, p) -> Array:
    """Assemble q' (file order) from independent q and passive p."""
    ia, ip = _split(mech)
    qp = np.zeros(len(mech.coordinates), dtype=np.result_type(np.asarray(q), np.asarray(p)))
    qp[ia], qp[ip] = q, p
    return qp


def sigma(mech, q, guess, tol: float = 1e-14) -> Array:
    """q' with phi(q') = 0 from a guess q' (n',): scipy root (hybr), then Newton to max|phi| < tol.

    Angles are not wrapped. Raises ValueError if the solve fails. The branch is
    whatever the guess leads to; callers check it separately.
    """
    _, ip = _split(mech)
    q = np.asarray(q, dtype=float)
    f = lambda p: phi(mech, full(mech, q, p))                       # noqa: E731
    jf = lambda p: phi_jacobian(mech, full(mech, q, p))[:, ip]      # noqa: E731
    sol = root(f, np.asarray(guess, dtype=float)[ip], jac=jf, method="hybr", options={"xtol": 1e-15})
    p = sol.x
    for _ in range(10):
        r = f(p)
        if np.max(np.abs(r)) < tol:
            return full(mech, q, p)
        p = p - np.linalg.solve(jf(p), r)
    raise ValueError(f"sigma: no convergence at q={q!r}: max|phi| = {np.max(np.abs(f(p))):.3g}")


def psi_det(mech, qp) -> float:
    """det psi_q', psi_q' = [phi_q'; selection rows of the independent coordinates]."""
    ia, _ = _split(mech)
    return float(np.linalg.det(np.vstack([phi_jacobian(mech, qp), np.eye(len(mech.coordinates))[ia]])))


def rho(mech, qp) -> Array:
    """(n', n): qd' = rho qd, rows of q in the identity, passive rows -J_p^{-1} J_a."""
    ia, ip = _split(mech)
    J = phi_jacobian(mech, qp)
    r = np.zeros((len(mech.coordinates), len(ia)), dtype=J.dtype)
    r[ia] = np.eye(len(ia))
    r[ip] = -np.linalg.solve(J[:, ip], J[:, ia])
    return r


def free_mass_matrix(mech, qp) -> Array:
    """D'(q') = sum m Jv^T Jv + I Jw^T Jw over the links' centres of mass, plus motor_inertia on its joint."""
    n = len(mech.coordinates)
    D = np.diag([j.motor_inertia for j in mech.joints]).astype(np.result_type(np.asarray(qp), float))
    for link in mech.links:
        jv = point_jacobian(mech, qp, link.name, "com")
        jw = angle_jacobian(mech, qp, link.name)
        D = D + link.mass * jv.T @ jv + link.inertia * np.outer(jw, jw)
    assert D.shape == (n, n)
    return D


def potential(mech, qp):
    """V = -sum m gravity . com (J), zero at the base origin's level."""
    gv = np.array(mech.gravity)
    return -sum(link.mass * gv @ point_position(mech, qp, link.name, "com") for link in mech.links)


def free_gravity(mech, qp) -> Array:
    """g' = dV/dq' (n',), by complex step."""
    return complex_step_jacobian(lambda x: np.atleast_1d(potential(mech, x)), qp)[0]


def free_velocity_terms(mech, qp, qdp) -> Array:
    """C'qd' = (d/dt D') qd' - 1/2 grad(qd'^T D' qd'), each derivative by complex step (exact to rounding)."""
    qp, qdp = np.asarray(qp, dtype=float), np.asarray(qdp, dtype=float)
    ddot = np.imag(free_mass_matrix(mech, qp + 1j * H_CS * qdp)) / H_CS
    grad = np.array([np.imag(qdp @ free_mass_matrix(mech, qp + 1j * H_CS * e) @ qdp) / H_CS
                     for e in np.eye(len(qp))])
    return ddot @ qdp - 0.5 * grad


def constraint_bias(mech, qp, qdp) -> Array:
    """b = d^2 phi / dt^2 at qdd' = 0 = d/de [J(q' + e qd') qd'], complex step on the analytic J qd'."""
    qp, qdp = np.asarray(qp, dtype=float), np.asarray(qdp, dtype=float)
    jv = lambda x: np.concatenate([point_velocity(mech, x, qdp, lp.a.link, lp.a.point)    # noqa: E731
                                   - point_velocity(mech, x, qdp, lp.b.link, lp.b.point) for lp in mech.loops]
                                  + [np.atleast_1d(v) for _, _, v in _coupling_parts(mech, x, qdp)])
    return np.imag(jv(qp + 1j * H_CS * qdp)) / H_CS


def reduced(mech, q, qd, qp) -> dict:
    """Reduced model at a closed q' = sigma(q): D, Cqd, g (and rho, qd', free terms) by Lagrange multipliers.

    qdd' = rho qdd + [0; -J_p^{-1} b]; the constraint forces J^T lam are removed by rho^T (J rho = 0).
    """
    _, ip = _split(mech)
    qd = np.asarray(qd, dtype=float)
    r = rho(mech, qp)
    qdp = r @ qd
    J = phi_jacobian(mech, qp)
    bias = np.zeros(len(qp))
    bias[ip] = -np.linalg.solve(J[:, ip], constraint_bias(mech, qp, qdp))
    Df, Cf, gf = free_mass_matrix(mech, qp), free_velocity_terms(mech, qp, qdp), free_gravity(mech, qp)
    return {"rho": r, "qdp": qdp, "D": r.T @ Df @ r, "Cqd": r.T @ (Df @ bias + Cf), "g": r.T @ gf,
            "Dfree": Df, "Cfree": Cf, "gfree": gf}


def forward_dynamics_lagrange(mech, q, qd, u, qp) -> Array:
    """qdd of the independent coordinates from the saddle-point system of the constrained free system.

    [[D', J^T], [J, 0]] [qdd'; -lam] = [S^T u - C'qd' - g'; -b], J = phi_q'.
    """
    ia, _ = _split(mech)
    n_full, m = len(qp), 2 * len(mech.loops) + len(getattr(mech, "couplings", ()))
    qdp = rho(mech, qp) @ np.asarray(qd, dtype=float)
    J = phi_jacobian(mech, qp)
    K = np.block([[free_mass_matrix(mech, qp), J.T], [J, np.zeros((m, m))]])
    rhs_top = -free_velocity_terms(mech, qp, qdp) - free_gravity(mech, qp)
    rhs_top[ia] += np.asarray(u, dtype=float)
    sol = np.linalg.solve(K, np.concatenate([rhs_top, -constraint_bias(mech, qp, qdp)]))
    return sol[:n_full][ia]


def energy(mech, q, qd, qp) -> float:
    """1/2 qd^T D qd + V (J) at the closed configuration qp = sigma(q)."""
    qd = np.asarray(qd, dtype=float)
    D = reduced(mech, q, np.zeros_like(qd), qp)["D"]
    return float(0.5 * qd @ D @ qd + potential(mech, qp))


def free_passive(mech, qp, qdp) -> Array:
    """Q' per joint coordinate (N m or N), MuJoCo's joint spring and damper, from mech.springs as data:
    x = q' - springref, v = qd', Q' = -x (k + s1 x + s2 x^2) - v (d + d1 |v| + d2 v^2)."""
    out = np.zeros(len(mech.coordinates))
    for s in mech.springs:
        i = mech.coordinates.index(s.coordinate)
        x, v = qp[i] - s.springref, qdp[i]
        (s1, s2), (d1, d2) = s.stiffnesspoly, s.dampingpoly
        out[i] = -x * (s.stiffness + s1 * x + s2 * x * x) - v * (s.damping + d1 * abs(v) + d2 * v * v)
    return out


def reduced_passive(mech, qd, qp) -> Array:
    """rho^T Q' at a closed q' = sigma(q), with this module's own numeric rho: the springs and dampers in q."""
    r = rho(mech, qp)
    return r.T @ free_passive(mech, qp, r @ np.asarray(qd, dtype=float))


def spring_energy(mech, qp) -> float:
    """The springs' potential, sum over the joint coordinates of k x^2/2 + s1 x^3/3 + s2 x^4/4 (J)."""
    total = 0.0
    for s in mech.springs:
        x = qp[mech.coordinates.index(s.coordinate)] - s.springref
        s1, s2 = s.stiffnesspoly
        total += s.stiffness * x * x / 2 + s1 * x ** 3 / 3 + s2 * x ** 4 / 4
    return float(total)
