"""metrics.py - one closed-loop run's sweep metrics (issue 14 §2): settling, overshoot, peak torque, status.

Inputs are a run's arrays as codegen.runtime.simulate.Run holds them: t (s, shape
(N,)), q (rad or m, (N, n)), u (N m or N, (N, n)), status ((N,)), with the goal
(rad or m, (n,)) and the settling band per coordinate in the same SI units.

Unit rule: angles are reported in degrees and travels (prismatic coordinates) in
metres, so the `_deg` metrics of a mechanism whose coordinates are all prismatic
(the Stewart platform) are in m. A mechanism mixing revolute and prismatic
coordinates is refused (ValueError): a maximum over degrees and metres means
nothing. The band is given in SI per coordinate; the sweep file gives it as
`settle_deg` for revolute coordinates and `settle_m` (default 1 mm) for prismatic ones.

Definitions (e_k(t) = q_k(t) - goal_k):
- within(t): |e_k(t)| <= band_k for every joint k (a NaN is never within).
- settle_time_s: t[m] for the smallest m such that within holds at every sample
  m..N-1; None if it does not hold at the last sample. `settled` is whether it is
  not None. A run cut short (run_status != 0, or fewer samples than n_expected) is
  never settled, whatever its last samples show.
- overshoot_deg: max over joints of max(0, max_t d_k e_k(t)), with d_k = sign(goal_k
  - q_k(t0)) the direction of the move; for a joint that starts at its goal
  (d_k = 0) every excursion counts: max_t |e_k(t)|. 0 if none.
- peak_abs_u: max over joints and samples of |u|.
- final_error_deg: max over joints of |e_k(t_{N-1})|.
- worst_status: the C statuses have no severity order (docs/c-api.md), so "worst"
  is the first: the first non-zero per-sample status in time; else the run's
  status (a plant error that stopped the run); else 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from codegen.runtime.simulate import Run
from codegen.spec.experiment import Experiment
from codegen.spec.sweep import DEFAULT_SETTLE_M


@dataclass(frozen=True)
class Metrics:
    """The metric columns of one run (units: see the module docstring)."""

    settled: bool
    settle_time_s: float | None
    overshoot_deg: float
    peak_abs_u: float
    final_error_deg: float
    worst_status: int


def report_scale(kinds: tuple[str, ...] | list[str]) -> float:
    """The factor from SI to the report unit: 180/pi for revolute coordinates, 1 (m) for prismatic ones."""
    found = set(kinds)
    if not found <= {"revolute", "prismatic"} or not found:
        raise ValueError(f"unknown coordinate kinds {sorted(found)}")
    if len(found) > 1:
        raise ValueError("a mechanism mixing revolute and prismatic coordinates has no single unit for its "
                         "_deg metrics")
    return 180.0 / math.pi if found == {"revolute"} else 1.0


def settle_index(t: np.ndarray, q: np.ndarray, goal: np.ndarray, band: np.ndarray) -> int | None:
    """The first sample from which every joint stays within its band to the end; None if the last one is not."""
    within = np.all(np.abs(q - goal) <= band, axis=1)     # NaN compares False: never within
    if within.size == 0 or not within[-1]:
        return None
    outside = np.flatnonzero(~within)
    return 0 if outside.size == 0 else int(outside[-1]) + 1


def metrics(t, q, u, status, goal, band, kinds, *, run_status: int = 0, n_expected: int | None = None) -> Metrics:
    """The metrics of one run; `band` per coordinate (or one number) in SI, `kinds` the coordinates' joint kinds."""
    t, q, u = np.asarray(t, dtype=float), np.asarray(q, dtype=float), np.asarray(u, dtype=float)
    status = np.asarray(status)
    goal = np.asarray(goal, dtype=float).reshape(1, -1)
    band = np.broadcast_to(np.asarray(band, dtype=float), (goal.shape[1],)).reshape(1, -1)
    if q.ndim != 2 or q.shape[1] != goal.shape[1] or u.shape != q.shape or t.shape != (q.shape[0],):
        raise ValueError(f"shapes disagree: t {t.shape}, q {q.shape}, u {u.shape}, goal {goal.shape}")
    if q.shape[0] == 0:
        raise ValueError("a run without samples has no metrics")
    if not np.all(band > 0):
        raise ValueError(f"the settling band must be positive, got {band.ravel().tolist()}")
    scale = report_scale(kinds)
    cut_short = run_status != 0 or (n_expected is not None and q.shape[0] < n_expected)
    m = None if cut_short else settle_index(t, q, goal, band)
    e = q - goal
    d = np.sign(goal - q[:1])
    beyond = np.where(d == 0, np.abs(e), d * e)
    overshoot = max(0.0, float(np.max(beyond))) * scale if not np.isnan(beyond).any() else math.nan
    nonzero = np.flatnonzero(status)
    worst = int(status[nonzero[0]]) if nonzero.size else int(run_status)
    return Metrics(settled=m is not None, settle_time_s=None if m is None else float(t[m]),
                   overshoot_deg=overshoot, peak_abs_u=float(np.max(np.abs(u))),
                   final_error_deg=float(np.max(np.abs(e[-1]))) * scale, worst_status=worst)


def independent_kinds(exp: Experiment) -> tuple[str, ...]:
    """The joint kinds ("revolute", "prismatic") of the experiment's independent coordinates q."""
    mech = exp.mech
    return tuple(mech.coordinate_kinds[mech.coordinates.index(c)] for c in mech.independent)


def run_metrics(run: Run, exp: Experiment, settle_deg: float, settle_m: float = DEFAULT_SETTLE_M) -> Metrics:
    """The metrics of a simulated run: the band `settle_deg` on a revolute coordinate, `settle_m` on a prismatic one."""
    kinds = independent_kinds(exp)
    band = [math.radians(settle_deg) if k == "revolute" else settle_m for k in kinds]
    return metrics(run.t, run.q, run.u, run.status, exp.goal, band, kinds,
                   run_status=run.run_status, n_expected=run.n_expected)
