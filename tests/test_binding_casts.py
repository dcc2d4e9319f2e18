"""test_binding_casts.py - the generated binding casts nothing silently: strings, bools, masks and objects are refused.

The README promises a ValueError naming the argument for anything that is not
numbers of the build's real type. Before issue 11, a list of strings was
parsed ("0.1" became 0.1), a list of bools became 1.0 and 0.0, a masked array's
mask was ignored (its hidden values were evaluated), and the configuration
structs took True as 1.0 and wrapped integers beyond 32 bits.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import binding_of

Q = (-0.4537856055185257, 2.129301687433082)     # the paper's start, inside the workspace (rad)


@pytest.fixture(scope="module")
def m(lib):
    return binding_of(lib)


REFUSED_Q = {
    "list of strings": ["-0.45", "2.13"],
    "list of bools": [True, False],
    "bool among floats": [-0.45, True],
    "row of strings": [[-0.45, 2.13], ["0.1", "2.5"]],
    "None": [-0.45, None],
    "complex": [-0.45 + 0j, 2.13],
    "masked array": np.ma.masked_array(np.array(Q), mask=[False, True]),
    "masked array, no mask set": np.ma.masked_array(np.array(Q)),
    "masked row in a list": [np.ma.masked_array(np.array(Q))],
    "object array": np.array(Q, dtype=object),
    "bool array": np.array([True, True]),
    "string array": np.array(["-0.45", "2.13"]),
    "bool array row in a list": [np.array([True, False])],
    "nested too deep": [[[-0.45, 2.13]]],
}


@pytest.mark.parametrize("case", sorted(REFUSED_Q))
@pytest.mark.parametrize("call", ["sigma", "model_qdot", "gravity", "controller_step", "plant_step"])
def test_refused_with_a_value_error_naming_the_argument(lib, m, case, call):
    x = REFUSED_Q[case]
    with pytest.raises(ValueError) as exc:
        if call == "sigma":
            lib.sigma(x)
        elif call == "model_qdot":
            lib.model(np.array([Q]), x)
        elif call == "gravity":
            lib.gravity(x)
        elif call == "controller_step":
            cfg = m.ControllerConfig(law=0, velocity=0, rate_hz=1000.0, filter_cutoff_hz=50.0, kp=(10.0, 10.0),
                                     kv=(0.65, 0.6), goal=(0.5, 3.1), torque_limit=(math.inf, math.inf))
            lib.controller(cfg).step(Q, x)
        else:
            pcfg = m.PlantConfig(period_s=1e-3, step_s=1e-4, viscous=(0.0, 0.0), coulomb=(0.0, 0.0),
                                 static_friction=(0.0, 0.0), stribeck_velocity=0.05, smoothing_velocity=0.01)
            lib.plant(pcfg, Q, (0.0, 0.0)).step(x)
    named = {"sigma": "sigma: q", "model_qdot": "model: qdot", "gravity": "gravity: q",
             "controller_step": "qdot", "plant_step": "u"}[call]
    assert str(exc.value).startswith(named), str(exc.value)


def test_numbers_of_every_plain_kind_are_still_accepted(lib):
    """ints, floats, numpy scalars, and rows given as numpy arrays inside a list: the same σ as float64 input."""
    ref, st = lib.sigma(np.array([Q]))
    assert st[0] == 0
    for x in ([Q[0], Q[1]], (np.float64(Q[0]), Q[1]), [np.array(Q)], [list(Q)]):
        qp, st = lib.sigma(x)
        assert st[0] == 0
        np.testing.assert_array_equal(qp, ref)       # the same doubles in, the same bits out
    qp, st = lib.sigma([0, np.int64(2)])              # Python and numpy ints: exactly representable
    np.testing.assert_array_equal(qp, lib.sigma(np.array([[0.0, 2.0]]))[0])


@pytest.mark.parametrize("field, value, message", [
    ("rate_hz", True, "rate_hz: expected a number"),
    ("rate_hz", "1000", "rate_hz: expected a number"),
    ("kp", (True, 10.0), "kp[0]: expected a number"),
    ("kp", ("10", 10.0), "kp[0]: expected a number"),
    ("kp", (10.0,), "kp: expected 2 numbers"),
    ("kp", np.ma.masked_array([10.0, 10.0]), "kp: expected 2 numbers"),
    ("watchdog_limit", 2**40, "watchdog_limit: 1099511627776 does not fit a 32-bit C integer"),
    ("watchdog_limit", True, "watchdog_limit: expected a number"),
    ("law", 1.0, "law: expected an integer"),
    ("encoder_counts", 2**70, "encoder_counts"),
    ("kpp", 10.0, "kpp: not a field of ControllerConfig"),
])
def test_controller_config_fields_are_checked(m, field, value, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace("]", r"\]")):
        m.ControllerConfig(**{"law": 0, "velocity": 0, "rate_hz": 1000.0, "filter_cutoff_hz": 50.0, field: value})


def test_config_assignment_is_checked_too(m):
    cfg = m.PlantConfig(period_s=1e-3, step_s=1e-4)
    with pytest.raises(ValueError, match="step_s"):
        cfg.step_s = False
    with pytest.raises(ValueError, match="viscous"):
        cfg.viscous = [0.1, "0.1"]
    cfg.viscous = np.array([0.1, 0.2])
    assert list(cfg.viscous) == [0.1, 0.2] and cfg.step_s == 1e-4
    cfg.stribeck_velocity = math.inf                  # inf is a number (the C checks its range)
    assert cfg.stribeck_velocity == math.inf


@pytest.mark.parametrize("code", ["1", True, np.bool_(True), 1.5, 1.0, None, 2**40])
def test_status_text_refuses_what_the_binding_refuses(lib, code):
    """Issue 21 item 10: status_text took "1", True and 1.5 (int() of them) and answered some status's text."""
    import codegen as cg
    from codegen.spec.mechanism import Options
    model = cg.Model(lib_mech(), Options(), lib)
    for call in (lib.status_text, model.status_text, binding_of(lib).status_text):
        with pytest.raises(ValueError, match="code"):
            call(code)


def lib_mech():
    from codegen.spec.mechanism import load
    return load("rpdr")


def test_status_text_takes_ints_and_numpy_integers(lib):
    assert lib.status_text(0).startswith("OK")
    assert lib.status_text(np.intc(1)) == lib.status_text(1)
    assert lib.status_text(np.int64(9)) == lib.status_text(9)
    assert lib.status_text(12345).startswith("UNKNOWN")
