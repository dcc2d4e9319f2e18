"""mujoco_rpdr.py - the RPDR paper experiment in MuJoCo, as an independent baseline.

The Rice Planar Delta Robot (a planar five-bar) in MuJoCo is the file `ccgen export rpdr` writes
(codegen/mjcf/exporter.py, docs/mjcf.md; until issue 15 this module wrote its own MJCF by hand):
two open hinge chains, (q1, q3) from joint 1 at the origin and (q2, q4) from joint 2 at (c, 0), whose tips
E and F (sites `link3.tip`, `link4.tip`) are pinned together by a `connect` equality (site semantics).
Parameters are those of the RPDR model sheet (section 4; codegen/mechanisms/rpdr.toml); the experiment is
its section 5 (experiments/paper_ideal.toml): PD plus simple gravity compensation at 1 kHz with a
zero-order hold, 2 s, exact velocity, no friction. Each variant sets the equality's solref/solimp (None:
MuJoCo's defaults), the timestep and the integrator on the exported MjSpec; the rest (Newton solver,
tolerance 1e-12, contacts off) is the export's.

Conventions (the export's). The mechanism plane (x, y), gravity along -y, is MuJoCo's (x, z)
plane, gravity along -z. Every hinge axis is its body's z, which is MuJoCo's -y: a rotation by +q about
-y takes the x axis to (cos q, 0, sin q), so MuJoCo's joint angles are exactly the
sheet's angles: q1, q2 absolute from the x axis, q3, q4 relative to links 1, 2.

g(q_d), the constant of the control law, is computed by MuJoCo itself: qfrc_bias
at rest at the assembled goal configuration sigma(q_d) (gravity only, since
qvel = 0) projected through the constraint, g = rho^T qfrc_bias, where
rho = [I; -J_p^-1 J_a] comes from the site Jacobians of E and F (mj_jacSite).
A second route, central differences of MuJoCo's potential energy (mj_energyPos)
along sigma(q), is computed as a check. The passive angles come from this module's own closed form
(`sigma`), not from ccgen.

Runs in the project's venv (it imports codegen for the exported model):

    .venv/bin/python bench/mujoco_rpdr.py [--compare tests/data/rpdr_paper_ideal.csv]
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

try:
    import mujoco
except ImportError as exc:  # pragma: no cover - depends on the environment
    print(f"mujoco_rpdr.py: MuJoCo is not importable ({exc}); pip install -e . (mujoco==3.17.0 is a core "
          "dependency)", file=sys.stderr)
    sys.exit(2)

# --- parameters: model sheet section 4 ----------------------------------------------------------
M = (0.2451, 0.2352, 0.2611, 0.2611)          # kg, links 1..4
A = (0.2794, 0.2794, 0.3048, 0.3048)          # m, lengths a_i
LC = (0.1466, 0.1410, 0.1581, 0.1467)         # m, joint to centre of mass along the link
INERTIA = (2.779e-3, 2.607e-3, 3.476e-3, 3.476e-3)  # kg m^2 about the COM, normal to the plane
I_MOTOR = 3.3263e-3                           # kg m^2, armature of joints 1 and 2
C_BASE = 0.3048                               # m, joint 2 at (c, 0)
GRAVITY = 9.81

# --- the experiment: sheet section 5, experiments/paper_ideal.toml -------------------------------
Q0_DEG = (-26.0, 122.0)
QD_DEG = (30.0, 180.0)
KP = np.array([10.0, 10.0])
KV = np.array([0.65, 0.6])
RATE_HZ = 1000.0
STEP_S = 1e-4


def sigma(q1: float, q2: float, mode: int = +1) -> tuple[float, float]:
    """Closed-form passive angles (q3, q4) of the sheet's section 3; mode +1 is the default
    assembly mode (sin(theta3 - theta4) > 0), -1 the mirror one."""
    a1, a2, a3, a4 = A
    lam = C_BASE + a2 * math.cos(q2) - a1 * math.cos(q1)
    mu = a2 * math.sin(q2) - a1 * math.sin(q1)
    aa, bb = 2 * a4 * lam, 2 * a4 * mu
    cc = a3 * a3 - a4 * a4 - lam * lam - mu * mu
    r = math.hypot(aa, bb)
    if r == 0.0 or abs(cc) > r:
        raise ValueError(f"q = ({q1}, {q2}) cannot be assembled")
    th4 = math.atan2(bb, aa) - mode * math.acos(cc / r)
    th3 = math.atan2(mu + a4 * math.sin(th4), lam + a4 * math.cos(th4))

    def wrap(x: float) -> float:
        return math.pi - (math.pi - x) % (2 * math.pi)

    return wrap(th3 - q1), wrap(th4 - q2)


# MuJoCo's own default softness of an equality, what the "default" variant runs with
MJ_DEFAULT_SOLREF = (0.02, 1.0)
MJ_DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
JOINTS = ("q1", "q2", "q3", "q4")           # the exported joints: ccgen's coordinate names
SITES = ("link3.tip", "link4.tip")          # E and F: the connect equality's sites, named <link>.<point>


def _numbers(text: str | None, default: tuple[float, ...]) -> list[float]:
    """A solref/solimp string as MuJoCo reads it: the given leading values, the rest default."""
    out = list(default)
    if text is not None:
        vals = [float(v) for v in text.split()]
        out[:len(vals)] = vals
    return out


def mjcf(eq_solref: str | None = None, eq_solimp: str | None = None,
         timestep: float = STEP_S, integrator: str = "RK4") -> str:
    """The MJCF text of the RPDR: `ccgen export rpdr`'s file (codegen.mjcf.exporter, keyframe at the
    paper's start q0), with this run's constraint softness (None: MuJoCo's defaults), timestep and integrator."""
    from codegen.mjcf import exporter as mjcf_export
    from codegen.spec.mechanism import load
    q1, q2 = np.radians(Q0_DEG)
    spec = mjcf_export.to_spec(load("rpdr"), (q1, q2, *sigma(q1, q2)))
    for eq in spec.equalities:
        eq.solref = _numbers(eq_solref, MJ_DEFAULT_SOLREF)
        eq.solimp = _numbers(eq_solimp, MJ_DEFAULT_SOLIMP)
    spec.option.timestep = timestep
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    return mjcf_export.spec_to_xml(spec)


class Rpdr:
    """A compiled model with the index bookkeeping."""

    def __init__(self, eq_solref: str | None = None, eq_solimp: str | None = None,
                 timestep: float = STEP_S, integrator: str = "RK4"):
        self.xml = mjcf(eq_solref, eq_solimp, timestep, integrator)
        self.m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(self.m)
        jnt = {n: self.m.joint(n) for n in JOINTS}
        self.qadr = np.array([int(jnt[n].qposadr[0]) for n in JOINTS])
        self.vadr = np.array([int(jnt[n].dofadr[0]) for n in JOINTS])
        self.site_e = self.m.site(SITES[0]).id
        self.site_f = self.m.site(SITES[1]).id
        # the motors of q1, q2 are ctrl[0], ctrl[1] (the export adds them in link order); the loop relies on it
        if [self.m.actuator(n).id for n in JOINTS[:2]] != [0, 1] or self.m.nu != 2:
            raise RuntimeError("the exported RPDR's motors are not (q1, q2) in that order")

    def set_state(self, q: tuple[float, float], qdot=(0.0, 0.0), mode: int = +1) -> None:
        """Assemble the passive joints by sigma, and the passive velocities by rho."""
        mujoco.mj_resetData(self.m, self.d)
        q3, q4 = sigma(q[0], q[1], mode)
        self.d.qpos[self.qadr] = (q[0], q[1], q3, q4)
        self.d.qvel[:] = 0.0
        mujoco.mj_forward(self.m, self.d)
        if any(qdot):
            rho = self.rho()
            self.d.qvel[self.vadr] = rho @ np.asarray(qdot, dtype=float)
            mujoco.mj_forward(self.m, self.d)

    def rho(self) -> np.ndarray:
        """q̇' = rho q̇ in the order (q1, q2, q3, q4), from the site Jacobians at the current qpos
        (kinematics must be current). Only the in-plane rows x and z of E - F are used."""
        nv = self.m.nv
        je, jf = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(self.m, self.d, je, None, self.site_e)
        mujoco.mj_jacSite(self.m, self.d, jf, None, self.site_f)
        jphi = (je - jf)[[0, 2]][:, self.vadr]       # 2 x 4, columns (q1, q2, q3, q4)
        ja, jp = jphi[:, :2], jphi[:, 2:]
        return np.vstack([np.eye(2), -np.linalg.solve(jp, ja)])

    def gravity_reduced(self, q: tuple[float, float], mode: int = +1) -> np.ndarray:
        """g(q) = rho^T qfrc_bias at rest at sigma(q): MuJoCo's own gravity forces, projected."""
        self.set_state(q, (0.0, 0.0), mode)
        bias = self.d.qfrc_bias[self.vadr].copy()     # qvel = 0: gravity only
        return self.rho().T @ bias

    def gravity_fd(self, q: tuple[float, float], h: float = 1e-6, mode: int = +1) -> np.ndarray:
        """Check: central differences of MuJoCo's potential energy along the constrained motion."""
        saved = self.m.opt.enableflags
        self.m.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        try:
            def pot(qq):
                self.set_state(qq, (0.0, 0.0), mode)
                mujoco.mj_energyPos(self.m, self.d)
                return float(self.d.energy[0])
            g = np.zeros(2)
            for i in range(2):
                e = np.zeros(2)
                e[i] = h
                g[i] = (pot(np.add(q, e)) - pot(np.subtract(q, e))) / (2 * h)
        finally:
            self.m.opt.enableflags = saved
        return g


def settling_time(t: np.ndarray, q: np.ndarray, qd: np.ndarray, tol: float) -> float:
    """The first time after which every joint stays within tol of the goal (nan if never)."""
    inside = np.all(np.abs(q - qd) <= tol, axis=1)
    if not inside[-1]:
        return float("nan")
    outside = np.nonzero(~inside)[0]
    return float(t[0] if outside.size == 0 else t[outside[-1] + 1])


def _loop(r: Rpdr, n_ctrl: int, substeps: int, qd: np.ndarray, g_qd: np.ndarray,
          log_q: np.ndarray, log_qdot: np.ndarray, log_u: np.ndarray, log_res: np.ndarray | None) -> float:
    """The control loop; returns its wall time. Logs q, q̇, u at each control instant and, when
    log_res is given, the E-F distance at the start of every substep (mj_step computes the
    kinematics of the state it starts from, so this costs no extra evaluation)."""
    m, d = r.m, r.d
    qa, va = r.qadr[:2], r.vadr[:2]
    se, sf = r.site_e, r.site_f
    step = mujoco.mj_step
    sx = d.site_xpos
    ctrl = d.ctrl
    t0 = time.perf_counter()
    k = 0
    for i in range(n_ctrl):
        q = d.qpos[qa]
        qdot = d.qvel[va]
        u = -KP * (q - qd) - KV * qdot + g_qd
        ctrl[:] = u
        log_q[i] = q
        log_qdot[i] = qdot
        log_u[i] = u
        if log_res is None:
            for _ in range(substeps):
                step(m, d)
        else:
            for _ in range(substeps):
                step(m, d)
                log_res[k] = sx[se] - sx[sf]
                k += 1
    wall = time.perf_counter() - t0
    log_q[n_ctrl] = d.qpos[qa]
    log_qdot[n_ctrl] = d.qvel[va]
    log_u[n_ctrl] = -KP * (log_q[n_ctrl] - qd) - KV * log_qdot[n_ctrl] + g_qd
    return wall


def run(duration_s: float = 2.0, substeps: int = 10, eq_solref: str | None = None,
        eq_solimp: str | None = None, repeats: int = 5, residual_every_substep: bool = True,
        integrator: str = "RK4") -> dict:
    """The paper experiment. The control period is 1/RATE_HZ; the MuJoCo timestep is
    control period / substeps (1e-4 s for the default 10). wall_s is the median over `repeats`
    runs of the loop alone (model compilation, g(q_d) and initial assembly excluded)."""
    dt = 1.0 / RATE_HZ / substeps
    r = Rpdr(eq_solref, eq_solimp, timestep=dt, integrator=integrator)
    q0, qd = np.radians(Q0_DEG), np.radians(QD_DEG)
    g_qd = r.gravity_reduced(tuple(qd))
    g_fd = r.gravity_fd(tuple(qd))
    n_ctrl = int(round(duration_s * RATE_HZ))
    t = np.arange(n_ctrl + 1) / RATE_HZ
    walls = []
    for _ in range(max(1, repeats)):
        log_q, log_qdot, log_u = np.zeros((n_ctrl + 1, 2)), np.zeros((n_ctrl + 1, 2)), np.zeros((n_ctrl + 1, 2))
        log_res = np.zeros((n_ctrl * substeps, 3)) if residual_every_substep else None
        r.set_state(tuple(q0))
        res0 = r.d.site_xpos[r.site_e] - r.d.site_xpos[r.site_f]
        walls.append(_loop(r, n_ctrl, substeps, qd, g_qd, log_q, log_qdot, log_u, log_res))
    mujoco.mj_kinematics(r.m, r.d)                  # the final state's tips
    res_end = r.d.site_xpos[r.site_e] - r.d.site_xpos[r.site_f]
    if log_res is None:                             # fall back to the control instants only
        log_res = np.zeros((0, 3))
    dist = np.linalg.norm(np.vstack([res0, log_res, res_end]), axis=1)
    # passive joints at the end, against sigma of the final actuated angles
    q_end = log_q[-1]
    q34 = r.d.qpos[r.qadr[2:]]
    q34_sigma = np.array(sigma(*q_end))
    dq34 = (q34 - q34_sigma + np.pi) % (2 * np.pi) - np.pi
    return {
        "mujoco_version": mujoco.__version__,
        "integrator": integrator,
        "timestep_s": dt,
        "substeps": substeps,
        "eq_solref": eq_solref if eq_solref is not None else "default (0.02 1)",
        "eq_solimp": eq_solimp if eq_solimp is not None else "default (0.9 0.95 0.001 0.5 2)",
        "wall_s": float(np.median(walls)),
        "wall_all_s": [float(w) for w in walls],
        "residual_max_m": float(dist.max()),
        "residual_final_m": float(dist[-1]),
        "residual_samples": int(dist.size),
        "passive_vs_sigma_final_rad": dq34.tolist(),
        "g_qd": g_qd.tolist(),
        "g_qd_fd": g_fd.tolist(),
        "t": t,
        "q": log_q,
        "qdot": log_qdot,
        "u": log_u,
        "q_final_deg": np.degrees(q_end).tolist(),
        "settling_1deg_s": settling_time(t, log_q, qd, math.radians(1.0)),
    }


def compare(result: dict, csv_path: str) -> dict:
    """Max deviation from a reference trajectory CSV with columns t,q1,q2,qd1,qd2,u1,u2."""
    ref = np.genfromtxt(csv_path, delimiter=",", names=True)
    tr = ref["t"]
    qr = np.column_stack([ref["q1"], ref["q2"]])
    ur = np.column_stack([ref["u1"], ref["u2"]])
    n = min(len(tr), len(result["t"]))
    if not np.allclose(tr[:n], result["t"][:n], atol=1e-9):
        raise ValueError(f"{csv_path}: time grid differs")
    return {"max_dq_rad": float(np.abs(result["q"][:n] - qr[:n]).max()),
            "max_du_Nm": float(np.abs(result["u"][:n] - ur[:n]).max()),
            "samples": n}


def summary(res: dict, ref: dict | None = None) -> str:
    lines = [
        f"  solref {res['eq_solref']}, solimp {res['eq_solimp']}",
        f"  wall time (median of {len(res['wall_all_s'])}): {res['wall_s'] * 1e3:.1f} ms "
        f"for {res['t'][-1]:.1f} s simulated ({res['t'][-1] / res['wall_s']:.1f}x real time)",
        f"  loop-closure residual |E-F|: max {res['residual_max_m']:.3e} m, final {res['residual_final_m']:.3e} m"
        f" ({res['residual_samples']} samples)",
        f"  final q = ({res['q_final_deg'][0]:.4f}, {res['q_final_deg'][1]:.4f}) deg; "
        f"settling to 1 deg: {res['settling_1deg_s']:.3f} s",
        f"  passive joints minus sigma(q) at the end: {res['passive_vs_sigma_final_rad'][0]:.2e}, "
        f"{res['passive_vs_sigma_final_rad'][1]:.2e} rad",
    ]
    if ref is not None:
        lines.append(f"  vs reference: max |q - q_ref| = {ref['max_dq_rad']:.3e} rad, "
                     f"max |u - u_ref| = {ref['max_du_Nm']:.3e} N m ({ref['samples']} samples)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--substeps", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--compare", metavar="CSV", help="reference trajectory, e.g. tests/data/rpdr_paper_ideal.csv")
    ap.add_argument("--no-variants", action="store_true", help="only the default constraint softness")
    args = ap.parse_args(argv)

    print(f"MuJoCo {mujoco.__version__}; RPDR, RK4, control {RATE_HZ:.0f} Hz ZOH, {args.substeps} substeps")
    r = Rpdr()
    q0 = np.radians(Q0_DEG)
    print("sigma(q0) = ({:.4f}, {:.4f}) deg".format(*np.degrees(sigma(*q0))))
    r.set_state(tuple(q0))
    e = r.d.site_xpos[r.site_e]
    print(f"end-effector at q0: x = {e[0]:.4f} m, y = {e[2]:.4f} m")
    qd = tuple(np.radians(QD_DEG))
    print("g(q_d), rho^T qfrc_bias: ({:.10f}, {:.10f}) N m".format(*r.gravity_reduced(qd)))
    print("g(q_d), FD of mj_energyPos: ({:.10f}, {:.10f}) N m".format(*r.gravity_fd(qd)))

    variants = [("default", None, None)]
    if not args.no_variants:
        variants += [("stiff solref", "0.0002 1", None),
                     ("stiff solimp", None, "0.9999 0.9999 0.001"),
                     ("both", "0.0002 1", "0.9999 0.9999 0.001"),
                     # timeconst 0.0002 s is MuJoCo's floor of 2 timesteps, where RK4 resolves the
                     # constraint's own fast dynamics poorly; about 10 timesteps is far more accurate
                     ("tuned", "0.001 1", "0.9999 0.9999 0.001")]
    for name, sref, simp in variants:
        res = run(args.duration, args.substeps, sref, simp, repeats=args.repeats)
        ref = compare(res, args.compare) if args.compare else None
        print(f"[{name}]")
        print(summary(res, ref))
    return 0


if __name__ == "__main__":
    sys.exit(main())
