"""ident_models.py - independent numpy models of the RPDR and the Delta with any inertial parameters (issue 25).

The geometry (lengths, joint positions, sigma) is the built-ins'; only the inertial parameters
change, so both models wrap the existing oracles' geometry and rebuild the energies:

- `RpdrModel(RpdrInertia)`: tests/numeric_rpdr.py's sigma, rho and constraint bias, with each
  link a planar rigid body of mass m, centre of mass (cx, cy) in its link frame (x along the
  link) and inertia I about it, and a motor inertia on joints 1 and 2. Points are sums of
  segments R(theta) v, theta a sum of entries of q', so Jacobians and velocity-product
  accelerations are written by hand (R' = R J, R'' = -R).
- `DeltaModel(DeltaInertia)`: tests/numeric_spatial.py's closed-form sigma, with every arm and
  forearm a general rigid body (mass, com, 3x3 inertia about the com in link axes) and the
  platform a translating point mass. Each body's kinetic energy is an exact constant quadratic
  form in (origin velocity, columns of R'): T = 1/2 m|p'|^2 + m p'.(R' c) + 1/2 tr(R' S R'^T),
  S = 1/2 tr(I) 1 - I + m c c^T, so the reduced D = J^T M J, C = J^T M J', g = J^T G follow as
  in numeric_spatial (J' by the complex step). The frames come from the physics, not from
  ccgen's joint conventions: an arm turns about its motor axis t_i (frame [u_i, t_i, e_z] at
  theta = 0); a forearm's x points from its elbow B_i to C_i = P + r_p u_i, and its z is the
  universal joint's second axis, body-fixed and perpendicular to t_i and to x, so
  z = (x cross t_i) / |x cross t_i| (the file's home orientation fixes the sign).

Both give `model(q, qd) -> {"D", "Cqd", "g"}` and `inverse_dynamics(q, qd, qdd)` (one point) and
`forward(q, qd, u)`. At the built-ins' parameters they reduce to numeric_rpdr and
numeric_spatial exactly (tests/test_ident_oracle.py checks it). SI units throughout.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import numeric_rpdr as nr
import numeric_spatial as ns

Array = np.ndarray
Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]


class _ReducedDynamics:
    """u = D q̈ + C q̇ + g and its inverse from a model's `model(q, qd)` dict (D, Cqd, g)."""

    def inverse_dynamics(self, q, qd, qdd) -> Array:
        m = self.model(q, qd)
        return m["D"] @ np.asarray(qdd, dtype=float) + m["Cqd"] + m["g"]

    def forward(self, q, qd, u) -> Array:
        m = self.model(q, qd)
        return np.linalg.solve(m["D"], np.asarray(u, dtype=float) - m["Cqd"] - m["g"])


# ---------------------------------------------------------------- RPDR
@dataclass(frozen=True)
class RpdrInertia:
    """Links 1..4: mass (kg), com (m, link frame), inertia about the com (kg m^2); motor inertias of q1, q2."""

    mass: tuple[float, float, float, float]
    com: tuple[Vec2, Vec2, Vec2, Vec2]
    inertia: tuple[float, float, float, float]
    motor: tuple[float, float]
    payload: tuple[float, int, Vec2] = (0.0, 2, (0.0, 0.0))    # a point mass (kg) at a point of link index k (m)


P = nr.PARAMS
RPDR_NOMINAL = RpdrInertia((P.m1, P.m2, P.m3, P.m4), ((P.lc1, 0.0), (P.lc2, 0.0), (P.lc3, 0.0), (P.lc4, 0.0)),
                           (P.I1, P.I2, P.I3, P.I4), (P.Im, P.Im))
_ORIGIN = {0: ((0.0, 0.0), []), 1: ((P.c, 0.0), []),            # link index -> (base, segments to its joint)
           2: ((0.0, 0.0), [((P.a1, 0.0), (0,))]), 3: ((P.c, 0.0), [((P.a2, 0.0), (1,))])}
_ANGLE = {0: (0,), 1: (1,), 2: (0, 2), 3: (1, 3)}                 # q' entries summed into each link's angle
_J = np.array([[0.0, -1.0], [1.0, 0.0]])


def _rot(th: float) -> Array:
    c, s = np.cos(th), np.sin(th)
    return np.array([[c, -s], [s, c]])


