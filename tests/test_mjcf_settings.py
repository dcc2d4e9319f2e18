"""test_mjcf_settings.py - issue 21 items 1 and 7: every MuJoCo setting `ccgen import` meets is modelled, refused
or noted as codegen/mjcf/settings.py's table says (or is a no-op that changes nothing), the table covers
every flag, option and attribute this MuJoCo has, and docs/mjcf.md lists the same; a failure at qpos0 names the
file's keyframes.

Each case is tests/data/mjcf_fourbar.xml with one setting changed on its MjSpec (MuJoCo writes the MJCF), imported
by the CLI. The modelled dynamics are checked against tests/mjcf_reference.py (MuJoCo alone).
"""
from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
import pytest

import codegen as cg
from codegen import cli
from codegen.mjcf import exporter as mjcf_export
from codegen.mjcf import settings as mjcf_settings
from mjcf_reference import MujocoReduced

DATA = Path(__file__).parent / "data"
FOURBAR = DATA / "mjcf_fourbar.xml"
DOCS = Path(__file__).parent.parent / "docs" / "mjcf.md"
FLAGS = [(E, word, bit) for E, word in ((mujoco.mjtDisableBit, "disable"), (mujoco.mjtEnableBit, "enable"))
         for name, bit in E.__members__.items() if not name.startswith("mjN")]
SPEC_TYPES = {"body": mujoco.MjsBody, "joint": mujoco.MjsJoint, "geom": mujoco.MjsGeom,
              "actuator": mujoco.MjsActuator, "tendon": mujoco.MjsTendon, "equality": mujoco.MjsEquality}


def _fields(cls) -> set[str]:
    return {a for a in dir(cls) if not a.startswith("_") and not callable(getattr(cls, a))}


def _table(element: str) -> set[str]:
    return {n for row in mjcf_settings.TABLE if row.element == element for n in row.names}


# ---- the table covers this MuJoCo -------------------------------------------------------------------------

def test_every_flag_has_a_row_and_its_mjcf_name_sets_that_bit():
    """A flag MuJoCo adds cannot be missed: every member of mjtDisableBit and mjtEnableBit has a row, under the
    MJCF name that MuJoCo's own parser maps to that bit."""
    text = FOURBAR.read_text()
    names = set()
    for E, word, bit in FLAGS:
        name = mjcf_settings.flag_name(bit)
        names.add(name)
        mjcf_settings.outcome("flag", name)
        integrator = ' integrator="discrete" solver="CG"' * (name == "ipc")   # MuJoCo: what ipc requires
        m = mujoco.MjModel.from_xml_string(text.replace(
            '<option gravity="0 0 -9.81" timestep="1e-4"/>',
            f'<option gravity="0 0 -9.81" timestep="1e-4"{integrator}><flag {name}="{word}"/></option>'))
        assert (m.opt.disableflags if word == "disable" else m.opt.enableflags) == int(bit), name
    assert names == _table("flag")


def test_every_option_field_has_a_row():
    assert _fields(mujoco.MjOption) == _table("option")


@pytest.mark.parametrize("element", sorted(SPEC_TYPES))
def test_every_attribute_has_a_row(element):
    """Every field of MjSpec's element (what an MJCF attribute compiles from) is in the table, and nothing else."""
    assert _fields(SPEC_TYPES[element]) == _table(element)


def test_no_name_has_two_rows():
    seen = [(row.element, n) for row in mjcf_settings.TABLE for n in row.names]
    assert len(seen) == len(set(seen))


def _docs_table() -> set[tuple[str, str, str]]:
    """(element, name, outcome) of every row of docs/mjcf.md's settings table: | `<element>` | `a`, `b` | outcome |"""
    out = set()
    for line in DOCS.read_text().splitlines():
        cells = [c.strip() for c in line.split("|")[1:-1]]
        if len(cells) >= 3 and re.fullmatch(r"`<\w+>`", cells[0]):
            for name in re.findall(r"`([^`]+)`", cells[1]):
                out.add((cells[0][2:-2], name, cells[2]))
    return out


def test_the_docs_table_lists_the_same():
    code = {(row.element, n, row.outcome) for row in mjcf_settings.TABLE for n in row.names}
    assert _docs_table() == code


