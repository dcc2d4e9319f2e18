"""mjcf_reference.py - an MJCF model's reduced dynamics computed by MuJoCo alone: the independent side of the
MJCF import tests.

At a closed configuration q' (MuJoCo's qpos), MuJoCo gives the free system's mass matrix M (armature
included, mj_fullM), its bias c(q', q̇') = C'q̇' + g' (qfrc_bias) and the connect anchors' Jacobians
(mj_jac) and their rates (mj_jacDot). With E the stacked anchor-difference Jacobian, ρ = [I; −E_p⁺ E_a]
(actuated columns a, passive p) and ρ̇q̇ = [0; −E_p⁺ Ė q̇'] (q̈ = 0):

    D = ρᵀ M ρ,   C q̇ = ρᵀ (c(q', ρq̇) − c(q', 0) + M ρ̇q̇),   g = ρᵀ c(q', 0).

The passive term is Nᵀ qfrc_passive(q', ρq̇) with N = ρ (MuJoCo's joint springs and dampers: `passive`).

A planar model's out-of-plane rows of E are zero: the pseudo-inverse (lstsq) ignores them. Nothing here
imports ccgen.
"""
from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np


class MujocoReduced:
    """The reduced model of an MJCF file, by MuJoCo's own kinematics and dynamics."""

    def __init__(self, path: Path | str) -> None:
        self.m = mujoco.MjModel.from_xml_path(str(path))
        self.d = mujoco.MjData(self.m)
        m = self.m
        self.loops = []
        for i in range(m.neq):
            assert m.eq_type[i] == mujoco.mjtEq.mjEQ_CONNECT
            if m.eq_objtype[i] == mujoco.mjtObj.mjOBJ_SITE:
                s1, s2 = m.eq_obj1id[i], m.eq_obj2id[i]
                self.loops.append((m.site_bodyid[s1], m.site_pos[s1].copy(), m.site_bodyid[s2], m.site_pos[s2].copy()))
            else:
                self.loops.append((m.eq_obj1id[i], m.eq_data[i, :3].copy(), m.eq_obj2id[i], m.eq_data[i, 3:6].copy()))
        self.act = sorted({int(m.jnt_dofadr[m.actuator_trnid[a, 0]]) for a in range(m.nu)})
        self.pas = [k for k in range(m.nv) if k not in self.act]

    def _points(self):
        d = self.d
        return [(b, d.xpos[b] + d.xmat[b].reshape(3, 3) @ a) for b1, a1, b2, a2 in self.loops
                for b, a in ((b1, a1), (b2, a2))]

    def residual(self, qpos) -> float:
        """max |anchor1 − anchor2| over the loops at qpos, m."""
        self.d.qpos[:] = qpos
        mujoco.mj_kinematics(self.m, self.d)
        p = self._points()
        return max(float(np.max(np.abs(p[2 * k][1] - p[2 * k + 1][1]))) for k in range(len(self.loops)))

    def _E(self, dot: bool = False) -> np.ndarray:
        m, d = self.m, self.d
        rows = []
        pts = self._points()
        for k in range(len(self.loops)):
            J = []
            for b, x in pts[2 * k:2 * k + 2]:
                jp = np.zeros((3, m.nv))
                (mujoco.mj_jacDot if dot else mujoco.mj_jac)(m, d, jp, None, x, b)
                J.append(jp)
            rows.append(J[0] - J[1])
        return np.vstack(rows)

    def reduced(self, qpos, qd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """D, C q̇ and g at the closed configuration qpos and independent rates qd (actuated joints' order)."""
        m, d = self.m, self.d
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        g_full = d.qfrc_bias.copy()
        E = self._E()
        rho = np.zeros((m.nv, len(self.act)))
        rho[self.act] = np.eye(len(self.act))
        rho[self.pas] = -np.linalg.lstsq(E[:, self.pas], E[:, self.act], rcond=None)[0]
        v = rho @ np.asarray(qd, dtype=float)
        d.qvel[:] = v
        mujoco.mj_forward(m, d)
        bias = d.qfrc_bias.copy()
        Edot = self._E(dot=True)
        a = np.zeros(m.nv)
        a[self.pas] = -np.linalg.lstsq(E[:, self.pas], Edot @ v, rcond=None)[0]
        return rho.T @ M @ rho, rho.T @ (bias - g_full + M @ a), rho.T @ g_full

    def passive(self, qpos, qd) -> np.ndarray:
        """ρᵀ qfrc_passive at the closed configuration qpos, q̇' = ρ q̇ (MuJoCo's springs and dampers, reduced)."""
        m, d = self.m, self.d
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        E = self._E()
        rho = np.zeros((m.nv, len(self.act)))
        rho[self.act] = np.eye(len(self.act))
        rho[self.pas] = -np.linalg.lstsq(E[:, self.pas], E[:, self.act], rcond=None)[0]
        d.qvel[:] = rho @ np.asarray(qd, dtype=float)
        mujoco.mj_forward(m, d)
        return rho.T @ d.qfrc_passive
