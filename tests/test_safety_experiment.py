"""test_safety_experiment.py - the experiment file's [controller] safety keys, down to a closed-loop run.

Defaults, loading, the errors naming file and key, integers beyond the C type, and closed-loop
runs of experiments/paper.toml that leave the safe region (zero torque; damping, matched by a
Python loop over the binding).
"""
from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest

from codegen.spec import experiment
from codegen.spec.errors import SpecError
from helpers import write_toml
from safety_common import EXPERIMENTS, INF, NAN


# ---- the experiment file's safety keys -----------------------------------------------

def paper() -> dict:
    return tomllib.loads((EXPERIMENTS / "paper.toml").read_text(encoding="utf-8"))


def test_experiment_safety_defaults():
    exp = experiment.load(EXPERIMENTS / "paper.toml")
    assert exp.safety == experiment.Safety(
        region=((-INF, INF), (-INF, INF)), region_hysteresis=math.radians(1.0), det_min=0.0, det_hysteresis=0.0,
        action="zero_torque", max_jitter_s=0.5 / 1000.0, watchdog_limit=10)


def test_experiment_safety_keys_load(tmp_path, lib, m):
    data = paper()
    data["controller"].update(safe_region_deg=[-30.0, 40.0, -INF, 200.0], region_hysteresis_deg=2.0,
                              safety_det_min=1e-3, det_hysteresis=5e-4, safe_action="damping", max_jitter_s=1e-4,
                              watchdog_limit=5)
    exp = experiment.load(write_toml(data, tmp_path / "safe.toml"))
    s = exp.safety
    assert s.region == ((math.radians(-30.0), math.radians(40.0)), (-INF, math.radians(200.0)))
    assert s.region_hysteresis == math.radians(2.0)
    assert (s.det_min, s.det_hysteresis, s.action, s.max_jitter_s, s.watchdog_limit) == \
        (1e-3, 5e-4, "damping", 1e-4, 5)
    from codegen.runtime.simulate import configs
    c, _ = configs(exp, lib)
    assert list(c.region_min) == [math.radians(-30.0), -INF]
    assert list(c.region_max) == [math.radians(40.0), math.radians(200.0)]
    assert (c.region_hysteresis, c.safety_det_min, c.det_hysteresis) == (math.radians(2.0), 1e-3, 5e-4)
    assert (c.safe_action, c.max_jitter_s, c.watchdog_limit) == (m.SAFE_ACTIONS["damping"], 1e-4, 5)
    lib.controller(c)


def test_experiment_default_jitter_follows_the_rate():
    data = paper()
    data["controller"]["rate_hz"] = 250.0
    data["plant"]["step_s"] = 4e-4
    assert experiment.parse(data, "x.toml").safety.max_jitter_s == 0.5 / 250.0


SAFETY_ERRORS = {
    "region_min_equals_max": ("safe_region_deg", [40.0, 40.0, -INF, INF]),
    "region_min_above_max": ("safe_region_deg", [-INF, INF, 200.0, 100.0]),
    "region_short": ("safe_region_deg", [-30.0, 40.0]),
    "region_nan": ("safe_region_deg", [NAN, 40.0, -INF, INF]),
    "region_string": ("safe_region_deg", ["-30", 40.0, -INF, INF]),
    "unknown_safe_action": ("safe_action", "brake"),
    "safe_action_not_a_string": ("safe_action", 1),
    "negative_watchdog": ("watchdog_limit", -1),
    "fractional_watchdog": ("watchdog_limit", 2.5),
    "bool_watchdog": ("watchdog_limit", True),
    "negative_hysteresis": ("region_hysteresis_deg", -1.0),
    "nan_hysteresis": ("region_hysteresis_deg", NAN),
    "negative_det_min": ("safety_det_min", -1e-3),
    "infinite_det_min": ("safety_det_min", INF),
    "negative_det_hysteresis": ("det_hysteresis", -1.0),
    "zero_jitter": ("max_jitter_s", 0.0),
    "negative_jitter": ("max_jitter_s", -1e-3),
}


