"""test_actuators.py - issue 23 items 2(a) and 4: [[actuator]] tables (a joint or a fixed tendon, gear, MuJoCo's
fixed gain and affine bias with its clamps), their B(q) and force law in the generated C against MuJoCo on the same
MJCF file, the import of <position>/<general> servos and of an underactuated finger, and the refusals.

The reference is MuJoCo alone: its actuator_length, actuator_moment, actuator_velocity and actuator_force after
mj_forward at ccgen's q' (MuJoCo's qpos, by the import's contract), and N = dq'/dq from its connect Jacobians
(mj_jac, as tests/mjcf_reference.py, with the import's independent coordinates), so B = Nᵀ momentᵀ.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
from codegen import cli
from codegen.runtime import simulate as simulate_mod
from codegen.spec import experiment as cg_experiment
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError
from mjcf_reference import MujocoReduced

DATA = Path(__file__).parent / "data"
SERVOS = DATA / "mjcf_fourbar_servos.xml"
FOURBAR = DATA / "mjcf_fourbar.xml"
FINGER = DATA / "menagerie" / "robotiq_2f85" / "right_finger.xml"
DELTA = DATA / "mjcf_delta.xml"
# B and L are one model's kinematics in double precision on both sides; ccgen's q' closes MuJoCo's loops to the
# Newton tolerance (1e-12 m) or to rounding, and N is a least-squares solve of the same Jacobian: 1e-10 of the
# largest entry leaves a wide margin and still catches a wrong gear, coefficient or sign (>= 1e-3 here).
RTOL = 1e-10
# The force law is a few products and sums of the same doubles: MuJoCo and the C differ by rounding only.
LAW_RTOL = 1e-12


def _import(xml: Path, out: Path, *extra: str) -> cg.Mechanism:
    assert cli.main(["import", str(xml), "--output", str(out), *extra]) == 0
    return cg.load_mechanism(out)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(mechanism, model) of the servo four-bar and of the 2F-85 finger, imported by the CLI and built once."""
    tmp = tmp_path_factory.mktemp("actuators")
    out = {}
    for key, xml in (("servos", SERVOS), ("finger", FINGER)):
        mech = _import(xml, tmp / f"{key}.toml")
        out[key] = (mech, cg.build(mech, workdir=tmp))
    return out


def _dense_moment(m, d) -> np.ndarray:
    dense = np.zeros((m.nu, m.nv))
    mujoco.mju_sparse2dense(dense, d.actuator_moment, d.moment_rownnz, d.moment_rowadr, d.moment_colind)
    return dense


def _N(ref: MujocoReduced, qpos: np.ndarray, indep: list[int]) -> np.ndarray:
    """dq'/dq with the independent dofs `indep`, from MuJoCo's connect Jacobians (mjcf_reference's ρ)."""
    m, d = ref.m, ref.d
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    E = ref._E()
    pas = [k for k in range(m.nv) if k not in indep]
    N = np.zeros((m.nv, len(indep)))
    N[indep] = np.eye(len(indep))
    N[pas] = -np.linalg.lstsq(E[:, pas], E[:, indep], rcond=None)[0]
    return N


def _points(model, n: int, k: int = 12, seed: int = 3) -> np.ndarray:
    """k independent-coordinate points around the reference where σ succeeds."""
    rng = np.random.default_rng(seed)
    q0 = np.array([model.mechanism.assembly.reference[model.mechanism.coordinates.index(c)]
                   for c in model.mechanism.independent])
    q = q0 + rng.uniform(-0.3, 0.3, size=(k, n))
    _, st = model.library.sigma(q)
    return q[st == 0]


