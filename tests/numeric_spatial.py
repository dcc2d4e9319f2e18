"""Independent numpy reference model of the spatial built-ins `delta` and `stewart` (issue 13 §2).

Nothing here comes from codegen: the parameters are the issue's, written out below as data
(DELTA, STEWART) for the future mechanism files to mirror. Route: every body is written as a
constant quadratic form in the velocities of a few points, T = ½ Ẋᵀ M Ẋ, which is exact for
these bodies (a thin rod from a to b: T = m/6 (|ȧ|² + ȧ·ḃ + |ḃ|²); a point mass; a rotor,
½ J_m θ̇²; a rigid body: T = ½ m|ṗ|² + ½ tr(Ṙ Σ Ṙᵀ), Σ = ½ tr(I) 1 − I). With J = dX/dq the
reduced point Jacobian (X through σ), Ghorbel's reduced model is then
    D = Jᵀ M J,   C = Jᵀ M J̇,   g = Jᵀ G   (G = ∂V/∂X, constant: V is linear in X),
because for T = ½ Ẋᵀ M Ẋ the Christoffel matrix of D' = J'ᵀ M J' in ANY free coordinates q' is
C' = J'ᵀ M J̇', so ρᵀ C' ρ + ρᵀ D' ρ̇ = Jᵀ M (J̇' ρ + J' ρ̇) = Jᵀ M J̇ with J = J' ρ: the reduced C
matrix (not only the vector C q̇) does not depend on how the free system is parameterised.

σ: the Delta by three-sphere intersection in closed form (the platform below the base); Stewart
by Newton on the 6 pose unknowns, continued from home (0, 0, 0.9), identity, to the asked leg
lengths (so the branch is the one connected to home). The velocity map Ẋ = V(pose, q̇) is solved
linearly from the loop closures' derivative; J̇ comes from V by the complex step along the
motion of the pose (exact to rounding, h = 1e-30), so no second derivative is differenced.
SI units throughout; gravity (0, 0, −9.81).
"""
from __future__ import annotations

import numpy as np

Array = np.ndarray
G0 = 9.81
H_CS = 1e-30  # complex step: truncation O(h²) = 1e-60 relative, no subtractive cancellation

# The mechanisms as data (issue 13 §2), for the future TOML files to mirror.
DELTA = {
    "name": "delta", "dof": 3, "coordinates": ["theta1", "theta2", "theta3"], "inputs": "torque",
    "gravity": [0.0, 0.0, -G0],
    "R_b": 0.20, "L_a": 0.25, "L_f": 0.55, "r_p": 0.05,
    "m_a": 0.30, "m_f": 0.15, "m_p": 0.40, "J_m": 1e-4,
    "motor_angles_deg": [0.0, 120.0, 240.0],
    "links": {"upper_arm_i": {"mass": 0.30, "rod": True, "length": 0.25, "rotor_inertia": 1e-4},
              "forearm_i": {"mass": 0.15, "rod": True, "length": 0.55},
              "platform": {"mass": 0.40, "point_mass": True, "translates_only": True}},
    "loops": "far end of forearm i coincides with C_i = P + r_p u_i (3 point coincidences)",
    "assembly": "platform below the base (z < 0)",
    "home_platform": [0.0, 0.0, -0.377492],  # at q = 0, stated by the issue to 1e-6 m
    "outputs": ["platform"],
}
STEWART = {
    "name": "stewart", "dof": 6, "coordinates": [f"s{i}" for i in range(1, 7)], "inputs": "force",
    "gravity": [0.0, 0.0, -G0],
    "base_radius": 0.50, "base_angles_deg": [-15.0, 15.0, 105.0, 135.0, 225.0, 255.0],
    "platform_radius": 0.30, "platform_angles_deg": [-45.0, 45.0, 75.0, 165.0, 195.0, 285.0],
    "platform_mass": 12.0, "platform_com": [0.0, 0.0, 0.0], "platform_inertia": [0.30, 0.30, 0.55],
    "cylinder_mass": 1.5, "cylinder_length": 0.5, "piston_mass": 0.8, "piston_length": 0.5,
    "joints": "universal at the base B_i, prismatic along the leg, spherical at platform point i",
    "home_position": [0.0, 0.0, 0.9], "home_rotation": "identity",
    "assembly": "the branch connected to home",
    "outputs": ["platform"],
}


