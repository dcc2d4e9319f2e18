"""test_coupling.py - `[[coupling]]` closures (issue 23 item 2(b)): MuJoCo's joint equality
y - y0 = c0 + c1 (x - x0) + ... + c4 (x - x0)^4, x0 and y0 the joints' qpos0, as one more closure equation.

The expected values come from routes independent of ccgen's derivation:
- tests/numeric_generic.py, the numpy model, whose closure rows include each coupling's residual, Jacobian row
  and velocity product (written there from the formula, not from ccgen);
- MuJoCo itself on an MJCF file of the same mechanism (tests/mjcf_projected.py: N from MuJoCo's own equality rows,
  D = N^T M N, ...), at 20 points reached by continuation from the reference: a hand-written planar five-bar
  and two spatial arms, both with joint refs (qpos0 != 0, so the offsets matter), and ccgen's own export;
- MuJoCo's efc_pos of a joint-equality row, which fixes what the polynomial is in (offsets from qpos0).
"""
from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
import numeric_generic as ng
from codegen import cli
from codegen.derive.derivation import derivation
from codegen.derive.sigma_planar import closed_form_possible
from codegen.mjcf import exporter as mjcf_export
from codegen.spec import mechanism
from codegen.spec.errors import SpecError
from helpers import DATA, ROOT, write_toml
from mjcf_projected import MujocoProjected, continuation_points

FIVEBAR_XML = DATA / "coupled_fivebar.xml"
SPATIAL_XML = DATA / "coupled_spatial.xml"
LINEAR = [0.1, -1.0, 0.0, 0.0, 0.0]         # what the grippers' couplings are: c2 = c3 = c4 = 0
NONLINEAR = [0.1, -1.0, 0.6, -0.4, 0.3]     # P'' != 0: the velocity product -P''(x - x0) xdot^2 counts
# The numpy model and ccgen are two double-precision evaluations of one model; measured 5e-15 of each quantity's
# largest entry (sigma a Newton solve to 1e-12 rad or m). 1e-10 still catches a wrong sign anywhere.
RTOL = 1e-10
# MuJoCo against ccgen: the bound. Measured: 2e-15 (D, g) and 2e-13 (C qdot) on the hand-written files,
# 2e-12 on the exported nonlinear one, whose polycoef export re-expands about qpos0 = 0 (coefficients ~10,
# cancelling in MuJoCo's evaluation of P).
MJ_RTOL = 1e-9


def fivebar(name: str, polycoef, *, ref: float = 1.2, of_ref: float = 1.6, reference=None,
            independent=None) -> dict:
    """A planar five-bar (cranks a1 at (0, 0) and a2 at (0.2, 0), couplers b1, b2 meeting at their tips) whose
    crank a2 is coupled to a1: a2 - ref = P(a1 - of_ref). One DOF, a1."""
    links = [{"name": n, "mass": m, "length": L} for n, m, L in
             (("crank1", 0.2, 0.1), ("coupler1", 0.3, 0.25), ("crank2", 0.25, 0.12), ("coupler2", 0.35, 0.22))]
    links[1]["com"] = [0.12, 0.02]
    links[1]["inertia"] = 2e-3
    data: dict = {
        "name": name, "gravity": [0.0, -9.81], "link": links,
        "joint": [{"name": "a1", "link": "crank1", "parent": "base", "position": [0.0, 0.0], "actuated": True},
                  {"name": "b1", "link": "coupler1", "parent": "crank1", "actuated": False},
                  {"name": "a2", "link": "crank2", "parent": "base", "position": [0.2, 0.0], "actuated": False},
                  {"name": "b2", "link": "coupler2", "parent": "crank2", "actuated": False}],
        "loop": [{"a": "coupler1.tip", "b": "coupler2.tip"}],
        "coupling": [{"joint": "a2", "of": "a1", "polycoef": list(polycoef), "ref": ref, "of_ref": of_ref}]}
    if reference is not None:
        data["assembly"] = {"reference": list(reference)}
    if independent is not None:
        data["independent"] = independent
    return data


def load(tmp: Path, data: dict) -> cg.Mechanism:
    return mechanism.load(str(write_toml(data, tmp / f"{data['name']}.toml")))


