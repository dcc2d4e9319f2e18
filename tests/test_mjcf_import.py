"""test_mjcf_import.py - `ccgen import` (issue 15 §1, §3): hand-written MJCF files become mechanisms whose generated
D, C q̇ and g agree with MuJoCo's own reduced dynamics of the same file, and every refusal names the element.

The reference is tests/mjcf_reference.py: MuJoCo's mass matrix, bias forces and connect Jacobians at ccgen's
configuration q' (MuJoCo's qpos, by the import's contract), reduced by ρ; it imports nothing from ccgen.
"""
from __future__ import annotations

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
    ("mjcf_bad_ball", "joint 'coupler_angle' (ball) is inside a loop"),
    ("mjcf_bad_free", "joint 'box_free' (free): ccgen imports hinge and slide joints only"),
    ("mjcf_bad_tendon", "tendon 'coupling'"),
    ("mjcf_bad_undetermined", "joint 'swing' is neither actuated nor fixed by a loop"),
    ("mjcf_bad_equality", "equality 'gear' (joint)"),
    ("mjcf_bad_weld", "equality 'coupler_weld' (weld)"),
    ("mjcf_bad_servo", "actuator 'crank_servo' is not a <motor>"),
    ("mjcf_bad_world_connect", "body 'post' is fixed to the world"),
    ("mjcf_bad_flipped", "joint 'rocker_angle' turns about the opposite axis to joint 'crank_angle'"),
    ("mjcf_bad_overconstrained", "per actuated joint ('crank_angle', 'rocker_angle')"),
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
    """Limits and gear are not part of ccgen's model: the import says so on stderr and goes on (damping is)."""
    text = FOURBAR.read_text().replace('damping="0"', 'damping="0.1" range="-90 90" limited="true"').replace(
        '<motor name="crank_motor" joint="crank_angle"/>', '<motor name="crank_motor" joint="crank_angle" gear="5"/>')
    xml = tmp_path / "damped.xml"
    xml.write_text(text)
    assert cli.main(["import", str(xml), "--output", str(tmp_path / "d.toml")]) == 0
    err = capsys.readouterr().err
    assert "damping of joint(s)" not in err                 # joint damping is modelled (tests/test_passive.py)
    assert [j["damping"] for j in tomllib.loads((tmp_path / "d.toml").read_text())["joint"]] == [0.1] * 3
    assert "joint ranges (limits) of 'crank_angle', 'coupler_angle', 'rocker_angle'" in err
    assert "actuator gear and gain ('crank_motor') are not imported" in err