def _cross(a, b) -> Array:
    """a × b for (3,) vectors (complex allowed)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _hat(w) -> Array:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]], dtype=np.result_type(w, float))


def _exp_so3(w) -> Array:
    """Rodrigues' formula (real w)."""
    th = float(np.sqrt(w @ w))
    K = _hat(w)
    if th < 1e-12:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th ** 2 * K @ K


# ---------------------------------------------------------------- Delta
class NoAssembly(ValueError):
    """No configuration closes the loops at this q."""


def delta_geometry(p=DELTA):
    """Motor positions A_i, radial u_i, motor axes t_i (each (3, 3), row i)."""
    phi = np.radians(p["motor_angles_deg"])
    u = np.stack([np.cos(phi), np.sin(phi), 0 * phi], axis=1)
    t = np.stack([-np.sin(phi), np.cos(phi), 0 * phi], axis=1)
    return p["R_b"] * u, u, t


def delta_elbows(theta, p=DELTA) -> Array:
    """B_i = A_i + L_a (cos θ_i u_i − sin θ_i e_z), rows; θ may be complex."""
    A, u, _ = delta_geometry(p)
    th = np.asarray(theta)
    ez = np.array([0.0, 0.0, 1.0])
    return A + p["L_a"] * (np.cos(th)[:, None] * u - np.sin(th)[:, None] * ez)


def delta_sigma(theta, p=DELTA) -> dict:
    """Closed-form σ: P from |P + r_p u_i − B_i| = L_f (three spheres), the lower root (z < 0)."""
    theta = np.asarray(theta, dtype=float)
    _, u, _ = delta_geometry(p)
    B = delta_elbows(theta, p)
    c = B - p["r_p"] * u                     # sphere centres: |P − c_i| = L_f
    A2 = 2 * (c[0] - c[1:])                  # 2 (c_1 − c_i) · P = |c_1|² − |c_i|²
    r2 = (c[0] @ c[0]) - np.einsum("ij,ij->i", c[1:], c[1:])
    d = _cross(c[0] - c[1], c[0] - c[2])
    P0 = A2.T @ np.linalg.solve(A2 @ A2.T, r2)   # the least-norm point of the line
    w = P0 - c[0]
    a, b, cc = d @ d, w @ d, w @ w - p["L_f"] ** 2
    disc = b * b - a * cc
    if disc < 0:
        raise NoAssembly(f"delta: no assembly at theta={theta.tolist()}")
    roots = [(-b + s * np.sqrt(disc)) / a for s in (1.0, -1.0)]
    P = min((P0 + tt * d for tt in roots), key=lambda v: v[2])
    if P[2] >= 0:
        raise NoAssembly(f"delta: the platform is not below the base at theta={theta.tolist()}")
    return {"theta": theta, "P": P, "B": B, "C": P + p["r_p"] * u}


def delta_residual(s: dict, p=DELTA) -> float:
    """Worst loop residual | |C_i − B_i| − L_f | in m."""
    return float(np.max(np.abs(np.linalg.norm(s["C"] - s["B"], axis=1) - p["L_f"])))


def _delta_points_velocity(theta, P, thd, p=DELTA) -> Array:
    """Ẋ = (θ̇ (3), Ḃ_i (9, arm), then per forearm (Ḃ_i, Ċ_i) (18), Ṗ (3)); complex-capable."""
    _, u, _ = delta_geometry(p)
    ez = np.array([0.0, 0.0, 1.0])
    B = delta_elbows(theta, p)
    Bd = p["L_a"] * (-np.sin(theta)[:, None] * u - np.cos(theta)[:, None] * ez) * np.asarray(thd)[:, None]
    a = P + p["r_p"] * u - B                 # (C_i − B_i) · (Ṗ − Ḃ_i) = 0
    Pd = np.linalg.solve(a, np.einsum("ij,ij->i", a, Bd))
    fore = np.concatenate([np.concatenate([Bd[i], Pd]) for i in range(3)])
    return np.concatenate([np.asarray(thd, dtype=Pd.dtype), Bd.ravel(), fore, Pd])