# ---- each row, on a four-bar ------------------------------------------------------------------------------

def _bit(E, name: str) -> int:
    return int(getattr(E, name))


def _flag(name: str, also: Callable | None = None) -> Callable:
    def edit(s):
        if name == "ipc":      # MuJoCo: ipc requires these
            s.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
            s.option.solver = mujoco.mjtSolver.mjSOL_CG
        for E, word, bit in FLAGS:
            if mjcf_settings.flag_name(bit) == name:
                if word == "disable":
                    s.option.disableflags |= int(bit)
                else:
                    s.option.enableflags |= int(bit)
        if also:
            also(s)
    return edit


def _joints(**kw) -> Callable:
    def edit(s):
        for j in s.joints:
            for k, v in kw.items():
                setattr(j, k, v)
    return edit


def _set(find: Callable, **kw) -> Callable:
    def edit(s):
        for k, v in kw.items():
            setattr(find(s), k, v)
    return edit


def _no_note(word: str) -> Callable:
    def check(data, notes):
        assert not any(word in n for n in notes), notes
    return check


def _motor(s):
    return s.actuators[0]


def _tendon(s):
    """The motor on a fixed tendon over the crank (coef 1): the baseline of the tendon's cases (plain_tendon)."""
    t = s.add_tendon(name="drive")
    t.wrap_joint("crank_angle", 1.0)
    s.actuators[0].target, s.actuators[0].trntype = "drive", mujoco.mjtTrn.mjTRN_TENDON
    return t


def _on_tendon(**values) -> Callable:
    def edit(s):
        t = _tendon(s)
        for k, v in values.items():
            setattr(t, k, v)
    edit.__name__ = "_on_tendon"
    return edit


def _inactive_twin(s):
    e = s.add_equality(type=mujoco.mjtEq.mjEQ_CONNECT, objtype=mujoco.mjtObj.mjOBJ_BODY, name1="coupler",
                       name2="rocker", name="spare", active=False)
    e.data[:3] = [0.35, 0.0, 0.0]


def _mocap_xml(text: str) -> str:
    """The rocker hung from a mocap body (a mocap body must be a child of the world)."""
    return re.sub(r'(<body name="rocker".*?\n    </body>)', r'<body name="stand" mocap="true">\1</body>', text,
                  count=1, flags=re.S)


def _pid_xml(text: str) -> str:
    """The motor replaced by MuJoCo's PID actuator plugin."""
    return text.replace("<worldbody>", '<extension><plugin plugin="mujoco.pid"><instance name="pid1"><config '
                        'key="kp" value="1"/></instance></plugin></extension><worldbody>', 1).replace(
        '<motor name="crank_motor" joint="crank_angle"/>',
        '<plugin name="crank_pid" plugin="mujoco.pid" instance="pid1" joint="crank_angle"/>')


def _modelled(get: Callable, value) -> Callable:
    def check(data, notes):
        assert get(data) == value, data
    return check