def coupled_fivebar(tmp: Path, name: str, polycoef) -> cg.Mechanism:
    """fivebar with a reference that closes it: the numpy model's sigma at a1 = 1.7 rad."""
    free = load(tmp, fivebar(name, polycoef))
    qp = ng.sigma(free, [1.7], [1.7, -1.0, 1.2, 1.0])
    return load(tmp, fivebar(name, polycoef, reference=[float(x) for x in qp]))


# ---- the format --------------------------------------------------------------

def test_a_coupling_is_read_and_a_file_without_one_keeps_its_digest(tmp_path):
    mech = load(tmp_path, fivebar("cfb", NONLINEAR))
    (c,) = mech.couplings
    assert (c.joint, c.of, c.polycoef, c.ref, c.of_ref) == ("a2", "a1", tuple(NONLINEAR), 1.2, 1.6)
    assert mech.independent == ("a1",) and len(mech.passive) == 3      # 4 coordinates, 2 + 1 equations
    other = load(tmp_path, fivebar("cfb", LINEAR))
    assert mechanism.digest(other) != mechanism.digest(mech)
    assert "couplings" not in repr(mechanism.load("fourbar"))      # what the digest hashes: as before
    manifest = json.loads((ROOT / "generated" / "fourbar" / "manifest.json").read_text())
    assert mechanism.digest(mechanism.load("fourbar")) == manifest["mechanism_digest"]
    spatial = mechanism.load("delta")
    assert spatial.couplings == ()
    assert mechanism.digest(spatial) == json.loads(
        (ROOT / "generated" / "delta" / "manifest.json").read_text())["mechanism_digest"]


def test_the_defaults_of_ref_and_of_ref_are_zero(tmp_path):
    data = fivebar("cfb", LINEAR)
    del data["coupling"][0]["ref"], data["coupling"][0]["of_ref"]
    (c,) = load(tmp_path, data).couplings
    assert (c.ref, c.of_ref) == (0.0, 0.0)


@pytest.mark.parametrize("edit, needle", [
    ({"joint": "nope"}, "joint: no coordinate named 'nope'"),
    ({"of": "a3"}, "of: no coordinate named 'a3'"),
    ({"of": "a2"}, "joint and of are the same coordinate 'a2'"),
    ({"polycoef": [1.0, 2.0, 3.0, 4.0]}, "expected a list of 5 numbers"),
    ({"polycoef": [0.0, 1.0, math.inf, 0.0, 0.0]}, "expected finite numbers"),
    ({"polycoef": [0.0, math.nan, 0.0, 0.0, 0.0]}, "expected finite numbers"),
    ({"ref": math.nan}, "expected a finite number"),
    ({"of_ref": "zero"}, "expected a number"),
    ({"gear": 2.0}, "unknown key 'gear'"),
])
def test_a_bad_coupling_is_refused_naming_it(tmp_path, edit, needle):
    data = fivebar("cfb", LINEAR)
    data["coupling"][0].update(edit)
    with pytest.raises(SpecError, match=r"coupling\[0\]") as err:
        load(tmp_path, data)
    assert needle in str(err.value)


def test_a_coupling_counts_one_equation(tmp_path):
    with pytest.raises(SpecError, match="4 coordinates and 3 loop equations leave 1 degrees of freedom, but 2"):
        load(tmp_path, fivebar("cfb", LINEAR, independent=["a1", "b1"]))


def test_a_coupling_takes_the_newton_path(tmp_path):
    """The closed-form dyads know point loops only: with a coupling sigma is a Newton solve."""
    mech = coupled_fivebar(tmp_path, "cfb", LINEAR)
    assert not closed_form_possible(mech)
    der = derivation(mech)
    assert der.sig.kind == "newton" and not der.link_angles
    assert der.red.phi.rows == 3 and der.red.phi_q.shape == (3, 4)


# ---- MuJoCo's definition -----------------------------------------------------