def _delta_mass(p=DELTA) -> tuple[Array, Array]:
    """M (33×33) and G = ∂V/∂X for the point vector of _delta_points_velocity."""
    rod2 = p["m_f"] / 3 * np.kron(np.array([[1.0, 0.5], [0.5, 1.0]]), np.eye(3))
    blocks = [p["J_m"] * np.eye(3), p["m_a"] / 3 * np.eye(9)] + [rod2] * 3 + [p["m_p"] * np.eye(3)]
    n = sum(b.shape[0] for b in blocks)
    M, k = np.zeros((n, n)), 0
    for b in blocks:
        M[k:k + b.shape[0], k:k + b.shape[0]] = b
        k += b.shape[0]
    G = np.zeros(n)
    G[3 + 2:12:3] = p["m_a"] * G0 / 2              # arm midpoints (A fixed)
    for i in range(3):
        G[12 + 6 * i + 2] = G[12 + 6 * i + 5] = p["m_f"] * G0 / 2   # forearm B_z and C_z
    G[-1] = p["m_p"] * G0
    return M, G


def delta_potential(s: dict, p=DELTA) -> float:
    A, _, _ = delta_geometry(p)
    return G0 * (p["m_a"] * np.sum(A[:, 2] + s["B"][:, 2]) / 2
                 + p["m_f"] * np.sum(s["B"][:, 2] + s["C"][:, 2]) / 2 + p["m_p"] * s["P"][2])


# ---------------------------------------------------------------- Stewart
def stewart_geometry(p=STEWART) -> tuple[Array, Array]:
    """Base joints b_i (world) and platform joints a_i (platform frame), rows."""
    def ring(r, deg, z=0.0):
        a = np.radians(deg)
        return np.stack([r * np.cos(a), r * np.sin(a), z + 0 * a], axis=1)
    return ring(p["base_radius"], p["base_angles_deg"]), ring(p["platform_radius"], p["platform_angles_deg"])


def stewart_lengths(pos, R, p=STEWART) -> Array:
    """Leg lengths |pos + R a_i − b_i| (complex-capable, no abs)."""
    b, a = stewart_geometry(p)
    l = pos + a @ R.T - b
    return np.sqrt(np.einsum("ij,ij->i", l, l))


def _stewart_jac(pos, R, p=STEWART) -> Array:
    """ṡ = J (ṗ; ω) with ω the world angular velocity: rows (n_iᵀ, (R a_i × n_i)ᵀ)."""
    b, a = stewart_geometry(p)
    Ra = a @ R.T
    l = pos + Ra - b
    n = l / np.sqrt(np.einsum("ij,ij->i", l, l))[:, None]
    return np.hstack([n, np.stack([_cross(Ra[i], n[i]) for i in range(6)])])


HOME_S = None  # filled below: the home leg lengths


def stewart_sigma(s, p=STEWART, steps: int = 8, tol: float = 1e-14) -> dict:
    """Pose (pos, R) with leg lengths s: damped Newton continued from home in `steps` stages."""
    s = np.asarray(s, dtype=float)
    pos, R = np.array(p["home_position"], dtype=float), np.eye(3)
    s0 = stewart_lengths(pos, R, p)
    for k in range(1, steps + 1):
        target = s0 + (s - s0) * k / steps
        for _ in range(50):
            r = stewart_lengths(pos, R, p) - target
            if np.max(np.abs(r)) < tol:
                break
            J = _stewart_jac(pos, R, p)
            if np.linalg.cond(J) > 1e10:
                raise NoAssembly(f"stewart: near singular pose on the way to s={s.tolist()}")
            dx = -np.linalg.solve(J, r)
            lam = min(1.0, 0.2 / max(np.max(np.abs(dx)), 1e-300))   # damping: steps ≤ 0.2 m / rad
            pos, R = pos + lam * dx[:3], _exp_so3(lam * dx[3:]) @ R
        else:
            raise NoAssembly(f"stewart: Newton did not converge at s={s.tolist()}")
    return {"s": s, "pos": pos, "R": R}


