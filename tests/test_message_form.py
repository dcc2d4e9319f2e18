"""test_message_form.py - messages read `file.toml: key: ...` at every level, and show numbers, not NumPy reprs.

Issue 21 item 11: a top-level key's message read `gbig.toml.gravity: ...` where
a table's read `file.toml: [controller].kp: ...`; friction identification's
replay error printed `t = np.float64(0.385) s`.
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from codegen.spec import experiment as experiment_mod
from codegen.spec import mechanism as mechanism_mod
from codegen.spec import sweep as sweep_mod
from codegen.spec.errors import SpecError, number
from helpers import ROOT

FOURBAR = ROOT / "codegen" / "mechanisms" / "fourbar.toml"
IDEAL = ROOT / "experiments" / "paper_ideal.toml"


def _refused(load, path: Path) -> str:
    with pytest.raises(SpecError) as err:
        load(str(path))
    return str(err.value)


@pytest.mark.parametrize("key, value, expected", [
    ("gravity", '"down"', "gbig.toml: gravity: expected a list of 2 numbers"),
    ("gravity", "[0.0, -9.81, 0.0]", "gbig.toml: gravity: a 3-vector in a planar file"),
    ("singular_det_tol", "-1.0", "gbig.toml: singular_det_tol: expected a positive number"),
    ("dimension", "4", "gbig.toml: dimension: expected 2"),
    ("independent", '["nowhere"]', "gbig.toml: independent: no joint named 'nowhere'"),
])
def test_a_top_level_key_of_a_mechanism_reads_file_colon_key(tmp_path, key, value, expected):
    lines = [ln for ln in FOURBAR.read_text().splitlines() if not ln.startswith(f"{key} ")]
    path = tmp_path / "gbig.toml"
    path.write_text(f"{key} = {value}\n" + "\n".join(lines) + "\n")
    msg = _refused(mechanism_mod.load, path)
    assert msg.startswith(expected), msg
    assert "gbig.toml." not in msg


def test_a_key_in_a_table_keeps_its_table(tmp_path):
    path = tmp_path / "e.toml"
    path.write_text(IDEAL.read_text().replace("rate_hz = ", "rate_hz = -", 1))
    msg = _refused(experiment_mod.load, path)
    assert msg.startswith("e.toml: [controller].rate_hz: expected a positive number"), msg


def test_an_experiment_and_a_sweep_top_level_key(tmp_path):
    exp = tmp_path / "e.toml"
    exp.write_text(IDEAL.read_text().replace('mechanism = "rpdr"', 'mechanism = 3'))
    assert _refused(experiment_mod.load, exp).startswith("e.toml: mechanism: expected a string, got 3")
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'experiment = "{IDEAL}"\nsettle_deg = "two"\n')
    assert _refused(sweep_mod.load, sweep).startswith("s.toml: settle_deg: expected a number")


def test_number_shows_numpy_scalars_as_python_numbers():
    assert number(np.float64(0.385)) == "0.385"
    assert number(np.float32(0.5)) == "0.5"
    assert number(np.int64(3)) == "3"
    assert number(np.bool_(True)) == "True"
    assert number(0.1) == "0.1" and number("x") == "'x'"


def test_the_friction_replay_error_shows_the_time_as_a_number():
    """The message of a replay that fails mid-log (friction_fit._fail), as identify prints it."""
    from codegen.identification import fit as friction_fit
    log = SimpleNamespace(path=Path("step.csv"), t=np.array([0.0, 0.385, 0.386]), q=np.array([[0.1, 2.0]]))
    model = SimpleNamespace(m=SimpleNamespace(status_text=lambda st: "PLANT_DIVERGED (a made-up status)"))
    with pytest.raises(SpecError) as err:
        friction_fit._fail(model, log, 5, 2, "at sample 3")
    assert "after t = 0.385 s" in str(err.value) and "np." not in str(err.value), err.value
    with pytest.raises(SpecError) as err:
        friction_fit._fail(model, log, 5, 0, "at the start")
    assert "(0.1, 2.0)" in str(err.value) and "np." not in str(err.value), err.value


def test_an_uneven_log_names_its_times_as_numbers(tmp_path):
    from codegen.identification.logs import read_log
    path = tmp_path / "log.csv"
    path.write_text("t,q1,q2,u1,u2\n0,0,2,0,0\n0.001,0,2,0,0\n0.0035,0,2,0,0\n")
    with pytest.raises(SpecError) as err:
        read_log(path, 2, 0.001)
    assert "from 0.001 to 0.0035 s" in str(err.value) and "np." not in str(err.value), err.value


def test_a_refused_binding_value_is_shown_as_a_number():
    from codegen.runtime.ctypes_binding import _field
    with pytest.raises(ValueError) as err:
        _field("watchdog_limit", ctypes.c_int, np.float64(1.5))
    assert str(err.value) == "watchdog_limit: expected an integer, got 1.5"
    with pytest.raises(ValueError) as err:
        _field("kp", ctypes.c_float, np.float64(1e300))
    assert str(err.value) == "kp: 1e+300 does not fit a float32"


@pytest.mark.slow      # Stewart's library: compiled on first use (about 40 s), then reused from build/
def test_a_start_the_model_refuses_is_shown_in_its_units():
    """A prismatic start was printed converted to degrees ("(5.72958, ...) deg" for 0.1 m): in m, not deg."""
    import dataclasses

    from codegen.pipeline import library_for
    from codegen.runtime.simulate import check
    for name, bad, shown_as in (("stewart", (0.1,) * 6, "(0.1 m, 0.1 m, 0.1 m, 0.1 m, 0.1 m, 0.1 m)"),
                                ("paper", (math.radians(170.0), math.radians(10.0)), "(170 deg, 10 deg)")):
        exp = experiment_mod.load(name)
        exp = dataclasses.replace(exp, q0=bad)
        with pytest.raises(SpecError) as err:
            check(exp, library_for(exp.mech))
        assert shown_as in str(err.value), err.value
        assert ("deg" not in str(err.value)) == (name == "stewart"), err.value