# (element, name, edit of the MjSpec or of the MJCF text, what to find): a needle for refused and noted rows, a
# check for modelled ones, None for no-op (the import's text and notes equal the unchanged file's).
CASES: list[tuple[str, str, Callable, object]] = [
    ("flag", "constraint", _flag("constraint"), '<flag constraint="disable"/>'),
    ("flag", "gravity", _flag("gravity"), _modelled(lambda d: d['gravity'], [0.0, 0.0])),
    ("flag", "spring", _flag("spring", _joints(stiffness=[1.0, 0.0, 0.0])),
     _modelled(lambda d: [j.get('stiffness', 0.0) for j in d['joint']], [0.0] * 3)),
    ("flag", "damper", _flag("damper", _joints(damping=[0.1, 0.0, 0.0])),
     _modelled(lambda d: [j.get('damping', 0.0) for j in d['joint']], [0.0] * 3)),
    ("flag", "frictionloss", _flag("frictionloss", _joints(frictionloss=0.1)), _no_note("friction loss")),
    ("flag", "limit", _flag("limit", _joints(limited=1, range=[-1.0, 1.0])), _no_note("limits")),
    ("flag", "actuation", _flag("actuation"), '<flag actuation="disable"/>: MuJoCo applies no actuator force'),
    ("flag", "clampctrl", _flag("clampctrl", _set(_motor, ctrllimited=1, ctrlrange=[-1.0, 1.0])),
     _no_note("control and force ranges")),
    ("option", "gravity", _set(lambda s: s.option, gravity=[0.0, 0.0, -3.0]),
     _modelled(lambda d: d['gravity'], [0.0, -3.0])),
    ("option", "density", _set(lambda s: s.option, density=1.2),
     'fluid forces (<option density="1.2" viscosity="0">: drag on moving bodies) are not part of ccgen\'s model'),
    ("option", "disableflags", _set(lambda s: s.option, disableflags=int(mujoco.mjtDisableBit.mjDSBL_GRAVITY)),
     _modelled(lambda d: d['gravity'], [0.0, 0.0])),
    ("option", "disableactuator", lambda s: (setattr(s.actuators[0], "group", 3),
                                             setattr(s.option, "disableactuator", 1 << 3)),
     "actuator(s) 'crank_motor' are in a disabled group"),
    ("option", "magnetic", _set(lambda s: s.option, magnetic=[0.0, 0.0, 1.0]), None),
    ("option", "timestep", _set(lambda s: s.option, timestep=2e-3, integrator=mujoco.mjtIntegrator.mjINT_RK4,
                                iterations=7, tolerance=1e-5, impratio=3.0, cone=mujoco.mjtCone.mjCONE_ELLIPTIC,
                                solver=mujoco.mjtSolver.mjSOL_CG), None),
    ("option", "o_margin", _set(lambda s: s.option, o_margin=0.01, o_solref=[0.05, 2.0], o_friction=[2, 2, 0, 0, 0]),
     None),
    ("body", "mass", _set(lambda s: s.body("coupler"), mass=0.7), _modelled(lambda d: d['link'][1]['mass'], 0.7)),
    ("body", "gravcomp", _set(lambda s: s.body("coupler"), gravcomp=1.0), "body 'coupler': gravcomp 1"),
    ("body", "mocap", _mocap_xml, "mocap body 'stand' carries moving bodies: imported fixed"),
    ("body", "sleep", _set(lambda s: s.body("crank"), sleep=mujoco.mjtSleepPolicy.mjSLEEP_NEVER), None),
    ("body", "userdata", _set(lambda s: s.body("crank"), userdata=[1.0]), None),
    ("joint", "type", lambda s: None,
     _modelled(lambda d: [j.get('kind', 'revolute') for j in d['joint']], ["revolute"] * 3)),
    ("joint", "armature", _set(lambda s: s.joint("rocker_angle"), armature=3e-4),
     _modelled(lambda d: d['joint'][2]['motor_inertia'], 3e-4)),
    ("joint", "stiffness", _set(lambda s: s.joint("rocker_angle"), stiffness=[2.0, 0.0, 0.0], springref=0.25),
     # springref in degrees (the file's compiler), imported in rad; MjSpec.to_xml writes it to 6 digits
     _modelled(lambda d: (d['joint'][2]['stiffness'], abs(np.degrees(d['joint'][2]['springref']) - 0.25) < 1e-5),
               (2.0, True))),
    ("joint", "frictionloss", _set(lambda s: s.joint("crank_angle"), frictionloss=0.02),
     "friction loss of joint(s) crank_angle is not part of ccgen's model: left out"),
    ("joint", "range", _set(lambda s: s.joint("crank_angle"), limited=1, range=[-1.0, 1.0]),
     "joint ranges (limits) of 'crank_angle' are not part of ccgen's model"),
    ("joint", "actfrcrange", _set(lambda s: s.joint("crank_angle"), actfrclimited=1, actfrcrange=[-1.0, 1.0]),
     "the actuator force range of joint(s) 'crank_angle' is not part of ccgen's model"),
    ("joint", "actgravcomp", _set(lambda s: s.joint("crank_angle"), actgravcomp=1), None),
    ("joint", "solref_limit", _set(lambda s: s.joint("crank_angle"), solref_limit=[0.05, 2.0]), None),
    ("joint", "group", _set(lambda s: s.joint("crank_angle"), group=3), None),
    ("geom", "density", _set(lambda s: s.body("crank").geoms[0], density=5000.0),
     lambda data, notes: _crank_mass_is_mujocos(data, 5000.0)),
    ("geom", "contype", lambda s: [setattr(g, "contype", 0) or setattr(g, "friction", [2, 0.1, 0.01])
                                   for g in s.geoms], None),
    ("geom", "fluid_ellipsoid", _set(lambda s: s.body("crank").geoms[0], fluid_ellipsoid=1.0), None),
    ("geom", "rgba", _set(lambda s: s.body("crank").geoms[0], rgba=[1, 0, 0, 1]), None),
    ("actuator", "dyntype", _set(_motor, dyntype=mujoco.mjtDyn.mjDYN_FILTER),
     "actuator 'crank_motor': dyntype filter (activation dynamics) is not modelled"),
    ("actuator", "trntype", lambda s: None,
     _modelled(lambda d: [j['actuated'] for j in d['joint']], [True, False, False])),
    ("actuator", "gaintype", lambda s: (setattr(s.actuators[0], "biastype", mujoco.mjtBias.mjBIAS_AFFINE),
                                        s.actuators[0].biasprm.__setitem__(1, -2.0)),
     _modelled(lambda d: (d['actuator'][0]['joint'], d['actuator'][0]['bias'], d.get('independent')),
               ("crank_angle", [0.0, -2.0, 0.0], ["crank_angle"]))),
    ("actuator", "armature", _set(_motor, armature=0.5),
     _modelled(lambda d: d['joint'][0]['motor_inertia'], 2e-4 + 0.5)),
    ("actuator", "gainprm", lambda s: s.actuators[0].gainprm.__setitem__(0, 2.0),
     _modelled(lambda d: (d['actuator'][0]['gain'], [j['actuated'] for j in d['joint']]), (2.0, [False] * 3))),
    ("actuator", "forcerange", _set(_motor, forcelimited=1, forcerange=[-1.0, 1.0]),
     _modelled(lambda d: d['actuator'][0]['forcerange'], [-1.0, 1.0])),
    ("actuator", "damping", _set(_motor, damping=[0.3, 0.0, 0.0]),
     "damping of joint(s) crank_angle is not part of ccgen's model"),
    ("actuator", "delay", _set(_motor, delay=0.01, nsample=20),
     "the delay of actuator(s) 'crank_motor' is not part of ccgen's model"),
    ("actuator", "biasprm", lambda s: (s.actuators[0].biasprm.__setitem__(0, 5.0),
                                       setattr(s.actuators[0], "biastype", mujoco.mjtBias.mjBIAS_AFFINE)),
     _modelled(lambda d: d['actuator'][0]['bias'], [5.0, 0.0, 0.0])),
    ("actuator", "dynprm", lambda s: s.actuators[0].dynprm.__setitem__(0, 0.3), None),
    ("actuator", "plugin", _pid_xml, "plugin 'pid1': a plugin's forces are unknown to ccgen"),
    ("actuator", "group", _set(_motor, group=2), None),
    ("tendon", "path", _tendon, _modelled(lambda d: d['actuator'][0]['tendon'], [["crank_angle", 1.0]])),
    ("tendon", "armature", _on_tendon(armature=0.01), "tendon 'drive': its armature is not modelled"),
    ("tendon", "stiffness", _on_tendon(stiffness=[2.0, 0.0, 0.0], damping=[0.1, 0.0, 0.0]),
     "the stiffness, damping of tendon 'drive' is not part of ccgen's model: left out"),
    ("tendon", "range", _on_tendon(limited=1, range=[-1.0, 1.0]), "the range (limits) of tendon 'drive'"),
    ("tendon", "actfrcrange", _on_tendon(actfrclimited=1, actfrcrange=[-1.0, 1.0]),
     "the actuator force range of tendon 'drive'"),
    ("tendon", "margin", _on_tendon(margin=0.01, solref_limit=[0.05, 2.0]), None),
    ("tendon", "rgba", _on_tendon(rgba=[1, 0, 0, 1], width=0.01, group=2), None),
    ("equality", "type", lambda s: None, _modelled(lambda d: len(d['loop']), 1)),
    ("equality", "active", _inactive_twin, "equality 'spare' is inactive in the model"),
    ("equality", "solref", _set(lambda s: s.equalities[0], solref=[0.05, 2.0], solimp=[0.5, 0.6, 0.01, 0.5, 2]), None),
    ("equality", "info", _set(lambda s: s.equalities[0], info="a note"), None),
]
CASES += [("flag", mjcf_settings.flag_name(bit), _flag(mjcf_settings.flag_name(bit)), None)
          for _, _, bit in FLAGS if mjcf_settings.outcome("flag", mjcf_settings.flag_name(bit)) == "no-op"]