def stewart_residual(sg: dict, p=STEWART) -> float:
    """Worst loop residual | |W_i − B_i| − s_i | in m, and R's orthogonality defect."""
    return float(max(np.max(np.abs(stewart_lengths(sg["pos"], sg["R"], p) - sg["s"])),
                     np.max(np.abs(sg["R"].T @ sg["R"] - np.eye(3)))))


def _stewart_points_velocity(pos, R, sd, p=STEWART) -> Array:
    """Ẋ = (ṗ, columns of Ṙ, then per leg ċ_i, ė_i, Ẇ_i): c = B + 0.5 n, e = W − 0.5 n."""
    b, a = stewart_geometry(p)
    tw = np.linalg.solve(_stewart_jac(pos, R, p), np.asarray(sd))
    v, w = tw[:3], tw[3:]
    Rd = _hat(w) @ R
    out = [v, Rd.T.ravel()]
    for i in range(6):
        Ra = R @ a[i]
        l = pos + Ra - b[i]
        sl = np.sqrt(l @ l)
        n = l / sl
        Wd = v + _cross(w, Ra)
        nd = (Wd - n * (n @ Wd)) / sl
        out += [p["cylinder_length"] * nd, Wd - p["piston_length"] * nd, Wd]
    return np.concatenate(out)


def _stewart_mass(p=STEWART) -> tuple[Array, Array]:
    I = np.diag(p["platform_inertia"])
    Sig = 0.5 * np.trace(I) * np.eye(3) - I          # second moments about the centre of mass
    leg = np.zeros((9, 9))
    leg[:3, :3] = p["cylinder_mass"] / 3 * np.eye(3)  # cylinder: one end fixed at B_i
    leg[3:, 3:] = p["piston_mass"] / 3 * np.kron(np.array([[1.0, 0.5], [0.5, 1.0]]), np.eye(3))
    n = 12 + 54
    M = np.zeros((n, n))
    M[:3, :3] = p["platform_mass"] * np.eye(3)
    M[3:12, 3:12] = np.kron(Sig, np.eye(3))          # columns of Ṙ: ½ Σ_k Σ_kk |Ṙ e_k|²
    for i in range(6):
        M[12 + 9 * i:21 + 9 * i, 12 + 9 * i:21 + 9 * i] = leg
    G = np.zeros(n)
    G[2] = p["platform_mass"] * G0
    for i in range(6):
        k = 12 + 9 * i
        G[k + 2] = p["cylinder_mass"] * G0 / 2                    # cylinder midpoint (B_i fixed)
        G[k + 5] = G[k + 8] = p["piston_mass"] * G0 / 2          # piston e_z and W_z
    return M, G


def stewart_potential(sg: dict, p=STEWART) -> float:
    b, a = stewart_geometry(p)
    W = sg["pos"] + a @ sg["R"].T
    n = (W - b) / sg["s"][:, None]
    c, e = b + p["cylinder_length"] * n, W - p["piston_length"] * n
    return G0 * (p["platform_mass"] * sg["pos"][2] + p["cylinder_mass"] * np.sum(b[:, 2] + c[:, 2]) / 2
                 + p["piston_mass"] * np.sum(e[:, 2] + W[:, 2]) / 2)


HOME_S = stewart_lengths(np.array(STEWART["home_position"]), np.eye(3))


