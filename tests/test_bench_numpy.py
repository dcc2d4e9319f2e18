"""test_bench_numpy.py - the hand-written numpy model (bench/numpy_rpdr.py) and its solve_ivp closed loop
(bench/ivp_rpdr.py) against the generated C library.

The numpy model is written from the model sheet alone (sections 1, 3, 4); the C
code comes from the symbolic derivation. They share only the formulas' meaning,
so agreement to rounding checks both the sheet and the generated code.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import time

import numpy as np
import pytest

from helpers import ROOT
from codegen.spec import experiment
from codegen.runtime import simulate as runtime

sys.path.insert(0, str(ROOT / "bench"))
import ivp_rpdr  # noqa: E402
import numpy_rpdr  # noqa: E402

PAPER = ROOT / "experiments" / "paper.toml"
PAPER_IDEAL = ROOT / "experiments" / "paper_ideal.toml"
QUANTUM = 2 * math.pi / 8000          # one encoder count of paper.toml, rad


def _box_points(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n random (q, q̇) in box D: q1 ∈ [−30°, 30°], q2 ∈ [120°, 180°], q̇ ∈ [−5, 5] rad/s."""
    rng = np.random.default_rng(seed)
    q = np.radians(np.column_stack([rng.uniform(-30, 30, n), rng.uniform(120, 180, n)]))
    return q, rng.uniform(-5, 5, (n, 2))


# ---- the model at points ----------------------------------------------------------------------------------

def test_numpy_model_matches_generated_c(lib):
    q, qd = _box_points(500, seed=20240617)
    c = lib.model(q, qd)
    assert np.all(c["status"] == 0)
    err = {"qp": 0.0, "D": 0.0, "Cqdot": 0.0, "g": 0.0}
    for i in range(len(q)):
        qp, D, Cqd, g = numpy_rpdr.model(q[i], qd[i])
        err["qp"] = max(err["qp"], float(np.max(np.abs(qp - c["qp"][i]))))
        err["D"] = max(err["D"], float(np.max(np.abs(D - c["D"][i]))))
        err["Cqdot"] = max(err["Cqdot"], float(np.max(np.abs(Cqd - c["Cqdot"][i]) / (1.0 + np.abs(c["Cqdot"][i])))))
        err["g"] = max(err["g"], float(np.max(np.abs(g - c["g"][i]))))
    print("\n  numpy model vs C at 500 points of box D:", ", ".join(f"{k} {v:.2e}" for k, v in err.items()))
    # Both sides evaluate the same closed form in double precision, in a different order of operations.
    # On box D, |sin(θ3 − θ4)| ≥ 0.41 and cond(ψ_q') ≤ 14 (measured over 2e4 points), so nothing amplifies
    # rounding by more than ~10-100: each tolerance is ~100 eps-scaled units above the measured ~1e-15.
    # qp (rad, |q'| ≤ π): atan2/acos rounding, ≤ 1/|sin(θ3 − θ4)| ≈ 2.4 times eps·π ≈ 7e-16 per step.
    assert err["qp"] <= 1e-13, err
    # D (kg m², entries ≤ 0.11): ρ from a solve with cond ≤ 14, so ~14 · eps · 0.1 ≈ 3e-16; 1e-14 for margin.
    assert err["D"] <= 1e-14, err
    # C q̇ (N m, |C q̇| ≤ 2.7 on D at |q̇| ≤ 5): ρ̇ = −ψ⁻¹ ψ̇ ρ is two solves (cond² ≈ 200) times velocity
    # products ~25; relative to 1 + |C q̇|, 200 · eps ≈ 4e-14 worst case; measured ~1e-15.
    assert err["Cqdot"] <= 1e-13, err
    # g (N m, |g| ≤ 1.6): ρᵀ g' with ρ from a solve of cond ≤ 14: ~14 · eps · 1.6 ≈ 5e-15.
    assert err["g"] <= 1e-13, err


def test_numpy_forward_dynamics_matches_generated_c(lib):
    q, qd = _box_points(100, seed=7)
    u = np.random.default_rng(8).uniform(-3, 3, (100, 2))
    c, st = lib.forward_dynamics(q, qd, u)
    assert np.all(st == 0)
    err = max(float(np.max(np.abs(numpy_rpdr.forward_dynamics(q[i], qd[i], u[i]) - c[i]) / (1.0 + np.abs(c[i]))))
              for i in range(len(q)))
    print(f"\n  forward dynamics vs C: {err:.2e}")
    # q̈ = D⁻¹(u − C q̇ − g): the model's ~1e-15 errors (N m) times |D⁻¹| ≤ 42 (cond(D) ≤ 6 on D): ~5e-14.
    assert err <= 1e-12