CASES.append(("flag", "equality", _flag("equality"), '<flag equality="disable"/>: MuJoCo then enforces no equality'))
# Plugins are one check (any plugin instance in the model), whichever element carries it: the actuator's case
# stands for the body's and the geom's (MuJoCo's body and geom plugins need a cable or an SDF mesh).
SHARED = {("body", "plugin"), ("geom", "plugin")}


def _crank_mass_is_mujocos(data, density: float) -> None:
    s = mujoco.MjSpec.from_file(str(FOURBAR))
    s.body("crank").geoms[0].density = density
    m = s.compile()
    assert data["link"][0]["name"] == "crank"
    assert data["link"][0]["mass"] == pytest.approx(float(m.body("crank").mass[0]), rel=1e-12)   # 17-digit text


def test_every_row_has_a_case():
    covered = {(e, n) for e, n, *_ in CASES} | SHARED
    for row in mjcf_settings.TABLE:
        assert any((row.element, n) in covered for n in row.names), row


def _write(tmp: Path, name: str, edit: Callable | None) -> Path:
    xml = tmp / f"{name}.xml"
    if edit is not None and edit.__name__.endswith("_xml"):
        xml.write_text(edit(FOURBAR.read_text()))
        return xml
    s = mujoco.MjSpec.from_file(str(FOURBAR))
    if edit is not None:
        edit(s)
    xml.write_text(s.to_xml())
    return xml