@pytest.mark.parametrize("key", ["servos", "finger"])
def test_B_lengths_and_velocities_are_mujocos(built, key):
    """B(q) = Nᵀ momentᵀ, L = actuator_length and Bᵀ q̇ = actuator_velocity, at points around the reference."""
    mech, model = built[key]
    xml = SERVOS if key == "servos" else FINGER
    ref = MujocoReduced(xml) if key == "servos" else _Finger(xml)
    m, d = ref.m, ref.d
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    indep = [int(m.jnt_dofadr[names.index(c)]) for c in mech.independent]
    n, nu = len(indep), m.nu
    q = _points(model, n)
    assert len(q) >= 8
    B, L, st = model.library.actuation(q)
    assert np.all(st == 0) and B.shape == (len(q), n, nu)
    qp, _ = model.library.sigma(q)
    rng = np.random.default_rng(5)
    want_B, want_L, want_v, got_v = [], [], [], []
    for i in range(len(q)):
        assert ref.residual(qp[i]) < 1e-11      # m; σ's Newton tolerance is 1e-12 m per component
        N = _N(ref, qp[i], indep)
        qd = rng.normal(size=n)
        d.qvel[:] = N @ qd
        mujoco.mj_forward(m, d)
        want_B.append(N.T @ _dense_moment(m, d).T)
        want_L.append(d.actuator_length.copy())
        want_v.append(d.actuator_velocity.copy())
        got_v.append(B[i].T @ qd)
    for got, want in ((B, want_B), (L, want_L), (np.array(got_v), want_v)):
        want = np.array(want)
        scale = float(np.max(np.abs(want)))
        assert scale > 0.1
        assert float(np.max(np.abs(got - want))) <= RTOL * scale
    # tau = B f, the same B
    f = rng.normal(size=(len(q), nu))
    tau, st = model.library.actuator_tau(q, f)
    assert np.all(st == 0)
    assert np.allclose(tau, np.einsum("kij,kj->ki", B, f), rtol=1e-14, atol=0.0)   # one dot product: rounding


class _Finger(MujocoReduced):
    """mjcf_reference's MujocoReduced for the finger cut, whose one actuator drives one of its two DOF."""


def test_the_force_law_is_mujocos(built):
    """actuator_force at several ctrl and states, clamped ones included, from MuJoCo's own length and velocity."""
    _, model = built["servos"]
    m = mujoco.MjModel.from_xml_path(str(SERVOS))
    d = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    rows_ctrl, rows_L, rows_v, want = [], [], [], []
    for ctrl in ([0.3, -0.2], [2.5, 1.0], [-4.0, 0.0], [0.0, 3.0], [0.9, -7.0]):
        d.qpos[:] = rng.uniform(-1.0, 1.0, m.nq)    # any state: the law reads only length and velocity
        d.qvel[:] = rng.normal(scale=3.0, size=m.nv)
        d.ctrl[:] = ctrl
        mujoco.mj_forward(m, d)
        rows_ctrl.append(list(ctrl))
        rows_L.append(d.actuator_length.copy())
        rows_v.append(d.actuator_velocity.copy())
        want.append(d.actuator_force.copy())
    f, st = model.library.actuator_force(np.array(rows_ctrl), np.array(rows_L), np.array(rows_v))
    assert np.all(st == 0)
    want = np.array(want)
    assert np.any(np.abs(want[:, 0]) == 1.5)          # the crank servo's forcerange clamps somewhere
    # each force relative to its largest term (gain c, b1 L, b2 Ldot), so cancellation cannot hide an error
    terms = np.abs(np.array(rows_L)) * np.array([3.0, 0.7]) + np.abs(np.array(rows_v)) * np.array([0.4, 0.05]) + 3.0
    assert np.all(np.abs(f - want) <= LAW_RTOL * terms), (f, want)


