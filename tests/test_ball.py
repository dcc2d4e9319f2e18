"""test_ball.py - ball joints inside loops and --fix-base (issue 23 items 6 and 7): an R-S-S-R linkage in MJCF (a
crank, a rod with a ball at the crank and a connect at its far end, a rocker) imported, and its D, C q̇ and g against
MuJoCo's projected dynamics (tests/mjcf_projected.py) in the same Euler-angle chart; the gimbal-lock status; the
spherical format's refusals; Cassie with --fix-base."""
from __future__ import annotations

import time
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
from codegen import cli
from codegen.mjcf import balls as mjcf_balls
from codegen.mjcf import importer as mjcf_import
from codegen.spec.contract import STATUSES
from codegen.spec.errors import SpecError
from mjcf_projected import MujocoProjected, continuation_points, euler_zyx_chart, fixed_base_model

DATA = Path(__file__).parent / "data"
CASSIE = DATA / "menagerie" / "agility_cassie"
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
# Both sides evaluate one model in double precision: ccgen's q' closes the loop to its Newton tolerance (1e-13 m),
# MuJoCo's reference to CLOSE_TOL (1e-13 m), and the reference's C q̇ carries its chart's 5-point Ṫ (error
# ~1e-13); 1e-9 of each quantity's largest entry (the bar) is far above both and far below any wrong
# mass, axis or chart (>= 1e-6).
RTOL = 1e-9
NEAR_SINGULAR = next(v for s, v, _ in STATUSES if s == "NEAR_SINGULAR")


PENDULUM = """    <body name="bob" pos="0 -0.3 0">
      <joint name="bob" type="ball"/>
      <inertial pos="0.15 0.01 -0.02" mass="0.3" diaginertia="1e-4 2e-3 2.05e-3"/>
    </body>
"""


def rssr_xml(pendulum: bool = False) -> str:
    """The R-S-S-R linkage: the crank turns about z, the rod hangs from its tip by a ball, and the rod's far end (on
    the rod body's x axis, so the rod's spin is the chart's last angle) is connected to the rocker's tip. With
    `pendulum`, a body hanging from the world by a ball, on no loop (its three angles independent)."""
    A = np.array([0.1, 0.0, 0.0])            # m: the crank's tip at qpos0
    P = np.array([0.3, 0.25, 0.2])           # m: the rocker's pivot
    Q = P + np.array([0.0, -0.2, 0.0])       # m: the rocker's tip at qpos0
    L = float(np.linalg.norm(Q - A))
    u = (Q - A) / L                          # the rod's axis, its body's x
    y = np.cross([0.0, 0.0, 1.0], u)
    y /= np.linalg.norm(y)
    xy = " ".join(f"{v:.17g}" for v in (*u, *y))
    return f"""<mujoco model="rssr">
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="crank">
      <joint name="crank" type="hinge" axis="0 0 1"/>
      <inertial pos="0.05 0 0" mass="0.5" diaginertia="1e-4 5e-4 5e-4"/>
      <body name="rod" pos="0.1 0 0" xyaxes="{xy}">
        <joint name="rod" type="ball" damping="0.03"/>
        <inertial pos="{L / 2:.17g} 0.002 0" mass="0.2" diaginertia="2e-4 1.5e-3 1.6e-3"/>
      </body>
    </body>
    <body name="rocker" pos="0.3 0.25 0.2">
      <joint name="rocker" type="hinge" axis="1 0.3 0.2"/>
      <inertial pos="0 -0.1 0.01" mass="0.4" diaginertia="2e-3 1e-4 2e-3"/>
    </body>
{PENDULUM if pendulum else ""}  </worldbody>
  <equality>
    <connect body1="rod" body2="rocker" anchor="{L:.17g} 0 0"/>
  </equality>
  <actuator>
    <motor name="crank" joint="crank"/>
  </actuator>
  <keyframe>
    <key name="turned" qpos="0 0.9238795325112867 0 0 0.3826834323650898 0{' 1 0 0 0' if pendulum else ''}"/>
  </keyframe>
</mujoco>
"""


@pytest.fixture(scope="module")
def rssr(tmp_path_factory):
    """(xml path, the imported mechanism)."""
    tmp = tmp_path_factory.mktemp("ball")
    xml = tmp / "rssr.xml"
    xml.write_text(rssr_xml())
    out = tmp / "rssr.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 0
    return xml, cg.load_mechanism(out)