def _run(xml: Path, out: Path, capsys) -> tuple[int, list[str], str]:
    code = cli.main(["import", str(xml), "--output", str(out)])
    err = capsys.readouterr().err
    notes = [line[len("ccgen import: note: "):] for line in err.splitlines() if line.startswith("ccgen import: note: ")]
    return code, notes, err


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """The unchanged four-bar, written by MuJoCo as every case is: (text, notes)."""
    tmp = tmp_path_factory.mktemp("settings_plain")
    out = tmp / "plain.toml"
    assert cli.main(["import", str(_write(tmp, "plain", None)), "--output", str(out)]) == 0
    return out.read_text().replace("plain.xml", "case.xml"), []


@pytest.fixture(scope="module")
def plain_tendon(tmp_path_factory):
    """The four-bar with its motor on a fixed tendon over the crank (the tendon cases' baseline): (text, notes)."""
    tmp = tmp_path_factory.mktemp("settings_plain_tendon")
    out = tmp / "plain.toml"
    assert cli.main(["import", str(_write(tmp, "plain", _tendon)), "--output", str(out)]) == 0
    return out.read_text().replace("plain.xml", "case.xml"), []


@pytest.mark.parametrize("element, name, edit, expect", CASES, ids=[f"{e}-{n}" for e, n, *_ in CASES])
def test_each_setting_has_its_outcome(tmp_path, capsys, plain, plain_tendon, element, name, edit, expect):
    row = mjcf_settings.outcome(element, name)
    out = tmp_path / "case.toml"
    code, notes, err = _run(_write(tmp_path, "case", edit), out, capsys)
    if row == "refused":
        assert code == 2 and expect in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
        return
    assert code == 0, err
    if row == "no-op":
        assert expect is None
        assert (out.read_text(), notes) == (plain_tendon if element == "tendon" else plain), err
    elif row == "noted":
        assert any(expect in n for n in notes), err
    else:
        expect(tomllib.loads(out.read_text()), notes)


def test_a_plain_file_gets_no_note(plain):
    assert plain[1] == []