def test_the_servo_import_writes_actuator_tables(built):
    mech, _ = built["servos"]
    assert mech.independent == ("crank_angle",)
    assert not any(j.actuated for j in mech.joints)
    servo, tendon = mech.actuators
    assert (servo.name, servo.joint, servo.gear, servo.gain, servo.bias) == (
        "crank_servo", "crank_angle", 2.0, 3.0, (0.0, -3.0, -0.4))
    assert servo.ctrlrange == (-1.0, 1.0) and servo.forcerange == (-1.5, 1.5)
    assert tendon.joint is None and tendon.tendon == (("crank_angle", 1.0), ("coupler_angle", 0.5))
    assert (tendon.gear, tendon.gain, tendon.bias, tendon.ctrlrange) == (-1.5, 2.0, (0.1, -0.7, -0.05), None)


def test_the_finger_is_underactuated_with_its_spring_independent(built):
    """2F-85 finger cut: 2 DOF, one actuator on the driver; the second independent coordinate is the spring joint."""
    mech, model = built["finger"]
    assert mech.independent == ("right_driver_joint", "right_spring_link_joint")
    B, _, st = model.library.actuation(_points(model, 2)[:1])
    assert st[0] == 0 and np.linalg.matrix_rank(B[0]) == 1 < len(mech.independent)


def test_a_plain_motor_file_keeps_its_form(tmp_path):
    """All actuators gear-1 motors on joints: `actuated = true`, no [[actuator]] tables (as before)."""
    mech = _import(FOURBAR, tmp_path / "fb.toml")
    assert mech.actuators == () and [j.actuated for j in mech.joints] == [True, False, False]


# ---- refusals --------------------------------------------------------------------------------------------------

def _servo_xml(tmp: Path, old: str, new: str, extra: tuple[str, str] = ("", "")) -> Path:
    text = SERVOS.read_text()
    assert old in text
    text = text.replace(old, new)
    if extra[0]:
        assert extra[0] in text
        text = text.replace(extra[0], extra[1])
    xml = tmp / "case.xml"
    xml.write_text(text)
    return xml


GENERAL = ('<general name="tendon_servo" tendon="drive" gear="-1.5" gainprm="2" biastype="affine" '
           'biasprm="0.1 -0.7 -0.05"/>')


@pytest.mark.parametrize("new, extra, needle", [
    ('<general name="tendon_servo" tendon="drive" dyntype="filter" dynprm="0.1"/>', ("", ""),
     "actuator 'tendon_servo': dyntype filter (activation dynamics) is not modelled"),
    ('<general name="tendon_servo" tendon="drive" dyntype="integrator"/>', ("", ""),
     "actuator 'tendon_servo': dyntype integrator"),
    ('<general name="tendon_servo" tendon="drive" gaintype="affine" gainprm="1 2 0"/>', ("", ""),
     "actuator 'tendon_servo': gaintype affine is not modelled"),
    ('<muscle name="tendon_servo" tendon="drive" lengthrange="0.1 1"/>', ("", ""),
     "actuator 'tendon_servo': dyntype muscle"),
    ('<general name="tendon_servo" tendon="drive" biastype="user"/>', ("", ""),
     "actuator 'tendon_servo': biastype user is not modelled"),
    ('<general name="tendon_servo" site="tip"/>', ('<geom fromto="0 0 0 0.35 0 0"/>',
                                                    '<geom fromto="0 0 0 0.35 0 0"/><site name="tip"/>'),
     "actuator 'tendon_servo': it drives a site, not a joint or a tendon"),
    ('<general name="tendon_servo" tendon="rope"/>',
     ('<fixed name="drive">', '<spatial name="rope"><site site="s1"/><site site="s2"/></spatial><fixed name="drive">'),
     "actuator 'tendon_servo': tendon 'rope' is a spatial tendon"),
    ('<general name="tendon_servo" tendon="drive" armature="0.1"/>', ("", ""),
     "actuator 'tendon_servo': an armature on a tendon transmission is not modelled"),
    ('', ("", ""), "tendon 'drive': no actuator drives it"),
])
def test_refusals_name_the_actuator(tmp_path, capsys, new, extra, needle):
    if "rope" in new:
        extra_xml = extra
        xml = _servo_xml(tmp_path, GENERAL, new, extra_xml)
        text = xml.read_text().replace('<joint name="coupler_angle"/>',
                                       '<joint name="coupler_angle"/><site name="s1"/><site name="s2" pos="0.1 0 0"/>')
        xml.write_text(text)
    else:
        xml = _servo_xml(tmp_path, GENERAL, new, extra)
    out = tmp_path / "out.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert needle in err and all(line.startswith("ccgen import: error: ") for line in lines), err
    # every blocker at once: one line per element; a site or spatial-tendon case also leaves 'drive' undriven
    assert sum("actuator 'tendon_servo'" in line for line in lines) <= 1, err
    if "dyntype" in needle or "type" in needle:
        assert "ccgen takes <motor>, <position> and <general>" in err
    assert not out.exists()