def test_the_ball_is_a_spherical_joint_and_its_spin_is_independent(rssr):
    _, mech = rssr
    assert mech.coordinates == ("crank", "rod_1", "rod_2", "rod_3", "rocker")
    rod = next(j for j in mech.joints if j.name == "rod")
    assert rod.kind == "spherical" and not rod.actuated
    R = np.array(rod.orientation)            # the ball body's axes in its parent's frame: z, y, x in that order
    assert np.allclose(np.array(rod.axes), R.T[[2, 1, 0]], atol=1e-15)
    assert mech.independent == ("crank", "rod_3")     # the rod's spin about its own axis: no loop fixes it


def _chart_ref(xml: Path) -> MujocoProjected:
    return MujocoProjected(xml, ["crank", "rod[2]"], charts={"rod": euler_zyx_chart(IDENTITY)})


@pytest.mark.slow
def test_d_cqd_g_match_mujoco_in_the_same_chart(rssr, tmp_path):
    """20 continuation points, random rates: ccgen's D, C q̇, g, the ball's damping (passive) and q' are MuJoCo's,
    projected in the chart."""
    xml, mech = rssr
    t0 = time.perf_counter()
    model = cg.build(mech, workdir=tmp_path)
    print(f"rssr: generated and compiled in {time.perf_counter() - t0:.2f} s")
    ref = _chart_ref(xml)
    pts = continuation_points(ref, n=20)
    rng = np.random.default_rng(7)
    q = np.array([ref.q_indep(x) for x in pts])
    qd = rng.uniform(-2.0, 2.0, q.shape)      # rad/s
    t0 = time.perf_counter()
    for _ in range(10):
        res = model.eval(q, qd)
    per_point = (time.perf_counter() - t0) / (10 * len(q))
    assert np.all(res["status"] == 0), res["status"]
    want = [ref.projected(x, v) for x, v in zip(pts, qd)]
    res["passive"], st = model.passive(q, qd)
    assert np.all(st == 0)
    # q' is the reference's full coordinates (the chart's angles): the same closed configuration
    turns = np.remainder(res["qp"] - np.array(pts) + np.pi, 2 * np.pi) - np.pi
    assert float(np.max(np.abs(turns))) < 1e-9       # rad: two Newton solves to 1e-13 m on a 0.1 m crank
    for key, attr in (("D", "D"), ("Cqdot", "Cqd"), ("g", "g"), ("passive", "passive")):
        v = np.array([getattr(p, attr) for p in want]).reshape(res[key].shape)
        scale = float(np.max(np.abs(v)))
        assert scale > 0
        err = float(np.max(np.abs(res[key] - v))) / scale
        assert err <= RTOL, (key, err)
        print(f"rssr: {key} agrees to {err:.2g} relative")
    print(f"rssr: eval {per_point * 1e6:.1f} us per point")


def test_the_spin_column_is_zero(rssr):
    """The loop Jacobian's column of the spin is exactly zero: MuJoCo's rows in the chart, at a closed point."""
    xml, _ = rssr
    ref = _chart_ref(xml)
    x = continuation_points(ref, n=1)[0]
    E = ref.rows(ref.qpos(x))[0] @ ref._T(x)
    assert float(np.max(np.abs(E[:, 3]))) < 1e-15 and float(np.max(np.abs(E[:, :3]))) > 0.01


