"""mujoco_spatial.py - the spatial built-ins `delta` and `stewart` in MuJoCo, a peer q̈ route (issue 13 §5).

Each mechanism is the MJCF that `ccgen export` writes (codegen/mjcf/exporter.py, docs/mjcf.md;
until issue 15 this module wrote its own by hand): one body per link of the mechanism file, hinge and
slide joints named after ccgen's coordinates (a universal joint as two hinges in one body), and the loops
closed by `connect` equalities between sites `<link>.<point>`, stiffened as bench/mujoco_rpdr.py's stiff
variant: solref "0.0002 1" (timestep 1e-4 s so that MuJoCo's safety clamp of 2 timesteps leaves it
alone), solimp "0.9999 0.9999 0.001" (0.9999 is MuJoCo's largest impedance), Newton solver to tolerance 1e-15.

- Delta: the arms' hinges θ_i (rotor inertia as armature), the forearms on universal joints at the
  elbows, the point-mass platform carried by three slides (x, y, z) through two massless frames.
- Stewart: per leg a universal joint at B_i, the cylinder, the piston on a slide (its coordinate the leg
  length); leg 1 carries the platform through three hinges and two massless frames; legs 2..6 close by
  connect (the hand-written model had the platform on a free joint and six connects).
MuJoCo refuses a moving body whose mass or any principal moment is ≤ 1e-15, so the export gives massless
frames 1e-12 kg and every zero principal moment (thin rods about their axis, the point-mass platform)
1e-12 kg m²; this changes q̈ by about 1e-9 relative, far under the soft constraints' error.

q̈ at (q, q̇, u): qpos from ccgen's generated σ at the numpy σ's independent coordinates, checked
against the numpy σ's platform pose (so both models sit at one configuration), qvel = ρ q̇ with ρ from
MuJoCo's own site Jacobians (mj_jacSite), u as qfrc_applied on the independent joints, then mj_forward;
q̈ is qacc on the independent joints. MuJoCo's equality constraints are soft (the impedance d < 1
regularises the constraint force by (1−d)/d of the constraint-space inertia), so q̈ agrees with a rigid
model only to about 1e-4 relative.

    .venv/bin/python bench/mujoco_spatial.py
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import numeric_spatial as ns  # noqa: E402

try:
    import mujoco
except ImportError as exc:  # pragma: no cover - depends on the environment
    mujoco = None
    MUJOCO_ERROR = f"MuJoCo is not importable ({exc}); install the bench extra: pip install -e '.[bench]'"
else:
    MUJOCO_ERROR = ""

STIFF = {"solref": "0.0002 1", "solimp": "0.9999 0.9999 0.001"}
TIMESTEP = 1e-4


def _numbers(text: str, default: tuple[float, ...]) -> list[float]:
    """A solref/solimp string as MuJoCo reads it: the given leading values, the rest default."""
    out = list(default)
    vals = [float(v) for v in text.split()]
    out[:len(vals)] = vals
    return out


def mjcf(name: str, solref=STIFF["solref"], solimp=STIFF["solimp"], tol=1e-15) -> str:
    """`ccgen export NAME`'s MJCF (codegen/mjcf/exporter.py) with this softness on every connect,
    the Newton solver to `tol` in at most 200 iterations, and timestep TIMESTEP."""
    from codegen.mjcf import exporter as mjcf_export
    from codegen.spec.mechanism import load
    spec = mjcf_export.to_spec(load(name))
    for eq in spec.equalities:
        eq.solref = _numbers(solref, (0.02, 1.0))
        eq.solimp = _numbers(solimp, (0.9, 0.95, 0.001, 0.5, 2.0))
    spec.option.tolerance = tol
    spec.option.iterations = 200
    spec.option.timestep = TIMESTEP
    return mjcf_export.spec_to_xml(spec)


def delta_mjcf(solref=STIFF["solref"], solimp=STIFF["solimp"], tol=1e-15) -> tuple[str, list]:
    """(the exported Delta's MJCF text, []): kept for callers of the hand-written version, whose frames
    the exported tree no longer needs."""
    return mjcf("delta", solref, solimp, tol), []


def stewart_mjcf(solref=STIFF["solref"], solimp=STIFF["solimp"], tol=1e-15) -> tuple[str, list]:
    """(the exported Stewart platform's MJCF text, []), as delta_mjcf."""
    return mjcf("stewart", solref, solimp, tol), []


class MjSpatial:
    """A compiled MuJoCo model of `delta` or `stewart` (the exported file) with its loops and independent joints."""

    def __init__(self, name: str, solref: str = STIFF["solref"], solimp: str = STIFF["solimp"],
                 tol: float = 1e-15):
        if mujoco is None:
            raise RuntimeError(MUJOCO_ERROR)
        from codegen import api
        self.name, self.n = name, 3 if name == "delta" else 6
        self.mech = api.load_mechanism(name)
        self.xml, self.frames = mjcf(name, solref, solimp, tol), []
        self.m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(self.m)
        self.model = api.build(self.mech)        # ccgen's σ places the passive joints (checked in set_config)
        self.qadr = np.array([int(self.m.joint(c).qposadr[0]) for c in self.mech.coordinates])
        self.indep = np.array([int(self.m.joint(c).dofadr[0]) for c in self.mech.independent])
        self.dep = np.array([k for k in range(self.m.nv) if k not in set(self.indep)])
        self.loops = [(self.m.site(str(lp.a)).id, self.m.site(str(lp.b)).id) for lp in self.mech.loops]
        self.platform = self.m.body("platform").id

    def set_config(self, sg: dict) -> None:
        """qpos from the numpy σ's independent coordinates (θ, or the leg lengths s): ccgen's generated σ
        gives the passive joints; the platform pose MuJoCo then computes must be the numpy σ's (1e-9 m,
        1e-9 in the rotation), else RuntimeError: the two σ assembled different branches."""
        q = np.asarray(sg["theta"] if self.name == "delta" else sg["s"], float)
        qp, st = self.model.sigma(q[None, :])
        if st[0] != 0:
            raise RuntimeError(f"{self.name}: ccgen's sigma refused q = {q.tolist()} (status {int(st[0])})")
        self.d.qpos[:] = 0.0
        self.d.qpos[self.qadr] = qp[0]
        self.d.qvel[:] = 0.0
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)
        pos = sg["P"] if self.name == "delta" else sg["pos"]
        off = float(np.abs(self.d.xpos[self.platform] - pos).max())
        if self.name == "stewart":
            off = max(off, float(np.abs(self.d.xmat[self.platform].reshape(3, 3) - sg["R"]).max()))
        if off > 1e-9:
            raise RuntimeError(f"{self.name}: ccgen's sigma and the numpy sigma place the platform {off:.1e} apart")

    def residual(self) -> float:
        """Worst |tip − platform site| by MuJoCo's kinematics (current), m."""
        x = self.d.site_xpos
        return max(float(np.linalg.norm(x[i] - x[j])) for i, j in self.loops)

    def platform_velocity(self) -> np.ndarray:
        """The platform frame origin's linear velocity in the world (m/s), at the current qpos, qvel."""
        mujoco.mj_comVel(self.m, self.d)
        res = np.zeros(6)
        mujoco.mj_objectVelocity(self.m, self.d, mujoco.mjtObj.mjOBJ_BODY, self.platform, res, 0)
        return res[3:]

    def rho(self) -> np.ndarray:
        """q̇' = ρ q̇ (nv × n) from the connect sites' Jacobians at the current configuration."""
        nv = self.m.nv
        rows = []
        for i, j in self.loops:
            ji, jj = np.zeros((3, nv)), np.zeros((3, nv))
            mujoco.mj_jacSite(self.m, self.d, ji, None, i)
            mujoco.mj_jacSite(self.m, self.d, jj, None, j)
            rows.append(ji - jj)
        Phi = np.vstack(rows)
        rho = np.zeros((nv, self.n))
        rho[self.indep] = np.eye(self.n)
        rho[self.dep] = -np.linalg.solve(Phi[:, self.dep], Phi[:, self.indep])
        return rho

    def set_state(self, sg: dict, qd, u) -> None:
        """The full state (qpos, qvel = ρ q̇, qfrc_applied = S u), ready for mj_forward."""
        self.set_config(sg)
        self.d.qvel[:] = self.rho() @ np.asarray(qd, float)
        self.d.qfrc_applied[:] = 0.0
        self.d.qfrc_applied[self.indep] = u

    def forward_only(self) -> np.ndarray:
        """mj_forward at the state already set (what the bench times): q̈ of the independent joints."""
        mujoco.mj_forward(self.m, self.d)
        return self.d.qacc[self.indep].copy()

    def forward(self, sg: dict, qd, u) -> np.ndarray:
        self.set_state(sg, qd, u)
        return self.forward_only()


def agreement(name: str, n_points: int = 50, seed: int = 13, **kw) -> dict:
    """Worst relative q̈ difference (to max|q̈| of each point) from the numpy model, and the median."""
    m, mj = ns.Spatial(name), MjSpatial(name, **kw)
    rng = np.random.default_rng(seed)
    rel, res = [], 0.0
    for _ in range(n_points):
        q, qd = m.random_q(rng), rng.normal(size=m.n)
        u = rng.normal(size=m.n) * (1.0 if m.n == 3 else 50.0)
        sg = m.sigma(q)
        ref = m.forward(q, qd, u)
        got = mj.forward(sg, qd, u)
        res = max(res, mj.residual())
        rel.append(np.max(np.abs(got - ref)) / np.max(np.abs(ref)))
    return {"worst": float(max(rel)), "median": float(np.median(rel)), "residual_m": res}


def main() -> int:
    if mujoco is None:
        print(f"mujoco_spatial.py: {MUJOCO_ERROR}", file=sys.stderr)
        return 2
    print(f"MuJoCo {mujoco.__version__}; q̈ against tests/numeric_spatial.py at 50 points")
    for name in ("delta", "stewart"):
        for label, kw in (("default", {"solref": "0.02 1", "solimp": "0.9 0.95 0.001 0.5 2"}), ("stiff", {})):
            a = agreement(name, **kw)
            mj = MjSpatial(name, **kw)
            t0 = time.perf_counter()
            for _ in range(2000):
                mujoco.mj_forward(mj.m, mj.d)
            us = (time.perf_counter() - t0) / 2000 * 1e6
            print(f"{name:8s} {label:8s} worst {a['worst']:.2e}  median {a['median']:.2e}  "
                  f"loop residual {a['residual_m']:.1e} m  mj_forward {us:.1f} µs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
