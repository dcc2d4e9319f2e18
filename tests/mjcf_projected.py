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

Closure: Gauss-Newton on the dependent dofs, δv_d = −E_d⁺ φ, applied by mj_integratePos (so a dependent ball
joint moves on its quaternion), the independent qpos held.

fix_base=True builds the model through mujoco.MjSpec: every free joint is deleted and its body placed at the
free joint's pose in the keyframe (or its qpos0 pose, which is the body's own pos/quat), the key's qpos and qvel
losing those entries. The base is then welded to the world: a floating base is not modelled.

Ball joints can be compiled, closed and given rows, but N needs a chart (3 angles and their rate map to the
ball's local angular velocity), which is ccgen's choice; until it is made, projected() raises NotImplementedError.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

RANK_RTOL = 1e-9    # a singular value below RANK_RTOL x the largest is zero: closed rows are exact to ~1e-16
CLOSE_TOL = 1e-13   # m (or rad): Newton stops when max |φ| is below this (1e3 x rounding of link-sized sums)
SV_FLOOR = 1e-3     # continuation stops where σ_min(E_d)/σ_max(E_d) falls below this (N's error grows as 1/σ)

_J = mujoco.mjtJoint
_ONE_DOF = (int(_J.mjJNT_HINGE), int(_J.mjJNT_SLIDE))
_EQ_KINDS = (int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_JOINT))


@dataclass(frozen=True)
class Projected:
    """The projected model at one closed configuration (see the module docstring for the formulas)."""
    qpos: np.ndarray      # the configuration used (nq)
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


