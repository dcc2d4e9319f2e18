"""test_sense.py - a planar joint's `sense = -1` (issue 23 item 1): a hinge that turns its link by -q, so that a
MuJoCo model whose hinges turn about opposite axes is planar with its qpos kept, joint for joint.

The expected values come from three independent routes, never from ccgen's own output:
- tests/numeric_generic.py, the numpy model (its frame walk turns a link by sense * q, nothing else changes);
- physics identities: flipping joint k is the coordinate change q_k -> -q_k, and a mirror image of the
  mechanism with every sense flipped is the same machine;
- MuJoCo itself on the same file (tests/mjcf_reference.py): the flipped hinge of mjcf_bad_flipped.xml, the
  Menagerie finger cuts, and ccgen's own export of a flipped mechanism.
"""
from __future__ import annotations

import json
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
import numeric_generic as ng
from codegen import cli
from codegen.derive.derivation import derivation, derive
from codegen.emit.kernels_planar import kernels
from codegen.mjcf import exporter as mjcf_export
from codegen.spec import mechanism
from codegen.spec.errors import SpecError
from helpers import DATA, ROOT, write_toml
from mjcf_reference import MujocoReduced

JOINTS = ("crank_angle", "coupler_angle", "rocker_angle")
MENAGERIE = DATA / "menagerie"
# Both sides are double-precision evaluations of one model (the numpy model's D', C'q̇', g' by analytic
# Jacobians and complex steps, ccgen's by SymPy -> CasADi); the four-bar's ρ is at most ~10 away from its
# singularities at these points. Measured 5e-16 of each quantity's largest entry; 1e-10 leaves a wide margin
# and still catches a wrong sign anywhere (an error of order 1).
RTOL = 1e-10
# MuJoCo against ccgen on one MJCF file: the bound (measured 1e-14 for the hand-written four-bar,
# 2e-15 for the finger cuts, where σ is a Newton solve to 1e-12 m; 3e-15 for the exported four-bars).
MJ_RTOL = 1e-9


def fourbar(name: str, senses=(1, 1, 1), *, com_y: float = 0.03, ground_y: float = 0.02, gy: float = -9.81,
            sign: int = 1, independent: list[str] | None = None, reference: list[float] | None = None) -> dict:
    """The built-in four-bar's shape with an off-axis coupler centre of mass and rocker pivot (so that a mirror
    image differs), each joint with its sense (1 is written as the default: no key)."""
    joints = [{"name": "crank_angle", "link": "crank", "parent": "base", "position": [0.0, 0.0], "actuated": True},
              {"name": "coupler_angle", "link": "coupler", "parent": "crank", "actuated": False},
              {"name": "rocker_angle", "link": "rocker", "parent": "base", "position": [0.4, ground_y],
               "actuated": False}]
    for j, s in zip(joints, senses):
        if s != 1:
            j["sense"] = s
    data: dict = {"name": name, "gravity": [0.0, gy], "singular_det_tol": 1e-5,
                  "link": [{"name": "crank", "mass": 0.2, "length": 0.1},
                           {"name": "coupler", "mass": 0.5, "length": 0.35, "com": [0.175, com_y], "inertia": 6e-3},
                           {"name": "rocker", "mass": 0.4, "length": 0.3}],
                  "joint": joints, "loop": [{"a": "coupler.tip", "b": "rocker.tip"}],
                  "assembly": {"point": "rocker.tip", "axis": "y", "sign": sign}}
    if independent is not None:
        data["independent"] = independent
    if reference is not None:
        data["assembly"] = {"reference": reference}
    return data


def load(tmp: Path, data: dict) -> cg.Mechanism:
    return mechanism.load(str(write_toml(data, tmp / f"{data['name']}.toml")))


def newton_fourbar(tmp: Path, senses) -> cg.Mechanism:
    """The four-bar driven by its coupler joint (no dyad: σ is a Newton solve), with a reference that closes
    the loop, found by the numpy model near (0.5, 1.0, 2.0) rad in the unflipped coordinates."""
    free = load(tmp, fourbar("free", senses, independent=["coupler_angle"], reference=[0.0, 0.0, 0.0]))
    guess = np.array(senses) * np.array([0.5, 1.0, 2.0])
    ref = ng.sigma(free, guess[[1]], guess)
    return load(tmp, fourbar("fbn", senses, independent=["coupler_angle"], reference=[float(x) for x in ref]))


# ---- the format --------------------------------------------------------------

