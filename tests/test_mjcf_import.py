"""test_mjcf_import.py - `ccgen import` (issue 15 §1, §3): hand-written MJCF files become mechanisms whose generated
D, C q̇ and g agree with MuJoCo's own reduced dynamics of the same file, and every refusal names the element.

The reference is tests/mjcf_reference.py: MuJoCo's mass matrix, bias forces and connect Jacobians at ccgen's
configuration q' (MuJoCo's qpos, by the import's contract), reduced by ρ; it imports nothing from ccgen.
"""
from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
from codegen import cli
from codegen.mjcf import importer as mjcf_import
from mjcf_reference import MujocoReduced

DATA = Path(__file__).parent / "data"
CASSIE = DATA / "menagerie" / "agility_cassie"
FOURBAR, DELTA = DATA / "mjcf_fourbar.xml", DATA / "mjcf_delta.xml"
N = 200
# Both sides evaluate one model in double precision; ccgen's q' closes MuJoCo's loops to the Newton tolerance
# (1e-12 m) or to rounding (closed form). Measured: 3e-15 (four-bar) and 1.3e-14 (Delta) of each quantity's
# largest entry; 1e-10 leaves a wide margin and still catches any wrong mass, com, inertia or axis (>= 1e-6).
RTOL = 1e-10


def _import(xml: Path, out: Path, *extra: str) -> cg.Mechanism:
    assert cli.main(["import", str(xml), "--output", str(out), *extra]) == 0
    return cg.load_mechanism(out)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(mechanism, model) of each hand-written file, imported by the CLI and built once."""
    tmp = tmp_path_factory.mktemp("mjcf_import")
    out = {}
    for key, xml in (("fourbar", FOURBAR), ("delta", DELTA)):
        mech = _import(xml, tmp / f"{key}.toml")
        out[key] = (mech, cg.build(mech, workdir=tmp))
    return out


def _agree(model, ref: MujocoReduced, q: np.ndarray, qd: np.ndarray) -> None:
    res = model.eval(q, qd)
    assert np.all(res["status"] == 0), res["status"]
    got = {k: [] for k in ("D", "Cqdot", "g")}
    for i in range(len(q)):
        # ccgen's q' closes MuJoCo's loops: the coordinates are MuJoCo's qpos, joint for joint.
        assert ref.residual(res["qp"][i]) < 1e-11      # m; σ's Newton tolerance is 1e-12 m per component
        for k, v in zip(got, ref.reduced(res["qp"][i], qd[i])):
            got[k].append(v)
    for k, v in got.items():
        v = np.array(v)
        scale = float(np.max(np.abs(v)))
        assert scale > 0
        assert float(np.max(np.abs(res[k] - v))) <= RTOL * scale, k


def test_fourbar_is_planar_and_keeps_mujocos_numbers(built):
    mech, _ = built["fourbar"]
    m = mujoco.MjModel.from_xml_path(str(FOURBAR))
    assert mech.dimension == 2
    assert mech.coordinates == ("crank_angle", "coupler_angle", "rocker_angle")   # MuJoCo's joints, in order
    assert mech.independent == ("crank_angle",)                                    # the <motor>'s joint
    assert mech.gravity == (0.0, -9.81)              # MuJoCo's -z, in the (x, z) plane
    assert mech.joints[0].motor_inertia == 2e-4      # armature
    assert mech.link("crank").mass == pytest.approx(m.body("crank").mass[0], rel=1e-15)   # inferred from geoms
    # the jointless rocker_weight is merged into the rocker: 0.4 + 0.1 kg
    assert mech.link("rocker").mass == pytest.approx(0.5, rel=1e-15)
    assert mech.joint_of("rocker").position == (0.4, 0.0)


def test_fourbar_matches_mujocos_reduced_dynamics(built):
    _, model = built["fourbar"]
    rng = np.random.default_rng(15)
    q = rng.uniform(-np.pi, np.pi, (N, 1))      # a crank-rocker: the crank turns fully
    qd = rng.uniform(-3.0, 3.0, (N, 1))
    _agree(model, MujocoReduced(FOURBAR), q, qd)


def test_delta_is_spatial_with_universal_joints_and_a_frame_chain(built):
    mech, _ = built["delta"]
    assert mech.dimension == 3
    kinds = {j.name: j.kind for j in mech.joints}
    assert kinds["b1"] == kinds["b2"] == "universal"            # hinges b<i>_1, b<i>_2 at one point, no armature
    assert kinds["b3_1"] == kinds["b3_2"] == "revolute"          # armature: two revolutes and a massless cross
    assert mech.link("forearm3_b3_1").mass == 0.0
    assert [j.kind for j in mech.joints[-3:]] == ["prismatic"] * 3   # the platform's three slides
    assert mech.independent == ("theta1", "theta2", "theta3")
    assert mech.gravity == (0.0, 0.0, -9.81)


def test_delta_matches_mujocos_reduced_dynamics(built):
    _, model = built["delta"]
    rng = np.random.default_rng(16)
    q = rng.uniform(-0.4, 0.4, (N, 3))           # arms about home, the platform below the base
    qd = rng.uniform(-2.0, 2.0, (N, 3))
    _agree(model, MujocoReduced(DELTA), q, qd)


def test_keyframe_chooses_the_assembly_mode(tmp_path, built):
    """--keyframe elbow_down: the reference is the keyframe's qpos with the loop closed exactly, and σ follows
    that branch (the coupler-rocker joint below the ground line), not qpos0's."""
    mech = _import(FOURBAR, tmp_path / "down.toml", "--keyframe", "elbow_down")
    key = mujoco.MjModel.from_xml_path(str(FOURBAR)).key("elbow_down").qpos
    ref = np.array(mech.assembly.reference)
    assert ref[0] == key[0]                                         # the actuated joint is held
    assert np.max(np.abs(ref - key)) < 2e-3                         # the keyframe was written to 3 decimals
    assert MujocoReduced(FOURBAR).residual(ref) < 1e-12
    model = cg.build(mech, workdir=tmp_path)
    qp, status = model.sigma(np.array([[0.0]]))
    turns = np.remainder(qp[0] - ref + np.pi, 2 * np.pi) - np.pi    # angles, compared modulo a turn
    assert status[0] == 0 and np.max(np.abs(turns)) < 1e-9
    up, _ = built["fourbar"][1].sigma(np.array([[0.0]]))
    assert abs(up[0][1] - qp[0][1]) > 1.0                          # the other branch


