"""test_hypothesis_parsers.py - property tests of the file parsers: mutated and random mechanism and experiment files.

Every parse of a mutated built-in file, and every load of random bytes, either returns a
valid result or raises SpecError naming the file. Never another exception.
"""
from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from codegen.spec import experiment, mechanism
from codegen.spec.errors import SpecError
from helpers import ROOT, toml_of
from hostile import PARSE, hostile_float

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: property-based search over many inputs

EXPERIMENTS = ROOT / "experiments"
MECHANISMS = ROOT / "codegen" / "mechanisms"


# ---- parsers ---------------------------------------------------------------------------

MECH_BASES = {p.stem: toml_of(p) for p in sorted(MECHANISMS.glob("*.toml"))}
EXP_BASES = {p.stem: toml_of(p) for p in sorted(EXPERIMENTS.glob("*.toml"))}
# the four-bar with [[actuator]] tables (a servo on a joint, a fixed tendon): their parser is mutated too
MECH_BASES["fourbar_actuators"] = {
    **copy.deepcopy(MECH_BASES["fourbar"]), "independent": ["crank_angle"],
    "joint": [{**j, "actuated": False} for j in MECH_BASES["fourbar"]["joint"]],
    "actuator": [{"name": "servo", "joint": "crank_angle", "gear": 2.0, "gain": 3.0, "bias": [0.0, -3.0, -0.4],
                  "ctrlrange": [-1.0, 1.0], "forcerange": [-1.5, 1.5]},
                 {"name": "pull", "tendon": [["crank_angle", 1.0], ["coupler_angle", 0.5]], "gear": -1.5}]}
NAMES = sorted({str(v) for d in MECH_BASES.values() for t in ("link", "joint") for item in d[t]
                for k, v in item.items() if k in ("name", "link", "parent")} | {"base", "rpdr", "tip", "com"})

# TOML-representable values (integers are 64-bit, as the TOML spec says)
toml_scalar = st.one_of(st.booleans(), st.integers(-2**63, 2**63 - 1), st.integers(-3, 3), hostile_float,
                        st.text(max_size=12), st.sampled_from(NAMES),
                        st.sampled_from(["link1.tip", "link2.com", "link3.joint", "x.y.z", ".", "", "base"]))
toml_value = st.recursive(toml_scalar, lambda kids: st.one_of(
    st.lists(kids, max_size=5), st.dictionaries(st.text(max_size=8), kids, max_size=3)), max_leaves=10)


def paths(obj, prefix=()):
    """Every (container, key) position in a nested dict/list."""
    out = []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.append(prefix + (k,))
            out.extend(paths(v, prefix + (k,)))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.append(prefix + (i,))
            out.extend(paths(v, prefix + (i,)))
    return out


def containers(obj, prefix=()):
    out = [prefix] if isinstance(obj, dict) else []
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.extend(containers(v, prefix + (k,)))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.extend(containers(v, prefix + (i,)))
    return out


def get(obj, path):
    for k in path:
        obj = obj[k]
    return obj


@st.composite
def mutated(draw, bases: dict):
    data = copy.deepcopy(bases[draw(st.sampled_from(sorted(bases)))])
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["replace", "replace", "number", "number", "name", "delete", "add",
                                     "duplicate"]))
        ps = paths(data)
        if kind in ("replace", "delete", "duplicate") and ps:
            path = draw(st.sampled_from(ps))
            parent = get(data, path[:-1])
            if kind == "replace":
                parent[path[-1]] = draw(toml_value)
            elif kind == "delete":
                del parent[path[-1]]
            elif isinstance(parent, list):
                parent.append(copy.deepcopy(parent[path[-1]]))
        elif kind == "number":          # a hostile number in place of a number
            num_paths = [p for p in ps if isinstance(get(data, p), (int, float)) and not isinstance(get(data, p), bool)]
            if num_paths:
                path = draw(st.sampled_from(num_paths))
                get(data, path[:-1])[path[-1]] = draw(st.one_of(hostile_float, st.integers(-2**63, 2**63 - 1),
                                                                st.sampled_from([0, -1, 1, 2**31, 2**32 + 3])))
        elif kind == "name":
            name_paths = [p for p in ps if p and p[-1] in ("name", "link", "parent", "at", "a", "b", "point")]
            if name_paths:
                path = draw(st.sampled_from(name_paths))
                get(data, path[:-1])[path[-1]] = draw(st.one_of(st.text(max_size=10), st.sampled_from(NAMES)))
        else:
            where = get(data, draw(st.sampled_from(containers(data))))
            where[draw(st.text(max_size=10))] = draw(toml_value)
    return data


def test_mutation_strategy_is_not_trivial():
    """The mutations reach the deep fields: links, joints, the assembly, the controller's safety keys."""
    assert ("link", 2, "mass") in paths(MECH_BASES["rpdr"])
    assert ("assembly", "det_sign") in paths(MECH_BASES["rpdr"])
    assert any(p[:2] == ("controller", "kp") for p in paths(EXP_BASES["paper"]))


def _with(base: dict, path: tuple, value) -> dict:
    data = copy.deepcopy(base)
    get(data, path[:-1])[path[-1]] = value
    return data