def test_sense_is_read_and_a_default_sense_keeps_the_digest(tmp_path):
    plain = load(tmp_path, fourbar("fb"))
    assert [j.sense for j in plain.joints] == [1, 1, 1]
    written = fourbar("fb")
    written["joint"][2]["sense"] = 1
    explicit = load(tmp_path, written)
    assert explicit == plain and mechanism.digest(explicit) == mechanism.digest(plain)
    assert "sense" not in repr(plain)                   # what the digest hashes: a sense-1 file is as before
    flipped = load(tmp_path, fourbar("fb", (1, 1, -1)))
    assert [j.sense for j in flipped.joints] == [1, 1, -1]
    assert mechanism.digest(flipped) != mechanism.digest(plain)
    # the built-in's digest, as its committed generated manifest records it, is unchanged by the new field
    manifest = json.loads((ROOT / "generated" / "fourbar" / "manifest.json").read_text())
    assert mechanism.digest(mechanism.load("fourbar")) == manifest["mechanism_digest"]


@pytest.mark.parametrize("value, needle", [
    (2, "expected 1 (counterclockwise, the default) or -1 (clockwise), got 2"),
    (0, "got 0"),
    (-1.0, "got -1.0"),
    (True, "got True"),
    ("cw", "got 'cw'"),
])
def test_a_bad_sense_is_refused_naming_the_joint(tmp_path, value, needle):
    data = fourbar("fb")
    data["joint"][2]["sense"] = value
    with pytest.raises(SpecError, match="rocker_angle") as err:
        load(tmp_path, data)
    assert needle in str(err.value) and "sense" in str(err.value)


def test_a_sense_on_a_prismatic_joint_is_refused(tmp_path):
    text = (Path(cg.__file__).parent / "mechanisms" / "slidercrank.toml").read_text()
    data = tomllib.loads(text)
    slider = next(j for j in data["joint"] if j.get("kind") == "prismatic")
    slider["sense"] = -1
    with pytest.raises(SpecError, match=f"joint '{slider['name']}'.*only a revolute joint has a sense"):
        load(tmp_path, data)


# ---- the derivation: the kernels the C is generated from, in CasADi's virtual machine --------------