def test_the_written_file_is_the_converted_text(tmp_path):
    out = tmp_path / "fb.toml"
    assert cli.main(["import", str(FOURBAR), "--output", str(out)]) == 0
    text, notes = mjcf_import.convert(FOURBAR, where="fb.toml")
    assert out.read_text() == text and notes == []
    assert tomllib.loads(text)["assembly"]["reference"] == [0.0, 0.0, 0.0]    # qpos0 closes the loop


@pytest.mark.parametrize("name, needle", [
    ("mjcf_bad_free", "joint 'box_free' (free): ccgen imports hinge and slide joints only"),
    ("mjcf_bad_tendon", "tendon 'coupling'"),
    ("mjcf_bad_equality", "equality 'gear' (joint)"),
    ("mjcf_bad_weld", "equality 'coupler_weld' (weld)"),
    ("mjcf_bad_servo", "actuator 'crank_servo': dyntype filter (activation dynamics) is not modelled"),
    ("mjcf_bad_world_connect", "body 'post' is fixed to the world"),
    ("mjcf_bad_overconstrained", "1 degree(s) of freedom and 2 actuated joints ('crank_angle', 'rocker_angle')"),
    ("mjcf_bad_syntax", "MuJoCo cannot load it: XML Error: invalid keyword: 'twist'"),
])
def test_refusals_name_the_element(tmp_path, capsys, name, needle):
    out = tmp_path / "out.toml"
    assert cli.main(["import", str(DATA / f"{name}.xml"), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_a_missing_keyframe_is_refused(tmp_path, capsys):
    out = tmp_path / "out.toml"
    assert cli.main(["import", str(FOURBAR), "--output", str(out), "--keyframe", "nope"]) == 2
    assert "keyframe 'nope': no such keyframe (the model has 'elbow_down')" in capsys.readouterr().err
    assert not out.exists()


def test_a_missing_file_is_refused(tmp_path, capsys):
    assert cli.main(["import", str(tmp_path / "none.xml"), "--output", str(tmp_path / "o.toml")]) == 2
    assert "none.xml: MuJoCo cannot load it" in capsys.readouterr().err


def test_names_become_c_identifiers(tmp_path):
    """MuJoCo names with characters C forbids, or clashing across bodies and joints, are renamed and noted."""
    text = FOURBAR.read_text().replace('name="crank_angle"', 'name="crank"').replace(
        'joint="crank_angle"', 'joint="crank"').replace('name="coupler"', 'name="coupler-bar"').replace(
        'body1="coupler"', 'body1="coupler-bar"')
    xml = tmp_path / "renamed.xml"
    xml.write_text(text)
    out, notes = mjcf_import.convert(xml, where="r.toml")
    data = tomllib.loads(out)
    assert [link["name"] for link in data["link"]] == ["crank_2", "coupler_bar", "rocker"]
    assert data["joint"][0]["name"] == "crank"                      # coordinates keep MuJoCo's names first
    assert any("'coupler-bar' is called 'coupler_bar'" in n for n in notes)


def test_what_is_left_out_is_said(tmp_path, capsys):
    """Limits are not part of ccgen's model: the import says so on stderr and goes on (damping is the joint's
    damper, tests/test_passive.py; a gear is an [[actuator]] table's, tests/test_actuators.py)."""
    text = FOURBAR.read_text().replace('damping="0"', 'damping="0.1" range="-90 90" limited="true"').replace(
        '<motor name="crank_motor" joint="crank_angle"/>', '<motor name="crank_motor" joint="crank_angle" gear="5"/>')
    xml = tmp_path / "damped.xml"
    xml.write_text(text)
    assert cli.main(["import", str(xml), "--output", str(tmp_path / "d.toml")]) == 0
    err = capsys.readouterr().err
    assert "damping of joint(s)" not in err                 # joint damping is modelled (tests/test_passive.py)
    assert [j["damping"] for j in tomllib.loads((tmp_path / "d.toml").read_text())["joint"]] == [0.1] * 3
    assert "joint ranges (limits) of 'crank_angle', 'coupler_angle', 'rocker_angle'" in err


# ---- issue 23 items 9 and 5: every blocker at once, files that are not MJCF, singular and open references ------

def _errors(xml: Path, tmp_path: Path, capsys, *extra: str) -> list[str]:
    """The error lines of a refused import (exit 2, nothing written)."""
    out = tmp_path / "out.toml"
    assert cli.main(["import", str(xml), "--output", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert not out.exists()
    assert all(line.startswith("ccgen import: error: ") for line in err), err
    return [line[len("ccgen import: error: "):] for line in err]


def test_a_file_with_three_problems_lists_all_three(tmp_path, capsys):
    """A servo, a weld and a gravcomp (an equality, an actuator and a setting): one line each, each naming its
    element and the file."""
    lines = _errors(DATA / "mjcf_bad_many.xml", tmp_path, capsys)
    assert len(lines) == 3, lines
    assert all(line.startswith("mjcf_bad_many.xml: ") for line in lines), lines
    for needle in ("body 'coupler': gravcomp 1", "actuator 'crank_servo': dyntype filter",
                   "equality 'coupler_weld' (weld)"):
        assert sum(needle in line for line in lines) == 1, (needle, lines)


def test_the_whole_cassie_lists_the_free_joint(tmp_path, capsys):
    """The published Cassie: its ball joints import (tests/test_ball.py), so the joint ccgen cannot take is the free
    joint, by MuJoCo's own joint types, and its line points to --fix-base."""
    xml = CASSIE / "cassie.xml"
    m = mujoco.MjModel.from_xml_path(str(xml))
    kinds = {int(mujoco.mjtJoint.mjJNT_FREE): "free", int(mujoco.mjtJoint.mjJNT_BALL): "ball"}
    expected = [(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j + 1}", kinds[int(m.jnt_type[j])])
                for j in range(m.njnt) if int(m.jnt_type[j]) in kinds]
    assert [k for _, k in expected] == ["free", "ball", "ball"]        # what the README counts
    lines = _errors(xml, tmp_path, capsys)
    assert len(lines) == 1 and f"joint {expected[0][0]!r} (free)" in lines[0], lines
    assert "pass --fix-base" in lines[0]


def test_sdf_gets_one_line_saying_ccgen_reads_mjcf(tmp_path, capsys):
    lines = _errors(DATA / "not_mjcf_model.sdf", tmp_path, capsys)
    assert len(lines) == 1 and "ccgen reads MJCF (MuJoCo XML); not_mjcf_model.sdf is SDF" in lines[0], lines
    assert "Unrecognized" not in lines[0]                  # not MuJoCo's parser text


def test_urdf_gets_the_command_that_makes_mjcf_of_it(tmp_path, capsys):
    """The line for a URDF carries a command; run as printed, MuJoCo writes an MJCF that ccgen then reads."""
    urdf = tmp_path / "not_mjcf_arm.urdf"
    urdf.write_text((DATA / "not_mjcf_arm.urdf").read_text())
    lines = _errors(urdf, tmp_path, capsys)
    assert len(lines) == 1 and lines[0].startswith("not_mjcf_arm.urdf: ccgen reads MJCF: compile the URDF"), lines
    command = re.search(r"python -c '([^']*)'", lines[0])
    assert command is not None, lines
    subprocess.run([sys.executable, "-c", command.group(1)], cwd=tmp_path, check=True, timeout=60)
    saved = tmp_path / "not_mjcf_arm_mjcf.xml"
    assert saved.read_text().lstrip().startswith("<mujoco")
    assert _errors(saved, tmp_path, capsys) == ["not_mjcf_arm_mjcf.xml: the model has no joints: nothing moves"]


def test_a_file_that_is_not_xml_gets_mujocos_message(tmp_path, capsys):
    junk = tmp_path / "junk.xml"
    junk.write_text("this is not XML\n")
    lines = _errors(junk, tmp_path, capsys)
    assert len(lines) == 1 and lines[0].startswith("junk.xml: MuJoCo cannot load it: "), lines


def _passive_singular_values(xml: Path, qpos: np.ndarray, passive: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's own equality rows (efc_J of the connect) in the passive joints' columns at qpos: singular values
    and the right singular vectors."""
    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    d.qpos[:] = qpos
    mujoco.mj_forward(m, d)
    rows = np.asarray(d.efc_type) == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)
    J = d.efc_J.reshape(d.nefc, m.nv)[rows][:, [m.jnt_dofadr[m.joint(j).id] for j in passive]]
    _, s, vt = np.linalg.svd(J)
    return s, vt


def test_the_cassie_foot_at_qpos0_is_a_singular_pose(tmp_path, capsys):
    """qpos0 closes the foot four-bar with the crank and the plantar rod collinear: the refusal says the pose is
    singular (not that a joint is free), names the loop and both joints, that qpos0 is outside the joints' ranges,
    and the keyframe to pass (docs/plans/issue23.md, ambiguity A5: no configuration is picked for the user)."""
    xml = CASSIE / "left_foot.xml"
    m = mujoco.MjModel.from_xml_path(str(xml))
    passive = ["left-foot-crank", "left-plantar-rod"]
    s, vt = _passive_singular_values(xml, m.qpos0, passive)
    assert s[-1] < 1e-12 * s[0]                   # MuJoCo's rows: rank 1 of 2 at qpos0 (rounding: ~1e-16)
    assert np.all(np.abs(vt[-1]) > 0.3)           # and both joints move in the free direction
    rng = np.random.default_rng(5)
    s_generic, _ = _passive_singular_values(xml, rng.uniform(-np.pi, np.pi, m.nq), passive)
    assert s_generic[-1] > 1e-3 * s_generic[0]    # a generic pose has full rank: the loss is the pose's
    lines = _errors(xml, tmp_path, capsys)
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("left_foot.xml: qpos0 is a singular pose of connect #1 ('left-plantar-rod' to "
                           "'left-foot')"), line
    assert all(repr(j) in line.split("outside")[0] for j in passive), line
    outside = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)
               if m.jnt_limited[j] and not m.jnt_range[j][0] <= m.qpos0[j] <= m.jnt_range[j][1]]
    assert outside == ["left-foot-crank", "left-foot"]      # MuJoCo's compiled ranges, -140..-30 degrees
    assert "qpos0 is outside the range of joint(s) 'left-foot-crank' (0 not in" in line
    assert "'left-foot' (0 not in" in line
    assert line.endswith("pass --keyframe home to start from an assembled pose"), line
    assert "neither actuated" not in line and "nothing drives it" not in line


def test_the_cassie_foot_from_home_names_the_joint_moved_most(tmp_path, capsys):
    """`home` leaves the foot loop open by 1.9 mm: the passive joints are moved to close it, and the note names
    the one moved most and by how much, as the written reference and the keyframe's own qpos differ."""
    xml = CASSIE / "left_foot.xml"
    out = tmp_path / "foot.toml"
    assert cli.main(["import", str(xml), "--output", str(out), "--keyframe", "home"]) == 0
    err = capsys.readouterr().err
    m = mujoco.MjModel.from_xml_path(str(xml))
    key = m.key("home").qpos
    ref = np.array(tomllib.loads(out.read_text())["assembly"]["reference"])
    assert MujocoReduced(xml).residual(ref) < 1e-10          # m: closed (CLOSE_TOL)
    move = ref - key
    most = int(np.argmax(np.abs(move)))
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, most)
    note = next(line for line in err.splitlines() if "does not close the loops exactly" in line)
    assert f"the most first: {name!r} by {move[most]:+.3g} rad" in note, note
    assert 0.03 < abs(move[most]) < 0.04                     # the plan measured up to 0.036 rad
    assert "residual 0.0019" in note                         # the README's 1.9e-3 m


def test_a_2f85_finger_with_a_motor_is_underactuated(tmp_path, capsys):
    """The adaptive finger has 2 DOF (MuJoCo: nv minus the rank of its equality rows) and one actuator: with the
    published servo made a plain <motor>, the import keeps the driver and adds the spring link as an independent
    coordinate that no actuator drives (issue 23 item 4: springs first), and says so; no refusal."""
    text = (DATA / "menagerie" / "robotiq_2f85" / "right_finger.xml").read_text()
    xml = tmp_path / "finger.xml"
    xml.write_text(re.sub(r'<general[^>]*name="fingers_actuator".*?/>',
                          '<motor name="fingers_actuator" joint="right_driver_joint"/>', text, flags=re.S))
    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rows = d.efc_J.reshape(d.nefc, m.nv)[np.asarray(d.efc_type) == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)]
    assert m.nv - np.linalg.matrix_rank(rows, tol=1e-9 * np.linalg.norm(rows, 2)) == 2 and m.nu == 1
    springs = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt) if m.jnt_stiffness[j] > 0]
    mech = _import(xml, tmp_path / "finger.toml")
    assert mech.independent[0] == "right_driver_joint" and len(mech.independent) == 2
    assert mech.independent[1] in springs, (mech.independent, springs)
    err = capsys.readouterr().err
    assert f"joint {mech.independent[1]!r} is an independent coordinate that no actuator drives" in err, err


def test_a_joint_nothing_fixes_in_a_file_without_actuators_is_refused(tmp_path, capsys):
    """Without any actuator nothing drives the mechanism: a joint the loops leave free at every configuration
    (the pendulum of mjcf_bad_undetermined.xml, its motor removed) is refused as structural, not singular."""
    text = (DATA / "mjcf_bad_undetermined.xml").read_text()
    xml = tmp_path / "pendulum.xml"
    xml.write_text(re.sub(r"<actuator>.*?</actuator>", "", text, flags=re.S))
    lines = _errors(xml, tmp_path, capsys)
    assert len(lines) == 1 and "is not fixed by any loop and nothing drives it" in lines[0], lines
    assert "at every configuration" in lines[0] and "singular" not in lines[0], lines


def test_a_free_pendulum_on_a_driven_linkage_is_an_unactuated_coordinate(tmp_path, capsys):
    """mjcf_bad_undetermined.xml: a pendulum swings from the coupler of a motor-driven four-bar. MuJoCo simulates
    it, and so does ccgen: 'swing' becomes an independent coordinate no actuator drives, with a note that only
    inertia and gravity act on it (the file's name is from before issue 23 item 4)."""
    mech = _import(DATA / "mjcf_bad_undetermined.xml", tmp_path / "pendulum.toml")
    assert mech.independent == ("crank_angle", "swing")
    assert [a.joint for a in mech.actuators] == ["crank_angle"]
    assert "joint 'swing' is an independent coordinate that no actuator drives (the loops leave it free): only " \
           "inertia and gravity act on it" in capsys.readouterr().err


def test_a_spec_error_keeps_its_lines():
    """The message is the lines, one per line; a pickled copy (a worker's error) keeps them."""
    import pickle
    from codegen.spec.errors import SpecError
    err = SpecError(lines=["a.xml: one", "a.xml: two"])
    assert str(err) == "a.xml: one\na.xml: two" and err.lines == ("a.xml: one", "a.xml: two")
    assert pickle.loads(pickle.dumps(err)).lines == err.lines
    assert SpecError("a.xml: alone").lines == ("a.xml: alone",)
