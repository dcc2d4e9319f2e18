"""test_hypothesis.py - property tests with hostile inputs: the RPDR binding and the file parsers.

Every binding call either returns, with statuses in the documented set and
finite outputs (zero where the status says the outputs are zero), or raises
ValueError naming the argument; every parser either returns a valid result or
raises SpecError. Never a crash, never another exception.
"""
from __future__ import annotations

import copy
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from codegen.spec import experiment

from codegen.spec import mechanism
from codegen.spec.errors import SpecError
from helpers import ROOT, binding_of, toml_of, vec

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: property-based search over many inputs

EXPERIMENTS = ROOT / "experiments"
MECHANISMS = ROOT / "codegen" / "mechanisms"

FAST = settings(deadline=None, max_examples=400, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])
SLOW = settings(FAST, max_examples=200)
PARSE = settings(FAST, max_examples=800)

ZERO_STATUSES = frozenset(range(1, 8))     # the statuses whose outputs are all zero
MODEL_STATUSES = frozenset(range(0, 8))
CONTROLLER_STATUSES = frozenset(range(0, 12))

SPECIAL = [math.nan, -math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324,
           2.2250738585072014e-308, 1e-310, -0.0, 0.0, 1e6, -1e6, 1e6 + 1, -(1e6 + 1), 1e300, -1e300, 1e-300,
           math.pi, -math.pi, 2 * math.pi]


@pytest.fixture(scope="module")
def m(lib):
    return binding_of(lib)


# ---- strategies -------------------------------------------------------------------

hostile_float = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
    st.floats(-4.0, 4.0),                   # mostly inside the workspace: the OK paths run too
    st.floats(-4.0, 4.0),
)


def good_arrays(width: int, max_rows: int = 4):
    """float64, C-contiguous, shape (n, width) or (width,), hostile values."""
    return st.one_of(
        hnp.arrays(np.float64, st.tuples(st.integers(0, max_rows), st.just(width)), elements=hostile_float),
        hnp.arrays(np.float64, st.just((width,)), elements=hostile_float),
    )


def bad_shapes(width: int):
    shapes = st.sampled_from([(), (0,), (width + 1,), (max(width - 1, 0),), (1, width + 1), (2, width - 1),
                              (2, width, 1), (1, 1, width), (width, 0), (0, 0), (3,) * 3])
    return shapes.flatmap(lambda s: hnp.arrays(np.float64, st.just(s), elements=hostile_float))


def wrong_dtypes(width: int):
    dtypes = st.sampled_from([np.int32, np.int64, np.float32, np.float16, np.complex128, np.bool_, np.uint8,
                              np.dtype(">f8"), np.longdouble])
    typed = dtypes.flatmap(lambda dt: hnp.arrays(dt, st.tuples(st.integers(1, 3), st.just(width))))
    objects = st.lists(hostile_float, min_size=width, max_size=width).map(lambda v: np.array(v, dtype=object))
    return st.one_of(typed, objects)


def non_contiguous(width: int):
    """float64 views that are not C-contiguous: column steps, row steps, Fortran order."""
    col_step = hnp.arrays(np.float64, st.tuples(st.integers(2, 4), st.just(2 * width)), elements=hostile_float) \
        .map(lambda a: a[:, ::2])
    row_step = hnp.arrays(np.float64, st.tuples(st.integers(3, 6), st.just(width)), elements=hostile_float) \
        .map(lambda a: a[::2])
    fortran = hnp.arrays(np.float64, st.tuples(st.integers(2, 4), st.just(width)), elements=hostile_float) \
        .map(np.asfortranarray)
    reversed_ = hnp.arrays(np.float64, st.tuples(st.integers(2, 4), st.just(width)), elements=hostile_float) \
        .map(lambda a: a[::-1])
    return st.one_of(col_step, row_step, fortran, reversed_)


def python_values(width: int):
    """Lists, tuples, nested lists, with numbers, strings, None, complex, bools; and non-sequences."""
    item = st.one_of(hostile_float, st.integers(-2**63, 2**63), st.booleans(), st.none(), st.text(max_size=4),
                     st.complex_numbers(max_magnitude=10), st.just(b"1"))
    return st.one_of(
        st.lists(hostile_float, min_size=width, max_size=width),
        st.lists(hostile_float, min_size=width, max_size=width).map(tuple),
        st.lists(st.lists(hostile_float, min_size=width, max_size=width), min_size=0, max_size=3),
        st.lists(item, min_size=0, max_size=width + 2),
        st.lists(st.lists(item, max_size=width + 1), max_size=3),
        st.text(max_size=8), st.binary(max_size=8), st.none(), hostile_float, st.integers(),
        st.dictionaries(st.text(max_size=2), hostile_float, max_size=2), st.just(np.float64(1.0)),
    )


