"""test_open_loop.py - the open_loop law: a gripper finger under a constant actuator ctrl, against MuJoCo's mj_step.

ccgen simulates the rigid, continuous-time model (RK4 on the reduced dynamics, the servo law f(ctrl, L, Ldot)
evaluated at every stage). MuJoCo simulates the same file with soft equality constraints (solref/solimp) and its
first-order semi-implicit Euler step. So the comparison with the file as published (timestep 2 ms) is within what
those two allow, measured here, not guessed: the softness is MuJoCo at a fine step with the file's solref against
the same step with a much stiffer one, and its integrator's share is the published step against the fine one. A
sharper check is against MuJoCo's limit of a rigid constraint and dt -> 0: runs with a stiff constraint (time
constant 2 dt, the least MuJoCo takes) at two small steps, whose error is first order in dt (Euler, and a softness
that scales with dt), Richardson-extrapolated. MuJoCo's qpos of the import's `independent` joints is compared with
ccgen's q, at the controller's 1 kHz instants (2 ms for the published step).

Measured (MuJoCo 3.17.0), max over the run, rad:
- v4 left finger, ctrl 100 for 0.3 s (closes to 0.614 rad): ccgen dt vs dt/4 2.9e-8; softness 2.2e-4; published
  step vs 1e-4 s 4.9e-3; ccgen vs the file as published 5.4e-3 (bound 7.7e-3); ccgen vs the extrapolated rigid
  limit 3.8e-8 (bound 2.9e-6; the finer stiff run itself is 2.6e-5 from that limit).
- 2F-85 right finger, ctrl 100 for 20 ms: ccgen dt vs dt/4 2.2e-8; softness 3.2e-4; published step 1.7e-2;
  ccgen vs the file 1.8e-2 (bound 2.5e-2); ccgen vs the extrapolated limit 5.3e-7 (bound 9.4e-6; the finer
  stiff run: 9.2e-5 from it).
- the whole v4 gripper, ctrl 100 for 0.3 s (closes to 0.308 rad): ccgen dt vs dt/4 2.7e-8; softness 1.5e-4;
  published step 2.9e-3; ccgen vs the file 3.2e-3 (bound 4.6e-3); ccgen vs the extrapolated limit 2.7e-8
  (bound 1.8e-6; the finer stiff run: 1.6e-5 from it).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
from codegen import cli
from codegen.runtime import rt_loop
from codegen.spec import experiment as cg_experiment
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError

DATA = Path(__file__).parent / "data"
MENAGERIE = DATA / "menagerie"
CTRL = 100.0        # of ctrlrange 0..255: the servo's target L = gain ctrl / kp = 0.31, mid-range of the joints
RATE_HZ = 1000.0
STEP_S = 1e-4       # ccgen's RK4 step; STEP_S / 4 measures its integration error


@dataclass(frozen=True)
class Case:
    xml: Path
    duration_s: float
    limits: bool    # MuJoCo's joint limits kept (ccgen has none: they must not act along the run)


CASES = {
    # 1 DOF: the four-bar closes under the servo; no limit is reached (0.614 of the driver's 0..0.9 rad)
    "v4": Case(MENAGERIE / "robotiq_2f85_v4" / "left_finger.xml", 0.3, True),
    # 2 DOF (driver, spring link). As published, the spring holds the coupler against its upper limit (0) from
    # the first step: MuJoCo's limit row is what keeps the adaptive finger's shape, and ccgen models no joint
    # limits. So MuJoCo runs with limits disabled (mjDSBL_LIMIT), which is ccgen's model; the coupler then folds
    # and the follower loop nears a singular pose at 25 ms (ccgen stops there with NEAR_SINGULAR, MuJoCo's soft
    # constraint passes through): the run is the 20 ms before it.
    "2f85": Case(MENAGERIE / "robotiq_2f85" / "right_finger.xml", 0.02, False),
    # the whole v4 gripper (the "Done when"): two four-bar fingers, the servo on a fixed tendon over both
    # drivers, a joint equality coupling them (soft in MuJoCo too: its solref is also made stiff below); 1 DOF.
    # The pads do not touch (ncon 0) and no limit is reached (0.31 of 0.9 rad) in 0.3 s
    "v4_gripper": Case(MENAGERIE / "robotiq_2f85_v4" / "2f85.xml", 0.3, True),
}


class Built:
    """Each case imported by the CLI on first use, and built on first use: (mechanism, model)."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.mechs: dict[str, cg.Mechanism] = {}
        self.models: dict[str, object] = {}

    def mech(self, key: str) -> cg.Mechanism:
        if key not in self.mechs:
            toml = self.tmp / f"{key}.toml"
            assert cli.main(["import", str(CASES[key].xml), "--output", str(toml)]) == 0
            self.mechs[key] = cg.load_mechanism(toml)
        return self.mechs[key]

    def __getitem__(self, key: str):
        if key not in self.models:
            self.models[key] = cg.build(self.mech(key), workdir=self.tmp)
        return self.mech(key), self.models[key]


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Built:
    return Built(tmp_path_factory.mktemp("open_loop"))


