"""test_files.py - the experiment and mechanism file schemas: shipped files load, defaults apply, errors name file and key."""
from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest

from codegen.spec import experiment

from codegen.spec import mechanism
from codegen.spec.errors import SpecError
from helpers import ROOT, toml_of, write_toml

EXPERIMENTS = ROOT / "experiments"
RPDR_TOML = ROOT / "codegen" / "mechanisms" / "rpdr.toml"


# ---- experiments: the shipped files and defaults ------------------------------

def test_paper_experiment_loads(tmp_path):
    exp = experiment.load(EXPERIMENTS / "paper.toml")
    # (the test helper `dump` writes TOML that loads back to the same experiment)
    assert experiment.load(write_toml(toml_of(EXPERIMENTS / "paper.toml"), tmp_path / "paper.toml")) == exp
    assert exp.source == "paper.toml"
    assert exp.mechanism == "rpdr"
    assert exp.q0 == (math.radians(-26.0), math.radians(122.0))
    assert exp.qdot0 == (0.0, 0.0)
    assert exp.goal == (math.radians(30.0), math.radians(180.0))
    assert exp.law == "pd_simple_gravity"
    assert exp.kp == (10.0, 10.0) and exp.kv == (0.65, 0.6)
    assert exp.rate_hz == 1000.0 and exp.period_s == 1e-3
    assert exp.velocity == "filtered" and exp.filter_cutoff_hz == 50.0
    assert exp.encoder_counts == 8000 and isinstance(exp.encoder_counts, int)
    assert exp.coulomb_feedforward == (0.05, 0.05)
    assert exp.torque_limit == (math.inf, math.inf)
    assert exp.step_s == 1e-4
    f = exp.friction
    assert (f.viscous, f.coulomb, f.static) == ((0.1, 0.1), (0.05, 0.05), (0.07, 0.07))
    assert (f.stribeck_velocity, f.smoothing_velocity) == (0.05, 0.01)
    assert exp.duration_s == 2.0 and exp.n_samples == 2001


def test_paper_ideal_experiment_loads_with_defaults():
    exp = experiment.load(EXPERIMENTS / "paper_ideal.toml")
    assert exp.velocity == "exact" and exp.encoder_counts == 0
    assert exp.q0 == (math.radians(-26.0), math.radians(122.0))
    assert exp.goal == (math.radians(30.0), math.radians(180.0))
    # not in the file: defaults
    assert exp.filter_cutoff_hz == experiment.DEFAULT_FILTER_CUTOFF_HZ == 50.0
    assert exp.torque_limit == (math.inf, math.inf)
    f = exp.friction
    assert (f.viscous, f.coulomb, f.static) == ((0.0, 0.0),) * 3
    assert f.stribeck_velocity == 0.05 and f.smoothing_velocity == 0.01
    assert exp.n_samples == 2001


def minimal_experiment() -> dict:
    """Only the required keys."""
    return {
        "mechanism": "rpdr",
        "initial": {"q_deg": [-26.0, 122.0]},
        "controller": {"law": "pd_full_gravity", "goal_deg": [30.0, 180.0], "kp": [10.0, 10.0],
                       "kv": [0.65, 0.6], "rate_hz": 500.0},
        "plant": {"step_s": 2e-4},
        "run": {"duration_s": 0.5},
    }