# ---------------------------------------------------------------- the reduced model, both
class Spatial:
    """σ and Ghorbel's reduced D, C, g, forward dynamics of one of the two mechanisms."""

    def __init__(self, name: str):
        if name not in ("delta", "stewart"):
            raise ValueError(name)
        self.name = name
        self.n = 3 if name == "delta" else 6
        self.M, self.G = _delta_mass() if name == "delta" else _stewart_mass()

    def sigma(self, q) -> dict:
        return delta_sigma(q) if self.name == "delta" else stewart_sigma(q)

    def residual(self, sg: dict) -> float:
        return delta_residual(sg) if self.name == "delta" else stewart_residual(sg)

    def potential(self, sg: dict) -> float:
        return delta_potential(sg) if self.name == "delta" else stewart_potential(sg)

    def _vel(self, sg: dict, qd, h=None) -> Array:
        """Ẋ at σ, or with h = q̇ the complex-step derivative of Ẋ(pose(t), qd) along the motion."""
        if self.name == "delta":
            th, P = sg["theta"], sg["P"]
            if h is not None:
                Pd = _delta_points_velocity(th, P, h)[-3:]
                th, P = th + 1j * H_CS * np.asarray(h), P + 1j * H_CS * Pd
                return np.imag(_delta_points_velocity(th, P, qd)) / H_CS
            return _delta_points_velocity(th, P, qd)
        pos, R = sg["pos"], sg["R"]
        if h is not None:
            tw = np.linalg.solve(_stewart_jac(pos, R), np.asarray(h))
            pos, R = pos + 1j * H_CS * tw[:3], R + 1j * H_CS * _hat(tw[3:]) @ R
            return np.imag(_stewart_points_velocity(pos, R, qd)) / H_CS
        return _stewart_points_velocity(pos, R, qd)

    def jacobian(self, sg: dict) -> Array:
        return np.stack([self._vel(sg, e) for e in np.eye(self.n)], axis=1)

    def jacobian_dot(self, sg: dict, qd) -> Array:
        return np.stack([self._vel(sg, e, h=qd) for e in np.eye(self.n)], axis=1)

    def model(self, q, qd) -> dict:
        """{'sigma', 'D', 'C' (matrix), 'Cqd', 'g'} at (q, q̇)."""
        sg = self.sigma(q)
        J = self.jacobian(sg)
        C = J.T @ self.M @ self.jacobian_dot(sg, qd)
        return {"sigma": sg, "D": J.T @ self.M @ J, "C": C, "Cqd": C @ np.asarray(qd), "g": J.T @ self.G}

    def forward(self, q, qd, u) -> Array:
        """q̈ = D⁻¹ (u − C q̇ − g)."""
        m = self.model(q, qd)
        return np.linalg.solve(m["D"], np.asarray(u) - m["Cqd"] - m["g"])

    def energy(self, q, qd) -> float:
        m = self.model(q, qd)
        return 0.5 * qd @ m["D"] @ qd + self.potential(m["sigma"])

    def random_q(self, rng, spread: float | None = None) -> Array:
        """A random point of the workspace near home (θ ± 0.5 rad; s ± 0.08 m)."""
        if self.name == "delta":
            return rng.uniform(-0.5, 0.5, 3) if spread is None else rng.uniform(-spread, spread, 3)
        return HOME_S + rng.uniform(-1, 1, 6) * (0.08 if spread is None else spread)


def gravity_jacobian(model: Spatial, q, h: float = 1e-5) -> Array:
    """∂g/∂q of `model` by central differences of its g (symmetric part, as a Hessian of V is).

    Error: truncation h²|g'''|/6 ~ 1e-10 and rounding eps|g|/h ~ 1e-10 N m/rad for the Delta's |g| ~ 1.5 N m."""
    q = np.asarray(q, dtype=float)
    cols = []
    for k in range(q.shape[0]):
        e = np.zeros(q.shape[0])
        e[k] = h
        cols.append((model.model(q + e, np.zeros_like(q))["g"] - model.model(q - e, np.zeros_like(q))["g"]) / (2 * h))
    J = np.stack(cols, axis=1)
    return 0.5 * (J + J.T)