def test_numpy_sigma_sheet_check_and_refusal(lib):
    qp = numpy_rpdr.sigma(np.radians([-26.0, 122.0]))
    assert np.degrees(qp[2:]) == pytest.approx([78.2737, -144.8472], abs=1e-4)   # the sheet's check values
    # Elbows 0.864 m and 0.648 m apart, beyond a3 + a4 = 0.6096 m: the loop cannot close (C agrees).
    for deg in ([180.0, 0.0], [180.0, 90.0]):
        with pytest.raises(ValueError):
            numpy_rpdr.model(np.radians(deg), np.zeros(2))
        assert lib.sigma(np.radians(deg))[1][0] != 0


# ---- the experiment files -----------------------------------------------------------------------------------

# ---- the closed loop: solve_ivp on the numpy model against the C simulator ----------------------------------

@pytest.fixture(scope="module")
def ivp_runs():
    out = {}
    for name, path in (("paper_ideal", PAPER_IDEAL), ("paper", PAPER)):
        t0 = time.perf_counter()
        out[name] = ivp_rpdr.run(path)
        print(f"\n  solve_ivp {name}: {time.perf_counter() - t0:.2f} s, {out[name]['nfev']} rhs evaluations")
    return out


def _c_run(lib, path, **changes):
    exp = experiment.load(path)
    if changes:
        exp = dataclasses.replace(exp, **changes)
    t0 = time.perf_counter()
    run = runtime.simulate(exp, lib)
    wall = time.perf_counter() - t0
    assert run.run_status == 0 and np.all(run.status == 0)
    return run, wall


def test_ivp_paper_ideal_matches_c(lib, ivp_runs):
    r = ivp_runs["paper_ideal"]
    c, wall = _c_run(lib, PAPER_IDEAL)
    assert r["status"] == "ok" and len(r["t"]) == len(c.t) == r["n_expected"] == 2001
    assert np.array_equal(r["t"], c.t)          # k / rate_hz on both sides
    dq = float(np.max(np.abs(r["q"] - c.q)))
    dqd = float(np.max(np.abs(r["qdot"] - c.qdot)))
    du = float(np.max(np.abs(r["u"] - c.u)))
    print(f"\n  paper_ideal: solve_ivp (RK45 rtol {r['rtol']:g}, atol {r['atol']:g}) vs C (RK4 at 1e-4 s): "
          f"max |Δq| = {dq:.2e} rad, max |Δq̇| = {dqd:.2e} rad/s, max |Δu| = {du:.2e} N m; "
          f"wall {r['wall_s']:.2f} s vs {wall * 1e3:.1f} ms")
    # The bound from the tolerances. RK45 keeps each step's local error below rtol·|y| + atol; with one
    # step or more per period and a stable closed loop (perturbations decay, they do not grow), the global
    # error is at most the sum over the 2000 periods: q: 2000 · (1e-10 · π + 1e-12) ≈ 6.3e-7 rad, q̇:
    # 2000 · (1e-10 · 5 + 1e-12) ≈ 1e-6 rad/s (|q̇| ≤ 5). The C plant's RK4 at 1e-4 s adds its own error,
    # O(h⁴): 3e-14 rad here (against RK4 at 1e-5 s). Exact velocity and no encoder: u = −Kp q − Kv q̇ + const,
    # so |Δu| ≤ 10 · 6.3e-7 + 0.65 · 1e-6 ≈ 7e-6 N m. In practice RK45 takes a single step per 1 ms period
    # on this smooth motion and the measured deviation is ~5e-14 rad, near rounding.
    n = len(r["t"]) - 1
    bound_q = n * (r["rtol"] * math.pi + r["atol"]) + 1e-12
    bound_qd = n * (r["rtol"] * 5.0 + r["atol"]) + 1e-12
    assert dq <= bound_q, (dq, bound_q)
    assert dqd <= bound_qd, (dqd, bound_qd)
    assert du <= 10.0 * bound_q + 0.65 * bound_qd