def test_mujocos_joint_equality_is_a_polynomial_in_offsets_from_qpos0():
    """The basis of the mapping, measured: MuJoCo's efc_pos of a joint-equality row is y - y0 - P(x - x0) with
    x0, y0 = qpos0 (the joints' ref), and its efc_J row is 1 at y, -P'(x - x0) at x."""
    m = mujoco.MjModel.from_xml_path(str(FIVEBAR_XML))
    d = mujoco.MjData(m)
    eq = next(i for i in range(m.neq) if m.eq_type[i] == mujoco.mjtEq.mjEQ_JOINT)
    jy, jx = int(m.eq_obj1id[eq]), int(m.eq_obj2id[eq])
    y0, x0 = m.qpos0[m.jnt_qposadr[jy]], m.qpos0[m.jnt_qposadr[jx]]
    assert (y0, x0) == (-1.2, -1.5)                  # the file's refs: the offsets are not zero
    c = m.eq_data[eq, :5]
    rng = np.random.default_rng(3)
    for _ in range(5):
        d.qpos[:] = rng.uniform(-2.0, 2.0, m.nq)
        mujoco.mj_forward(m, d)
        row = [r for r in range(d.nefc) if d.efc_type[r] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
               and d.efc_id[r] == eq]
        assert len(row) == 1
        dx = d.qpos[m.jnt_qposadr[jx]] - x0
        want = d.qpos[m.jnt_qposadr[jy]] - y0 - sum(c[k] * dx ** k for k in range(5))
        assert abs(d.efc_pos[row[0]] - want) < 1e-14            # rad: one rounding of a sum of order 1
        J = np.zeros(m.nv)
        J[m.jnt_dofadr[jy]], J[m.jnt_dofadr[jx]] = 1.0, -sum(k * c[k] * dx ** (k - 1) for k in range(1, 5))
        assert np.max(np.abs(d.efc_J.reshape(d.nefc, m.nv)[row[0]] - J)) < 1e-14


# ---- the generated C against the numpy model ---------------------------------

def close(a, b, what: str, rtol: float = RTOL) -> None:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = float(np.max(np.abs(b)))
    assert scale > 0, what
    err = float(np.max(np.abs(a - b)))
    assert err <= rtol * scale, f"{what}: {err:.3g} of {scale:.3g}"


@pytest.mark.parametrize("polycoef", [LINEAR, NONLINEAR], ids=["linear", "nonlinear"])
def test_generated_c_matches_the_numpy_model(tmp_path, polycoef):
    mech = coupled_fivebar(tmp_path, "cfb", polycoef)
    model = cg.build(mech, workdir=tmp_path)
    rng = np.random.default_rng(7)
    q = 1.7 + rng.uniform(-0.3, 0.3, (60, 1))                 # continuation from the reference's a1 = 1.7 rad
    qd, qdd = rng.uniform(-3.0, 3.0, q.shape), rng.uniform(-10.0, 10.0, q.shape)
    res = model.eval(q, qd)
    assert np.all(res["status"] == 0), np.unique(res["status"])
    assert max(float(np.max(np.abs(ng.phi(mech, qp)))) for qp in res["qp"]) < 1e-11   # Newton's tol: 1e-12
    refs = [ng.reduced(mech, q[i], qd[i], res["qp"][i]) for i in range(len(q))]
    close(res["D"], [r["D"] for r in refs], "D")
    close(res["Cqdot"], [r["Cqd"] for r in refs], "C qdot")
    close(res["g"], [r["g"] for r in refs], "g")
    tau, status = model.inverse_dynamics(q, qd, qdd)
    assert np.all(status == 0)
    back = [ng.forward_dynamics_lagrange(mech, q[i], qd[i], tau[i], res["qp"][i]) for i in range(len(q))]
    close(back, qdd, "qddot under ccgen's tau (the saddle-point route)")


# ---- against MuJoCo ----------------------------------------------------------

