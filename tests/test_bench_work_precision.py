"""test_bench_work_precision.py - bench/work_precision.py: the cost-at-error rule, the fairness check, and a small run.

What is asserted is structure and accuracy facts (the reference's convergence, strict
JSON, every route run on the same experiment), never timings: those are for `make bench`.
"""
from __future__ import annotations

import json
import math
import sys

import pytest

from helpers import ROOT

sys.path[:0] = [str(ROOT / "bench")]
import work_precision as wp  # noqa: E402


def test_cost_is_interpolated_log_log_between_the_bracketing_settings():
    # errors 1e-4 at cost 1 and 1e-8 at cost 100: 1e-6 is halfway in log error, so halfway in log cost
    c, how = wp.cost_at([1e-4, 1e-8], [1.0, 100.0], 1e-6)
    assert how == "interpolated" and c == pytest.approx(10.0, rel=1e-12)   # rel: rounding of log/exp
    # the order of the settings does not matter (sorted by cost)
    assert wp.cost_at([1e-8, 1e-4], [100.0, 1.0], 1e-6) == (c, how)


def test_cost_of_a_route_already_below_the_target_is_its_cheapest_setting():
    assert wp.cost_at([1e-10, 1e-12], [3.0, 9.0], 1e-6) == (3.0, "cheapest")


def test_a_target_no_setting_reaches_is_not_extrapolated():
    assert wp.cost_at([1e-5, 1e-7], [1.0, 2.0], 1e-9) == (None, "not reached")
    assert wp.cost_at([], [], 1e-9) == (None, "not reached")


def test_every_route_runs_the_same_ideal_experiment():
    # MuJoCo's script hard-codes the experiment: its start, goal, gains, rate and duration must be
    # paper_ideal.toml's, and that file must have no friction, filter, encoder or torque limit
    assert wp.same_experiment() == []


def _strict(text: str):
    def bad(name: str):
        raise ValueError(f"non-strict JSON constant {name}")
    return json.loads(text, parse_constant=bad)


@pytest.mark.slow      # about half a minute: the reference run twice, one setting per route
def test_a_small_measurement_has_every_curve_and_a_converged_reference(tmp_path):
    from codegen.files.destinations import json_text
    r = wp.measure(1, steps=(1e-3, 1e-4), rtols=(1e-4,), substeps=(1,))
    back = _strict(json_text(r, default=float))
    assert back["experiment"] == "experiments/paper_ideal.toml"
    ref = back["reference"]
    # The reference against the same integrator with ten times more steps, and against our RK4 at 1e-5 s
    # (another integrator, another model: the generated C, not bench/numpy_rpdr.py): both far below the
    # smallest target, 1e-9 rad, so the errors plotted are the routes' own. 1e-12: three orders below it.
    assert 0 <= ref["vs_dop853_max_step_1e-4_rad"] < 1e-12
    assert 0 <= ref["vs_ours_rk4_step_1e-5_rad"] < 1e-12
    routes = back["routes"]
    expected = {"ours", "solve_ivp"} | (set() if back["mujoco_missing"] else {"mujoco"})
    assert set(routes) == expected
    for key, c in routes.items():
        assert len(c["param"]) == len(c["error_rad"]) == len(c["cost_s"]) >= 1, key
        assert all(e > 0 and math.isfinite(e) for e in c["error_rad"]), key
        assert all(t > 0 for t in c["cost_s"]), key
    # RK4's error falls with the step: 1e-4 s is 10^4 times more accurate than 1e-3 s in theory
    # (h^4); at least 100 times here, allowing for the reference's floor (~1e-14 rad)
    e_coarse, e_fine = routes["ours"]["error_rad"]
    assert e_fine < e_coarse / 100
    for target in ("1e-06", "1e-09"):
        row = back["at"][target]
        assert set(row) == expected
        for key, v in row.items():
            assert v["how"] in ("interpolated", "cheapest", "not reached"), key
            assert (v["cost_s"] is None) == (v["how"] == "not reached"), key
            if key != "ours":
                want = None if v["cost_s"] is None else v["cost_s"] / row["ours"]["cost_s"]
                assert v["over_ours"] == want, key
    assert set(wp.ratios(r)) == {f"wp_{k}_over_ours_{t}" for t in ("1e-06", "1e-09") for k in expected - {"ours"}}
    png = wp.plot(r, tmp_path / "wp.png")
    assert png.stat().st_size > 10_000
    assert any("ours faster by" in line for line in wp.table(r))