def test_ivp_paper_matches_c(lib, ivp_runs):
    """paper.toml: encoders, filtered velocity, friction. Quantization makes the run sensitive; see below."""
    r = ivp_runs["paper"]
    c, wall = _c_run(lib, PAPER)
    assert r["status"] == "ok" and len(r["t"]) == len(c.t) == 2001
    counts_ivp, counts_c = np.floor(r["q"] / QUANTUM + 0.5), np.floor(c.q / QUANTUM + 0.5)
    flips = int(np.count_nonzero(np.any(counts_ivp != counts_c, axis=1)))
    dq = float(np.max(np.abs(r["q"] - c.q)))
    du = float(np.max(np.abs(r["u"] - c.u)))
    dfinal = float(np.max(np.abs(r["q"][-1] - c.q[-1])))
    goal = np.array(experiment.load(PAPER).goal)
    settle = {k: [ivp_rpdr.settling_time(x["t"] if k == "ivp" else x.t, x["q"] if k == "ivp" else x.q, goal,
                                         math.radians(d)) for d in (2.0, 1.0)] for k, x in (("ivp", r), ("C", c))}
    print(f"\n  paper: solve_ivp vs C (RK4 at 1e-4 s): max |Δq| = {dq:.2e} rad ({dq / QUANTUM:.3f} counts), "
          f"max |Δu| = {du:.3f} N m, samples with a different encoder count: {flips}, final |Δq| = {dfinal:.2e} rad; "
          f"settling to 2°/1°: ivp {settle['ivp']} s, C {settle['C']} s; "
          f"wall {r['wall_s']:.2f} s vs {wall * 1e3:.1f} ms")
    # The C plant's RK4 at 1e-4 s is much less accurate here than on paper_ideal: the friction's
    # tanh(q̇/ε), ε = 0.01 rad/s, is steep at every velocity reversal. Its error is ~1e-6 rad (3e-7 rad
    # before the first count flip; RK4 at 5e-5 s is off by 7e-7 rad), which is enough to put q on the
    # other side of a count boundary at a few samples. One flipped count changes qm by 7.9e-4 rad for one
    # sample, u by up to Kp·quantum + Kv·α·quantum/T ≈ 0.008 + 0.14 N m for one period, which moves q by
    # ~1e-5 rad afterwards. So: the two runs must stay within one encoder count of each other everywhere,
    # and the controller must never see them more than one count apart.
    assert dq <= QUANTUM
    assert np.max(np.abs(counts_ivp - counts_c)) <= 1
    assert flips <= 0.05 * len(r["t"])
    # Final state and settling: the same resting point (the final errors ~0.24° and ~0.25° both sides, set by
    # friction against Kp) within one count, and settling times within 5 ms.
    assert dfinal <= QUANTUM
    assert np.all(np.abs(np.degrees(r["q"][-1] - goal)) <= 0.5)
    for a, b in zip(settle["ivp"], settle["C"]):
        assert a is not None and b is not None and abs(a - b) <= 5e-3
    assert settle["ivp"][0] <= 0.5          # the sheet: the assumed friction settles within about 0.45 s


def test_ivp_paper_matches_c_at_fine_step(lib, ivp_runs):
    """paper.toml with the C plant at step_s = 1e-5 s: now the RK4 error is below the count boundaries."""
    r = ivp_runs["paper"]
    c, _ = _c_run(lib, PAPER, step_s=1e-5)
    counts_ivp, counts_c = np.floor(r["q"] / QUANTUM + 0.5), np.floor(c.q / QUANTUM + 0.5)
    dq = float(np.max(np.abs(r["q"] - c.q)))
    du = float(np.max(np.abs(r["u"] - c.u)))
    print(f"\n  paper, C at step 1e-5 s: max |Δq| = {dq:.2e} rad, max |Δu| = {du:.2e} N m")
    # RK4's error is O(h⁴): 1.4e-8 rad at 2e-5 s, so ~1e-9 at 1e-5 s (measured 8e-10); RK45 at rtol 1e-10 is
    # converged to ~2e-12 (against rtol 1e-13). 1e-8 rad leaves a factor 10. With errors that small no count
    # flips, so both controllers see the same qm, compute the same filtered velocity and the same u exactly
    # up to the last-digit rounding of the PD sum (1e-12 N m).
    assert np.array_equal(counts_ivp, counts_c)
    assert dq <= 1e-8
    assert du <= 1e-12


def test_ivp_refuses_safe_mode(tmp_path):
    text = PAPER_IDEAL.read_text(encoding="utf-8").replace(
        'law = "pd_simple_gravity"', 'law = "pd_simple_gravity"\nsafe_region_deg = [-40.0, 40.0, 110.0, 190.0]')
    path = tmp_path / "safe.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ValueError, match="safe mode"):
        ivp_rpdr.load(path)