def test_minimal_experiment_gets_every_default(tmp_path):
    exp = experiment.load(write_toml(minimal_experiment(), tmp_path / "min.toml"))
    assert exp.source == "min.toml"
    assert exp.qdot0 == (0.0, 0.0)
    assert exp.velocity == "exact"
    assert exp.filter_cutoff_hz == 50.0
    assert exp.encoder_counts == 0
    assert exp.coulomb_feedforward == (0.0, 0.0)
    assert exp.torque_limit == (math.inf, math.inf)
    assert exp.friction == experiment.Friction((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.05, 0.01)
    assert exp.n_samples == 251           # 0.5 s at 500 Hz, both ends included


def test_partial_friction_table_defaults_the_rest():
    data = minimal_experiment()
    data["plant"]["friction"] = {"coulomb": [0.05, 0.04]}
    exp = experiment.parse(data, "x.toml")
    assert exp.friction == experiment.Friction((0.0, 0.0), (0.05, 0.04), (0.0, 0.0), 0.05, 0.01)


def test_experiment_integers_are_accepted_as_numbers():
    data = minimal_experiment()
    data["controller"].update(kp=[10, 10], rate_hz=1000, torque_limit=[2, 3])
    data["run"]["duration_s"] = 1
    exp = experiment.parse(data, "x.toml")
    assert exp.kp == (10.0, 10.0) and exp.rate_hz == 1000.0 and exp.torque_limit == (2.0, 3.0)
    assert exp.n_samples == 1001


# ---- experiments: errors name the file and the key ------------------------------

def _set(path: str, value):
    """A mutation setting the dotted key `path` (tables created as needed)."""
    def f(d):
        *tables, key = path.split(".")
        for t in tables:
            d = d.setdefault(t, {})
        d[key] = value
    return f


EXPERIMENT_ERRORS = {
    "unknown_top_level_key": (_set("colour", "red"), "colour"),
    "unknown_key_in_controller": (_set("controller.gain", 1.0), "gain"),
    "unknown_key_in_initial": (_set("initial.q_rad", [0.0, 0.0]), "q_rad"),
    "unknown_key_in_plant": (_set("plant.method", "rk4"), "method"),
    "unknown_key_in_friction": (_set("plant.friction.viscus", [0.1, 0.1]), "viscus"),
    "unknown_key_in_run": (_set("run.duration", 2.0), "duration"),
    "string_for_number": (_set("controller.rate_hz", "1000"), "rate_hz"),
    "string_in_vector": (_set("controller.kp", ["10", 10.0]), "kp"),
    "bool_for_number": (_set("plant.step_s", True), "step_s"),
    "string_for_integer": (_set("controller.encoder_counts", "8000"), "encoder_counts"),
    "float_for_integer": (_set("controller.encoder_counts", 8000.5), "encoder_counts"),
    "number_for_vector": (_set("controller.goal_deg", 30.0), "goal_deg"),
    "short_vector": (_set("initial.q_deg", [-26.0]), "q_deg"),
    "long_vector": (_set("controller.kv", [0.65, 0.6, 0.1]), "kv"),
    "long_friction_vector": (_set("plant.friction.static", [0.07, 0.07, 0.07]), "static"),
    "negative_kp": (_set("controller.kp", [-10.0, 10.0]), "kp"),
    "negative_kv": (_set("controller.kv", [0.65, -0.6]), "kv"),
    "negative_viscous": (_set("plant.friction.viscous", [-0.1, 0.1]), "viscous"),
    "nan_gain": (_set("controller.kp", [math.nan, 10.0]), "kp"),
    "zero_rate": (_set("controller.rate_hz", 0.0), "rate_hz"),
    "negative_rate": (_set("controller.rate_hz", -1000.0), "rate_hz"),
    "infinite_rate": (_set("controller.rate_hz", math.inf), "rate_hz"),
    "step_not_dividing": (_set("plant.step_s", 3e-4), "step_s"),
    "step_longer_than_period": (_set("plant.step_s", 5e-3), "step_s"),
    "step_zero": (_set("plant.step_s", 0.0), "step_s"),
    "unknown_law": (_set("controller.law", "pid"), "law"),
    "unknown_velocity_mode": (_set("controller.velocity", "differentiated"), "velocity"),
    "unknown_mechanism": (_set("mechanism", "scara"), "mechanism"),
    "zero_cutoff": (_set("controller.filter_cutoff_hz", 0.0), "filter_cutoff_hz"),
    "zero_torque_limit": (_set("controller.torque_limit", [0.0, 1.0]), "torque_limit"),
    "negative_encoder_counts": (_set("controller.encoder_counts", -1), "encoder_counts"),
    "zero_duration": (_set("run.duration_s", 0.0), "duration_s"),
    "table_is_a_number": (_set("plant", 3), "plant"),
}


@pytest.mark.parametrize("case", sorted(EXPERIMENT_ERRORS))
def test_experiment_errors_name_file_and_key(tmp_path, case):
    mutate, key = EXPERIMENT_ERRORS[case]
    data = toml_of(EXPERIMENTS / "paper.toml")
    mutate(data)
    # through parse(), with the file name given ...
    with pytest.raises(SpecError) as exc:
        experiment.parse(copy.deepcopy(data), "exp_under_test.toml")
    assert "exp_under_test.toml" in str(exc.value) and key in str(exc.value)
    # ... and through load() of a file on disk
    path = write_toml(data, tmp_path / "my_experiment.toml")
    with pytest.raises(SpecError) as exc:
        experiment.load(path)
    msg = str(exc.value)
    assert "my_experiment.toml" in msg and key in msg
    assert "\n" not in msg


@pytest.mark.parametrize("key", ["mechanism", "initial.q_deg", "controller.law", "controller.goal_deg",
                                 "controller.kp", "controller.kv", "controller.rate_hz", "plant.step_s",
                                 "run.duration_s"])
def test_experiment_missing_required_key(key):
    data = minimal_experiment()
    *tables, last = key.split(".")
    d = data
    for t in tables:
        d = d[t]
    del d[last]
    with pytest.raises(SpecError, match=rf"x\.toml.*{last}"):
        experiment.parse(data, "x.toml")


def test_experiment_toml_syntax_error(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('mechanism = "rpdr"\n[controller\nkp = [10.0, 10.0]\n', encoding="utf-8")
    with pytest.raises(SpecError, match=r"broken\.toml.*TOML syntax error"):
        experiment.load(path)


def test_experiment_missing_file(tmp_path):
    with pytest.raises(SpecError, match="nothere.toml"):
        experiment.load(tmp_path / "nothere.toml")


def test_step_dividing_period_within_rounding_is_accepted():
    data = minimal_experiment()
    data["controller"]["rate_hz"] = 3000.0        # period 1/3 ms, not a binary fraction
    data["plant"]["step_s"] = 1.0 / 30000.0
    assert experiment.parse(data, "x.toml").step_s == 1.0 / 30000.0


# ---- mechanisms ------------------------------------------------------------------

def rpdr_data() -> dict:
    return toml_of(RPDR_TOML)


def test_builtin_mechanism_loads(mech):
    assert mech.name == "rpdr"
    assert mech.coordinates == ("q1", "q2", "q3", "q4")
    assert mech.independent == ("q1", "q2") and mech.passive == ("q3", "q4")
    assert [link.name for link in mech.links] == ["link1", "link2", "link3", "link4"]
    assert mech.link("link3").length == 0.3048
    assert mech.joint_of("link2").position == (0.3048, 0.0)
    assert mech.gravity == (0.0, -9.81)
    assert mech.assembly.det_sign == 1 and mech.singular_det_tol == 1e-4
    assert mech.loops == (mechanism.Loop(mechanism.PointRef("link3"), mechanism.PointRef("link4")),)
    assert "rpdr" in mechanism.builtin_names()


def test_mechanism_load_by_path_equals_builtin(tmp_path, mech):
    path = write_toml(rpdr_data(), tmp_path / "copy.toml")
    m2 = mechanism.load(str(path))
    assert m2.source == "copy.toml"
    assert (m2.links, m2.joints, m2.loops, m2.independent) == (mech.links, mech.joints, mech.loops,
                                                                 mech.independent)


def test_mechanism_defaults_applied():
    data = rpdr_data()
    del data["singular_det_tol"], data["assembly"], data["description"]
    for j in data["joint"]:
        j.pop("motor_inertia", None)
    m = mechanism.parse(data, "x.toml")
    assert m.singular_det_tol == 1e-6 and m.assembly.det_sign == 1 and m.description == ""
    assert all(j.motor_inertia == 0.0 for j in m.joints)
    assert m.independent == ("q1", "q2")      # the actuated joints


def _link(i, **kv):
    def f(d):
        d["link"][i].update(kv)
    return f


def _joint(i, **kv):
    def f(d):
        d["joint"][i].update(kv)
    return f


def _top(**kv):
    def f(d):
        d.update(kv)
    return f


def _duplicate_link(d):
    d["link"][1]["name"] = "link1"       # and every reference to link2 follows it
    d["joint"][1]["link"] = "link1"
    d["joint"][3]["parent"] = "link1"


def _not_actuated(d):
    d["joint"][1]["actuated"] = False


MECHANISM_ERRORS = {
    "negative_mass": (_link(0, mass=-0.2451), "mass"),
    "zero_mass": (_link(2, mass=0.0), "mass"),
    "zero_length": (_link(1, length=0.0), "length"),
    "negative_length": (_link(3, length=-0.3), "length"),
    "negative_inertia": (_link(0, inertia=-1e-3), "inertia"),
    "nan_com": (_link(0, com=math.nan), "com"),
    "string_mass": (_link(0, mass="light"), "mass"),
    "negative_motor_inertia": (_joint(0, motor_inertia=-1.0), "motor_inertia"),
    "unknown_top_key": (_top(colour="blue"), "colour"),
    "unknown_link_key": (_link(2, colour="blue"), "colour"),
    "unknown_joint_key": (_joint(0, friction=0.1), "friction"),
    "position_on_link_joint": (_joint(2, position=[0.0, 0.0]), "position"),
    "unknown_loop_key": (lambda d: d["loop"][0].update(c="link1"), "'c'"),
    "unknown_assembly_key": (lambda d: d["assembly"].update(mode="mirror"), "mode"),
    "bad_det_sign": (lambda d: d["assembly"].update(det_sign=0), "det_sign"),
    "gravity_length": (_top(gravity=[0.0, -9.81, 0.0]), "gravity"),
    "duplicate_link_name": (_duplicate_link, "'link1'"),
    "duplicate_joint_name": (_joint(1, name="q1"), "'q1'"),
    "link_and_joint_same_name": (_joint(3, name="link1"), "'link1'"),
    "mechanism_named_like_a_link": (_top(name="link2"), "'link2'"),
    "unknown_link_in_loop_a": (lambda d: d["loop"][0].update(a="link7"), "link7"),
    "unknown_link_in_loop_b": (lambda d: d["loop"][0].update(b="link7"), "link7"),
    "loop_with_itself": (lambda d: d["loop"][0].update(b="link3"), "loop"),
    "joint_of_unknown_link": (_joint(2, link="link7"), "link7"),
    "unknown_parent": (_joint(2, parent="link7"), "link7"),
    "too_few_independent": (_top(independent=["q1"]), "independent"),
    "too_many_independent": (_top(independent=["q1", "q2", "q3"]), "independent"),
    "too_few_actuated": (_not_actuated, "independent"),
    "independent_unknown_joint": (_top(independent=["q1", "q9"]), "q9"),
    "independent_repeated": (_top(independent=["q1", "q1"]), "independent"),
}


@pytest.mark.parametrize("case", sorted(MECHANISM_ERRORS))
def test_mechanism_errors_name_file_and_key(case):
    mutate, key = MECHANISM_ERRORS[case]
    data = rpdr_data()
    mutate(data)
    with pytest.raises(SpecError) as exc:
        mechanism.parse(data, "x.toml")
    msg = str(exc.value)
    assert msg.startswith("x.toml") and key in msg, msg


BAD_NAMES = ["*/", "; system(x)", "../x", "é", "int", "class", "double", "return", "None", "lambda",
             "1link", "", "a b", "x\n", "__x", "_Bool", "a-b", "a.b"]


@pytest.mark.parametrize("where", ["mechanism", "link", "joint"])
@pytest.mark.parametrize("name", BAD_NAMES, ids=[repr(n) for n in BAD_NAMES])
def test_mechanism_names_must_be_c_identifiers(where, name):
    data = rpdr_data()
    if where == "mechanism":
        data["name"] = name
        key = "name"
    elif where == "link":
        data["link"][2]["name"] = name      # references to it left alone: the name check comes first
        key = "link[2].name"
    else:
        data["joint"][2]["name"] = name
        key = "joint[2].name"
    with pytest.raises(SpecError) as exc:
        mechanism.parse(data, "x.toml")
    msg = str(exc.value)
    assert msg.startswith("x.toml") and key in msg and repr(name) in msg, msg


@pytest.mark.parametrize("name", [123, ["rpdr"], True])
def test_mechanism_name_must_be_a_string(name):
    data = rpdr_data()
    data["name"] = name
    with pytest.raises(SpecError, match=r"x\.toml.*name"):
        mechanism.parse(data, "x.toml")


def test_mechanism_file_errors_through_load(tmp_path):
    data = rpdr_data()
    data["link"][0]["mass"] = -1.0
    with pytest.raises(SpecError, match=r"neg_mass\.toml: link\[0\]\.mass"):
        mechanism.load(str(write_toml(data, tmp_path / "neg_mass.toml")))
    bad = tmp_path / "syntax.toml"
    bad.write_text('name = "rpdr"\n[[link]\n', encoding="utf-8")
    with pytest.raises(SpecError, match=r"syntax\.toml: TOML syntax error"):
        mechanism.load(str(bad))
    with pytest.raises(SpecError, match="missing.toml"):
        mechanism.load(str(tmp_path / "missing.toml"))
    with pytest.raises(SpecError, match="unknown mechanism 'scara'"):
        mechanism.load("scara")