def agree_with_mujoco(model: cg.Model, xml: Path, keyframe: str | None) -> None:
    """ccgen's q', D, C q̇ and g against MuJoCo's projected dynamics of `xml` at 20 continuation points."""
    mech = model.mechanism
    ref = MujocoProjected(xml, list(mech.independent), keyframe=keyframe)
    perm = [mjcf_export.qpos_order(ref.m).index(c) for c in mech.coordinates]
    rng = np.random.default_rng(11)
    pts = continuation_points(ref)
    assert len(pts) == 20
    got: dict[str, list] = {k: [] for k in ("qp", "D", "Cqdot", "g")}
    want: dict[str, list] = {k: [] for k in got}
    for x in pts:
        q, qd = ref.q_indep(x), rng.uniform(-3.0, 3.0, len(mech.independent))
        res = model.eval(q[None, :], qd[None, :])
        assert res["status"][0] == 0, model.status_text(int(res["status"][0]))
        P = ref.projected(q, qd)
        for k, v in (("qp", x[perm]), ("D", P.D), ("Cqdot", P.Cqd), ("g", P.g)):
            got[k].append(res[k][0])
            want[k].append(v)
    assert np.max(np.abs(np.array(got["qp"]) - np.array(want["qp"]))) < 1e-11    # both close to ~1e-13
    close(got["D"], want["D"], "D", MJ_RTOL)
    close(got["g"], want["g"], "g", MJ_RTOL)
    # C q̇'s terms are of order |D| |q̇|² (a gripper's D is nearly constant, so its C q̇ is ~1e-5 of that): its
    # error is relative to that scale
    scale = float(np.max(np.abs(want["D"]))) * 9.0                  # |q̇| <= 3
    err = float(np.max(np.abs(np.array(got["Cqdot"]) - np.array(want["Cqdot"]))))
    assert err <= MJ_RTOL * scale, f"C qdot: {err:.3g} of {scale:.3g}"


@pytest.mark.parametrize("polycoef", [LINEAR, NONLINEAR], ids=["linear", "nonlinear"])
def test_the_export_loads_in_mujoco_with_the_couplings_rows_and_matches_it(tmp_path, polycoef):
    """Export writes <equality><joint polycoef> about qpos0 = 0 (it writes no ref); MuJoCo's own efc row of it is
    the numpy model's coupling row at every point, and its projected dynamics are ccgen's."""
    mech = coupled_fivebar(tmp_path, "cfb", polycoef)
    xml = tmp_path / "cfb.xml"
    mjcf_export.export(mech, xml, workdir=tmp_path)
    m = mujoco.MjModel.from_xml_path(str(xml))
    assert [int(t) for t in m.eq_type] == [int(mujoco.mjtEq.mjEQ_CONNECT), int(mujoco.mjtEq.mjEQ_JOINT)]
    assert [m.joint(int(o)).name for o in (m.eq_obj1id[1], m.eq_obj2id[1])] == ["a2", "a1"]
    assert not np.any(m.qpos0)
    d = mujoco.MjData(m)
    perm = [mjcf_export.qpos_order(m).index(c) for c in mech.coordinates]
    rng = np.random.default_rng(5)
    for _ in range(5):
        qp = rng.uniform(-2.0, 2.0, 4)
        d.qpos[perm] = qp
        mujoco.mj_forward(m, d)
        r = [i for i in range(d.nefc) if d.efc_id[i] == 1]
        (res, row, _), = ng._coupling_parts(mech, qp)
        assert len(r) == 1 and abs(d.efc_pos[r[0]] - res) < 1e-12         # rad: the re-expanded P's rounding
        assert np.max(np.abs(d.efc_J.reshape(d.nefc, m.nv)[r[0]][perm] - row)) < 1e-12
    agree_with_mujoco(cg.build(mech, workdir=tmp_path), xml, mjcf_export.KEYFRAME)
    back = tmp_path / "back.toml"
    assert cli.main(["import", str(xml), "--output", str(back), "--keyframe", mjcf_export.KEYFRAME]) == 0
    (c,) = cg.load_mechanism(back).couplings
    assert (c.joint, c.of, c.ref, c.of_ref) == ("a2", "a1", 0.0, 0.0)


def test_a_hand_written_joint_equality_imports_and_matches_mujoco(tmp_path):
    """coupled_fivebar.xml: a nonlinear polycoef, and refs on both joints (MuJoCo's offsets x0, y0 = qpos0)."""
    out = tmp_path / "h.toml"
    assert cli.main(["import", str(FIVEBAR_XML), "--output", str(out), "--keyframe", "home"]) == 0
    data = tomllib.loads(out.read_text())
    assert data["coupling"] == [{"joint": "a2", "of": "a1", "polycoef": [0.0, 1.0, 0.3, -0.2, 0.1],
                                 "ref": -1.2, "of_ref": -1.5}]
    mech = cg.load_mechanism(out)
    assert mech.dimension == 2 and mech.independent == ("a1",)
    agree_with_mujoco(cg.build(mech, workdir=tmp_path), FIVEBAR_XML, "home")