class RpdrModel(_ReducedDynamics):
    """The RPDR's reduced model with the inertial parameters `p` (the built-in's geometry)."""

    n = 2

    def __init__(self, p: RpdrInertia = RPDR_NOMINAL):
        self.p = p
        self.points = []          # per link: (base, [(v, idx)]) of its centre of mass
        for k in range(4):
            base, segs = _ORIGIN[k]
            self.points.append((base, [*segs, (p.com[k], _ANGLE[k])]))
        mp, k, r = p.payload
        base, segs = _ORIGIN[k]
        self.payload_point = (base, [*segs, (r, _ANGLE[k])])     # the payload, a separate point mass

    @staticmethod
    def _jac(pt, qp: Array) -> Array:
        jac = np.zeros((2, 4))
        for v, idx in pt[1]:
            d = _rot(sum(qp[i] for i in idx)) @ _J @ np.asarray(v)
            for i in idx:
                jac[:, i] += d
        return jac

    @staticmethod
    def _acc_bias(pt, qp: Array, qdp: Array) -> Array:
        out = np.zeros(2)
        for v, idx in pt[1]:
            thd = sum(qdp[i] for i in idx)
            out -= thd ** 2 * (_rot(sum(qp[i] for i in idx)) @ np.asarray(v))
        return out

    def free(self, qp: Array, qdp: Array) -> tuple[Array, Array, Array]:
        """D' (4,4), C' qd' (4,) and g' (4,) of the free system."""
        p = self.p
        dm = np.diag([p.motor[0], p.motor[1], 0.0, 0.0])
        bias, grav = np.zeros(4), np.zeros(4)
        for k in range(4):
            jv = self._jac(self.points[k], qp)
            jw = np.zeros(4)
            jw[list(_ANGLE[k])] = 1.0
            dm += p.mass[k] * jv.T @ jv + p.inertia[k] * np.outer(jw, jw)
            bias += p.mass[k] * jv.T @ self._acc_bias(self.points[k], qp, qdp)
            grav += p.mass[k] * P.g * jv[1]
        mp = p.payload[0]
        if mp:
            jv = self._jac(self.payload_point, qp)
            dm += mp * jv.T @ jv
            bias += mp * jv.T @ self._acc_bias(self.payload_point, qp, qdp)
            grav += mp * P.g * jv[1]
        return dm, bias, grav

    def model(self, q, qd) -> dict:
        """{'qp', 'D' (2,2), 'Cqd' (2,), 'g' (2,)} at (q rad, qd rad/s), the default assembly mode."""
        qp = nr.sigma_newton(np.asarray(q, dtype=float))
        r = nr.rho(qp)
        qdp = r @ np.asarray(qd, dtype=float)
        jp = nr.phi_jacobian(qp)[:, 2:]
        b = np.r_[0.0, 0.0, -np.linalg.solve(jp, nr.constraint_bias(qp, qdp))]
        dm, bias, grav = self.free(qp, qdp)
        return {"qp": qp, "D": r.T @ dm @ r, "Cqd": r.T @ (dm @ b + bias), "g": r.T @ grav}



# ---------------------------------------------------------------- Delta
@dataclass(frozen=True)
class DeltaInertia:
    """Arms and forearms 1..3: mass (kg), com (m, link frame), inertia about the com (kg m^2, link axes);
    the platform's mass (kg, a translating point mass, payload included); the three motor inertias (kg m^2)."""

    arm_mass: Vec3
    arm_com: tuple[Vec3, Vec3, Vec3]
    arm_inertia: tuple[Mat3, Mat3, Mat3]
    fore_mass: Vec3
    fore_com: tuple[Vec3, Vec3, Vec3]
    fore_inertia: tuple[Mat3, Mat3, Mat3]
    platform_mass: float
    motor: Vec3
    payload: float = 0.0      # a point mass (kg) at the platform's P


def rod_inertia(m: float, length: float) -> Mat3:
    """A thin uniform rod along x about its centre: m L^2/12 diag(0, 1, 1)."""
    j = m * length ** 2 / 12
    return ((0.0, 0.0, 0.0), (0.0, j, 0.0), (0.0, 0.0, j))