@pytest.mark.slow
def test_gimbal_lock_is_near_singular(tmp_path):
    """A ball on no loop has three independent angles; with its middle one b at 90 deg minus 1e-7 rad (|cos b| below
    GIMBAL_COS_MIN = 1e-6) the model and sigma answer NEAR_SINGULAR; at 1e-3 rad they answer, and D, C q̇, g agree
    with MuJoCo there too."""
    xml = tmp_path / "pend.xml"
    xml.write_text(rssr_xml(pendulum=True))
    out = tmp_path / "pend.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    assert mech.independent == ("crank", "rod_3", "bob_1", "bob_2", "bob_3")
    model = cg.build(mech, workdir=tmp_path)
    near = NEAR_SINGULAR
    q = np.array([[0.1, 0.2, 0.3, np.pi / 2 - 1e-7, -0.4], [0.1, 0.2, 0.3, -np.pi / 2 + 1e-7, -0.4],
                  [0.1, 0.2, 0.3, np.pi / 2 - 1e-3, -0.4], [0.1, 0.2, 0.3, 0.5, -0.4]])
    qd = np.full(q.shape, 0.3)
    res = model.eval(q, qd)
    assert list(res["status"]) == [near, near, 0, 0], res["status"]
    _, st = model.sigma(q)
    assert list(st) == [near, near, 0, 0]
    ref = MujocoProjected(xml, ["crank", "rod[2]", "bob[0]", "bob[1]", "bob[2]"],
                          charts={"rod": euler_zyx_chart(IDENTITY), "bob": euler_zyx_chart(IDENTITY)})
    for i, tol in ((2, RTOL), (3, RTOL)):
        want = ref.projected(q[i], qd[i])
        for key, v in (("D", want.D), ("Cqdot", want.Cqd), ("g", want.g)):
            err = float(np.max(np.abs(res[key][i].reshape(v.shape) - v))) / float(np.max(np.abs(v)))
            assert err <= tol, (key, i, err)
            print(f"pendulum point {i}: {key} agrees to {err:.2g} relative")


def test_keyframe_quaternion_is_the_chart_angles(tmp_path):
    """A keyframe's ball quaternion becomes z-y'-x'' angles: here a turn of 45 deg about the body's z."""
    xml = tmp_path / "rssr.xml"
    xml.write_text(rssr_xml())
    m = mujoco.MjModel.from_xml_path(str(xml))
    angles = mjcf_balls.zyx_angles(m.key("turned").qpos[1:5])
    assert np.allclose(angles, (np.pi / 4, 0.0, 0.0), atol=1e-15)
    a, b, c = 0.3, -0.7, 1.1
    quat = euler_zyx_chart(IDENTITY)(np.array([a, b, c]))[0]
    assert np.allclose(mjcf_balls.zyx_angles(quat), (a, b, c), atol=1e-14)


def test_ball_stiffness_and_armature_are_refused(tmp_path):
    xml = tmp_path / "stiff.xml"
    xml.write_text(rssr_xml().replace('type="ball" damping="0.03"/>', 'type="ball" stiffness="3" armature="0.1"/>'))
    with pytest.raises(SpecError) as exc:
        mjcf_import.convert(xml)
    lines = exc.value.lines
    assert any("joint 'rod' (ball): its stiffness 3 is refused" in s for s in lines), lines
    assert any("joint 'rod' (ball): its armature is refused" in s for s in lines), lines


def test_cassie_without_fix_base_points_to_the_flag(tmp_path):
    """The published Cassie: its ball joints import now, so the one blocker left at the joint types is the free
    joint, whose line names --fix-base."""
    with pytest.raises(SpecError) as exc:
        mjcf_import.convert(CASSIE / "cassie.xml")
    lines = exc.value.lines
    assert len(lines) == 1 and "joint '#1' (free)" in lines[0] and "pass --fix-base" in lines[0], lines
    assert "not modelled" in lines[0]