def test_a_flex_is_refused_by_name(tmp_path, capsys):
    """A deformable (flexcomp) is refused naming it, not by the equalities MuJoCo generates for its edges."""
    xml = tmp_path / "flex.xml"
    xml.write_text(FOURBAR.read_text().replace("</worldbody>", '<flexcomp name="cloth" type="grid" count="3 3 1" '
                   'spacing="0.05 0.05 0.05" pos="0 0.5 0" radius="0.01" dim="2" mass="0.1"><edge equality="true"/>'
                   "</flexcomp></worldbody>"))
    code, _, err = _run(xml, tmp_path / "o.toml", capsys)
    assert code == 2 and "flex 'cloth': deformable bodies are not imported" in err, err
    assert not (tmp_path / "o.toml").exists()


# ---- the outcomes agree with MuJoCo -----------------------------------------------------------------------

def _forward(edit: Callable, qvel: float = 0.0):
    s = mujoco.MjSpec.from_file(str(FOURBAR))
    edit(s)
    m = s.compile()
    d = mujoco.MjData(m)
    d.qvel[:] = qvel
    mujoco.mj_forward(m, d)
    return d


def test_the_no_notes_are_mujocos():
    """Where the import notes nothing, MuJoCo applies nothing: gravcomp with gravity off, or with springs and
    dampers both off (MuJoCo then skips its passive forces); wind without density or viscosity. Where it notes or
    refuses, MuJoCo does apply a force (so the outcome is not a formality)."""
    grav = _set(lambda s: s.body("coupler"), gravcomp=1.0)
    assert np.any(_forward(grav).qfrc_gravcomp)
    assert not np.any(_forward(_flag("gravity", grav)).qfrc_gravcomp)
    assert not np.any(_forward(_flag("spring", _flag("damper", grav))).qfrc_gravcomp)
    assert np.any(_forward(_flag("spring", grav)).qfrc_gravcomp)          # one off is not enough
    assert not np.any(_forward(_set(lambda s: s.option, wind=[3.0, 0.0, 1.0]), qvel=1.0).qfrc_fluid)
    assert np.any(_forward(_set(lambda s: s.option, density=1.2), qvel=1.0).qfrc_fluid)
    assert np.any(_forward(_set(lambda s: s.option, viscosity=1e-3), qvel=1.0).qfrc_fluid)


@pytest.mark.parametrize("edit", [_flag("gravity", _set(lambda s: s.body("coupler"), gravcomp=1.0)),
                                  _flag("spring", _flag("damper", _set(lambda s: s.body("coupler"), gravcomp=1.0))),
                                  _set(lambda s: s.option, wind=[3.0, 0.0, 1.0])],
                         ids=["gravcomp-gravity-off", "gravcomp-passive-off", "wind-alone"])
def test_settings_without_effect_are_accepted_silently(tmp_path, capsys, edit):
    code, notes, err = _run(_write(tmp_path, "x", edit), tmp_path / "x.toml", capsys)
    assert code == 0 and not any("fluid" in n or "gravcomp" in n for n in notes), err


def test_gravity_off_and_actuator_armature_match_mujocos_reduced_dynamics(tmp_path, capsys):
    """<flag gravity="disable"/> and a motor's armature with gear 2, against MuJoCo's own reduced dynamics of the
    same file (mj_fullM adds gear² × armature to M; qfrc_bias has no gravity). Before issue 21 the import wrote
    MuJoCo's gravity (g ≠ 0 where MuJoCo's is 0) and dropped the armature (D off by 2 kg m²)."""
    def edit(s):
        _flag("gravity")(s)
        s.actuators[0].armature = 0.5
        s.actuators[0].gear[0] = 2.0
    xml = _write(tmp_path, "gravity_off", edit)
    out = tmp_path / "gravity_off.toml"
    code, notes, err = _run(xml, out, capsys)
    assert code == 0, err
    mech = cg.load_mechanism(out)
    assert mech.gravity == (0.0, 0.0)
    assert mech.joints[0].motor_inertia == 2e-4 + 4 * 0.5
    ref = MujocoReduced(xml)
    assert np.any(MujocoReduced(FOURBAR).reduced(np.zeros(3), np.zeros(1))[2])   # with gravity on, g ≠ 0 at rest
    model = cg.build(mech, workdir=tmp_path)
    rng = np.random.default_rng(21)
    q, qd = rng.uniform(-np.pi, np.pi, (50, 1)), rng.uniform(-3.0, 3.0, (50, 1))
    res = model.eval(q, qd)
    assert np.all(res["status"] == 0)
    want = [ref.reduced(res["qp"][i], qd[i]) for i in range(len(q))]
    D, Cqd, g = (np.array([w[k] for w in want]) for k in range(3))
    assert not np.any(g)                                   # MuJoCo's g with gravity disabled: exactly 0
    assert float(np.max(np.abs(res["g"]))) == 0.0          # ccgen's: g is linear in gravity, and gravity is 0
    # As tests/test_mjcf_import.py's RTOL: one model in double precision on both sides (measured ~1e-15).
    for got, v in ((res["D"], D), (res["Cqdot"], Cqd)):
        assert float(np.max(np.abs(got - v))) <= 1e-10 * float(np.max(np.abs(v)))
    assert float(np.min(np.abs(res["D"]))) > 2.0           # the armature is in D (gear² × 0.5 = 2 kg m²)