@PARSE
@given(mutated(MECH_BASES))
def test_mechanism_parse_of_mutated_files(data):
    try:
        mech = mechanism.parse(data, "fuzz.toml")
    except SpecError as exc:
        assert str(exc).startswith("fuzz.toml"), str(exc)
        return
    for name in [mech.name, *(link.name for link in mech.links), *mech.coordinates]:
        mechanism.check_identifier(name, "name")
    assert len(set(mech.coordinates)) == len(mech.coordinates)


@PARSE
@given(mutated(EXP_BASES))
def test_experiment_parse_of_mutated_files(data):
    try:
        exp = experiment.parse(data, "fuzz.toml", EXPERIMENTS)
    except SpecError as exc:
        assert "fuzz.toml" in str(exc), str(exc)
        return
    assert exp.rate_hz > 0 and exp.step_s > 0 and exp.duration_s > 0
    assert math.isfinite(exp.period_s) and exp.n_samples >= 1          # a valid experiment can be run
    assert all(lo < hi for lo, hi in exp.safety.region)
    assert exp.safety.watchdog_limit >= 0 and exp.safety.max_jitter_s > 0


def test_mechanism_huge_length_is_a_spec_error():
    """The default inertia m l^2 / 12 overflows for l = 1e200: OverflowError instead of SpecError."""
    data = copy.deepcopy(MECH_BASES["rpdr"])
    data["link"][0]["length"] = 1e200
    del data["link"][0]["inertia"]
    with pytest.raises(SpecError, match=r"x\.toml"):
        mechanism.parse(data, "x.toml")


@pytest.mark.parametrize("key, value", [("plant.step_s", 5e-324), ("plant.step_s", 1e-320),
                                        ("controller.rate_hz", 5e-324), ("run.duration_s", 1e308),
                                        ("mechanism", "x" * 300), ("mechanism", "x" * 300 + ".toml")])
def test_experiment_extreme_values_are_spec_errors(key, value):
    """Regressions found by the properties above: each is a SpecError, not OverflowError/OSError."""
    data = copy.deepcopy(EXP_BASES["paper"])
    table, _, leaf = key.rpartition(".")
    (data[table] if table else data)[leaf] = value
    if leaf == "rate_hz":
        data["controller"]["max_jitter_s"] = 1e-3
    try:
        exp = experiment.parse(data, "fuzz.toml", EXPERIMENTS)
    except SpecError as exc:
        assert "fuzz.toml" in str(exc)
        return
    assert exp.n_samples >= 1 and math.isfinite(exp.period_s)


HUGE = "1" + "0" * 400     # tomllib reads integers of any size


@pytest.mark.parametrize("line", ["mass = 0.2451", "length = 0.2794", "inertia = 2.779e-3", "com = 0.1466",
                                  "gravity = [0.0, -9.81]", "singular_det_tol = 1e-4"])
def test_mechanism_huge_integer_is_a_spec_error(tmp_path, line):
    """float() of 10**400 raises OverflowError inside the schema; it must be a SpecError naming the file."""
    text = (MECHANISMS / "rpdr.toml").read_text(encoding="utf-8")
    key = line.split(" = ")[0]
    bad = f"{key} = [{HUGE}, 0.0]" if key == "gravity" else f"{key} = {HUGE}"
    assert line in text
    path = tmp_path / "huge.toml"
    path.write_text(text.replace(line, bad, 1), encoding="utf-8")
    with pytest.raises(SpecError, match=r"huge\.toml"):
        mechanism.load(str(path))


def test_mechanism_name_too_long_is_a_spec_error():
    with pytest.raises(SpecError):
        mechanism.load("x" * 300)


VALID_TEXTS = {p.name: p.read_bytes() for p in [*sorted(MECHANISMS.glob("*.toml")), *sorted(EXPERIMENTS.glob("*.toml"))]}


@st.composite
def file_bytes(draw):
    kind = draw(st.integers(0, 2))
    if kind == 0:
        return draw(st.binary(max_size=300))
    raw = bytearray(VALID_TEXTS[draw(st.sampled_from(sorted(VALID_TEXTS)))])
    for _ in range(draw(st.integers(1, 6))):
        i = draw(st.integers(0, len(raw) - 1))
        op = draw(st.integers(0, 2))
        if op == 0:
            raw[i] = draw(st.integers(0, 255))
        elif op == 1:
            del raw[i:i + draw(st.integers(1, 40))]
        else:
            raw[i:i] = draw(st.sampled_from([b"\x00", b"\xff\xfe", b"'", b'"', b"[", b"]]", b"=", b"\n", b"nan",
                                             b"inf", b"-", b"1e999", b"99999999999999999999", b"\xc3\xa9"]))
    return bytes(raw)


@PARSE
@given(file_bytes())
def test_load_of_random_bytes(raw):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.toml"
        path.write_bytes(raw)
        for load in (lambda: mechanism.load(str(path)), lambda: experiment.load(path)):
            try:
                load()
            except SpecError as exc:
                assert "fuzz.toml" in str(exc), str(exc)