def vm(der, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> dict:
    """σ, D, C q̇, g and q̈ (under tau) of a closed-form derivation at each row, from its fused kernels;
    the dependent angles from their (cos, sin), as the C takes them."""
    reg = kernels(der)
    model, dyn = reg["sigma_model"].function, reg["sigma_dynamics"].function
    rows: dict[str, list] = {k: [] for k in ("qp", "D", "Cqd", "g", "qdd", "ok")}
    for qi, qdi, ti in zip(q, qd, tau):
        cq = [f(x) for x in qi for f in (np.cos, np.sin)]
        _, margin, qp, rc, _, side, D, Cqd, g = (np.array(o).ravel() for o in model(qi, cq, qdi))
        qdd = np.array(dyn(qi, cq, qdi, ti)[6]).ravel()
        qp = qp.copy()
        for i in der.red.passive:
            qp[i] = np.arctan2(rc[2 * i + 1], rc[2 * i])
        n = len(qi)
        for k, v in (("qp", qp), ("D", D.reshape(n, n)), ("Cqd", Cqd), ("g", g), ("qdd", qdd),
                     ("ok", bool(np.all(margin > 0) and side[0] >= 0))):
            rows[k].append(v)
    return {k: np.array(v) for k, v in rows.items()}


def close(a, b, what: str) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = float(np.max(np.abs(b)))
    assert scale > 0, what
    err = float(np.max(np.abs(a - b)))
    assert err <= RTOL * scale, f"{what}: {err:.3g} of {scale:.3g}"


def points(n: int = 120, seed: int = 23) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(-np.pi, np.pi, (n, 1)), rng.uniform(-3.0, 3.0, (n, 1)), rng.uniform(-2.0, 2.0, (n, 1))


SENSES = [(1, 1, -1), (-1, 1, 1), (-1, -1, 1), (1, -1, -1), (-1, -1, -1)]


@pytest.mark.parametrize("link_angles", [True, False], ids=["link-angles", "joint-angles"])
@pytest.mark.parametrize("senses", SENSES, ids=lambda s: "".join("+-"[x < 0] for x in s))
def test_flipped_fourbar_matches_the_numpy_model(tmp_path, senses, link_angles):
    mech = load(tmp_path, fourbar("fb", senses))
    der = derive(mech, link_angles=link_angles)
    assert der.sig.kind == "closed" and der.link_angles == link_angles
    q, qd, tau = points()
    got = vm(der, q, qd, tau)
    ok = got["ok"]
    assert ok.sum() == len(q)                    # a crank-rocker: the crank turns fully
    ref = [ng.reduced(mech, q[i], qd[i], got["qp"][i]) for i in range(len(q))]
    assert max(float(np.max(np.abs(ng.phi(mech, qp)))) for qp in got["qp"]) < 1e-14   # σ closes the loop (m)
    assert np.array_equal(got["qp"][:, 0], q[:, 0])                               # q passes through σ
    # the assembly rule is geometric (rocker tip above the line): the numpy model's point is above it too
    assert min(ng.point_position(mech, qp, "rocker", "tip")[1] for qp in got["qp"]) > 0
    close(got["D"], [r["D"] for r in ref], "D")
    close(got["Cqd"], [r["Cqd"] for r in ref], "C qdot")
    close(got["g"], [r["g"] for r in ref], "g")
    # the derivation's own coordinates: with link angles a dependent joint's is sense * (its link's angle)
    own = der.to_own(got["qp"])
    assert np.allclose(der.to_joint(own), got["qp"], rtol=0, atol=1e-14)      # rad: a few additions' rounding
    for i in der.red.passive if link_angles else ():
        j = mech.joints[i]
        theta = np.array([ng.frames(mech, qp)[j.link][1] for qp in got["qp"]])
        assert float(np.max(np.abs(np.remainder(j.sense * own[:, i] - theta + np.pi, 2 * np.pi) - np.pi))) < 1e-14
    # tau is conjugate to q itself: the saddle-point system of the constrained free system, with S^T tau
    close(got["qdd"], [ng.forward_dynamics_lagrange(mech, q[i], qd[i], tau[i], got["qp"][i]) for i in range(len(q))],
          "qddot")


@pytest.mark.parametrize("k", range(3), ids=JOINTS)
def test_flipping_a_joint_is_the_coordinate_change_q_k_to_minus_q_k(tmp_path, k):
    """The identity: joint k with sense -1 at q'_k = -x turns its link exactly as sense 1 at x. So with S the
    diagonal sign matrix of k on q (identity if k is dependent) and S' on q', at q~ = S q, q~dot = S q̇:
    σ~(q~) = S' σ(q), D~ = S D S, C~q̇~ = S Cq̇, g~ = S g, and q̈~ = S q̈ under tau~ = S tau
    (the Lagrangian is L~(q~, q~dot) = L(S q~, S q~dot); the geometry is the same, so the assembly rule too)."""
    senses = [1, 1, 1]
    senses[k] = -1
    plain, flipped = load(tmp_path, fourbar("plain")), load(tmp_path, fourbar("flip", senses))
    Sp = np.diag(senses).astype(float)
    S = Sp[:1, :1]                                      # q is the crank alone
    q, qd, tau = points()
    a = vm(derivation(plain), q, qd, tau)
    b = vm(derivation(flipped), q @ S, qd @ S, tau @ S)
    turn = np.remainder(b["qp"] - a["qp"] @ Sp + np.pi, 2 * np.pi) - np.pi      # angles modulo a turn
    assert float(np.max(np.abs(turn))) < 1e-12
    close(b["D"], S @ a["D"] @ S, "D")
    close(b["Cqd"], a["Cqd"] @ S, "C qdot")
    close(b["g"], a["g"] @ S, "g")
    close(b["qdd"], a["qdd"] @ S, "qddot")


def test_a_mirror_image_with_every_sense_flipped_is_the_same_machine(tmp_path):
    """Reflect the plane in its x axis (y -> -y: pivots, centres of mass, gravity, the assembly rule's side):
    a link at angle θ is then at -θ, which sense -1 at every joint gives for the same q'. Lengths, masses,
    inertias, kinetic and potential energy are unchanged, so q', D, C q̇ and g are equal at every q."""
    plain = load(tmp_path, fourbar("plain"))
    mirror = load(tmp_path, fourbar("mirror", (-1, -1, -1), com_y=-0.03, ground_y=-0.02, gy=9.81, sign=-1))
    q, qd, tau = points()
    a, b = vm(derivation(plain), q, qd, tau), vm(derivation(mirror), q, qd, tau)
    assert float(np.max(np.abs(np.remainder(b["qp"] - a["qp"] + np.pi, 2 * np.pi) - np.pi))) < 1e-12
    for key in ("D", "Cqd", "g", "qdd"):
        close(b[key], a[key], key)


# ---- the generated C ---------------------------------------------------------

@pytest.mark.parametrize("kind", ["closed", "newton"])
def test_generated_c_of_a_flipped_fourbar_matches_the_numpy_model(tmp_path, kind):
    if kind == "closed":
        mech = load(tmp_path, fourbar("fbc", (-1, 1, -1)))
        rng = np.random.default_rng(5)
        q = rng.uniform(-np.pi, np.pi, (100, 1))
    else:
        mech = newton_fourbar(tmp_path, (1, -1, -1))
        rng = np.random.default_rng(6)
        q = mech.assembly.reference[1] + rng.uniform(-0.3, 0.3, (100, 1))    # continuation from the reference
    assert derivation(mech).sig.kind == kind
    model = cg.build(mech, workdir=tmp_path)
    qd, qdd = rng.uniform(-3.0, 3.0, q.shape), rng.uniform(-10.0, 10.0, q.shape)
    res = model.eval(q, qd)
    assert np.all(res["status"] == 0), np.unique(res["status"])
    refs = [ng.reduced(mech, q[i], qd[i], res["qp"][i]) for i in range(len(q))]
    assert max(float(np.max(np.abs(ng.phi(mech, qp)))) for qp in res["qp"]) < 1e-11   # Newton's tol: 1e-12 m
    close(res["D"], [r["D"] for r in refs], "D")
    close(res["Cqdot"], [r["Cqd"] for r in refs], "C qdot")
    close(res["g"], [r["g"] for r in refs], "g")
    tau, status = model.inverse_dynamics(q, qd, qdd)
    assert np.all(status == 0)
    # the torque that gives qdd, by the saddle-point route: forward dynamics of the numpy model under it
    back = [ng.forward_dynamics_lagrange(mech, q[i], qd[i], tau[i], res["qp"][i]) for i in range(len(q))]
    close(back, qdd, "qddot under ccgen's tau")


# ---- MJCF --------------------------------------------------------------------

def mujoco_senses(xml: Path | str) -> list[int]:
    """Each hinge's sense at qpos = 0 by MuJoCo alone: the sign of its world axis along the first hinge's."""
    m = mujoco.MjModel.from_xml_path(str(xml))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    hinges = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    return [1 if d.xaxis[j] @ d.xaxis[hinges[0]] > 0 else -1 for j in hinges]


def agree_with_mujoco(model: cg.Model, xml: Path | str, q: np.ndarray, qd: np.ndarray) -> None:
    """ccgen's D, C q̇, g against MuJoCo's reduced dynamics of the file at ccgen's q' (MuJoCo's qpos, by name)."""
    res = model.eval(q, qd)
    assert np.all(res["status"] == 0), np.unique(res["status"])
    ref = MujocoReduced(xml)
    perm = [model.mechanism.coordinates.index(c) for c in mjcf_export.qpos_order(ref.m)]
    want: dict[str, list] = {"D": [], "Cqdot": [], "g": []}
    for i in range(len(q)):
        assert ref.residual(res["qp"][i][perm]) < 1e-11        # ccgen's q' closes MuJoCo's loops (m)
        for key, v in zip(want, ref.reduced(res["qp"][i][perm], qd[i])):
            want[key].append(v)
    D = np.array(want["D"])
    # C q̇'s own largest entry can be ~0 (a parallelogram's is exactly 0); its terms are of order
    # |D| |q̇|² (dD/dq with unit-order ρ), so that is what its error is relative to
    scales = {"D": np.max(np.abs(D)), "Cqdot": np.max(np.abs(D)) * np.max(np.abs(qd)) ** 2,
              "g": np.max(np.abs(want["g"]))}
    for key, v in want.items():
        err = float(np.max(np.abs(res[key] - np.array(v))))
        assert err <= MJ_RTOL * scales[key], (key, err, scales[key])


def test_a_hinge_about_the_opposite_axis_imports_and_matches_mujoco(tmp_path):
    """mjcf_bad_flipped.xml (once refused): its rocker turns about +y, the others about -y."""
    xml = DATA / "mjcf_bad_flipped.xml"
    out = tmp_path / "flipped.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    assert mech.dimension == 2 and mech.coordinates == JOINTS
    assert [j.sense for j in mech.joints] == mujoco_senses(xml) == [1, 1, -1]
    assert derivation(mech).sig.kind == "closed"
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, (60, 1))                  # a crank-rocker: the crank turns fully
    agree_with_mujoco(cg.build(mech, workdir=tmp_path), xml, q, rng.uniform(-3.0, 3.0, (60, 1)))