def test_cassie_fix_base_structure(tmp_path):
    """--fix-base --keyframe home: the pelvis held at home's pose, 26 hinges (20 joints and the 2 x 3 angles of the
    Achilles rods' balls), 4 connects; the key's quaternions are the chart's angles; and the rewritten model's joint
    space inertia is MuJoCo's own fixed-base model's in the same chart (T^T M T, tests/mjcf_projected.py), so the
    hinges are the chart. It imports: 16 independent coordinates (10 motors, 4 springs, the 2 spins), 4 loops (the
    foot four-bars with 2 rows each, item 8)."""
    path = CASSIE / "cassie.xml"
    m0 = mujoco.MjModel.from_xml_path(str(path))
    notes: list[str] = []
    t0 = time.perf_counter()
    rw = mjcf_balls.rewrite(m0, path, "cassie.xml", True, "home", notes)
    took = time.perf_counter() - t0
    m = rw.model
    assert not rw.problems and rw.fixed == ["cassie-pelvis"]
    assert m.njnt == 26 and m.nq == m.nv == 26
    assert all(int(t) == int(mujoco.mjtJoint.mjJNT_HINGE) for t in m.jnt_type)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    for side in ("left", "right"):
        assert [f"{side}-achilles-rod_{k}" for k in (1, 2, 3)] == [n for n in names if n.startswith(f"{side}-ach")]
    assert m.neq == 4 and all(int(t) == int(mujoco.mjtEq.mjEQ_CONNECT) for t in m.eq_type)
    assert any("--fix-base: body 'cassie-pelvis' held at the pose of keyframe 'home'" in n for n in notes), notes
    balls = {"left-achilles-rod": euler_zyx_chart(IDENTITY), "right-achilles-rod": euler_zyx_chart(IDENTITY)}
    ref = MujocoProjected(path, [], keyframe="home", fix_base=True, charts=balls)
    x = ref.coords(ref.qpos_ref)
    key = m.key("home").qpos
    assert np.allclose(key, x, atol=1e-12)           # rad: home's quaternions, as the chart's angles
    d = mujoco.MjData(m)
    d.qpos[:] = key
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    ref._forward(ref.qpos(x))
    M0 = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(ref.m, ref.d, M0)
    T = ref._T(x)         # qvel = T x': the charts' W blocks
    # both are MuJoCo's CRBA and RNE on one body tree in double: rounding (1e-16) times a few hundred operations
    assert float(np.max(np.abs(M - T.T @ M0 @ T))) <= 1e-12 * float(np.max(np.abs(M0)))
    assert float(np.max(np.abs(d.qfrc_bias - T.T @ ref.d.qfrc_bias))) <= 1e-12 * float(np.max(np.abs(ref.d.qfrc_bias)))
    print(f"cassie rewrite: {took:.3f} s")
    data = tomllib.loads(mjcf_import.convert(path, keyframe="home", fix_base=True)[0])
    assert len(data["loop"]) == 4 and len(data["assembly"]["reference"]) == 26
    ind = data["independent"]
    assert len(ind) == 16 and {"left_achilles_rod_3", "right_achilles_rod_3", "left_shin", "right_shin",
                                "left_heel_spring", "right_heel_spring"} <= set(ind)      # 10 motors, 4 springs, 2 spins


def test_cassie_left_leg_imports():
    """The left-leg cut at home: its ball is a spherical joint, the springs and the rod's spin are independent, and
    the foot four-bar keeps 2 rows in the tarsus frame (item 8)."""
    data = tomllib.loads(mjcf_import.convert(CASSIE / "left_leg.xml", keyframe="home")[0])
    assert data["independent"] == ["left_hip_roll", "left_hip_yaw", "left_hip_pitch", "left_knee", "left_foot",
                                   "left_shin", "left_heel_spring", "left_achilles_rod_3"]
    assert [j["kind"] for j in data["joint"] if j["name"] == "left_achilles_rod"] == ["spherical"]


def test_fix_base_reference_matches_the_importers_pose():
    """The rewritten model's held pelvis is tests/mjcf_projected.py's fixed_base_model's: the same world poses."""
    path = CASSIE / "cassie.xml"
    m0 = mujoco.MjModel.from_xml_path(str(path))
    rw = mjcf_balls.rewrite(m0, path, "cassie.xml", True, "home", [])
    ref = fixed_base_model(path, "home")
    assert np.allclose(rw.model.body_pos, ref.body_pos, atol=1e-15)
    assert np.allclose(rw.model.body_quat, ref.body_quat, atol=1e-15)


def test_a_planar_four_bar_with_a_ball_coupler_imports():
    """tests/data/mjcf_bad_ball.xml, once refused: the coupler's ball is a spherical joint, its spin independent."""
    text, _ = mjcf_import.convert(DATA / "mjcf_bad_ball.xml")
    data = tomllib.loads(text)
    assert data["independent"] == ["crank_angle", "coupler_angle_3"]
    assert [j["kind"] for j in data["joint"]] == ["revolute", "spherical", "revolute"]


def test_the_export_of_a_spherical_joint_loads_in_mujoco(rssr):
    """ccgen export writes the spherical joint as three hinges in one body: MuJoCo loads it, and at the reference
    its joint-space inertia is the imported file's own (MuJoCo on both, in the same chart)."""
    from codegen.mjcf import exporter
    xml, mech = rssr
    m = mujoco.MjModel.from_xml_string(exporter.to_xml(mech))
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert names == list(mech.coordinates)
    assert all(int(t) == int(mujoco.mjtJoint.mjJNT_HINGE) for t in m.jnt_type)
    ref = _chart_ref(xml)
    x = continuation_points(ref, n=1)[0]
    d = mujoco.MjData(m)
    d.qpos[:] = x
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    ref._forward(ref.qpos(x))
    M0 = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(ref.m, ref.d, M0)
    T = ref._T(x)
    # the export gives massless frames 1e-12 kg and zero moments 1e-12 kg m^2 (exporter.EPS_*): far below 1e-9
    assert float(np.max(np.abs(M - T.T @ M0 @ T))) <= 1e-9 * float(np.max(np.abs(M0)))