def _experiment(mech: cg.Mechanism, duration_s: float, step_s: float = STEP_S, **controller) -> cg_experiment.Experiment:
    n = len(mech.independent)
    ctl = {"law": "open_loop", "ctrl": [CTRL] * len(mech.actuators), "rate_hz": RATE_HZ, **controller}
    return cg_experiment.parse({"mechanism": str(mech.path), "initial": {"q": [0.0] * n}, "controller": ctl,
                                "plant": {"step_s": step_s}, "run": {"duration_s": duration_s}}, "exp.toml", mech=mech)


def _ccgen(mech: cg.Mechanism, model, case: Case, step_s: float) -> np.ndarray:
    run = cg.simulate(_experiment(mech, case.duration_s, step_s), model)
    assert run.run_status == 0 and not run.status.any() and len(run.t) == run.n_expected
    return run.q


def _mujoco(case: Case, independent: tuple[str, ...], dt: float, stiff: bool) -> np.ndarray:
    """MuJoCo's qpos of `independent` every max(dt, 1 ms) from qpos0 under ctrl = CTRL; `stiff`: the equality's
    solref time constant 2 dt and solimp d = 0.9999 (the file's: 0.005 s, 0.95..0.99). No contact, and no limit
    row where limits are kept, along the whole run."""
    m = mujoco.MjModel.from_xml_path(str(case.xml))
    m.opt.timestep = dt
    if stiff:
        m.eq_solref[:, 0] = 2 * dt
        m.eq_solimp[:, :2] = 0.9999
    if not case.limits:
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
    d = mujoco.MjData(m)
    d.ctrl[:] = CTRL
    adr = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in independent]
    per = max(1, round(1e-3 / dt))
    n = int(round(case.duration_s / (per * dt))) + 1
    q = np.empty((n, len(adr)))
    for k in range(n):
        q[k] = d.qpos[adr]
        for _ in range(per if k + 1 < n else 0):
            mujoco.mj_step(m, d)
            assert d.ncon == 0
            assert not np.any(d.efc_type == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT)
    return q


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)))


@pytest.mark.slow   # about 6 s a case: its import and build, and MuJoCo at 10 us steps
@pytest.mark.parametrize("key", list(CASES))
def test_a_finger_closes_as_mujoco_simulates_it(built, key):
    mech, model = built[key]
    case = CASES[key]
    ours = _ccgen(mech, model, case, STEP_S)
    ours_integration = _gap(ours, _ccgen(mech, model, case, STEP_S / 4))
    published = _mujoco(case, mech.independent, 0.002, stiff=False)        # the file's timestep and solref
    fine = _mujoco(case, mech.independent, 1e-4, stiff=False)
    softness = _gap(fine, _mujoco(case, mech.independent, 1e-4, stiff=True))
    euler = _gap(published, fine[::2])
    assert ours[-1].max() > 0.02          # the finger moved (a wrong sign or a zero force would fail below)
    # The file as published: within its softness and its Euler step's error, with half again for what one
    # measurement of each leaves out, and ccgen's own integration error (negligible: 1e-8 or less).
    assert _gap(ours[::2], published) <= 1.5 * (softness + euler) + 10 * ours_integration
    # MuJoCo's rigid, dt -> 0 limit: its error is first order in dt (Euler; solref's time constant 2 dt), so
    # Richardson's extrapolation from 25 us and 10 us cancels it; what is left is second order, taken as a tenth
    # of the finer run's own first-order error (1.6e-5 to 9.2e-5 rad here), plus ccgen's integration error.
    coarse = _mujoco(case, mech.independent, 2.5e-5, stiff=True)
    finer = _mujoco(case, mech.independent, 1e-5, stiff=True)
    rigid = finer + (finer - coarse) * (1e-5 / (2.5e-5 - 1e-5))
    assert _gap(ours, rigid) <= 0.1 * _gap(finer, rigid) + 10 * ours_integration


@pytest.mark.slow   # about 6 s: the v4 finger is imported and built
def test_the_log_holds_the_applied_actuator_force(built):
    """The log's u is B(q) f(ctrl, L, B^T qdot) at the sample: the binding's batches at the logged state."""
    mech, model = built["v4"]
    run = cg.simulate(_experiment(mech, 0.05), model)
    lib = model.library
    B, L, st = lib.actuation(run.q)
    assert not st.any()
    Ldot = np.einsum("kia,ki->ka", B, run.qdot)
    f, st = lib.actuator_force(np.full_like(L, CTRL), L, Ldot)
    assert not st.any()
    # the same doubles through the same kernels, summed in the same order: rounding only
    assert np.allclose(run.u, np.einsum("kia,ka->ki", B, f), rtol=1e-12, atol=1e-15)
    assert abs(f[0, 0]) == pytest.approx(5.0)     # the start: gain ctrl = 31 N, clamped to the forcerange 5 N