def any_arg(width: int):
    """Mostly valid arrays (so that the C runs), else anything hostile."""
    return st.one_of(good_arrays(width), good_arrays(width), good_arrays(width), bad_shapes(width),
                     wrong_dtypes(width), non_contiguous(width), python_values(width))


# ---- checks -----------------------------------------------------------------------

def assert_batch_ok(outputs: list[np.ndarray], status: np.ndarray, rows_expected: int | None = None) -> None:
    assert status.dtype.kind == "i"
    if rows_expected is not None:
        assert status.shape == (rows_expected,)
    assert set(np.unique(status).tolist()) <= MODEL_STATUSES, status
    for out in outputs:
        assert out.shape[0] == status.shape[0]
        assert np.all(np.isfinite(out)), out
        flat = out.reshape(out.shape[0], int(np.prod(out.shape[1:])))
        bad = np.isin(status, list(ZERO_STATUSES))
        assert np.all(flat[bad] == 0.0), (flat[bad], status)


def assert_names_argument(exc: ValueError, names: list[str], prefix: str = "") -> None:
    msg = str(exc)
    assert any(msg.startswith(f"{prefix}{nm}:") or msg.startswith(f"{prefix}{nm} ") for nm in names), msg


BATCH_FUNCS = {
    "sigma": (("q", 2),),
    "sigma_from": (("q", 2), ("guess", 4)),
    "model": (("q", 2), ("qdot", 2)),
    "coriolis": (("q", 2), ("qdot", 2)),
    "gravity": (("q", 2),),
    "potential": (("q", 2),),
    "det": (("q", 2),),
    "forward_dynamics": (("q", 2), ("qdot", 2), ("u", 2)),
}


def call_public(lib, fn, args):
    """The public method, its outputs flattened to a list of arrays and the status."""
    res = getattr(lib, fn)(*args)
    if fn == "model":
        return [res["qp"], res["D"], res["Cqdot"], res["g"]], res["status"]
    *outs, status = res
    return list(outs), status


def expected_rows(args):
    """The row count C sees when every argument is a valid float64 C-contiguous (n, w) or (w,) array."""
    rows = set()
    for a in args:
        if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous):
            return None
        rows.add(1 if a.ndim == 1 else a.shape[0])
    return rows.pop() if len(rows) == 1 else None


@pytest.mark.parametrize("fn", sorted(BATCH_FUNCS))
def test_model_functions_with_hostile_inputs(lib, fn):
    spec = BATCH_FUNCS[fn]

    @SLOW if fn in ("sigma_from", "forward_dynamics") else FAST
    @given(st.tuples(*[any_arg(w) for _, w in spec]))
    def prop(args):
        try:
            outs, status = call_public(lib, fn, args)
        except ValueError as exc:
            assert_names_argument(exc, [nm for nm, _ in spec], prefix=f"{fn}: ")
            return
        assert_batch_ok(outs, status, expected_rows(args))

    prop()


def test_model_on_hostile_floats_in_valid_arrays(lib):
    """All eight functions on one big array of hostile rows: statuses documented, outputs finite or zero."""
    rng = np.random.default_rng(7)
    pool = np.array(SPECIAL + list(rng.uniform(-4, 4, 40)))
    q = rng.choice(pool, size=(4000, 2))
    qd = rng.choice(pool, size=(4000, 2))
    guess = rng.choice(pool, size=(4000, 4))
    for fn, spec in BATCH_FUNCS.items():
        args = [{"q": q, "qdot": qd, "u": qd[::-1].copy(), "guess": guess}[nm] for nm, _ in spec]
        outs, status = call_public(lib, fn, args)
        assert_batch_ok(outs, status, 4000)
        assert np.any(status == 0) and np.any(status == 1)


# ---- controller ----------------------------------------------------------------------

def controller_configs(m):
    arr = lambda xs: vec(m, *xs)  # noqa: E731
    return st.builds(
        lambda law, vel, counts, limit, region, det_min, action, watchdog, jitter: m.ControllerConfig(
            law=law, velocity=vel, rate_hz=1000.0, filter_cutoff_hz=50.0, encoder_counts=counts,
            goal=arr((math.radians(30.0), math.radians(180.0))), kp=arr((10.0, 10.0)), kv=arr((0.65, 0.6)),
            coulomb_feedforward=arr((0.05, 0.05)), torque_limit=arr(limit),
            region_min=arr(region[0]), region_max=arr(region[1]), region_hysteresis=math.radians(1.0),
            safety_det_min=det_min, det_hysteresis=det_min / 2, safe_action=action, watchdog_limit=watchdog,
            max_jitter_s=jitter),
        st.sampled_from([0, 1]), st.sampled_from([0, 1]), st.sampled_from([0, 8000]),
        st.sampled_from([(math.inf, math.inf), (1.0, 0.5)]),
        st.sampled_from([((-math.inf, -math.inf), (math.inf, math.inf)), ((-0.6, 1.9), (0.7, 3.6))]),
        st.sampled_from([0.0, 2e-3]), st.sampled_from([0, 1]), st.sampled_from([0, 1, 3]),
        st.sampled_from([0.5e-3, 1e-5]),
    )