@pytest.mark.parametrize("case", sorted(SAFETY_ERRORS))
def test_experiment_safety_errors_name_file_and_key(tmp_path, case):
    key, value = SAFETY_ERRORS[case]
    data = paper()
    data["controller"][key] = value
    with pytest.raises(SpecError) as exc:
        experiment.parse(copy.deepcopy(data), "exp_under_test.toml")
    assert "exp_under_test.toml" in str(exc.value) and key in str(exc.value), str(exc.value)
    with pytest.raises(SpecError) as exc:
        experiment.load(write_toml(data, tmp_path / "my_safety.toml"))
    msg = str(exc.value)
    assert "my_safety.toml" in msg and key in msg and "\n" not in msg, msg


@pytest.mark.parametrize("key, value", [("watchdog_limit", 2**31), ("watchdog_limit", 2**32 + 3),
                                        ("encoder_counts", 2**64 + 8000), ("encoder_counts", 2**63)])
def test_experiment_integers_beyond_the_c_type_are_not_wrapped(lib, key, value):
    """An integer the C config cannot hold is an error, never silently wrapped (2**32 + 3 must not become 3)."""
    data = paper()
    data["controller"][key] = value
    try:
        exp = experiment.parse(data, "x.toml")
    except SpecError as exc:
        assert "x.toml" in str(exc) and key in str(exc)
        return
    from codegen.runtime.simulate import configs
    c, _ = configs(exp, lib)
    assert getattr(c, key) == value, f"{key} = {value} reached C as {getattr(c, key)}"


# ---- a closed-loop run leaving the safe region ----------------------------------------

def safe_run_experiment(action: str):
    data = paper()
    data["controller"].update(safe_region_deg=[-INF, 35.0, -INF, INF], safe_action=action)
    return experiment.parse(data, "paper_safe.toml", EXPERIMENTS)


def test_closed_loop_overshoot_enters_the_safe_region_mode_zero_torque(lib):
    from codegen.runtime.simulate import simulate
    exp = safe_run_experiment("zero_torque")
    plain = simulate(experiment.load(EXPERIMENTS / "paper.toml"), lib)
    assert plain.q[:, 0].max() > math.radians(35.0)           # the overshoot leaves the region
    run = simulate(exp, lib)
    nine = np.nonzero(run.status == 9)[0]
    assert nine.size > 0
    first = nine[0]
    assert np.all(run.status[:first] == 0)
    quantum = 2 * math.pi / exp.encoder_counts
    assert run.q[first, 0] > math.radians(35.0) - quantum
    assert np.all(run.q[:first, 0] <= math.radians(35.0) + quantum)
    assert np.all(run.u[nine] == 0.0)
    # identical to the unrestricted run until the region is left
    np.testing.assert_array_equal(run.u[:first], plain.u[:first])
    # safe mode holds until q1 is back by the hysteresis margin
    for k in range(first, run.status.shape[0] - 1):
        if run.status[k] == 9 and run.status[k + 1] != 9:
            assert run.q[k + 1, 0] <= math.radians(35.0 - 1.0) + quantum


def test_closed_loop_damping_safe_action_matches_a_python_loop(lib):
    from codegen.runtime.simulate import configs, simulate
    exp = safe_run_experiment("damping")
    run = simulate(exp, lib)
    c_cfg, p_cfg = configs(exp, lib)
    c = lib.controller(c_cfg)
    p = lib.plant(p_cfg, exp.q0, exp.qdot0)
    kv = np.array(exp.kv)
    nine = 0
    for k in range(run.t.shape[0]):
        assert np.array_equal(p.q, run.q[k]) and np.array_equal(p.qdot, run.qdot[k])
        u, st = c.step(p.q, p.qdot)
        assert u.tobytes() == run.u[k].tobytes()
        if st == 9:
            nine += 1
            assert np.array_equal(u, -kv * np.array(c.state.v_filt[:]))
        assert run.status[k] == st or (k == run.t.shape[0] - 1 and run.run_status)
        if k + 1 < run.t.shape[0]:
            assert p.step(u) == 0
    assert nine > 0
    assert np.any(run.status == 9)