def test_open_loop_keys(built):
    mech = built.mech("2f85")
    exp = _experiment(mech, 0.01)
    assert exp.ctrl == (CTRL,) and exp.kp == (0.0, 0.0) and exp.goal == exp.q0
    with pytest.raises(SpecError, match=r"\[controller\]\.ctrl"):
        cg_experiment.parse({"mechanism": str(mech.path), "initial": {"q": [0.0, 0.0]},
                             "controller": {"law": "open_loop", "ctrl": [1.0, 2.0], "rate_hz": 1000.0},
                             "plant": {"step_s": 1e-4}, "run": {"duration_s": 0.01}}, "exp.toml", mech=mech)
    with pytest.raises(SpecError, match="not available in the rt-loop program"):
        rt_loop.export_config(exp)


def test_open_loop_needs_actuator_tables():
    with pytest.raises(SpecError) as exc:
        cg_experiment.parse({"mechanism": "rpdr", "initial": {"q": [0.0, 2.0]},
                             "controller": {"law": "open_loop", "ctrl": [1.0], "rate_hz": 1000.0},
                             "plant": {"step_s": 1e-4}, "run": {"duration_s": 0.01}}, "exp.toml")
    assert str(exc.value).startswith("exp.toml: [controller].law: 'open_loop' drives the mechanism's actuators, "
                                     "and 'rpdr' has none")


@pytest.mark.slow   # about 6 s: the CLI generates and builds the v4 finger in its own folder
def test_ccgen_simulate_runs_open_loop(built, tmp_path, monkeypatch):
    """`ccgen simulate` of an open_loop experiment file: the finger closes toward the servo's target."""
    mech = built.mech("v4")
    (tmp_path / "close.toml").write_text(
        f'mechanism = "{mech.path}"\n[initial]\nq = [0.0]\n[controller]\nlaw = "open_loop"\nctrl = [{CTRL}]\n'
        'rate_hz = 1000.0\n[plant]\nstep_s = 1e-4\n[run]\nduration_s = 0.3\n')
    monkeypatch.chdir(tmp_path)
    assert cli.main(["simulate", "--experiment", "close.toml", "--output", "close.csv"]) == 0
    rows = np.loadtxt(tmp_path / "close.csv", delimiter=",", skiprows=1)
    assert rows.shape == (301, 5) and not rows[:, 4].any()
    # the driver moves toward the servo's rest L = gear q = gain ctrl / 100 (q = 0.647 rad), from 0 to 0.61
    assert 0.55 < rows[-1, 1] < 0.647


@pytest.mark.slow   # about 12 s: the 3-RRR's Newton path is derived and compiled
def test_the_newton_path_plant_applies_the_actuator_force(tmp_path):
    """The plant of the Newton path (plant_newton.c.j2: σ warm-started at every stage): the 3-RRR with a motor of
    gain 1 on each independent joint, so B = I and f = ctrl, a constant torque. open_loop must then be the
    existing route for a constant torque, the PD law with kp = kv = 0 and ctrl as its feed-forward (the 3-RRR is
    horizontal: g = 0), to rounding."""
    text = (mechanism_mod.BUILTIN_DIR / "rrr3.toml").read_text().replace("actuated = true", "actuated = false")
    text = text.replace('name = "rrr3"', 'name = "rrr3_motors"\nindependent = ["q1", "q2", "q3"]', 1)
    text += "".join(f'\n[[actuator]]\nname = "m{i}"\njoint = "q{i}"\n' for i in (1, 2, 3))
    path = tmp_path / "rrr3_motors.toml"
    path.write_text(text)
    mech = cg.load_mechanism(path)
    model = cg.build(mech, workdir=tmp_path)
    ctrl = [0.02, -0.01, 0.015]     # N m
    q0 = [mech.assembly.reference[mech.coordinates.index(c)] for c in mech.independent]
    base = {"mechanism": str(path), "initial": {"q": q0}, "plant": {"step_s": 1e-4}, "run": {"duration_s": 0.2}}
    open_loop = cg_experiment.parse(base | {"controller": {"law": "open_loop", "ctrl": ctrl, "rate_hz": 1000.0}},
                                    "a.toml", mech=mech)
    torque = cg_experiment.parse(base | {"controller": {"law": "pd_simple_gravity", "goal": q0, "kp": [0.0] * 3,
                                                        "kv": [0.0] * 3, "coulomb_feedforward": ctrl,
                                                        "rate_hz": 1000.0}}, "b.toml", mech=mech)
    a, b = cg.simulate(open_loop, model), cg.simulate(torque, model)
    assert a.run_status == 0 and b.run_status == 0 and not a.status.any()
    assert float(np.max(np.abs(a.q[-1] - a.q[0]))) > 0.01         # it moved (0.016 rad)
    # the same torque on the same state each stage (B = rho^T b is I up to rounding): rounding only
    assert np.allclose(a.q, b.q, rtol=0, atol=1e-12) and np.allclose(a.qdot, b.qdot, rtol=0, atol=1e-10)
    assert np.allclose(a.u, b.u, rtol=0, atol=1e-15)