@pytest.mark.parametrize("change, words", [
    ({"axes": [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [0.0, 0.01, 1.0]]}, "three axes must be orthogonal"),
    ({"axes": [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]}, "axes: expected three 3-vectors"),
    ({"axis": [0.0, 0.0, 1.0]}, "axis: a spherical joint has three axes"),
    ({"motor_inertia": 1e-3}, "motor_inertia: a spherical joint has no motor"),
    ({"stiffness": 1.0}, "a spherical joint takes damping only"),
    ({"damping": [0.1, 0.2, 0.1]}, "a spherical joint's damping is one number"),
])
def test_spherical_joint_refusals(change, words, tmp_path):
    from codegen.spec import mechanism as mechanism_mod
    xml = tmp_path / "rssr.xml"
    xml.write_text(rssr_xml())
    data = tomllib.loads(mjcf_import.convert(xml)[0])
    rod = next(j for j in data["joint"] if j["name"] == "rod")
    rod.update(change)
    with pytest.raises(SpecError) as exc:
        mechanism_mod.parse(data, "t.toml")
    assert str(exc.value).startswith("t.toml: joint[1].") and words in str(exc.value), str(exc.value)


@pytest.mark.slow
def test_the_whole_fixed_base_cassie_matches_mujoco(tmp_path):
    """Cassie, --fix-base --keyframe home: 26 coordinates, 4 loops (the foot four-bars with 2 rows each), 16
    independent (10 motors, 4 springs, 2 spins); D, C q̇, g and passive (springs, the joints' and the balls'
    damping) at 20 continuation points against MuJoCo's projected dynamics of the published file (its free joint
    held by tests/mjcf_projected.py's fixed_base_model) in the same charts. Measured (2 cores shared with other
    jobs): generation 10-24 s, the C compile 29-143 s, eval ~80 us per point; agreement 4e-14 (D), 9e-14 (C q̇),
    1e-13 (g), 4e-16 (passive)."""
    xml = CASSIE / "cassie.xml"
    out = tmp_path / "cassie.toml"
    assert cli.main(["import", str(xml), "--fix-base", "--keyframe", "home", "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    assert mech.singular_det_tol <= 1e-9     # scaled to its size (1e-6 L^10); its |det psi_q'| at home is 2.6e-7
    assert len(mech.coordinates) == 26 and len(mech.loops) == 4 and len(mech.independent) == 16
    t0 = time.perf_counter()
    model = cg.build(mech, workdir=tmp_path)
    print(f"cassie: generated and compiled in {time.perf_counter() - t0:.1f} s")
    ind = [c.replace("_", "-").replace("-rod-3", "-rod[2]") for c in mech.independent]    # MuJoCo's names
    chart = euler_zyx_chart(IDENTITY)
    ref = MujocoProjected(xml, ind, keyframe="home", fix_base=True,
                          charts={"left-achilles-rod": chart, "right-achilles-rod": chart})
    pts = continuation_points(ref, n=20)
    q = np.array([ref.q_indep(x) for x in pts])
    qd = np.random.default_rng(3).uniform(-1.0, 1.0, q.shape)      # rad/s
    res = model.eval(q, qd)
    assert np.all(res["status"] == 0), res["status"]
    res["passive"], st = model.passive(q, qd)
    assert np.all(st == 0)
    turns = np.remainder(res["qp"] - np.array(pts) + np.pi, 2 * np.pi) - np.pi
    assert float(np.max(np.abs(turns))) < 1e-9       # rad: both close the loops to ~1e-13 m
    want = [ref.projected(x, v) for x, v in zip(pts, qd)]
    for key, attr in (("D", "D"), ("Cqdot", "Cqd"), ("g", "g"), ("passive", "passive")):
        v = np.array([getattr(p, attr) for p in want]).reshape(res[key].shape)
        err = float(np.max(np.abs(res[key] - v))) / float(np.max(np.abs(v)))
        assert err <= RTOL, (key, err)
        print(f"cassie: {key} agrees to {err:.2g} relative")