# ---- item 7: ccgen's own export ---------------------------------------------------------------------------

def test_an_export_without_keyframe_names_its_keyframe(tmp_path, capsys):
    """The exported RPDR's qpos0 is the collinear pose (a stationary point of the loop residual): the import
    refuses it and says to pass --keyframe reference, which then imports."""
    xml = tmp_path / "rpdr.xml"
    xml.write_text(mjcf_export.to_xml(cg.load_mechanism("rpdr")))
    out = tmp_path / "r.toml"
    assert cli.main(["import", str(xml), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the file has keyframe(s) 'reference': pass --keyframe reference" in err and not out.exists(), err
    assert cli.main(["import", str(xml), "--output", str(out), "--keyframe", "reference"]) == 0
    assert MujocoReduced(xml).residual(tomllib.loads(out.read_text())["assembly"]["reference"]) < 1e-12


def test_the_hint_lists_the_keyframes_there_are(tmp_path, capsys):
    """No keyframe: no hint. Keyframes without one named 'reference': the first is suggested."""
    text = mjcf_export.to_xml(cg.load_mechanism("rpdr"))
    for name, body, needle in (("none", re.sub(r"\s*<keyframe>.*</keyframe>", "", text, flags=re.S), None),
                               ("other", text.replace('name="reference"', 'name="home"'),
                                "keyframe(s) 'home': pass --keyframe home")):
        xml = tmp_path / f"{name}.xml"
        xml.write_text(body)
        assert cli.main(["import", str(xml), "--output", str(tmp_path / "o.toml")]) == 2
        err = capsys.readouterr().err
        assert "cannot be closed near qpos0" in err
        assert (needle in err) if needle else ("--keyframe" not in err), err


def test_a_singular_qpos0_names_the_keyframes(tmp_path, capsys):
    """qpos0 closes the loop but at a singular pose (coupler and rocker folded onto one line, so the loop fixes
    only one of their angles): the refusal says qpos0 is singular, names the loop and the keyframe."""
    xml = tmp_path / "folded.xml"
    xml.write_text("""<mujoco model="folded">
  <worldbody>
    <body name="crank"><joint name="a" axis="0 -1 0"/><geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.01"/>
      <body name="coupler" pos="0.1 0 0"><joint name="b" axis="0 -1 0"/>
        <geom type="capsule" fromto="0 0 0 0.35 0 0" size="0.01"/></body></body>
    <body name="rocker" pos="0.75 0 0"><joint name="c" axis="0 -1 0"/>
      <geom type="capsule" fromto="0 0 0 -0.3 0 0" size="0.01"/></body>
  </worldbody>
  <equality><connect name="pin" body1="coupler" body2="rocker" anchor="0.35 0 0"/></equality>
  <actuator><motor name="m" joint="a"/></actuator>
  <keyframe><key name="reference" qpos="0.5 0 0"/></keyframe>
</mujoco>""")
    code, _, err = _run(xml, tmp_path / "o.toml", capsys)
    assert code == 2 and "qpos0 is a singular pose of connect 'pin'" in err, err
    assert "the file has keyframe(s) 'reference': pass --keyframe reference" in err