hostile_dt = st.one_of(
    st.none(), st.just(1e-3), st.just(1e-3), hostile_float, st.sampled_from([0.0, -1e-3, 2e-3, 1e6, 1e6 + 1]),
    st.integers(-3, 3), st.booleans(), st.text(max_size=3), st.just(1j), st.just(np.float32(1e-3)),
    st.just(np.int64(1)), st.just(np.float64(math.nan)), st.just([1e-3]),
)


def finite_state(h) -> bool:
    return all(np.all(np.isfinite(np.array(getattr(h.state, f)[:]))) for f in ("q_prev", "v_filt"))


def core(h):
    """The state without the fault counters and the safe-mode flag (a refused sample may trip the watchdog)."""
    s = type(h.state).from_buffer_copy(h.state)
    s.misses, s.bad_total, s.late_total, s.safe = 0, 0, 0, 0
    return bytes(s)


CONTROLLER_ARGS = ["q", "qdot", "dt"]


@SLOW
@given(data=st.data())
def test_controller_step_with_hostile_inputs(lib, m, data):
    h = lib.controller(data.draw(controller_configs(m)))
    steps = data.draw(st.lists(st.tuples(st.one_of(good_arrays(2, 1), any_arg(2)),
                                         st.one_of(good_arrays(2, 1), any_arg(2)), hostile_dt),
                               min_size=1, max_size=8))
    for q, qd, dt in steps:
        if data.draw(st.integers(0, 9)) == 0:
            assert h.reset() == 0
        before_all, before, safe_before = bytes(h.state), core(h), h.state.safe
        try:
            u, status = h.step(q, qd, dt)
        except ValueError as exc:
            assert_names_argument(exc, CONTROLLER_ARGS)
            assert bytes(h.state) == before_all          # nothing reached C
            continue
        assert status in CONTROLLER_STATUSES, status
        assert u.shape == (2,) and np.all(np.isfinite(u)), u
        if status in ZERO_STATUSES:
            assert np.all(u == 0.0), (u, status)
        if status == 1:
            assert core(h) == before                     # the filter and the previous sample are kept
            assert h.state.safe in (safe_before, 11)
        assert finite_state(h)


# ---- plant, plant_run, simulate ----------------------------------------------------------

def plant_config(m, period=1e-3, step=1e-4):
    arr = lambda xs: vec(m, *xs)  # noqa: E731
    return m.PlantConfig(period_s=period, step_s=step, viscous=arr((0.1, 0.1)), coulomb=arr((0.05, 0.05)),
                         static_friction=arr((0.07, 0.07)), stribeck_velocity=0.05, smoothing_velocity=0.01)


def plant_configs(m):
    return st.one_of(st.just(plant_config(m)), st.just(plant_config(m)),
                     st.builds(lambda p, s: plant_config(m, p, s), hostile_float, hostile_float))


torques = st.one_of(st.floats(-2.0, 2.0), hostile_float)


@SLOW
@given(data=st.data())
def test_plant_step_with_hostile_inputs(lib, m, data):
    q0 = data.draw(st.one_of(st.just((-0.2, 2.4)), any_arg(2)))
    qd0 = data.draw(st.one_of(st.just((0.0, 0.0)), any_arg(2)))
    try:
        p = lib.plant(plant_config(m), q0, qd0)
    except ValueError as exc:
        assert_names_argument(exc, ["q0", "qdot0"])
        return
    except RuntimeError as exc:                       # documented for a configuration it cannot start from
        assert "plant_init" in str(exc)
        return
    us = data.draw(st.lists(st.one_of(st.tuples(torques, torques), any_arg(2)), min_size=1, max_size=6))
    for u in us:
        before = bytes(p.state)
        try:
            status = p.step(u)
        except ValueError as exc:
            assert_names_argument(exc, ["u"])
            assert bytes(p.state) == before
            continue
        assert status in MODEL_STATUSES, status
        if status:
            assert bytes(p.state) == before           # "On error the state is left as it was."
        assert np.all(np.isfinite(p.q)) and np.all(np.isfinite(p.qdot))


