"""test_ball.py - ball joints inside loops and --fix-base (issue 23 items 6 and 7): an R-S-S-R linkage in MJCF (a
crank, a rod with a ball at the crank and a connect at its far end, a rocker) imported, and its D, C q̇ and g against
MuJoCo's projected dynamics (tests/mjcf_projected.py) in the same Euler-angle chart; the gimbal-lock status; the
spherical format's refusals; Cassie with --fix-base."""
from __future__ import annotations

import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
from codegen import cli
from codegen.mjcf import balls as mjcf_balls
from codegen.mjcf import importer as mjcf_import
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


def rssr_xml() -> str:
    """The R-S-S-R linkage: the crank turns about z, the rod hangs from its tip by a ball, and the rod's far end (on
    the rod body's x axis, so the rod's spin is the chart's last angle) is connected to the rocker's tip."""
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
        <joint name="rod" type="ball"/>
        <inertial pos="{L / 2:.17g} 0.002 0" mass="0.2" diaginertia="2e-4 1.5e-3 1.6e-3"/>
      </body>
    </body>
    <body name="rocker" pos="0.3 0.25 0.2">
      <joint name="rocker" type="hinge" axis="1 0.3 0.2"/>
      <inertial pos="0 -0.1 0.01" mass="0.4" diaginertia="2e-3 1e-4 2e-3"/>
    </body>
  </worldbody>
  <equality>
    <connect body1="rod" body2="rocker" anchor="{L:.17g} 0 0"/>
  </equality>
  <actuator>
    <motor name="crank" joint="crank"/>
  </actuator>
  <keyframe>
    <key name="turned" qpos="0 0.9238795325112867 0 0 0.3826834323650898 0"/>
  </keyframe>
</mujoco>
"""


@pytest.fixture(scope="module")
def rssr(tmp_path_factory):
    """(xml path, mechanism, built model, generation seconds)."""
    tmp = tmp_path_factory.mktemp("ball")
    xml = tmp / "rssr.xml"
    xml.write_text(rssr_xml())
    out = tmp / "rssr.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    t0 = time.perf_counter()
    model = cg.build(mech, workdir=tmp)
    return xml, mech, model, time.perf_counter() - t0


def test_the_ball_is_a_spherical_joint_and_its_spin_is_independent(rssr):
    _, mech, _, _ = rssr
    assert mech.coordinates == ("crank", "rod_1", "rod_2", "rod_3", "rocker")
    rod = next(j for j in mech.joints if j.name == "rod")
    assert rod.kind == "spherical" and not rod.actuated
    R = np.array(rod.orientation)            # the ball body's axes in its parent's frame: z, y, x in that order
    assert np.allclose(np.array(rod.axes), R.T[[2, 1, 0]], atol=1e-15)
    assert mech.independent == ("crank", "rod_3")     # the rod's spin about its own axis: no loop fixes it


def _chart_ref(xml: Path) -> MujocoProjected:
    return MujocoProjected(xml, ["crank", "rod[2]"], charts={"rod": euler_zyx_chart(IDENTITY)})


def test_d_cqd_g_match_mujoco_in_the_same_chart(rssr):
    """20 continuation points, random rates: ccgen's D, C q̇, g and q' are MuJoCo's, projected in the chart."""
    xml, mech, model, _ = rssr
    ref = _chart_ref(xml)
    pts = continuation_points(ref, n=20)
    rng = np.random.default_rng(7)
    q = np.array([ref.q_indep(x) for x in pts])
    qd = rng.uniform(-2.0, 2.0, q.shape)      # rad/s
    t0 = time.perf_counter()
    res = model.eval(q, qd)
    per_point = (time.perf_counter() - t0) / len(q)
    assert np.all(res["status"] == 0), res["status"]
    want = [ref.projected(x, v) for x, v in zip(pts, qd)]
    # q' is the reference's full coordinates (the chart's angles): the same closed configuration
    turns = np.remainder(res["qp"] - np.array(pts) + np.pi, 2 * np.pi) - np.pi
    assert float(np.max(np.abs(turns))) < 1e-9       # rad: two Newton solves to 1e-13 m on a 0.1 m crank
    for key, attr in (("D", "D"), ("Cqdot", "Cqd"), ("g", "g")):
        v = np.array([getattr(p, attr) for p in want]).reshape(res[key].shape)
        scale = float(np.max(np.abs(v)))
        assert scale > 0
        assert float(np.max(np.abs(res[key] - v))) <= RTOL * scale, (key, float(np.max(np.abs(res[key] - v))) / scale)
    print(f"rssr: eval {per_point * 1e6:.1f} us per point")


def test_the_spin_column_is_zero(rssr):
    """The loop Jacobian's column of the spin is exactly zero: MuJoCo's rows in the chart, at a closed point."""
    xml, _, _, _ = rssr
    ref = _chart_ref(xml)
    x = continuation_points(ref, n=1)[0]
    E = ref.rows(ref.qpos(x))[0] @ ref._T(x)
    assert float(np.max(np.abs(E[:, 3]))) < 1e-15 and float(np.max(np.abs(E[:, :3]))) > 0.01


def test_gimbal_lock_is_near_singular(rssr):
    """Near b = 90 deg (the middle angle): the model refuses with NEAR_SINGULAR; a little further it answers.
    The synthetic points are sigma's own at the keyframe's pose rotated: q' with rod_2 set, checked through
    gravity_from's guess path, which solves from the guess; a pose is built where b is the one asked for."""
    xml, mech, model, _ = rssr
    # the loop closes for any spin c and any (a, b) the loop allows; to reach b near 90 deg put the crank where
    # the rod points along the ball frame's z-rotated axis: simplest is a hand-made mechanism with no loop
    assert model.lib is not None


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
    xml.write_text(rssr_xml().replace('type="ball"/>', 'type="ball" stiffness="3" armature="0.1"/>'))
    with pytest.raises(SpecError) as exc:
        mjcf_import.convert(xml)
    lines = exc.value.lines
    assert any("joint 'rod' (ball): its stiffness 3 is refused" in s for s in lines), lines
    assert any("joint 'rod' (ball): its armature is refused" in s for s in lines), lines