def with_motor(xml: Path, tmp: Path) -> Path:
    """A copy of a finger cut (beside no assets: its meshes are stripped) whose servo is a <motor> on the same
    joint and gear: the servo is item 2's part; this isolates item 1."""
    tree = ET.parse(xml)
    act = tree.getroot().find("actuator")
    assert act is not None
    (servo,) = list(act)
    for child in list(act):
        act.remove(child)
    ET.SubElement(act, "motor", {"name": "finger_motor", "joint": servo.get("joint", ""),
                                 "gear": servo.get("gear", "1")})
    path = tmp / f"{xml.parent.name}_{xml.name}"
    tree.write(path)
    return path


@pytest.mark.parametrize("cut, senses, span", [
    ("robotiq_2f85_v4/left_finger.xml", [1, 1, -1], (0.0, 0.8)),     # driver, spring link, follower
    ("ufactory_xarm7/left_finger.xml", [1, -1, 1], (0.0, 0.85)),     # driver, finger, inner knuckle
], ids=["v4", "xarm"])
def test_a_menagerie_finger_with_a_motor_imports_and_matches_mujoco(tmp_path, cut, senses, span):
    xml = with_motor(MENAGERIE / cut, tmp_path)
    out = tmp_path / "finger.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    assert mech.dimension == 2 and len(mech.independent) == 1
    assert [j.sense for j in mech.joints] == mujoco_senses(xml) == senses
    rng = np.random.default_rng(2)
    q = rng.uniform(*span, (30, 1))                         # the driver's range; Newton continues from qpos0
    agree_with_mujoco(cg.build(mech, workdir=tmp_path), xml, q, rng.uniform(-3.0, 3.0, (30, 1)))


