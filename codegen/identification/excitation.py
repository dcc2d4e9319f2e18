"""excitation.py - excitation trajectories for inertial identification: Fourier series of least condition number.

Interface (what `ccgen excite` wires together):

* `FourierSeries(a, b, q0, base_hz)`: per joint i (Swevers et al. 1997), with ω = 2π base_hz,
      q_i(t) = q0_i + Σ_l [a_il/(lω) sin(lωt) - b_il/(lω) cos(lωt)],  l = 1..K,
  periodic with period 1/base_hz (the duration: base_hz = 1/duration); `.evaluate(t)` -> (q, qd, qdd).
* `Limits(lower, upper, qd_max, torque, torque_max, det, det_guard)`: the box (the certify region), the
  velocity limit, `torque(q, qd, qdd) -> (N, n)` (the nominal inverse dynamics, e.g. ccgen's lib) with its
  limit, `det(q) -> (N,)` (det ψ_q', e.g. lib's) with the guard |det| ≥ det_guard; None: not limited.
* `multisine(limits, duration, harmonics)`: the plain baseline: per joint K sines of equal amplitude (Schroeder
  phases, shifted per joint) around the box centre, scaled to fill FILL of the box half-width and shrunk until
  it meets the other limits; its peak deviation is the amplitude the designed trajectory is held to.
* `design(regressor, K, limits, duration=, harmonics=)` -> `Design`: the Fourier coefficients minimising
  log cond(Y_b) over `samples` points of one period (Y_b = Y K⁺, columns scaled to unit norm:
  inertial_fit.condition_number), by scipy.optimize.minimize (SLSQP) from the baseline, subject, at every
  sample, to the baseline's amplitude box, the velocity and torque limits and the determinant guard, each with
  SAMPLE_MARGIN to spare (where SLSQP ends outside them, e.g. a failed line search near where a closed
  chain does not assemble, its best iterate inside them, to half that margin, is taken instead); the
  result is re-checked on a grid CHECK_FACTOR times finer; if it fails there or is no better, the baseline
  is returned (`Design.improved` False; `Design.violation` says by how much the optimum failed).
* `write_trajectory(path, t, q, qd, qdd)`: CSV with header `t,q1..qn,qd1..qdn,qdd1..qddn` (SI units, one row
  per sample, 17 significant digits), the format chosen for the tracking controller's trajectory file.
* `ExciteResult`: what library.py's `excite` (`ccgen excite`, `cg.excite`) designed and sampled;
  `per_joint(values, n, name)`: a limit given once or per joint, checked.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.identification.inertial_fit import Regressor, base_regressor, condition_number
from codegen.spec.errors import SpecError

FILL = 0.9              # the baseline fills this fraction of the box's half-width
CHECK_FACTOR = 10       # the design's limits are re-checked on a grid this much finer than its samples
SAMPLE_MARGIN = 0.03    # at the design's samples each constraint keeps this relative margin, for between them
SHRINK = 0.9            # the baseline's amplitude is shrunk by this factor until it meets the limits
QD_FACTOR = 2.0         # excite's default velocity limit: this times the plain multi-sine's peak |q̇|
TORQUE_FACTOR = 2.0     # its default torque limit (no finite torque_limit): this times the plain one's peak |u|


@dataclass(frozen=True)
class FourierSeries:
    """q_i(t) = q0_i + Σ_l a_il/(lω) sin(lωt) - b_il/(lω) cos(lωt); a, b (n, K), q0 (n,), ω = 2π base_hz."""

    a: np.ndarray
    b: np.ndarray
    q0: np.ndarray
    base_hz: float

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd, each (len(t), n)."""
        w = 2 * math.pi * self.base_hz
        lw = w * np.arange(1, self.a.shape[1] + 1)                  # (K,)
        s, c = np.sin(np.outer(t, lw)), np.cos(np.outer(t, lw))     # (N, K)
        q = self.q0 + s @ (self.a / lw).T - c @ (self.b / lw).T
        qd = c @ self.a.T + s @ self.b.T
        qdd = -s @ (self.a * lw).T + c @ (self.b * lw).T
        return q, qd, qdd

    def times(self, samples: int) -> np.ndarray:
        """`samples` instants evenly over one period, the first at 0."""
        return np.arange(samples) / (samples * self.base_hz)


@dataclass(frozen=True)
class Limits:
    """What an excitation trajectory must respect; see the module docstring."""

    lower: np.ndarray
    upper: np.ndarray
    qd_max: np.ndarray | None = None
    torque: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None
    torque_max: np.ndarray | None = None
    det: Callable[[np.ndarray], np.ndarray] | None = None
    det_guard: float = 0.0