def test_a_tendon_armature_is_refused(tmp_path, capsys):
    xml = _servo_xml(tmp_path, '<fixed name="drive">', '<fixed name="drive" armature="0.01">')
    assert cli.main(["import", str(xml), "--output", str(tmp_path / "o.toml")]) == 2
    assert "tendon 'drive': its armature is not modelled" in capsys.readouterr().err


# ---- the format ------------------------------------------------------------------------------------------------

FB_TOML = mechanism_mod.BUILTIN_DIR / "fourbar.toml"


def _fourbar(tail: str, independent: bool = True, actuated: bool = False) -> str:
    text = FB_TOML.read_text()
    if not actuated:
        text = text.replace("actuated = true", "actuated = false")
    if independent:
        text = text.replace('singular_det_tol = 1e-5', 'singular_det_tol = 1e-5\nindependent = ["crank_angle"]', 1)
    return text + tail


def _parse(text: str) -> cg.Mechanism:
    return mechanism_mod.parse(tomllib.loads(text), "act.toml")


def test_a_joint_actuator_defaults_the_independent_coordinates():
    mech = _parse(_fourbar('\n[[actuator]]\nname = "m"\njoint = "crank_angle"\ngear = 3\n', independent=False))
    assert mech.independent == ("crank_angle",)
    assert mech.actuators[0].moment(mech.coordinates) == (3.0, 0.0, 0.0)


def test_actuator_tables_keep_the_digest_of_a_file_without_them():
    plain = mechanism_mod.load("fourbar")
    assert mechanism_mod.digest(plain) == mechanism_mod.digest(_parse(FB_TOML.read_text()))
    with_act = _parse(_fourbar('\n[[actuator]]\nname = "m"\njoint = "crank_angle"\n'))
    assert mechanism_mod.digest(with_act) != mechanism_mod.digest(plain)


@pytest.mark.parametrize("tail, kw, needle", [
    ('\n[[actuator]]\nname = "m"\ntendon = [["crank_angle", 1.0]]\n', {"independent": False},
     "a mechanism with a tendon actuator must name its independent coordinates"),
    ('\n[[actuator]]\nname = "m"\njoint = "crank_angle"\n', {"actuated": True},
     "joint 'crank_angle' is actuated = true, and the file has [[actuator]] tables"),
    ('\n[[actuator]]\nname = "m"\njoint = "nope"\n', {}, "actuator[0].joint: no coordinate named 'nope'"),
    ('\n[[actuator]]\nname = "m"\njoint = "crank_angle"\ntendon = [["crank_angle", 1.0]]\n', {},
     "exactly one of them"),
    ('\n[[actuator]]\nname = "m"\ntendon = [["crank_angle", 1.0], ["crank_angle", 2.0]]\n', {}, "listed twice"),
    ('\n[[actuator]]\nname = "m"\ntendon = [["crank_angle", 0.0]]\n', {}, "every coefficient is zero"),
    ('\n[[actuator]]\nname = "m"\ntendon = [["crank_angle", "x"]]\n', {}, "expected [joint, coef] pairs"),
    ('\n[[actuator]]\nname = "m"\njoint = "crank_angle"\ngear = 0\n', {}, "a gear of 0 transmits nothing"),
    ('\n[[actuator]]\nname = "m"\njoint = "crank_angle"\nctrlrange = [1.0, -1.0]\n', {}, "lo <= hi"),
    ('\n[[actuator]]\nname = "m"\njoint = "crank_angle"\n[[actuator]]\nname = "m"\njoint = "crank_angle"\n', {},
     "'m' names two actuators"),
    ('\n[[actuator]]\nname = "m"\njoint = "crank_angle"\nkp = 3\n', {}, "unknown key 'kp'"),
])
def test_bad_actuator_tables_are_refused(tail, kw, needle):
    with pytest.raises(SpecError, match=None) as exc:
        _parse(_fourbar(tail, **kw))
    assert needle in str(exc.value) and "act.toml" in str(exc.value)