_D = ns.DELTA
DELTA_NOMINAL = DeltaInertia(
    (_D["m_a"],) * 3, ((_D["L_a"] / 2, 0.0, 0.0),) * 3, (rod_inertia(_D["m_a"], _D["L_a"]),) * 3,
    (_D["m_f"],) * 3, ((_D["L_f"] / 2, 0.0, 0.0),) * 3, (rod_inertia(_D["m_f"], _D["L_f"]),) * 3,
    _D["m_p"], (_D["J_m"],) * 3)
_NX = 3 + 3 * 9 + 3 * 12 + 3      # X' = (theta', per arm vec R', per forearm (B', vec R'), P')


def _second_moments(m: float, c, inertia) -> Array:
    """S = integral of r r^T dm about the link origin: 1/2 tr(I) 1 - I + m c c^T (kg m^2)."""
    i = np.asarray(inertia, dtype=float)
    c = np.asarray(c, dtype=float)
    return 0.5 * np.trace(i) * np.eye(3) - i + m * np.outer(c, c)


def _cross(a, b) -> Array:
    return ns._cross(a, b)


class DeltaModel(ns.Spatial):
    """numeric_spatial.Spatial('delta') with general rigid arms and forearms (the parameters `p`)."""

    def __init__(self, p: DeltaInertia = DELTA_NOMINAL):
        super().__init__("delta")
        self.p = p
        self.M, self.G = self._mass()

    def _mass(self) -> tuple[Array, Array]:
        p, M, G = self.p, np.zeros((_NX, _NX)), np.zeros(_NX)
        M[:3, :3] = np.diag(p.motor)
        for i in range(3):
            k = 3 + 9 * i                            # arm i: vec R' (columns), origin A_i fixed
            M[k:k + 9, k:k + 9] = np.kron(_second_moments(p.arm_mass[i], p.arm_com[i], p.arm_inertia[i]), np.eye(3))
            G[k + 2:k + 9:3] = p.arm_mass[i] * ns.G0 * np.asarray(p.arm_com[i])   # V = m g (R c)_z + const
            k = 30 + 12 * i                          # forearm i: B', then vec R'
            m, c = p.fore_mass[i], np.asarray(p.fore_com[i], dtype=float)
            M[k:k + 3, k:k + 3] = m * np.eye(3)
            M[k + 3:k + 12, k + 3:k + 12] = np.kron(_second_moments(m, c, p.fore_inertia[i]), np.eye(3))
            cross = m * np.kron(c[None, :], np.eye(3))        # m B'.(R' c) = m sum_j c_j B'.R'e_j
            M[k:k + 3, k + 3:k + 12] = cross
            M[k + 3:k + 12, k:k + 3] = cross.T
            G[k + 2] = m * ns.G0
            G[k + 5:k + 12:3] = m * ns.G0 * c
        M[-3:, -3:] = (p.platform_mass + p.payload) * np.eye(3)
        G[-1] = (p.platform_mass + p.payload) * ns.G0
        return M, G

    def _vel(self, sg: dict, qd, h=None) -> Array:
        th, P = sg["theta"], sg["P"]
        if h is not None:
            Pd = _points_velocity(th, P, h)[-3:]
            th, P = th + 1j * ns.H_CS * np.asarray(h), P + 1j * ns.H_CS * Pd
            return np.imag(_points_velocity(th, P, qd)) / ns.H_CS
        return _points_velocity(th, P, qd)

    def inverse_dynamics(self, q, qd, qdd) -> Array:
        m = self.model(q, qd)
        return m["D"] @ np.asarray(qdd, dtype=float) + m["Cqd"] + m["g"]