@SLOW
@given(data=st.data())
def test_plant_run_with_hostile_inputs(lib, m, data):
    cfg = data.draw(plant_configs(m))
    q0 = data.draw(st.one_of(st.just((-0.2, 2.4)), any_arg(2)))
    qd0 = data.draw(st.one_of(st.just((0.0, 0.0)), any_arg(2)))
    u = data.draw(st.one_of(hnp.arrays(np.float64, st.tuples(st.integers(0, 6), st.just(2)), elements=torques),
                            any_arg(2)))
    try:
        log, status = lib.plant_run(cfg, q0, qd0, u)
    except ValueError as exc:
        assert_names_argument(exc, ["q0", "qdot0", "u"])
        return
    assert status in MODEL_STATUSES, status
    assert log.ndim == 2 and log.shape[1] == 4
    n = expected_rows([u])
    if n is not None:
        assert log.shape[0] <= n
        if status == 0:
            assert log.shape[0] == n
    assert np.all(np.isfinite(log))


n_samples_values = st.one_of(st.integers(1, 25), st.integers(1, 25).map(np.int64),
                             st.sampled_from([0, -1, 1.0, 2.5, math.nan, "3", None, [3], 3j]))   # bools: test below


def hostile_controller_configs(m):
    """Valid configurations, and ones with hostile values in any float field."""
    float_fields = ["rate_hz", "filter_cutoff_hz", "region_hysteresis", "safety_det_min", "det_hysteresis",
                    "max_jitter_s"]
    vec_fields = ["goal", "kp", "kv", "coulomb_feedforward", "torque_limit", "region_min", "region_max"]

    def spoil(cfg, field, value, index):
        if field in vec_fields:
            getattr(cfg, field)[index] = value
        else:
            setattr(cfg, field, value)
        return cfg

    return st.one_of(controller_configs(m),
                     st.builds(spoil, controller_configs(m), st.sampled_from(float_fields + vec_fields),
                               hostile_float, st.integers(0, 1)))


@SLOW
@given(data=st.data())
def test_simulate_with_hostile_inputs(lib, m, data):
    ccfg = data.draw(hostile_controller_configs(m))
    pcfg = data.draw(plant_configs(m))
    q0 = data.draw(st.one_of(st.just((-0.45, 2.13)), st.tuples(torques, torques), any_arg(2)))
    qd0 = data.draw(st.one_of(st.just((0.0, 0.0)), any_arg(2)))
    n = data.draw(n_samples_values)
    try:
        log, status, run_status = lib.simulate(ccfg, pcfg, q0, qd0, n)
    except ValueError as exc:
        assert_names_argument(exc, ["q0", "qdot0", "n_samples"])
        return
    assert run_status in MODEL_STATUSES, run_status
    assert log.ndim == 2 and log.shape[1] == 7 and status.shape == (log.shape[0],)
    assert log.shape[0] <= int(n)
    assert set(status.tolist()) <= CONTROLLER_STATUSES, status
    assert np.all(np.isfinite(log))
    # a row whose controller status is 1-7 has u = 0; only the last row of a run stopped by the plant
    # carries the plant's status with the controller's torque
    rows = log.shape[0] - (1 if run_status else 0)
    for k in range(rows):
        if status[k] in ZERO_STATUSES:
            assert np.all(log[k, 5:] == 0.0), (k, status[k], log[k])


def test_simulate_n_samples_bool_is_a_value_error_or_a_run(lib, m):
    """n_samples=True passes the isinstance(int) check; it must not surface as a ctypes TypeError."""
    arr = lambda xs: vec(m, *xs)  # noqa: E731
    ccfg = m.ControllerConfig(law=0, velocity=0, rate_hz=1000.0, filter_cutoff_hz=50.0,
                              torque_limit=arr((math.inf, math.inf)))
    try:
        log, status, st_ = lib.simulate(ccfg, plant_config(m), (-0.45, 2.13), (0.0, 0.0), True)
    except ValueError as exc:
        assert "n_samples" in str(exc)
    else:
        assert log.shape[0] == 1 and st_ == 0


@pytest.mark.parametrize("call", ["sigma", "controller_dt", "plant_step"])
def test_python_int_beyond_double_range_is_a_value_error(lib, m, call):
    big = 10**400
    with pytest.raises(ValueError) as exc:
        if call == "sigma":
            lib.sigma([big, 0.0])
        elif call == "controller_dt":
            h = lib.controller(m.ControllerConfig(law=0, velocity=0, rate_hz=1000.0, filter_cutoff_hz=50.0,
                                                  torque_limit=vec(m, math.inf, math.inf)))
            h.step((0.5, 2.5), (0.0, 0.0), big)
        else:
            lib.plant(plant_config(m), (-0.2, 2.4), (0.0, 0.0)).step([0.0, big])
    assert str(exc.value).split(":")[0] in ("sigma", "dt", "u")


# ---- parsers ---------------------------------------------------------------------------

MECH_BASES = {p.stem: toml_of(p) for p in sorted(MECHANISMS.glob("*.toml"))}
EXP_BASES = {p.stem: toml_of(p) for p in sorted(EXPERIMENTS.glob("*.toml"))}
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
