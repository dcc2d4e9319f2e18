"""Second independent route for `delta` and `stewart`: Pinocchio's free tree closed by Lagrange multipliers.

The free tree is built joint by joint from the issue's description (DELTA, STEWART of
tests/numeric_spatial.py are only read as parameter values): the Delta's arms as revolutes about
t_i, each forearm on a universal joint (two revolutes, a massless cross) at the elbow, the platform
on a 3D translation joint; Stewart's platform on a free flyer, each leg a universal joint at the
base, the cylinder, a prismatic joint along the leg whose coordinate is the leg length, the
piston. Thin rods are pin inertias with no moment about their own axis (no joint lets them spin).
Each loop is a 3D point coincidence Φ = p_tip − p_platform point, its Jacobian from pin's frame
Jacobians and its drift Φ̇ q̇' from pin's classical frame accelerations.

- `kkt_forward`: q̈ from [M' Φᵀ; Φ 0] [q̈'; −λ] = [S u − b'; −Φ̇q̇'] (the KKT system);
- `reduced`: Ghorbel's D = ρᵀ M' ρ, C q̇ = ρᵀ (C' q̇' + M' ρ̇ q̇), g = ρᵀ g', with ρ = ∂q̇'/∂q̇
  (independent rows the identity, the rest from Φ ρ = 0) and ρ̇ q̇ the dependent accelerations
  that Φ q̈' + Φ̇ q̇' = 0 asks for at q̈ = 0;
- `constraint_forward`: q̈ by Pinocchio's own `constraintDynamics`, each loop a
  RigidConstraintModel of type CONTACT_3D between the two joints (the tip's and the platform's,
  the frames' placements), solved with proximal settings mu = 0 (no regularisation: pin's
  contact Cholesky then solves the KKT system exactly, it stops after its second iterate) and no
  Baumgarte correction (the state is assembled to 1e-12 m). A solve that does not converge is
  refused (ConstraintSolveFailed), never returned.
The configuration q' is converted from the numpy σ (joint angles of the universal joints from the
rods' directions) and its loop residual is measured by pin's own kinematics.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

import numeric_spatial as ns

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _rod(m: float, L: float, start: float = 0.0, extra_yy: float = 0.0) -> pin.Inertia:
    """A thin rod along local x from `start` to `start + L`."""
    Iy = m * L * L / 12
    return pin.Inertia(m, np.array([start + L / 2, 0.0, 0.0]), np.diag([0.0, Iy + extra_yy, Iy]))


def _frame(x_axis, y_hint) -> np.ndarray:
    """A rotation whose x column is x_axis and whose y column is y_hint made orthogonal to it."""
    x = x_axis / np.linalg.norm(x_axis)
    y = y_hint - x * (x @ y_hint)
    y /= np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], axis=1)


def _universal_angles(Rw: np.ndarray, direction: np.ndarray) -> tuple[float, float]:
    """(a, b) with Ry(a) Rz(b) e_x = Rwᵀ direction (Ry then Rz: a universal joint)."""
    f = Rw.T @ (direction / np.linalg.norm(direction))
    return float(np.arctan2(-f[2], f[0])), float(np.arcsin(np.clip(f[1], -1, 1)))


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


class ConstraintSolveFailed(RuntimeError):
    """Pinocchio's proximal solver did not reach its accuracy within its iterations."""


def _std_vec(kind, items):
    v = kind()
    for it in items:
        v.append(it)
    return v


def constraint_models(p) -> tuple:
    """(models, datas, data) for constraintDynamics: one CONTACT_3D per loop, initialised."""
    mod = p.model
    cms = []
    for f, g in p.loops:
        F, G = mod.frames[f], mod.frames[g]
        cms.append(pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, mod, F.parentJoint, F.placement,
                                            G.parentJoint, G.placement, pin.ReferenceFrame.LOCAL))
    cmv = _std_vec(pin.StdVec_RigidConstraintModel, cms)
    cdv = _std_vec(pin.StdVec_RigidConstraintData, [c.createData() for c in cms])
    data = mod.createData()
    pin.initConstraintDynamics(mod, data, cmv, cdv)   # pin 4.1's binding takes the datas too
    return cmv, cdv, data


# absolute and relative accuracy 1e-14, mu = 0 (exact KKT), at most 10 iterates. With mu = 0 the
# first iterate is already the KKT solution; pin's relative residual (the change between iterates)
# is then exactly 0 at the second, where it stops.
PROX = (1e-14, 1e-14, 0.0, 10)