def test_two_spatial_arms_tied_by_a_coupling_alone_match_mujoco(tmp_path):
    """coupled_spatial.xml: a spatial mechanism whose only closure is a joint equality (no [[loop]])."""
    out = tmp_path / "s.toml"
    assert cli.main(["import", str(SPATIAL_XML), "--output", str(out)]) == 0
    data = tomllib.loads(out.read_text())
    assert "loop" not in data and data["dimension"] == 3
    assert data["coupling"] == [{"joint": "b2", "of": "a1", "polycoef": [0.1, 0.8, 0.2, -0.1, 0.05],
                                 "ref": -0.4, "of_ref": 0.2}]
    mech = cg.load_mechanism(out)
    assert mech.independent == ("a1", "b1", "a2") and derivation(mech).sig.kind == "newton"
    agree_with_mujoco(cg.build(mech, workdir=tmp_path), SPATIAL_XML, None)


@pytest.mark.slow       # ~30 s: the Delta's Newton model (12 coordinates) builds in ~25 s
def test_a_coupling_beside_spatial_point_loops_matches_mujoco(tmp_path):
    """The built-in Delta with theta2 coupled to theta1 (nonlinear; the home reference satisfies it: P(0) = 0),
    independent theta1 and theta3: three spatial point loops and a coupling, by Newton. Against MuJoCo on its
    export (measured 4e-11 of D, 2e-11 of |D||q̇|² for C q̇: the Delta's connect rows, 3 per loop, are
    pseudo-inverted by the reference)."""
    text = (Path(cg.__file__).parent / "mechanisms" / "delta.toml").read_text()
    text = text.replace('name = "delta"', 'name = "delta_coupled"\nindependent = ["theta1", "theta3"]', 1)
    text = text.replace("[assembly]", "[[coupling]]\njoint = \"theta2\"\nof = \"theta1\"\n"
                        "polycoef = [0.0, 0.8, 0.5, -0.3, 0.2]\n\n[assembly]")
    path = tmp_path / "delta_coupled.toml"
    path.write_text(text)
    mech = mechanism.load(str(path))
    assert len(mech.loops) == 3 and len(mech.couplings) == 1 and derivation(mech).sig.kind == "newton"
    xml = tmp_path / "delta_coupled.xml"
    mjcf_export.export(mech, xml, workdir=tmp_path)
    agree_with_mujoco(cg.build(mech, workdir=tmp_path), xml, mjcf_export.KEYFRAME)


@pytest.mark.slow       # ~20 s: the whole gripper's Newton model (6 coordinates) and MuJoCo's continuation
def test_the_v4_gripper_with_a_motor_on_its_driver_imports_its_coupling_and_matches_mujoco(tmp_path):
    """The published 2F-85 v4 (both four-bar fingers, the right driver coupled to the left, polycoef 0 1 0 0 0)
    with its tendon actuator replaced by a <motor> on left_driver_joint: until the import takes tendons, the
    coupling on the real file. The import keeps MuJoCo's joint names and takes the motor's joint as independent."""
    import re
    text = (DATA / "menagerie" / "robotiq_2f85_v4" / "2f85.xml").read_text()
    text = re.sub(r"<tendon>.*?</tendon>", "", text, flags=re.S)
    text = re.sub(r"<actuator>.*?</actuator>", '<actuator><motor name="m" joint="left_driver_joint"/></actuator>',
                  text, flags=re.S)
    xml = tmp_path / "2f85_motor.xml"
    xml.write_text(text)
    out = tmp_path / "v4.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    assert [(c.joint, c.of, c.polycoef) for c in mech.couplings] == [
        ("right_driver_joint", "left_driver_joint", (0.0, 1.0, 0.0, 0.0, 0.0))]
    assert mech.independent == ("left_driver_joint",) and len(mech.loops) == 2
    agree_with_mujoco(cg.build(mech, workdir=tmp_path), xml, None)