def test_a_spatial_mechanism_has_the_same_kernel(tmp_path):
    """The Delta (spatial, Newton σ) with servos through gears on its three arms, and a fixed tendon over a
    universal joint's first coordinate and the platform's z slide (both dependent): B and L against MuJoCo."""
    s = mujoco.MjSpec.from_file(str(DELTA))
    for k, a in enumerate(s.actuators):
        a.gear[0] = 1.5 + k
        a.gainprm[0] = 4.0
        a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        a.biasprm[:3] = [0.0, -4.0, -0.3]
    t = s.add_tendon(name="pull")
    t.wrap_joint("b1_1", 1.0)
    t.wrap_joint("z", -2.0)
    s.add_actuator(name="puller", target="pull", trntype=mujoco.mjtTrn.mjTRN_TENDON, gear=[0.7, 0, 0, 0, 0, 0])
    xml = tmp_path / "delta_servos.xml"
    xml.write_text(s.to_xml())
    mech = _import(xml, tmp_path / "delta_servos.toml")
    assert mech.dimension == 3 and len(mech.actuators) == 4
    assert mech.independent == ("theta1", "theta2", "theta3")
    assert mech.actuators[3].tendon == (("b1_1", 1.0), ("z", -2.0))
    model = cg.build(mech, workdir=tmp_path)
    ref = MujocoReduced(xml)
    m, d = ref.m, ref.d
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    indep = [int(m.jnt_dofadr[names.index(c)]) for c in mech.independent]
    q = _points(model, 3, k=6)
    assert len(q) >= 4
    B, L, st = model.library.actuation(q)
    qp, _ = model.library.sigma(q)
    assert np.all(st == 0)
    for i in range(len(q)):
        N = _N(ref, qp[i], indep)
        want = N.T @ _dense_moment(m, d).T
        assert np.max(np.abs(want[:, 3])) > 0.01          # the tendon's column is not trivial
        assert np.max(np.abs(B[i] - want)) <= RTOL * np.max(np.abs(want))
        assert np.max(np.abs(L[i] - d.actuator_length)) <= RTOL * np.max(np.abs(d.actuator_length))


# ---- item 4: the PD laws need an actuator per independent coordinate --------------------------------------------

def _experiment(mech_path: Path, n: int) -> dict:
    z = [0.0] * n
    return {"mechanism": str(mech_path), "initial": {"q": z},
            "controller": {"law": "pd_simple_gravity", "goal": z, "kp": [1.0] * n, "kv": [0.1] * n,
                           "rate_hz": 1000.0},
            "plant": {"step_s": 1e-4}, "run": {"duration_s": 0.01}}