def _points_velocity(theta, P, thd) -> Array:
    """X' of DeltaModel at (theta, P) and theta' (complex-capable: no abs, no conj)."""
    _, u, t = ns.delta_geometry()
    ez = np.array([0.0, 0.0, 1.0])
    thd = np.asarray(thd)
    B = ns.delta_elbows(theta)
    Bd = _D["L_a"] * (-np.sin(theta)[:, None] * u - np.cos(theta)[:, None] * ez) * thd[:, None]
    a = P + _D["r_p"] * u - B                     # (C_i - B_i) . (P' - B_i') = 0
    Pd = np.linalg.solve(a, np.einsum("ij,ij->i", a, Bd))
    out = [thd.astype(Pd.dtype)]
    for i in range(3):                            # R_arm = [cos u - sin e_z, t, sin u + cos e_z]
        s, c = np.sin(theta[i]), np.cos(theta[i])
        out.append(thd[i] * np.concatenate([-s * u[i] - c * ez, 0 * t[i], c * u[i] - s * ez]))
    for i in range(3):                            # R_fore = [x, z cross x, z], z = (x cross t) / |x cross t|
        x = a[i] / _D["L_f"]
        xd = (Pd - Bd[i]) / _D["L_f"]
        w, wd = _cross(x, t[i]), _cross(xd, t[i])
        nw = np.sqrt(w @ w)
        z = w / nw
        zd = wd / nw - w * (w @ wd) / nw ** 3
        yd = _cross(zd, x) + _cross(z, xd)
        out += [Bd[i], xd, yd, zd]
    out.append(Pd)
    return np.concatenate(out)


def delta_frames(theta) -> dict:
    """World rotation matrices of the arms and forearms at theta (rad): {'arm': [R]*3, 'fore': [R]*3}, and 'B', 'P'."""
    sg = ns.delta_sigma(theta)
    _, u, t = ns.delta_geometry()
    ez = np.array([0.0, 0.0, 1.0])
    arm, fore = [], []
    for i in range(3):
        s, c = np.sin(sg["theta"][i]), np.cos(sg["theta"][i])
        arm.append(np.column_stack([c * u[i] - s * ez, t[i], s * u[i] + c * ez]))
        x = (sg["C"][i] - sg["B"][i]) / _D["L_f"]
        z = np.cross(x, t[i])
        z /= np.linalg.norm(z)
        fore.append(np.column_stack([x, np.cross(z, x), z]))
    return {"arm": arm, "fore": fore, "B": sg["B"], "P": sg["P"]}


# ---------------------------------------------------------------- any planar mechanism file
class FileModel(_ReducedDynamics):
    """The reduced model of ANY planar mechanism file by tests/numeric_generic.py (numpy: frames walked from
    the base, Lagrange multipliers, complex-step derivatives), for a user-written file's plant (issue 25's
    acceptance). The file is read by ccgen's loader as data only (the frozen spec dataclasses: lengths,
    masses, com, inertia); nothing of ccgen's derivation or generated code. σ by numeric_generic.sigma,
    continued from the last point; the assembly branch is the file's det_sign (sign of det ψ_q', checked at
    every point; a start from a grid of passive angles where the continuation lands on the other one).
    Same interface as RpdrModel: `n`, `model(q, qd) -> {"D", "Cqd", "g", "det"}`, `inverse_dynamics`,
    `forward`. SI units."""

    def __init__(self, path) -> None:
        from codegen.spec.mechanism import load

        import numeric_generic as ng
        self.ng = ng
        self.mech = load(str(path))
        if self.mech.dimension != 2:
            raise ValueError(f"{path}: FileModel is planar only")
        self.n = len(self.mech.independent)
        self.sign = float(self.mech.assembly.det_sign or 1)
        self._last: Array | None = None

    def closed(self, q) -> Array:
        """q' = σ(q) on the file's branch; ValueError where it does not assemble there."""
        ng, mech = self.ng, self.mech
        q = np.asarray(q, dtype=float)
        guesses = [] if self._last is None else [self._last]
        ip = [mech.coordinates.index(c) for c in mech.passive]
        grid = np.linspace(-np.pi, np.pi, 9)[:-1]
        for combo in np.array(np.meshgrid(*[grid] * len(ip))).reshape(len(ip), -1).T:
            guesses.append(ng.full(mech, q, combo))
        for g in guesses:
            try:
                qp = ng.sigma(mech, q, g)
            except (ValueError, np.linalg.LinAlgError):
                continue
            if self.sign * ng.psi_det(mech, qp) > 0:
                self._last = qp
                return qp
        raise ValueError(f"FileModel: no assembly on the branch det_sign = {self.sign:+g} at q = {q}")

    def model(self, q, qd) -> dict:
        qp = self.closed(q)
        r = self.ng.reduced(self.mech, q, qd, qp)
        return {"D": r["D"], "Cqd": r["Cqd"], "g": r["g"], "det": self.ng.psi_det(self.mech, qp)}

