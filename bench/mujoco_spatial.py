"""mujoco_spatial.py - the spatial built-ins `delta` and `stewart` in MuJoCo, a peer q̈ route (issue 13 §5).

Each mechanism is an MJCF model written from the issue's description (parameters read from
tests/numeric_spatial.py's DELTA / STEWART), its loops closed by `connect` equalities (site
semantics), stiffened as bench/mujoco_rpdr.py's stiff variant: solref "0.0002 1" (timestep 1e-4 s
so that MuJoCo's safety clamp of 2 timesteps leaves it alone), solimp "0.9999 0.9999 0.001" (0.9999
is MuJoCo's largest impedance), Newton solver to tolerance 1e-15.

- Delta: the platform on three slide joints; arm i a hinge about t_i at A_i (rotor inertia as the
  hinge's armature), the forearm on a universal joint at the elbow (one body with two hinges, y
  then z of a frame whose x is the forearm at q = 0); connect: forearm tip = platform site C_i.
- Stewart: the platform on a free joint; leg i a universal joint at B_i (two hinges, frame x along
  the leg at home), the cylinder in that body, the piston a child body on a slide joint along x
  (its coordinate the leg length); connect: piston tip = platform site i.
Thin rods have no moment about their own axis, but MuJoCo refuses a principal moment ≤ 1e-15, so
they get EPS_I = 1e-12 kg m² (diaginertia ε I I): a rod on a universal joint does spin about its
own axis, and this ε changes q̈ by about ε / (m L²/12) ≈ 1e-9 relative, far under the soft
constraints' error. The Delta's point-mass platform, which only translates, gets 1e-9 kg m² that
no motion excites.

q̈ at (q, q̇, u): qpos from the σ of tests/numeric_spatial.py (universal angles from the rods'
directions), qvel = ρ q̇ with ρ from MuJoCo's own site Jacobians (mj_jacSite), u as qfrc_applied
on the independent joints, then mj_forward; q̈ is qacc on the independent joints. MuJoCo's
equality constraints are soft (the impedance d < 1 regularises the constraint force by (1−d)/d
of the constraint-space inertia), so q̈ agrees with a rigid model only to about 1e-4 relative.

    .venv/bin/pip install -e '.[dev,bench]' && .venv/bin/python bench/mujoco_spatial.py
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

EPS_I = 1e-12   # kg m², a thin rod's moment about its own axis (MuJoCo requires every one > 1e-15)
STIFF = {"solref": "0.0002 1", "solimp": "0.9999 0.9999 0.001"}
TIMESTEP = 1e-4


def _f(x) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(x))


def _quat(R) -> str:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, float).ravel())
    return _f(q)


def _frame(x_axis, y_hint) -> np.ndarray:
    """Rotation with x column along x_axis, y column y_hint orthogonalised."""
    x = x_axis / np.linalg.norm(x_axis)
    y = y_hint - x * (x @ y_hint)
    y = y / np.linalg.norm(y)
    return np.stack([x, y, np.cross(x, y)], axis=1)


def _ry(a) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _universal(Rw, d) -> tuple[float, float]:
    """Angles (a, b) of hinges y then z in frame Rw that point its x axis along d: Ry(a) Rz(b) e_x."""
    f = Rw.T @ (d / np.linalg.norm(d))
    return float(np.arctan2(-f[2], f[0])), float(np.arcsin(np.clip(f[1], -1.0, 1.0)))


def _rod(m, L, start=0.0) -> str:
    i = m * L * L / 12
    return f'<inertial pos="{start + L / 2!r} 0 0" mass="{m!r}" diaginertia="{EPS_I!r} {i!r} {i!r}"/>'


def _header(name, solref, solimp, tol) -> tuple[str, str]:
    head = f"""<mujoco model="{name}">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{TIMESTEP!r}" gravity="0 0 {-ns.G0!r}" solver="Newton" tolerance="{tol!r}" iterations="200">
    <flag contact="disable"/>
  </option>
  <default><joint damping="0" frictionloss="0" limited="false"/>
    <equality solref="{solref}" solimp="{solimp}"/></default>
  <worldbody>"""
    return head, "  </worldbody>\n  <equality>"


def delta_mjcf(solref=STIFF["solref"], solimp=STIFF["solimp"], tol=1e-15) -> tuple[str, list]:
    """(MJCF text, the arms' universal base frames R_i Ru_i as (R_i, Ru_i))."""
    p = ns.DELTA
    A, u, t = ns.delta_geometry(p)
    ez = np.array([0.0, 0.0, 1.0])
    home = ns.delta_sigma(np.zeros(3), p)
    head, mid = _header("delta", solref, solimp, tol)
    sites = "".join(f'<site name="pc{i}" pos="{_f(p["r_p"] * u[i])}"/>' for i in range(3))
    body = [f"""    <body name="platform">
      <joint name="px" type="slide" axis="1 0 0"/><joint name="py" type="slide" axis="0 1 0"/>
      <joint name="pz" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{p['m_p']!r}" diaginertia="1e-9 1e-9 1e-9"/>{sites}
    </body>"""]
    frames = []
    for i in range(3):
        Ri = np.stack([u[i], t[i], ez], axis=1)
        Ru = _frame(Ri.T @ (home["C"][i] - home["B"][i]), np.array([0.0, 1.0, 0.0]))
        frames.append((Ri, Ru))
        body.append(f"""    <body name="arm{i}" pos="{_f(A[i])}" quat="{_quat(Ri)}">
      <joint name="arm{i}" type="hinge" axis="0 1 0" armature="{p['J_m']!r}"/>{_rod(p['m_a'], p['L_a'])}
      <body name="fore{i}" pos="{p['L_a']!r} 0 0" quat="{_quat(Ru)}">
        <joint name="cross{i}" type="hinge" axis="0 1 0"/><joint name="fore{i}" type="hinge" axis="0 0 1"/>
        {_rod(p['m_f'], p['L_f'])}<site name="tip{i}" pos="{p['L_f']!r} 0 0"/>
      </body>
    </body>""")
    eq = "".join(f'\n    <connect name="loop{i}" site1="tip{i}" site2="pc{i}"/>' for i in range(3))
    return "\n".join([head] + body + [mid + eq, "  </equality>\n</mujoco>\n"]), frames


def stewart_mjcf(solref=STIFF["solref"], solimp=STIFF["solimp"], tol=1e-15) -> tuple[str, list]:
    """(MJCF text, the legs' universal base frames R_b,i)."""
    p = ns.STEWART
    b, a = ns.stewart_geometry(p)
    head, mid = _header("stewart", solref, solimp, tol)
    sites = "".join(f'<site name="pp{i}" pos="{_f(a[i])}"/>' for i in range(6))
    I = p["platform_inertia"]
    body = [f"""    <body name="platform">
      <freejoint name="platform"/>
      <inertial pos="{_f(p['platform_com'])}" mass="{p['platform_mass']!r}" diaginertia="{_f(I)}"/>{sites}
    </body>"""]
    frames = []
    W0 = np.array(p["home_position"]) + a
    for i in range(6):
        d = W0[i] - b[i]
        Rb = _frame(d, np.cross([0.0, 0.0, 1.0], d))
        frames.append(Rb)
        body.append(f"""    <body name="cyl{i}" pos="{_f(b[i])}" quat="{_quat(Rb)}">
      <joint name="ucross{i}" type="hinge" axis="0 1 0"/><joint name="cyl{i}" type="hinge" axis="0 0 1"/>
      {_rod(p['cylinder_mass'], p['cylinder_length'])}
      <body name="piston{i}">
        <joint name="s{i}" type="slide" axis="1 0 0"/>
        {_rod(p['piston_mass'], p['piston_length'], start=-p['piston_length'])}<site name="tip{i}" pos="0 0 0"/>
      </body>
    </body>""")
    eq = "".join(f'\n    <connect name="loop{i}" site1="tip{i}" site2="pp{i}"/>' for i in range(6))
    return "\n".join([head] + body + [mid + eq, "  </equality>\n</mujoco>\n"]), frames


class MjSpatial:
    """A compiled MuJoCo model of `delta` or `stewart` with its loops and independent joints."""

    def __init__(self, name: str, solref: str = STIFF["solref"], solimp: str = STIFF["solimp"],
                 tol: float = 1e-15):
        if mujoco is None:
            raise RuntimeError(MUJOCO_ERROR)
        self.name, self.n = name, 3 if name == "delta" else 6
        self.xml, self.frames = (delta_mjcf if name == "delta" else stewart_mjcf)(solref, solimp, tol)
        self.m = mujoco.MjModel.from_xml_string(self.xml)
        self.d = mujoco.MjData(self.m)
        indep = [f"arm{i}" for i in range(3)] if name == "delta" else [f"s{i}" for i in range(6)]
        self.indep = np.array([int(self.m.joint(j).dofadr[0]) for j in indep])
        self.dep = np.array([k for k in range(self.m.nv) if k not in set(self.indep)])
        other = "pc" if name == "delta" else "pp"
        self.loops = [(self.m.site(f"tip{i}").id, self.m.site(f"{other}{i}").id) for i in range(self.n)]

    def _qpos(self, name: str) -> int:
        return int(self.m.joint(name).qposadr[0])

    def set_config(self, sg: dict) -> None:
        """qpos from the numpy σ (universal angles from the rods' directions), then kinematics."""
        qp = self.d.qpos
        qp[:] = 0.0
        if self.name == "delta":
            for k, c in enumerate("xyz"):
                qp[self._qpos("p" + c)] = sg["P"][k]
            for i, (Ri, Ru) in enumerate(self.frames):
                th = sg["theta"][i]
                qp[self._qpos(f"arm{i}")] = th
                qp[self._qpos(f"cross{i}")], qp[self._qpos(f"fore{i}")] = _universal(
                    Ri @ _ry(th) @ Ru, sg["C"][i] - sg["B"][i])
        else:
            b, a = ns.stewart_geometry()
            k = self._qpos("platform")
            qp[k:k + 3] = sg["pos"]
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, np.asarray(sg["R"], float).ravel())
            qp[k + 3:k + 7] = quat
            W = sg["pos"] + a @ sg["R"].T
            for i, Rb in enumerate(self.frames):
                qp[self._qpos(f"ucross{i}")], qp[self._qpos(f"cyl{i}")] = _universal(Rb, W[i] - b[i])
                qp[self._qpos(f"s{i}")] = sg["s"][i]
        self.d.qvel[:] = 0.0
        mujoco.mj_kinematics(self.m, self.d)
        mujoco.mj_comPos(self.m, self.d)

    def residual(self) -> float:
        """Worst |tip − platform site| by MuJoCo's kinematics (current), m."""
        x = self.d.site_xpos
        return max(float(np.linalg.norm(x[i] - x[j])) for i, j in self.loops)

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