@pytest.mark.parametrize("law", ["pd_simple_gravity", "pd_full_gravity"])
def test_the_pd_laws_are_refused_for_the_underactuated_finger(built, law):
    mech, _ = built["finger"]
    data = _experiment(mech.path, 2)
    data["controller"]["law"] = law
    with pytest.raises(SpecError) as exc:
        cg_experiment.parse(data, "finger_exp.toml")
    assert str(exc.value) == (f"finger_exp.toml: [controller].law: {law!r}: the law of Theorem 2.1 needs an "
                              "actuator per independent coordinate; this mechanism has 2 independent coordinates "
                              "and 1 actuators")


def test_a_rank_deficient_B_is_refused_at_the_start(tmp_path):
    """Two actuators for one DOF, and then a second DOF: m = n = 2 and the arms have rank 2, but B(q) = rhoᵀ b has
    rank 1 (both act on the four-bar's one loop DOF, neither on the pendulum): refused by the run's check."""
    text = (DATA / "mjcf_bad_undetermined.xml").read_text().replace(
        '<actuator><motor name="crank_motor" joint="crank_angle"/></actuator>',
        '<actuator><motor name="crank_motor" joint="crank_angle" gear="2"/>'
        '<motor name="rocker_motor" joint="rocker_angle"/></actuator>')
    xml = tmp_path / "pend.xml"
    xml.write_text(text)
    mech = _import(xml, tmp_path / "pend.toml")
    assert len(mech.independent) == 2 and "swing" in mech.independent and len(mech.actuators) == 2
    exp = cg_experiment.parse(_experiment(tmp_path / "pend.toml", 2) | {"initial": {"q": list(
        mech.assembly.reference[mech.coordinates.index(c)] for c in mech.independent)}}, "pend_exp.toml")
    model = cg.build(mech, workdir=tmp_path)
    with pytest.raises(SpecError, match=r"needs an actuator per independent coordinate.*B\(q\) has rank 1"):
        simulate_mod.check(exp, model.library)


def test_eval_writes_the_B_columns(built, tmp_path):
    """`ccgen eval` of a mechanism with [[actuator]] tables ends its rows with B11..Bnm, the binding's B."""
    mech, model = built["finger"]
    q = _points(model, 2, k=4)
    inp = tmp_path / "in.csv"
    inp.write_text("q1,q2,qd1,qd2\n" + "".join(f"{float(a)!r},{float(b)!r},0.1,-0.2\n" for a, b in q))
    out = tmp_path / "out.csv"
    assert cli.main(["eval", str(mech.path), "--input", str(inp), "--output", str(out)]) == 0
    header, *rows = [line.split(",") for line in out.read_text().splitlines()]
    assert header[-2:] == ["B11", "B21"]
    B, _, _ = model.library.actuation(q)
    assert np.array_equal(np.array([[float(x) for x in r[-2:]] for r in rows]), B.reshape(len(q), 2))


def test_export_writes_the_actuators_back(built, tmp_path):
    """`ccgen export` of the imported servo four-bar loads in MuJoCo with the same actuators; imported again, the
    [[actuator]] tables are the same."""
    mech, _ = built["servos"]
    xml = tmp_path / "servos_export.xml"
    assert cli.main(["export", str(mech.path), "--output", str(xml)]) == 0
    m = mujoco.MjModel.from_xml_path(str(xml))
    assert m.nu == 2 and m.ntendon == 1
    again = _import(xml, tmp_path / "again.toml")
    assert again.actuators == mech.actuators and again.independent == mech.independent