class PinSpatial:
    """The free tree of `delta` or `stewart` in Pinocchio, with its loops and independent coordinates."""

    def __init__(self, name: str):
        self.name = name
        self.model = pin.Model()
        self.loops: list[tuple[int, int]] = []      # (tip frame, platform frame)
        self.indep: list[int] = []                   # velocity indices of q
        (self._build_delta if name == "delta" else self._build_stewart)()
        self.data = self.model.createData()
        self.dep = [k for k in range(self.model.nv) if k not in self.indep]
        self._cd = None                              # constraintDynamics' models and datas, on first use

    def _add_frame(self, name, joint, xyz) -> int:
        return self.model.addFrame(pin.Frame(name, joint, pin.SE3(np.eye(3), np.asarray(xyz, float)),
                                             pin.FrameType.OP_FRAME))

    def _build_delta(self):
        p, m = ns.DELTA, self.model
        A, u, t = ns.delta_geometry(p)
        ez = np.array([0.0, 0.0, 1.0])
        home = ns.delta_sigma(np.zeros(3), p)
        plat = m.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "platform")
        m.appendBodyToJoint(plat, pin.Inertia(p["m_p"], np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity())
        self.arm_R, self.cross_R = [], []
        for i in range(3):
            Ri = np.stack([u[i], t[i], ez], axis=1)
            arm = m.addJoint(0, pin.JointModelRY(), pin.SE3(Ri, A[i]), f"arm{i}")
            m.appendBodyToJoint(arm, _rod(p["m_a"], p["L_a"], extra_yy=p["J_m"]), pin.SE3.Identity())
            f0 = Ri.T @ (home["C"][i] - home["B"][i])          # forearm direction at q = 0, arm frame
            Ru = _frame(f0, np.array([0.0, 1.0, 0.0]))
            j1 = m.addJoint(arm, pin.JointModelRY(), pin.SE3(Ru, np.array([p["L_a"], 0, 0])), f"cross{i}")
            j2 = m.addJoint(j1, pin.JointModelRZ(), pin.SE3.Identity(), f"fore{i}")
            m.appendBodyToJoint(j2, _rod(p["m_f"], p["L_f"]), pin.SE3.Identity())
            self.loops.append((self._add_frame(f"tip{i}", j2, [p["L_f"], 0, 0]),
                               self._add_frame(f"pc{i}", plat, p["r_p"] * u[i])))
            self.indep.append(m.joints[arm].idx_v)
            self.arm_R.append(Ri)
            self.cross_R.append(Ru)

    def _build_stewart(self):
        p, m = ns.STEWART, self.model
        b, a = ns.stewart_geometry(p)
        plat = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "platform")
        m.appendBodyToJoint(plat, pin.Inertia(p["platform_mass"], np.array(p["platform_com"]),
                                              np.diag(p["platform_inertia"])), pin.SE3.Identity())
        W0 = np.array(p["home_position"]) + a
        self.base_R = []
        for i in range(6):
            Rb = _frame(W0[i] - b[i], np.cross([0.0, 0.0, 1.0], W0[i] - b[i]))
            j1 = m.addJoint(0, pin.JointModelRY(), pin.SE3(Rb, b[i]), f"ucross{i}")
            j2 = m.addJoint(j1, pin.JointModelRZ(), pin.SE3.Identity(), f"cyl{i}")
            m.appendBodyToJoint(j2, _rod(p["cylinder_mass"], p["cylinder_length"]), pin.SE3.Identity())
            j3 = m.addJoint(j2, pin.JointModelPX(), pin.SE3.Identity(), f"piston{i}")
            m.appendBodyToJoint(j3, _rod(p["piston_mass"], p["piston_length"], start=-p["piston_length"]),
                                pin.SE3.Identity())
            self.loops.append((self._add_frame(f"tip{i}", j3, np.zeros(3)),
                               self._add_frame(f"pp{i}", plat, a[i])))
            self.indep.append(m.joints[j3].idx_v)
            self.base_R.append(Rb)

    # ------------------------------------------------------------ configuration
    def config(self, sg: dict) -> np.ndarray:
        """pin's q' at the numpy σ (its universal angles from the rods' directions)."""
        m, qp = self.model, pin.neutral(self.model)
        idx = {m.names[j]: m.joints[j].idx_q for j in range(1, m.njoints)}
        if self.name == "delta":
            qp[idx["platform"]:idx["platform"] + 3] = sg["P"]
            for i in range(3):
                th = sg["theta"][i]
                qp[idx[f"arm{i}"]] = th
                Rw = self.arm_R[i] @ _ry(th) @ self.cross_R[i]
                qp[idx[f"cross{i}"]], qp[idx[f"fore{i}"]] = _universal_angles(Rw, sg["C"][i] - sg["B"][i])
        else:
            b, a = ns.stewart_geometry()
            qp[idx["platform"]:idx["platform"] + 7] = pin.SE3ToXYZQUAT(pin.SE3(sg["R"], sg["pos"]))
            W = sg["pos"] + a @ sg["R"].T
            for i in range(6):
                qp[idx[f"ucross{i}"]], qp[idx[f"cyl{i}"]] = _universal_angles(self.base_R[i], W[i] - b[i])
                qp[idx[f"piston{i}"]] = sg["s"][i]
        return qp

    def residual(self, qp) -> float:
        """Worst |p_tip − p_platform point| by pin's kinematics, m."""
        pin.framesForwardKinematics(self.model, self.data, qp)
        return max(float(np.linalg.norm(self.data.oMf[f].translation - self.data.oMf[g].translation))
                   for f, g in self.loops)

    def _constraint(self, qp, vp):
        """Φ's Jacobian (3k × nv) and drift Φ̇ q̇' (3k) at (q', q̇')."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, qp)
        pin.framesForwardKinematics(m, d, qp)
        Phi = np.vstack([pin.getFrameJacobian(m, d, f, LWA)[:3] - pin.getFrameJacobian(m, d, g, LWA)[:3]
                         for f, g in self.loops])
        pin.forwardKinematics(m, d, qp, vp, np.zeros(m.nv))
        gam = np.concatenate([pin.getFrameClassicalAcceleration(m, d, f, LWA).linear
                              - pin.getFrameClassicalAcceleration(m, d, g, LWA).linear for f, g in self.loops])
        return Phi, gam

    def _rho(self, Phi) -> np.ndarray:
        rho = np.zeros((self.model.nv, len(self.indep)))
        rho[self.indep] = np.eye(len(self.indep))
        rho[self.dep] = -np.linalg.solve(Phi[:, self.dep], Phi[:, self.indep])
        return rho

    def _free(self, qp, vp):
        m, d = self.model, self.data
        M = pin.crba(m, d, qp)
        M = np.triu(M) + np.triu(M, 1).T
        nle = pin.nonLinearEffects(m, d, qp, vp).copy()
        g = pin.computeGeneralizedGravity(m, d, qp).copy()
        return M, nle, g

    def reduced(self, sg: dict, qd) -> dict:
        """{'D', 'Cqd', 'g', 'rho', 'qp', 'vp'} by projection of pin's free dynamics."""
        qp = self.config(sg)
        Phi, _ = self._constraint(qp, np.zeros(self.model.nv))
        rho = self._rho(Phi)
        vp = rho @ np.asarray(qd, float)
        _, gam = self._constraint(qp, vp)
        abias = np.zeros(self.model.nv)
        abias[self.dep] = -np.linalg.solve(Phi[:, self.dep], gam)
        M, nle, g = self._free(qp, vp)
        return {"D": rho.T @ M @ rho, "Cqd": rho.T @ (nle - g + M @ abias), "g": rho.T @ g,
                "rho": rho, "qp": qp, "vp": vp}

    def kkt_forward(self, sg: dict, qd, u) -> np.ndarray:
        """q̈ from the KKT system of the free tree with the loops' multipliers."""
        qp = self.config(sg)
        Phi, _ = self._constraint(qp, np.zeros(self.model.nv))
        vp = self._rho(Phi) @ np.asarray(qd, float)
        Phi, gam = self._constraint(qp, vp)
        M, nle, _ = self._free(qp, vp)
        nv, k = self.model.nv, Phi.shape[0]
        tau = np.zeros(nv)
        tau[self.indep] = u
        K = np.block([[M, Phi.T], [Phi, np.zeros((k, k))]])
        sol = np.linalg.solve(K, np.concatenate([tau - nle, -gam]))
        return sol[self.indep]

    def constraint_forward(self, sg: dict, qd, u) -> np.ndarray:
        """q̈ by pin.constraintDynamics at the state (σ, ρ q̇) with the actuated joints' torques u."""
        qp, vp, tau = self.full_state(sg, qd, u)
        return self.constraint_forward_full(qp, vp, tau)[self.indep]

    def full_state(self, sg: dict, qd, u) -> tuple:
        """(q', q̇', τ') of the free tree: σ converted, q̇' = ρ q̇, τ' = S u."""
        qp = self.config(sg)
        Phi, _ = self._constraint(qp, np.zeros(self.model.nv))
        tau = np.zeros(self.model.nv)
        tau[self.indep] = u
        return qp, self._rho(Phi) @ np.asarray(qd, float), tau

    def constraint_forward_full(self, qp, vp, tau, prox=PROX) -> np.ndarray:
        """pin.constraintDynamics alone (what the bench times): q̈' (nv). prox = (absolute accuracy,
        relative accuracy, mu, max_iter) of ProximalSettings."""
        if self._cd is None:
            self._cd = constraint_models(self)
        cmv, cdv, data = self._cd
        st = pin.ProximalSettings(*prox)
        a = pin.constraintDynamics(self.model, data, qp, vp, tau, cmv, cdv, st)
        converged = st.absolute_residual <= prox[0] or st.relative_residual <= prox[1]
        if not converged or not np.all(np.isfinite(a)):
            raise ConstraintSolveFailed(f"{self.name}: constraintDynamics residual {st.absolute_residual:.2e} "
                                        f"after {st.iter} iterations")
        return a.copy()
