"""test_menagerie.py - issue 23's table: the published Menagerie files and their cuts import unedited, and the
imports agree with MuJoCo's own projected dynamics (tests/mjcf_projected.py, MuJoCo only) at 20 points each.

The points are reached by continuation from the file's reference (mjcf_projected.continuation_points: random
directions in the independent coordinates, 0.01 rad steps, loops re-closed by MuJoCo's kinematics, stopping at
joint limits and singular poses). The independent coordinates are those the import chose and wrote
(`independent`, MuJoCo's joint names made C identifiers); the reference is told the same joints by their
MuJoCo names. Nothing here imports ccgen's derivation: only `ccgen import`, the built library and its eval.
"""
from __future__ import annotations

import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

import codegen as cg
from codegen import cli
from mjcf_projected import MujocoProjected, continuation_points

MENAGERIE = Path(__file__).parent / "data" / "menagerie"
# 1e-9 relative (the bound): both sides are exact to rounding. C q̇ and the damper force are compared with
# |D| |q̇|² and the largest |passive| over the points, since a gripper's C q̇ is tiny beside them (its links are
# grams and centimetres) and an entry near zero has no relative error to speak of.
RTOL = 1e-9

# (file under tests/data/menagerie, extra import flags, marks): every row of the table but the SDF
FILES = [
    ("robotiq_2f85_v4/2f85.xml", (), (pytest.mark.slow,)),
    ("robotiq_2f85_v4/left_finger.xml", (), ()),
    ("ufactory_xarm7/hand.xml", (), ()),
    ("ufactory_xarm7/left_finger.xml", (), ()),
    ("robotiq_2f85/2f85.xml", (), (pytest.mark.slow,)),   # a few seconds each: the whole grippers
    ("robotiq_2f85/right_finger.xml", (), ()),
    ("agility_cassie/left_foot.xml", ("--keyframe", "home"), ()),
]


def _imported(xml: Path, tmp_path: Path, *extra: str) -> tuple[cg.Mechanism, list[str]]:
    """`ccgen import` of the published file (exit 0), and the MuJoCo names of the independent coordinates."""
    out = tmp_path / (xml.stem + ".toml")
    assert cli.main(["import", str(xml), "--output", str(out), *extra]) == 0
    data = tomllib.loads(out.read_text())
    mech = cg.load_mechanism(out)
    m = mujoco.MjModel.from_xml_path(str(xml))
    by_c_name = {}
    for j in range(m.njnt):
        raw = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        by_c_name[raw.replace("-", "_")] = raw
    independent = data.get("independent") or [j["name"] for j in data["joint"] if j.get("actuated")]
    return mech, [by_c_name[c] for c in independent]


@pytest.mark.parametrize("name, extra", [pytest.param(n, e, marks=k, id=n) for n, e, k in FILES])
def test_the_published_file_imports_and_agrees_with_mujoco(tmp_path, name, extra):
    xml = MENAGERIE / name
    mech, independent = _imported(xml, tmp_path, *extra)
    keyframe = extra[1] if extra else None
    ref = MujocoProjected(xml, independent, keyframe=keyframe)
    model = cg.build(mech, workdir=tmp_path)
    points = continuation_points(ref, n=20, seed=7)
    assert len(points) >= 20
    q = np.array([ref.q_indep(x) for x in points])
    qd = np.random.default_rng(11).uniform(-1.0, 1.0, q.shape)
    res = model.eval(q, qd)
    assert np.all(res["status"] == 0), res["status"]
    passive, status = model.passive(q, qd)
    assert np.all(status == 0)
    want = [ref.projected(x, qd[i]) for i, x in enumerate(points)]
    D = np.array([w.D for w in want])
    assert np.max(np.abs(res["D"] - D)) <= RTOL * np.max(np.abs(D))
    g = np.array([w.g for w in want])
    assert np.max(np.abs(res["g"] - g)) <= RTOL * max(np.max(np.abs(g)), 1e-300)
    Cqd = np.array([w.Cqd for w in want])
    scale = np.max(np.abs(D)) * float(np.max(np.sum(qd ** 2, axis=1)))
    assert np.max(np.abs(res["Cqdot"] - Cqd)) <= RTOL * scale
    P = np.array([w.passive for w in want])
    assert np.max(np.abs(passive - P)) <= RTOL * max(np.max(np.abs(P)), 1e-300)


def test_the_sdf_gets_one_line(tmp_path, capsys):
    """The table's last row: Cassie's SDF (example-robot-data) is refused in one line saying ccgen reads MJCF; a
    two-line SDF stands in for it (the root element is all the import reads)."""
    sdf = tmp_path / "cassie.sdf"
    sdf.write_text('<?xml version="1.0"?>\n<sdf version="1.6"><model name="cassie"/></sdf>\n')
    assert cli.main(["import", str(sdf), "--output", str(tmp_path / "out.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ccgen reads MJCF" in err[0] and "Unrecognized" not in err[0], err


@pytest.mark.parametrize("name", ["robotiq_2f85_v4/2f85.xml", "ufactory_xarm7/hand.xml"])
def test_the_export_of_an_imported_gripper_loads_in_mujoco(tmp_path, name):
    """`ccgen export` of the imported whole gripper loads in MuJoCo, with the published file's joints, loop and
    coupling equalities and actuators, and its projected D and g at the export's reference agree with the
    published file's at the same independent coordinates (one mechanism, two files)."""
    xml = MENAGERIE / name
    mech, independent = _imported(xml, tmp_path)
    out = tmp_path / "exported.xml"
    assert cli.main(["export", str(mech.path), "--output", str(out)]) == 0
    published, exported = (mujoco.MjModel.from_xml_path(str(p)) for p in (xml, out))
    assert exported.njnt == published.njnt and exported.nu == published.nu
    kinds = lambda m: sorted(int(k) for k in m.eq_type)     # noqa: E731
    assert kinds(exported) == kinds(published)
    names = [mujoco.mj_id2name(exported, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(exported.njnt)]
    c_names = [c.replace("-", "_") for c in independent]
    assert all(c in names for c in c_names), (c_names, names)
    ref_pub = MujocoProjected(xml, independent)
    ref_exp = MujocoProjected(out, c_names, keyframe="reference" if exported.nkey else None)
    for x in continuation_points(ref_pub, n=5, seed=3):
        a = ref_pub.projected(x, np.zeros(len(independent)))
        b = ref_exp.projected(ref_pub.q_indep(x), np.zeros(len(independent)))
        # 1e-9 of the largest entry: the export writes the model's numbers to 17 digits, the rest is rounding
        assert np.max(np.abs(a.D - b.D)) <= 1e-9 * np.max(np.abs(a.D))
        assert np.max(np.abs(a.g - b.g)) <= 1e-9 * max(np.max(np.abs(a.g)), 1e-300)