def test_a_joint_equality_of_one_joint_is_refused_with_a_next_step(tmp_path, capsys):
    """Plan A4: joint2 absent holds joint1 at a constant, a fixed joint: refused, saying to remove the joint."""
    out = tmp_path / "o.toml"
    assert cli.main(["import", str(DATA / "mjcf_bad_equality.xml"), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert "equality 'gear' (joint): it holds joint 'rocker_angle' at a constant" in err
    assert "remove the joint instead" in err and not out.exists()



def test_a_reference_that_breaks_the_coupling_is_refused(tmp_path):
    mech = coupled_fivebar(tmp_path, "cfb", LINEAR)
    ref = list(mech.assembly.reference)
    ref[2] += 1e-3                                                 # a2 off its coupled value by 1 mrad
    data = fivebar("cfb", LINEAR, reference=ref)
    with pytest.raises(SpecError, match="reference does not close the loops"):
        derivation(load(tmp_path, data))


def test_a_coupling_that_repeats_what_the_loop_fixes_is_refused(tmp_path):
    """A parallelogram's rocker turns with its crank; coupling the two (polycoef 0 1 0 0 0) repeats that: the rows
    of loop and coupling have rank 2, not 3, and the mechanism's one DOF is an arm of its own."""
    rod = lambda n, L: {"name": n, "mass": 0.2, "length": L}           # noqa: E731
    data = {"name": "para", "gravity": [0.0, -9.81],
            "link": [rod("crank", 0.1), rod("coupler", 0.3), rod("rocker", 0.1), rod("arm", 0.2)],
            "joint": [{"name": "crank_angle", "link": "crank", "parent": "base", "position": [0.0, 0.0],
                       "actuated": False},
                      {"name": "coupler_angle", "link": "coupler", "parent": "crank", "actuated": False},
                      {"name": "rocker_angle", "link": "rocker", "parent": "base", "position": [0.3, 0.0],
                       "actuated": False},
                      {"name": "e", "link": "arm", "parent": "base", "position": [0.0, -0.5], "actuated": True}],
            "loop": [{"a": "coupler.tip", "b": "rocker.tip"}],
            "coupling": [{"joint": "rocker_angle", "of": "crank_angle", "polycoef": [0.0, 1.0, 0.0, 0.0, 0.0]}],
            "assembly": {"reference": [1.0, -1.0, 1.0, 0.0]}}
    mech = load(tmp_path, data)
    assert max(abs(x) for x in ng.phi(mech, [1.0, -1.0, 1.0, 0.0])) < 1e-15
    with pytest.raises(SpecError, match=r"the couplings' rows \(\[\[coupling\]\] rocker_angle\(crank_angle\)\) "
                       r"depend on the loops' at \[assembly\].reference \(the closure Jacobian has rank 2, not 3\)"):
        derivation(mech)


@pytest.mark.slow       # ~10 s: the import, the build of the gripper's Newton model and MuJoCo's continuation
def test_the_whole_v4_gripper_imports_unedited_and_matches_mujoco(tmp_path):
    """The published 2F-85 v4 as it is: two four-bar fingers, the right driver coupled to the left (polycoef
    0 1 0 0 0), the actuator on the fixed tendon `split` (item 2(a)), springs on the spring links (item 3).
    D, C q̇, g, the passive term and B agree with MuJoCo's projected dynamics at 20 continuation points, in the
    independent coordinate the import chooses."""
    xml = DATA / "menagerie" / "robotiq_2f85_v4" / "2f85.xml"
    out = tmp_path / "v4.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 0
    mech = cg.load_mechanism(out)
    assert [(c.joint, c.of, c.polycoef, c.ref, c.of_ref) for c in mech.couplings] == [
        ("right_driver_joint", "left_driver_joint", (0.0, 1.0, 0.0, 0.0, 0.0), 0.0, 0.0)]
    assert len(mech.loops) == 2 and len(mech.independent) == 1 and len(mech.actuators) == 1
    model = cg.build(mech, workdir=tmp_path)
    agree_with_mujoco(model, xml, None)
    ref = MujocoProjected(xml, list(mech.independent))
    rng = np.random.default_rng(13)
    passive, want_passive, B, want_B = [], [], [], []
    for x in continuation_points(ref):
        q, qd = ref.q_indep(x), rng.uniform(-3.0, 3.0, len(mech.independent))
        P = ref.projected(q, qd)
        got, status = model.passive(q[None, :], qd[None, :])
        b, _, st = model.library.actuation(q[None, :])
        assert status[0] == 0 and st[0] == 0
        passive.append(got[0])
        want_passive.append(P.passive)
        B.append(b[0])
        want_B.append(P.B)
    close(passive, want_passive, "passive", MJ_RTOL)
    close(B, want_B, "B", MJ_RTOL)