@dataclass(frozen=True)
class Design:
    """The designed series, its condition number and the baseline's."""

    series: FourierSeries
    condition: float
    baseline: FourierSeries
    baseline_condition: float
    amplitude: np.ndarray           # per joint, the peak deviation from the box centre both are held to
    improved: bool                  # False: the optimum violated a limit on the fine grid or was no better,
                                    # and `series` is the baseline
    violation: float                # the optimum's largest violation on the fine grid, relative to its limit
    iterations: int
    message: str


def _margins(lim: Limits, center: np.ndarray, amp: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
             det_sign: float) -> np.ndarray:
    """Every constraint as margin / limit; all >= 0 when met."""
    parts = [((amp - np.abs(q - center)) / amp).ravel()]
    if lim.qd_max is not None:
        parts.append((1 - (qd / lim.qd_max) ** 2).ravel())
    if lim.torque is not None and lim.torque_max is not None:
        parts.append((1 - (lim.torque(q, qd, qdd) / lim.torque_max) ** 2).ravel())
    if lim.det is not None and lim.det_guard > 0:
        parts.append((det_sign * lim.det(q) - lim.det_guard) / lim.det_guard)
    return np.concatenate(parts)


def _check_box(lim: Limits, n: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = (np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in (lim.lower, lim.upper))
    if not np.all(np.isfinite(lo) & np.isfinite(hi) & (hi > lo)):
        raise SpecError(f"excitation box {lo.tolist()} .. {hi.tolist()}: expected finite bounds, lower < upper")
    return (lo + hi) / 2, (hi - lo) / 2


def multisine(lim: Limits, duration: float, harmonics: int, n: int, samples: int = 200) -> FourierSeries:
    """The plain baseline (module docstring), shrunk by SHRINK until it meets the limits at `samples` points.

    SpecError when no amplitude down to 1e-3 of the box does (the box's centre is too close to a limit)."""
    if not (duration > 0 and harmonics >= 1):
        raise SpecError(f"excitation: duration {duration!r} s and {harmonics!r} harmonics: expected > 0 and >= 1")
    center, half = _check_box(lim, n)
    w = 2 * math.pi / duration
    lw = w * np.arange(1, harmonics + 1)
    ell = np.arange(1, harmonics + 1)
    # q_i = Σ_l A sin(lωt + φ_il): a_il = A lω cos φ, b_il = -A lω sin φ (with the -b/(lω) cos term)
    phase = np.array([-math.pi * ell * (ell - 1) / harmonics + 2 * math.pi * i / max(n, 1) * ell
                      for i in range(n)])
    unit = FourierSeries(np.cos(phase) * lw, -np.sin(phase) * lw, np.zeros(n), 1 / duration)
    t = unit.times(samples * CHECK_FACTOR)
    peak = np.max(np.abs(unit.evaluate(t)[0]), axis=0)
    scale = FILL * half / peak
    sign = _det_sign(lim, center)
    while np.all(scale > 1e-3 * half / peak):
        s = FourierSeries(unit.a * scale[:, None], unit.b * scale[:, None], center.copy(), 1 / duration)
        q, qd, qdd = s.evaluate(t)
        if np.all(_margins(lim, center, half, q, qd, qdd, sign) >= 0):
            return s
        scale = scale * SHRINK
    raise SpecError("excitation: no multi-sine around the box's centre meets the velocity, torque and "
                    "singularity limits, even at 1e-3 of the box; check the limits and the box")


def _det_sign(lim: Limits, center: np.ndarray) -> float:
    if lim.det is None:
        return 1.0
    d = float(np.asarray(lim.det(center[None, :]))[0])
    if not abs(d) > lim.det_guard:
        raise SpecError(f"excitation: |det ψ_q'| = {abs(d):.3g} at the box's centre, not above the guard "
                        f"{lim.det_guard:.3g}")
    return math.copysign(1.0, d)


def trajectory_condition(regressor: Regressor, K: np.ndarray, series: FourierSeries, samples: int) -> float:
    """cond of the base regressor (unit-norm columns) over `samples` points of one period."""
    q, qd, qdd = series.evaluate(series.times(samples))
    return condition_number(base_regressor(regressor(q, qd, qdd), K))


def design(regressor: Regressor, K: np.ndarray, lim: Limits, *, duration: float = 10.0, harmonics: int = 5,
           samples: int = 200, maxiter: int = 200) -> Design:
    """The excitation of least base-regressor condition number within the limits (module docstring)."""
    from scipy.optimize import minimize

    n = np.asarray(lim.lower).size
    base = multisine(lim, duration, harmonics, n, samples)
    center, _ = _check_box(lim, n)
    t_fine = base.times(samples * CHECK_FACTOR)
    amp = np.max(np.abs(base.evaluate(t_fine)[0] - center), axis=0)
    sign = _det_sign(lim, center)
    t = base.times(samples)
    nk = n * harmonics
    xscale = np.concatenate([np.abs(base.a).ravel() + np.abs(base.b).ravel()] * 2 + [amp])
    xscale[xscale == 0] = 1.0

    def unpack(z: np.ndarray) -> FourierSeries:
        x = z * xscale
        return FourierSeries(x[:nk].reshape(n, harmonics), x[nk:2 * nk].reshape(n, harmonics), x[2 * nk:],
                             1 / duration)

    def cons(z: np.ndarray) -> np.ndarray:
        q, qd, qdd = unpack(z).evaluate(t)
        return _margins(lim, center, amp, q, qd, qdd, sign) - SAMPLE_MARGIN

    # the best iterate meeting the limits at the samples with half the margin (SLSQP's iterates sit on the
    # constraints to its own tolerance); the fine grid re-checks whichever is returned
    feasible: list[tuple[float, np.ndarray]] = []

    def objective(z: np.ndarray) -> float:
        s = unpack(z)
        q, qd, qdd = s.evaluate(t)
        Y = regressor(q, qd, qdd)
        if not np.all(np.isfinite(Y)):     # a closed chain's regressor fails where it cannot assemble
            return 1e3
        c = condition_number(base_regressor(Y, K))
        value = math.log(c) if math.isfinite(c) else 1e3
        if value < 1e3 and (not feasible or value < feasible[0][0]) and np.all(cons(z) >= -SAMPLE_MARGIN / 2):
            feasible[:] = [(value, z.copy())]
        return value

    z0 = np.concatenate([base.a.ravel(), base.b.ravel(), base.q0]) / xscale
    res = minimize(objective, z0, method="SLSQP", constraints=[{"type": "ineq", "fun": cons}],
                   options={"maxiter": maxiter, "ftol": 1e-9})
    best = unpack(res.x)
    if feasible and not np.all(cons(res.x) >= -SAMPLE_MARGIN / 2):     # SLSQP ended outside (a failed line search, a kink where
        best = unpack(feasible[0][1])                  # the chain does not close): its best inside instead
    q, qd, qdd = best.evaluate(t_fine)
    worst = float(np.min(_margins(lim, center, amp, q, qd, qdd, sign)))
    c_best, c_base = (trajectory_condition(regressor, K, s, samples) for s in (best, base))
    msg = str(res.message)
    if worst < 0 or not c_best < c_base:       # never hand back an infeasible trajectory, or a worse one
        msg = f"kept the baseline: the optimum {'violates a limit' if worst < 0 else 'is no better'} ({msg})"
        best, c_best = base, c_base
    return Design(best, c_best, base, c_base, amp, best is not base, max(-worst, 0.0), int(res.nit), msg)


def sample(series: FourierSeries, rate_hz: float, periods: int = 1) -> tuple[np.ndarray, ...]:
    """(t, q, qd, qdd) at `rate_hz` over `periods` periods, t from 0, the last sample one step before the end."""
    count = int(round(periods / series.base_hz * rate_hz))
    t = np.arange(count) / rate_hz
    return (t, *series.evaluate(t))


def trajectory_csv(t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> str:
    """The trajectory file's text: header t,q1..qn,qd1..qdn,qdd1..qddn, then one row per sample."""
    n = q.shape[1]
    head = ",".join(["t", *(f"q{i + 1}" for i in range(n)), *(f"qd{i + 1}" for i in range(n)),
                     *(f"qdd{i + 1}" for i in range(n))])
    rows = np.column_stack([t, q, qd, qdd])
    return head + "\n" + "\n".join(",".join(f"{v:.17g}" for v in row) for row in rows) + "\n"


def write_trajectory(path: Path, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> None:
    """trajectory_csv written to `path` by the house's output rules (files.destinations.write_file)."""
    from codegen.files.destinations import write_file

    write_file(path, trajectory_csv(t, q, qd, qdd), "trajectory")


@dataclass(frozen=True)
class ExciteResult:
    """What `excite` designed: the Design, the sampled trajectory (t s; q rad or m, q̇, q̈ per second and per
    second squared, each (N, n)), the limits it was held to, and the base parameters it excites."""

    design: Design
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    rate_hz: float
    qd_max: np.ndarray
    torque_max: np.ndarray
    det_guard: float
    rank: int                       # the number of base parameters
    base_text: tuple[str, ...]      # them in words (base_params' text)

    def csv(self) -> str:
        """The trajectory file's text (trajectory_csv)."""
        return trajectory_csv(self.t, self.q, self.qd, self.qdd)


def per_joint(values: Sequence[float] | np.ndarray | float | None, n: int, name: str) -> np.ndarray | None:
    """`values` as n finite positive numbers (one broadcast to all joints), None kept; SpecError naming `name`."""
    if values is None:
        return None
    v = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    if v.size == 1:
        v = np.full(n, v[0])
    if v.size != n or not np.all(np.isfinite(v) & (v > 0)):
        shown_values = list(values) if isinstance(values, (list, tuple, np.ndarray)) else values
        raise SpecError(f"{name}: expected 1 or {n} finite positive numbers, got {shown_values}")
    return v