class MujocoProjected:
    """MuJoCo's dynamics of an MJCF file projected onto the named independent joints (hinges or slides)."""

    def __init__(self, path: Path | str, independent: list[str], keyframe: str | None = None,
                 fix_base: bool = False, rank_rtol: float = RANK_RTOL) -> None:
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
        free = [self.joint_name(j) for j in range(m.njnt) if int(m.jnt_type[j]) == int(_J.mjJNT_FREE)]
        if free:
            raise NotImplementedError(f"{self.path}: free joint {free[0]!r}: pass fix_base=True")
        self.balls = [self.joint_name(j) for j in range(m.njnt) if int(m.jnt_type[j]) == int(_J.mjJNT_BALL)]
        self.independent = list(independent)
        self.jnt = [self._joint(name) for name in independent]
        self.qadr = [int(m.jnt_qposadr[j]) for j in self.jnt]
        self.ind = [int(m.jnt_dofadr[j]) for j in self.jnt]
        self.dep = [k for k in range(m.nv) if k not in self.ind]
        if keyframe is None:
            self.qpos_ref = m.qpos0.copy()
        else:
            k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, keyframe)
            if k < 0:
                raise ValueError(f"{self.path}: no keyframe {keyframe!r}")
            self.qpos_ref = m.key_qpos[k].copy()

    # ----- names and small helpers -----
    def joint_name(self, j: int) -> str:
        return mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j}"

    def dof_name(self, k: int) -> str:
        return self.joint_name(int(self.m.dof_jntid[k]))

    def _joint(self, name: str) -> int:
        j = mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j < 0:
            raise ValueError(f"{self.path}: no joint {name!r}")
        if int(self.m.jnt_type[j]) not in _ONE_DOF:
            raise NotImplementedError(f"{self.path}: independent joint {name!r} is a "
                                      f"{_J(self.m.jnt_type[j]).name}; only hinges and slides can be named")
        return int(j)

    def q_indep(self, qpos: np.ndarray) -> np.ndarray:
        """The independent coordinates' values in qpos."""
        return np.asarray(qpos, dtype=float)[self.qadr].copy()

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
    def close(self, qpos: np.ndarray, max_iter: int = 50) -> tuple[np.ndarray, float]:
        """qpos with the loops closed by Gauss-Newton on the dependent dofs, and the closure residual max |φ|."""
        q = np.array(qpos, dtype=float)
        res = np.inf
        for _ in range(max_iter):
            E, phi = self.rows(q)
            res = float(np.max(np.abs(phi))) if phi.size else 0.0
            if res < CLOSE_TOL:
                break
            v = np.zeros(self.m.nv)
            v[self.dep] = -self._pinv(E[:, self.dep])[0] @ phi
            mujoco.mj_integratePos(self.m, q, v, 1.0)
        return q, res

    def qpos_of(self, q_indep: np.ndarray, guess: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """The closed qpos with the independent coordinates at q_indep, from guess (default the reference)."""
        q = np.array(self.qpos_ref if guess is None else guess, dtype=float)
        q[self.qadr] = q_indep
        return self.close(q)

    # ----- projection -----
    def _N_of(self, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """N and E_d⁺ from E (see the module docstring); checks that N is well defined."""
        if self.balls:
            raise NotImplementedError(f"{self.path}: ball joint {self.balls[0]!r}: N needs a chart for its three "
                                      "coordinates (angles -> quaternion, angle rates -> local angular velocity)")
        Ed, Ei = E[:, self.dep], E[:, self.ind]
        Edp, s = self._pinv(Ed)
        rank = int(np.sum(s > self.rank_rtol * s[0])) if s.size and s[0] > 0 else 0
        if rank < len(self.dep):
            null = np.linalg.svd(Ed)[2][-1] if Ed.size else np.ones(len(self.dep))
            free = [self.dof_name(self.dep[k]) for k in np.argsort(-np.abs(null))[:2]]
            raise ValueError(f"{self.path}: the dependent joints have {len(self.dep) - rank} free direction(s), "
                             f"chiefly {free}: name more independent joints (or the pose is singular)")
        N = np.zeros((self.m.nv, len(self.ind)))
        N[self.ind] = np.eye(len(self.ind))
        N[self.dep] = -Edp @ Ei
        if E.size and np.max(np.abs(E @ N)) > 1e-8 * max(1.0, float(np.max(np.abs(E)))):
            raise ValueError(f"{self.path}: the independent joints {self.independent} are not independent "
                             "(a loop fixes a combination of them)")
        return N, Edp

    def N(self, qpos: np.ndarray) -> np.ndarray:
        """∂qvel/∂q̇_i at qpos (nv x n)."""
        return self._N_of(self.rows(qpos)[0])[0]

    def sigma_ratio(self, qpos: np.ndarray) -> float:
        """σ_min(E_d)/σ_max(E_d) at qpos, σ_min the n_d-th singular value (0 at a singular pose)."""
        if not self.dep:
            return 1.0
        s = np.linalg.svd(self.rows(qpos)[0][:, self.dep], compute_uv=False)
        if s.size < len(self.dep) or s[0] == 0:
            return 0.0
        return float(s[len(self.dep) - 1] / s[0])

    def projected(self, q: np.ndarray, qd: np.ndarray) -> Projected:
        """D, C q̇, g, passive and B at q (nq values: a closed qpos; n values: the independent coordinates,
        closed from the reference) and independent rates qd."""
        q = np.asarray(q, dtype=float)
        if q.shape == (self.m.nq,):
            qpos = q.copy()
        elif q.shape == (len(self.ind),):
            qpos, res = self.qpos_of(q)
            if res > 1e-10:
                raise ValueError(f"{self.path}: the loops do not close at {q} (residual {res:.2e})")
        else:
            raise ValueError(f"q has shape {q.shape}: give {self.m.nq} qpos or {len(self.ind)} independent values")
        m, d = self.m, self.d
        self._forward(qpos)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        c0 = d.qfrc_bias.copy()
        E, _, ids = self._rows_now()
        N, Edp = self._N_of(E)
        v = N @ np.asarray(qd, dtype=float)
        self._forward(qpos, v)
        a = np.zeros(m.nv)
        a[self.dep] = -Edp @ self._rates_now(ids)
        A = np.zeros((m.nu, m.nv))
        if m.nu:
            mujoco.mju_sparse2dense(A, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
        return Projected(qpos=qpos, N=N, D=N.T @ M @ N, Cqd=N.T @ (d.qfrc_bias - c0 + M @ a), g=N.T @ c0,
                         passive=N.T @ d.qfrc_passive, B=N.T @ A.T)

    def actuator_force(self, qpos: np.ndarray, qd: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        """MuJoCo's actuator force law (d.actuator_force, clamped as MuJoCo clamps) at qpos, qvel = N qd, ctrl."""
        N = self.N(qpos)
        self.d.ctrl[:] = ctrl
        self._forward(qpos, N @ np.asarray(qd, dtype=float))
        return self.d.actuator_force.copy()


def within_range(ref: MujocoProjected, qpos: np.ndarray) -> bool:
    """Every limited hinge or slide inside its range at qpos."""
    m = ref.m
    for j in range(m.njnt):
        if m.jnt_limited[j] and int(m.jnt_type[j]) in _ONE_DOF:
            x = qpos[m.jnt_qposadr[j]]
            if not m.jnt_range[j, 0] <= x <= m.jnt_range[j, 1]:
                return False
    return True


def continuation_points(ref: MujocoProjected, q_indep0: np.ndarray | None = None, n: int = 20,
                        step: float = 0.01, seed: int = 0, stride: int = 5, per_path: int = 5,
                        sv_floor: float = SV_FLOOR) -> list[np.ndarray]:
    """n closed qpos reached by continuation from the reference (plan ambiguity A11).

    Each path starts at the reference (closed; q_indep0 sets its independent coordinates) and walks a random
    unit direction of the independent coordinates in steps of `step` (rad or m), closing the loops by Newton
    from the previous point. Every `stride` steps it records a point, up to `per_path` per path. A path stops
    at a joint limit, where Newton does not close (residual > 1e-10), or near a singular pose
    (ref.sigma_ratio < sv_floor); a new direction is then drawn.
    """
    rng = np.random.default_rng(seed)
    start, res = ref.qpos_of(ref.q_indep(ref.qpos_ref) if q_indep0 is None else q_indep0)
    if res > 1e-10 or ref.sigma_ratio(start) < sv_floor:
        raise ValueError(f"{ref.path}: the reference does not close (residual {res:.2e}) or is singular")
    pts: list[np.ndarray] = []
    for _ in range(50 * n):
        u = rng.standard_normal(len(ref.ind))
        u /= np.linalg.norm(u)
        q, taken = start, 0
        for k in range(1, stride * per_path + 1):
            nxt, res = ref.qpos_of(ref.q_indep(q) + step * u, guess=q)
            if res > 1e-10 or not within_range(ref, nxt) or ref.sigma_ratio(nxt) < sv_floor:
                break
            q = nxt
            if k % stride == 0:
                pts.append(q)
                taken += 1
                if len(pts) == n:
                    return pts
    raise RuntimeError(f"{ref.path}: only {len(pts)} of {n} continuation points found")