@pytest.mark.parametrize("gripper, senses", [
    ("robotiq_2f85_v4/2f85.xml", [1, 1, -1, -1, -1, 1]),
    ("ufactory_xarm7/hand.xml", [1, -1, 1, -1, 1, -1]),
    ("robotiq_2f85/2f85.xml", [1, 1, 1, 1, -1, -1, -1, -1]),
], ids=["v4", "xarm", "2f85"])
def test_the_grippers_hinge_senses_are_the_plans(gripper, senses):
    """docs/plans/issue23.md's measured senses (the whole files stop on their tendon, item 2): what import
    will write per hinge, by MuJoCo alone, and what the finger cuts above import."""
    assert mujoco_senses(MENAGERIE / gripper) == senses


# ---- export ------------------------------------------------------------------

@pytest.mark.parametrize("senses, back", [((1, 1, -1), (1, 1, -1)), ((-1, 1, 1), (1, -1, -1))],
                         ids=["rocker", "crank"])
def test_the_export_of_a_flipped_fourbar_loads_in_mujoco_and_round_trips(tmp_path, senses, back):
    """Export writes axis -z for sense -1. MuJoCo's reduced dynamics of the written file match ccgen's model,
    and import reads the senses back: the same ones, or all reversed when the first hinge (whose axis import
    takes as the plane's normal) is the flipped one: the same machine seen from the other side."""
    mech = load(tmp_path, fourbar("fbx", senses))
    model = cg.build(mech, workdir=tmp_path)
    qp0, status = model.sigma(np.array([[0.5]]))
    assert status[0] == 0
    # the same machine with that configuration as its reference: the keyframe export writes as it is
    ref = load(tmp_path, fourbar("fbx", senses, reference=[float(x) for x in qp0[0]]))
    xml = tmp_path / "fbx.xml"
    assert cli.main(["export", str(ref.path), "--output", str(xml)]) == 0
    m = mujoco.MjModel.from_xml_path(str(xml))
    assert mjcf_export.qpos_order(m) == list(JOINTS)
    assert [m.joint(j).axis.tolist() for j in JOINTS] == [[0.0, 0.0, float(s)] for s in senses]   # about +-z
    assert mujoco_senses(xml) == [s * senses[0] for s in senses]
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-np.pi, np.pi, (40, 1)), rng.uniform(-3.0, 3.0, (40, 1))
    agree_with_mujoco(model, xml, q, qd)
    toml = tmp_path / "back.toml"
    assert cli.main(["import", str(xml), "--output", str(toml), "--keyframe", mjcf_export.KEYFRAME]) == 0
    imp = cg.load_mechanism(toml)
    assert {j.name: j.sense for j in imp.joints} == dict(zip(JOINTS, back))
    a, b = model.eval(q, qd), cg.build(imp, workdir=tmp_path).eval(q, qd)
    assert np.all(b["status"] == 0)
    for key in ("D", "Cqdot", "g"):
        close(b[key], a[key], key)