def test_the_underactuated_finger_matches_mujocos_reduced_dynamics(built):
    """D, C q̇ and g of the 2F-85 finger cut in its two independent coordinates (the driver and the spring link)
    against tests/mjcf_reference.py with those coordinates as its independent ones."""
    mech, model = built["finger"]
    ref = MujocoReduced(FINGER)
    m = ref.m
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    ref.act = [int(m.jnt_dofadr[names.index(c)]) for c in mech.independent]     # the import's choice, in order
    ref.pas = [k for k in range(m.nv) if k not in ref.act]
    q = _points(model, 2)
    qd = np.random.default_rng(11).normal(size=q.shape)
    res = model.eval(q, qd)
    assert np.all(res["status"] == 0)
    want: dict[str, list] = {"D": [], "Cqdot": [], "g": []}
    for i in range(len(q)):
        assert ref.residual(res["qp"][i]) < 1e-11      # m; σ's Newton tolerance is 1e-12 m per component
        for k, v in zip(want, ref.reduced(res["qp"][i], qd[i])):
            want[k].append(v)
    for k, v in want.items():
        v = np.array(v)
        scale = float(np.max(np.abs(v)))
        assert scale > 0
        assert float(np.max(np.abs(res[k] - v))) <= RTOL * scale, k


@pytest.mark.slow     # about 11 s: the 3-RRR's Newton path is derived and compiled
def test_the_planar_newton_path_has_the_same_kernel(tmp_path):
    """The 3-RRR (planar, σ by Newton) with a joint actuator on an independent joint, one on a dependent joint and a
    tendon over both kinds: B = ρᵀ b against tests/numeric_generic.py's ρ (numpy, from the loop equations)."""
    import numeric_generic
    text = (mechanism_mod.BUILTIN_DIR / "rrr3.toml").read_text().replace("actuated = true", "actuated = false")
    text = text.replace('name = "rrr3"', 'name = "rrr3_act"\nindependent = ["q1", "q2", "q3"]', 1)
    text += ('\n[[actuator]]\nname = "m1"\njoint = "q1"\ngear = 2.0\n'
             '\n[[actuator]]\nname = "m2"\ntendon = [["q2", 1.0], ["distal1_angle", -0.5], ["platform_angle", 2.0]]\n'
             'gear = 1.5\n'
             '\n[[actuator]]\nname = "m3"\njoint = "platform_angle"\ngear = -1.0\n')
    path = tmp_path / "rrr3_act.toml"
    path.write_text(text)
    mech = cg.load_mechanism(path)
    model = cg.build(mech, workdir=tmp_path)
    q = _points(model, 3, k=8)
    assert len(q) >= 5
    B, L, st = model.library.actuation(q)
    qp, _ = model.library.sigma(q)
    assert np.all(st == 0)
    b = np.array([a.moment(mech.coordinates) for a in mech.actuators]).T     # n' x m, from the file
    for i in range(len(q)):
        want = numeric_generic.rho(mech, qp[i]).T @ b
        assert np.max(np.abs(want[:, 2])) > 0.01          # the dependent joint's column is not trivial
        assert np.max(np.abs(B[i] - want)) <= RTOL * np.max(np.abs(want))
        # one dot product of three terms, in another order: a few ulps
        assert np.max(np.abs(L[i] - b.T @ qp[i])) <= 1e-14 * np.max(np.abs(b.T @ qp[i]))


def test_bad_inputs_get_statuses(built, tmp_path):
    """A non-finite or huge force or control is NONFINITE_INPUT (1) with zero outputs, and so is a NaN q for B and
    L; a mechanism without actuators has no such entry points (ValueError in the binding)."""
    _, model = built["servos"]
    lib = model.library
    q = _points(model, 1, k=1)
    f, st = lib.actuator_force(np.array([[np.nan, 0.0], [0.0, 2e6]]), np.zeros((2, 2)), np.zeros((2, 2)))
    assert list(st) == [1, 1] and not np.any(f)
    tau, st = lib.actuator_tau(np.repeat(q, 2, axis=0), np.array([[np.inf, 0.0], [1.0, 1.0]]))
    assert list(st) == [1, 0] and not np.any(tau[0]) and np.any(tau[1])
    B, L, st = lib.actuation(np.array([[np.nan]]))
    assert st[0] == 1 and not np.any(B) and not np.any(L)
    with pytest.raises(ValueError, match="no actuators"):
        cg.build(cg.load_mechanism("fourbar"), workdir=tmp_path).library.actuation(q)
