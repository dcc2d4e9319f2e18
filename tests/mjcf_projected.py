"""mjcf_projected.py - an MJCF model's dynamics projected onto chosen independent coordinates, by MuJoCo alone:
the issue-23 reference ("Test data") for the MJCF import tests. Nothing here imports ccgen.

Rows. At qpos, mj_forward builds MuJoCo's own constraint rows; the rows with efc_type == mjCNSTR_EQUALITY are
the loop closures, connect and joint equalities from one source: E = efc_J (nrows x nv, dof space) and the
residual φ = efc_pos. Contacts, limits and dof friction are disabled in this copy of the model, so no other
row exists (and the rows are filtered by type anyway). The velocity product Ė v of each row, v = qvel:

    connect (3 rows):  J̇(p1, body1) v − J̇(p2, body2) v          (mj_jacDot at the two anchors)
    joint   (1 row):   φ = y − y0 − P(x − x0),  E = [1 at y, −P′(x − x0) at x],  Ė v = −P″(x − x0) ẋ²

with P(t) = Σ polycoef[k] tᵏ, x0, y0 = qpos0 (MuJoCo's offsets), y = joint1 the dependent joint.

Projection. With the dofs split into independent (i, named by the caller) and dependent (d), E_d N_d + E_i = 0:

    N = ∂qvel/∂q̇_i = [I; −E_d⁺ E_i]   (rows in MuJoCo's dof order),   Ṅ q̇ = [0; −E_d⁺ Ė(N q̇)]

E_d⁺ is the pseudo-inverse with rank tolerance RANK_RTOL × σ_max(E_d), so redundant rows (a planar loop in the
spatial form: 3 rows, rank 2) are dropped, and N is exact as long as E_d keeps full column rank (checked: a
rank-deficient E_d means a dependent joint nothing fixes, an error naming it). With M = mj_fullM (armature
included), c(v) = qfrc_bias(q, v), P(v) = qfrc_passive(q, v) and the actuator moments A (nu x nv):

    D = Nᵀ M N,   g = Nᵀ c(0),   C q̇ = Nᵀ (c(N q̇) − c(0) + M Ṅ q̇),   passive = Nᵀ P(N q̇),   B = Nᵀ Aᵀ

in MuJoCo's sign: D q̈ + C q̇ + g = passive + B f, f = actuator_force.

Closure: Gauss-Newton on the dependent coordinates, the independent ones held: without charts δv_d = −E_d⁺ φ
applied by mj_integratePos (so an uncharted ball moves on its quaternion, min-norm); with charts δx_d = −(ET)_d⁺ φ.
continuation_points walks from the reference by small closed steps (plan ambiguity A11; its docstring).

fix_base=True builds the model through mujoco.MjSpec: every free joint is deleted and its body placed at the
free joint's pose in the keyframe (or its qpos0 pose, which is the body's own pos/quat), the key's qpos and qvel
losing those entries. The base is then welded to the world: a floating base is not modelled.

Coordinates. Without charts the full coordinates x are qpos itself (nq values). A ball joint needs a chart, which
is ccgen's choice, so it is an argument: charts = {ball joint name: f}, f(c) = (quat, W) for the 3 angles c, with
ω_local = W(c) ċ (MuJoCo's ball qvel is the local angular velocity). With charts the full coordinates x are nv
values in dof order (a ball's 3 angles at its 3 dofs, named "ball[0]".."ball[2]"), qvel = T(x) ẋ with T the
identity but for the W blocks, and the projection above is taken with E T in place of E:

    N_x = [I; −(ET)_d⁺ (ET)_i],   N = T N_x,   M Ṅ q̇ = M (T ẍ + Ṫ ẋ),   ẍ_d = −(ET)_d⁺ (Ė v + E Ṫ ẋ)

Ṫ ẋ is W's derivative along ẋ by a 5-point difference (h = 1e-3 rad: error ~1e-13). euler_zyx_chart gives one
chart. Without a chart, a ball joint can be closed and given rows, but N raises NotImplementedError.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

RANK_RTOL = 1e-9    # a singular value below RANK_RTOL x the largest is zero: closed rows are exact to ~1e-16
CLOSE_TOL = 1e-13   # m (or rad): Newton stops when max |φ| is below this (1e3 x rounding of link-sized sums)
SV_FLOOR = 1e-3     # continuation stops where σ_min(E_d)/σ_max(E_d) falls below this (N's error grows as 1/σ)

Chart = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]   # angles (3) -> (quaternion (4), W (3 x 3))
_J = mujoco.mjtJoint
_ONE_DOF = (int(_J.mjJNT_HINGE), int(_J.mjJNT_SLIDE))
_EQ_KINDS = (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_JOINT))


@dataclass(frozen=True)
class Projected:
    """The projected model at one closed configuration (see the module docstring for the formulas)."""
    qpos: np.ndarray      # the configuration used (nq)
    x: np.ndarray         # its full coordinates (qpos itself without charts)
    N: np.ndarray         # nv x n: ∂qvel/∂q̇_i
    D: np.ndarray         # n x n
    Cqd: np.ndarray       # n
    g: np.ndarray         # n
    passive: np.ndarray   # n
    B: np.ndarray         # n x nu: generalized force = B @ actuator force


def fixed_base_model(path: Path | str, keyframe: str | None = None) -> mujoco.MjModel:
    """The model of `path` with every free joint deleted and its body held at its keyframe (or qpos0) pose."""
    spec = mujoco.MjSpec.from_file(str(path))
    m0 = spec.compile()
    key = None if keyframe is None else mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_KEY, keyframe)
    if key is not None and key < 0:
        raise ValueError(f"{path}: no keyframe {keyframe!r}")
    qpos = m0.qpos0 if key is None else m0.key_qpos[key]
    drop_q: list[int] = []
    drop_v: list[int] = []
    for j in range(m0.njnt):
        if int(m0.jnt_type[j]) != int(_J.mjJNT_FREE):
            continue
        a, v = int(m0.jnt_qposadr[j]), int(m0.jnt_dofadr[j])
        body = spec.bodies[int(m0.jnt_bodyid[j])]   # spec.bodies is in the compiled body order
        if m0.body_parentid[m0.jnt_bodyid[j]] != 0:
            raise ValueError(f"{path}: free joint of body {body.name!r} whose parent is not the world")
        body.pos, body.quat = qpos[a:a + 3].copy(), qpos[a + 3:a + 7].copy()
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        spec.delete(next(jt for jt in body.joints if int(jt.type) == int(_J.mjJNT_FREE)))
        drop_q += range(a, a + 7)
        drop_v += range(v, v + 6)
    for k in spec.keys:
        if len(k.qpos) == m0.nq:
            k.qpos = np.delete(np.asarray(k.qpos), drop_q)
        if len(k.qvel) == m0.nv:
            k.qvel = np.delete(np.asarray(k.qvel), drop_v)
    return spec.compile()


def _quat_axis(axis: int, angle: float) -> np.ndarray:
    q = np.zeros(4)
    q[0], q[1 + axis] = np.cos(angle / 2), np.sin(angle / 2)
    return q


def euler_zyx_chart(quat0: np.ndarray) -> Chart:
    """Intrinsic z-y'-x'' Euler angles about quat0: quat = quat0 ⊗ qz(a) ⊗ qy(b) ⊗ qx(c); the last turn is about the
    ball body's own x axis. ω_local = Rx(c)ᵀ Ry(b)ᵀ e_z ȧ + Rx(c)ᵀ e_y ḃ + e_x ċ; singular at cos b = 0."""
    q0 = np.asarray(quat0, dtype=float)

    def chart(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, b, g = (float(v) for v in c)
        quat = q0
        for axis, ang in ((2, a), (1, b), (0, g)):
            nxt = np.zeros(4)
            mujoco.mju_mulQuat(nxt, quat, _quat_axis(axis, ang))
            quat = nxt
        cb, sb, cg, sg = np.cos(b), np.sin(b), np.cos(g), np.sin(g)
        W = np.array([[-sb, 0.0, 1.0], [cb * sg, cg, 0.0], [cb * cg, -sg, 0.0]])
        return quat, W
    return chart


class MujocoProjected:
    """MuJoCo's dynamics of an MJCF file projected onto the named independent coordinates."""

    def __init__(self, path: Path | str, independent: list[str], keyframe: str | None = None,
                 fix_base: bool = False, charts: dict[str, Chart] | None = None,
                 rank_rtol: float = RANK_RTOL) -> None:
        self.path = str(path)
        m = fixed_base_model(path, keyframe) if fix_base else mujoco.MjModel.from_xml_path(self.path)
        off = mujoco.mjtDisableBit
        m.opt.disableflags |= off.mjDSBL_CONTACT | off.mjDSBL_LIMIT | off.mjDSBL_FRICTIONLOSS
        m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
        self.m, self.d, self.rank_rtol = m, mujoco.MjData(m), rank_rtol
        for i in range(m.neq):
            if int(m.eq_type[i]) not in _EQ_KINDS:
                raise NotImplementedError(f"{self.path}: equality #{i} is a {mujoco.mjtEq(m.eq_type[i]).name}; "
                                          "this reference takes connect and joint equalities only")
        kinds = [int(t) for t in m.jnt_type]
        if int(_J.mjJNT_FREE) in kinds:
            raise NotImplementedError(f"{self.path}: free joint {self.joint_name(kinds.index(0))!r}: "
                                      "pass fix_base=True")
        self.balls = [self.joint_name(j) for j in range(m.njnt) if kinds[j] == int(_J.mjJNT_BALL)]
        charts = dict(charts or {})
        if charts and sorted(charts) != sorted(self.balls):
            raise ValueError(f"{self.path}: charts {sorted(charts)} must cover exactly the ball joints {self.balls}")
        self.charts = {self._joint(name, ball=True): f for name, f in charts.items()}
        self.names = [self.joint_name(int(m.dof_jntid[k])) + (f"[{k - m.jnt_dofadr[m.dof_jntid[k]]}]"
                      if kinds[m.dof_jntid[k]] == int(_J.mjJNT_BALL) else "") for k in range(m.nv)]
        self.independent = list(independent)
        if len(set(independent)) != len(independent):
            raise ValueError(f"{self.path}: independent coordinates named twice: {independent}")
        for name in independent:
            if name not in self.names:
                raise ValueError(f"{self.path}: no joint {name!r} (a ball's angles are named 'ball[0]'..'ball[2]')")
            if "[" in name and not self.charts:
                raise NotImplementedError(f"{self.path}: {name!r} is a ball joint's angle: pass charts")
        self.ind = [self.names.index(name) for name in independent]      # dof (and coordinate-rate) indices
        self.dep = [k for k in range(m.nv) if k not in self.ind]
        self.xind = self.ind if self.charts else [int(m.jnt_qposadr[m.dof_jntid[k]]) for k in self.ind]
        self.nx = m.nv if self.charts else m.nq                          # length of the full coordinates
        if keyframe is None:
            self.qpos_ref = m.qpos0.copy()
        else:
            k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, keyframe)
            if k < 0:
                raise ValueError(f"{self.path}: no keyframe {keyframe!r}")
            self.qpos_ref = m.key_qpos[k].copy()
        self.x_ref = self.coords(self.qpos_ref)

    # ----- names, coordinates and small helpers -----
    def joint_name(self, j: int) -> str:
        return mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"

    def _joint(self, name: str, ball: bool = False) -> int:
        j = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0 or (int(self.m.jnt_type[j]) == int(_J.mjJNT_BALL)) != ball:
            raise ValueError(f"{self.path}: no {'ball ' if ball else ''}joint {name!r}")
        return int(j)

    def qpos(self, x: np.ndarray) -> np.ndarray:
        """qpos of the full coordinates x (x itself without charts)."""
        x = np.asarray(x, dtype=float)
        if not self.charts:
            return x.copy()
        m = self.m
        q = m.qpos0.copy()
        for j in range(m.njnt):
            a, v = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
            if j in self.charts:
                q[a:a + 4] = self.charts[j](x[v:v + 3])[0]
            else:
                q[a] = x[v]
        return np.asarray(q, dtype=float)

    def coords(self, qpos: np.ndarray) -> np.ndarray:
        """The full coordinates of qpos: each chart inverted by Newton from angles 0."""
        qpos = np.asarray(qpos, dtype=float)
        if not self.charts:
            return qpos.copy()
        m = self.m
        x = np.zeros(m.nv)
        for j in range(m.njnt):
            a, v = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
            if j not in self.charts:
                x[v] = qpos[a]
                continue
            c, e = np.zeros(3), np.ones(3)
            for _ in range(50):
                quat, W = self.charts[j](c)
                mujoco.mju_subQuat(e, qpos[a:a + 4] / np.linalg.norm(qpos[a:a + 4]), quat)
                if np.max(np.abs(e)) < 1e-15:
                    break
                c = c + np.linalg.solve(W, e)
            if np.max(np.abs(e)) > 1e-12:
                raise ValueError(f"{self.path}: the chart of {self.joint_name(j)!r} does not reach {qpos[a:a + 4]}")
            x[v:v + 3] = c
        return x

    def _T(self, x: np.ndarray) -> np.ndarray:
        """qvel = T ẋ (the identity without charts)."""
        T = np.eye(self.m.nv)
        for j, f in self.charts.items():
            v = int(self.m.jnt_dofadr[j])
            T[v:v + 3, v:v + 3] = W = f(x[v:v + 3])[1]
            if abs(np.linalg.det(W)) < 1e-9:
                raise ValueError(f"{self.path}: the chart of {self.joint_name(j)!r} is singular at {x[v:v + 3]}")
        return T

    def _Tdot(self, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
        """Ṫ ẋ: each chart's W differentiated along ẋ by 5 points, h = 1e-3 (truncation ~h⁴, rounding ~1e-13)."""
        out = np.zeros(self.m.nv)
        for j, f in self.charts.items():
            v = int(self.m.jnt_dofadr[j])
            c, cd = x[v:v + 3], xd[v:v + 3]
            h = 1e-3 / max(1.0, float(np.max(np.abs(cd))))
            Wd = (f(c - 2 * h * cd)[1] - 8 * f(c - h * cd)[1] + 8 * f(c + h * cd)[1] - f(c + 2 * h * cd)[1]) / (12 * h)
            out[v:v + 3] = Wd @ cd
        return out

    def q_indep(self, x: np.ndarray) -> np.ndarray:
        """The independent coordinates' values in the full coordinates x."""
        return np.asarray(x, dtype=float)[self.xind].copy()

    def _forward(self, qpos: np.ndarray, qvel: np.ndarray | None = None) -> None:
        d = self.d
        d.qpos[:] = qpos
        d.qvel[:] = 0.0 if qvel is None else qvel
        mujoco.mj_forward(self.m, d)

    def _pinv(self, A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A⁺ with the rank tolerance, and A's singular values."""
        if A.size == 0:
            return np.zeros(A.shape[::-1]), np.zeros(0)
        U, s, Vt = np.linalg.svd(A, full_matrices=False)
        r = int(np.sum(s > self.rank_rtol * s[0])) if s[0] > 0 else 0
        return (Vt[:r].T / s[:r]) @ U[:, :r].T, s

    # ----- rows -----
    def _rows_now(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """E, φ and each row's equality id, from the last mj_forward."""
        m, d = self.m, self.d
        n = d.nefc
        sel = d.efc_type[:n] == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        if n and not np.all(sel):
            raise AssertionError(f"non-equality constraint rows leaked in: {set(d.efc_type[:n][~sel])}")
        J = d.efc_J[:n * m.nv].reshape(n, m.nv)
        return J[sel].copy(), d.efc_pos[:n][sel].copy(), d.efc_id[:n][sel].copy()

    def rows(self, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """E (equality rows x nv) and φ at qpos, MuJoCo's own equality rows."""
        self._forward(qpos)
        E, phi, _ = self._rows_now()
        return E, phi

    def anchors(self, i: int) -> tuple[tuple[int, np.ndarray], tuple[int, np.ndarray]]:
        """Connect i's two (body, world point) pairs, from the last mj_forward (as tests/mjcf_reference.py)."""
        m, d = self.m, self.d
        if int(m.eq_objtype[i]) == int(mujoco.mjtObj.mjOBJ_SITE):
            s1, s2 = m.eq_obj1id[i], m.eq_obj2id[i]
            ends = [(m.site_bodyid[s1], m.site_pos[s1]), (m.site_bodyid[s2], m.site_pos[s2])]
        else:
            ends = [(m.eq_obj1id[i], m.eq_data[i, :3]), (m.eq_obj2id[i], m.eq_data[i, 3:6])]
        b1, b2 = (int(b) for b, _ in ends)
        return ((b1, d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ ends[0][1]),
                (b2, d.xpos[b2] + d.xmat[b2].reshape(3, 3) @ ends[1][1]))

    def _rates_now(self, ids: np.ndarray) -> np.ndarray:
        """Ė v for the rows with equality ids `ids`, at the last mj_forward's qpos and qvel = v."""
        m, d = self.m, self.d
        out = np.zeros(len(ids))
        r = 0
        while r < len(ids):
            i = int(ids[r])
            if int(m.eq_type[i]) == int(mujoco.mjtEq.mjEQ_CONNECT):
                jd = []
                for b, p in self.anchors(i):
                    jp = np.zeros((3, m.nv))
                    mujoco.mj_jacDot(m, d, jp, None, p, b)
                    jd.append(jp)
                out[r:r + 3] = (jd[0] - jd[1]) @ d.qvel
                r += 3
            else:
                j2 = int(m.eq_obj2id[i])
                if j2 >= 0:
                    c = m.eq_data[i, :5]
                    t = d.qpos[m.jnt_qposadr[j2]] - m.qpos0[m.jnt_qposadr[j2]]
                    out[r] = -(2 * c[2] + 6 * c[3] * t + 12 * c[4] * t * t) * d.qvel[m.jnt_dofadr[j2]] ** 2
                r += 1
        return out

    def rates(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Ė qvel at (qpos, qvel): the rows' velocity product (see the module docstring)."""
        self._forward(qpos, qvel)
        return self._rates_now(self._rows_now()[2])

    # ----- closure -----
    def close(self, x: np.ndarray, max_iter: int = 50) -> tuple[np.ndarray, float]:
        """The full coordinates x with the loops closed by Gauss-Newton on the dependent coordinates (the
        independent ones held), and the closure residual max |φ|."""
        x = np.array(x, dtype=float)
        res = np.inf
        for _ in range(max_iter):
            E, phi = self.rows(self.qpos(x))
            res = float(np.max(np.abs(phi))) if phi.size else 0.0
            if res < CLOSE_TOL:
                break
            if self.charts:
                x[self.dep] -= self._pinv((E @ self._T(x))[:, self.dep])[0] @ phi
            else:
                v = np.zeros(self.m.nv)
                v[self.dep] = -self._pinv(E[:, self.dep])[0] @ phi
                mujoco.mj_integratePos(self.m, x, v, 1.0)
        return x, res

    def qpos_of(self, q_indep: np.ndarray, guess: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """The closed full coordinates with the independent ones at q_indep, from guess (default the
        reference), and the closure residual. (Full coordinates are qpos without charts.)"""
        x = np.array(self.x_ref if guess is None else guess, dtype=float)
        x[self.xind] = q_indep
        return self.close(x)

    # ----- projection -----
    def _N_of(self, ET: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """N_x and (ET)_d⁺ from the rows in coordinate rates (see the module docstring); checks N_x is defined."""
        if self.balls and not self.charts:
            raise NotImplementedError(f"{self.path}: ball joint {self.balls[0]!r}: N needs a chart for its three "
                                      "coordinates (pass charts: angles -> quaternion, rate map W)")
        Ed, Ei = ET[:, self.dep], ET[:, self.ind]
        Edp, s = self._pinv(Ed)
        rank = int(np.sum(s > self.rank_rtol * s[0])) if s.size and s[0] > 0 else 0
        if rank < len(self.dep):
            null = np.linalg.svd(Ed)[2][-1] if Ed.size else np.ones(len(self.dep))
            free = [self.names[self.dep[k]] for k in np.argsort(-np.abs(null))[:2]]
            raise ValueError(f"{self.path}: the dependent coordinates have {len(self.dep) - rank} free "
                             f"direction(s), chiefly {free}: name more independent ones (or the pose is singular)")
        Nx = np.zeros((self.m.nv, len(self.ind)))
        Nx[self.ind] = np.eye(len(self.ind))
        Nx[self.dep] = -Edp @ Ei
        if ET.size and np.max(np.abs(ET @ Nx)) > 1e-8 * max(1.0, float(np.max(np.abs(ET)))):
            raise ValueError(f"{self.path}: the coordinates {self.independent} are not independent "
                             "(a loop fixes a combination of them)")
        return Nx, Edp

    def _full(self, q: np.ndarray) -> np.ndarray:
        """Full coordinates from nx values (as they are) or n independent ones (closed from the reference)."""
        q = np.asarray(q, dtype=float)
        if q.shape == (len(self.ind),) and len(self.ind) != self.nx:
            x, res = self.qpos_of(q)
            if res > 1e-10:
                raise ValueError(f"{self.path}: the loops do not close at {q} (residual {res:.2e})")
            return x
        if q.shape == (self.nx,):
            return q.copy()
        raise ValueError(f"q has shape {q.shape}: give {self.nx} full or {len(self.ind)} independent coordinates")

    def N(self, q: np.ndarray) -> np.ndarray:
        """∂qvel/∂q̇_i at q (full or independent coordinates), nv x n."""
        x = self._full(q)
        T = self._T(x)
        Nx: np.ndarray = self._N_of(self.rows(self.qpos(x))[0] @ T)[0]
        N: np.ndarray = T @ Nx
        return N

    def sigma_ratio(self, q: np.ndarray) -> float:
        """σ_min/σ_max of (ET)_d at q, σ_min its n_d-th singular value (0 at a singular pose)."""
        if not self.dep:
            return 1.0
        x = self._full(q)
        s = np.linalg.svd((self.rows(self.qpos(x))[0] @ self._T(x))[:, self.dep], compute_uv=False)
        if s.size < len(self.dep) or s[0] == 0:
            return 0.0
        return float(s[len(self.dep) - 1] / s[0])

    def projected(self, q: np.ndarray, qd: np.ndarray) -> Projected:
        """D, C q̇, g, passive and B at q (full coordinates, closed; or the independent ones, closed from the
        reference) and the independent rates qd."""
        m, d = self.m, self.d
        x = self._full(q)
        qpos = self.qpos(x)
        self._forward(qpos)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        c0 = d.qfrc_bias.copy()
        E, _, ids = self._rows_now()
        T = self._T(x)
        Nx, Edp = self._N_of(E @ T)
        N = T @ Nx
        xd = Nx @ np.asarray(qd, dtype=float)
        Tdxd = self._Tdot(x, xd)
        self._forward(qpos, T @ xd)
        a = T[:, self.dep] @ (-Edp @ (self._rates_now(ids) + E @ Tdxd)) + Tdxd
        A = np.zeros((m.nu, m.nv))
        if m.nu:
            mujoco.mju_sparse2dense(A, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        return Projected(qpos=qpos, x=x, N=N, D=N.T @ M @ N, Cqd=N.T @ (d.qfrc_bias - c0 + M @ a),
                         g=N.T @ c0, passive=N.T @ d.qfrc_passive, B=N.T @ A.T)

    def actuator_force(self, q: np.ndarray, qd: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        """MuJoCo's actuator force law (d.actuator_force, clamped as MuJoCo clamps) at q, qvel = N qd, ctrl."""
        x = self._full(q)
        N = self.N(x)
        self.d.ctrl[:] = ctrl
        self._forward(self.qpos(x), N @ np.asarray(qd, dtype=float))
        return np.array(self.d.actuator_force, dtype=float)


def within_range(ref: MujocoProjected, x: np.ndarray) -> bool:
    """Every limited hinge or slide inside its range at the full coordinates x."""
    m, qpos = ref.m, ref.qpos(x)
    for j in range(m.njnt):
        if m.jnt_limited[j] and int(m.jnt_type[j]) in _ONE_DOF:
            if not m.jnt_range[j, 0] <= qpos[m.jnt_qposadr[j]] <= m.jnt_range[j, 1]:
                return False
    return True


def continuation_points(ref: MujocoProjected, q_indep0: np.ndarray | None = None, n: int = 20,
                        step: float = 0.01, seed: int = 0, stride: int = 5, per_path: int = 5,
                        sv_floor: float = SV_FLOOR) -> list[np.ndarray]:
    """n closed full coordinates (qpos without charts) reached by continuation from the reference (plan A11).

    Each path starts at the reference (closed; q_indep0 sets its independent coordinates) and walks a random
    unit direction of the independent coordinates in steps of `step` (rad or m), closing the loops by Newton
    from the previous point. Every `stride` steps it records a point, up to `per_path` per path. A path stops
    at a joint limit, where Newton does not close (residual > 1e-10), or near a singular pose
    (ref.sigma_ratio < sv_floor); a new direction is then drawn.
    """
    rng = np.random.default_rng(seed)
    start, res = ref.qpos_of(ref.q_indep(ref.x_ref) if q_indep0 is None else q_indep0)
    if res > 1e-10 or ref.sigma_ratio(start) < sv_floor:
        raise ValueError(f"{ref.path}: the reference does not close (residual {res:.2e}) or is singular")
    pts: list[np.ndarray] = []
    for _ in range(50 * n):
        u = rng.standard_normal(len(ref.ind))
        u /= np.linalg.norm(u)
        x = start
        for k in range(1, stride * per_path + 1):
            nxt, res = ref.qpos_of(ref.q_indep(x) + step * u, guess=x)
            if res > 1e-10 or not within_range(ref, nxt) or ref.sigma_ratio(nxt) < sv_floor:
                break
            x = nxt
            if k % stride == 0:
                pts.append(x)
                if len(pts) == n:
                    return pts
    raise RuntimeError(f"{ref.path}: only {len(pts)} of {n} continuation points found")
