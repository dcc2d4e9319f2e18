"""fit.py - fitting the plant's joint friction to step-response logs by least squares (`ccgen identify`).

The paper identified Coulomb, viscous and static friction by comparing measured
step responses with simulated ones. This does that with the generated plant:
each log (columns t, q1..qn, u1..un; samples at the experiment's control period,
u held over the period after its sample, at rest at its first q) is replayed
open loop through the compiled plant (`plant_run`, one C call per log, with the
experiment's step_s), and scipy's least_squares fits, per joint, the viscous b,
Coulomb f_c and static f_s of the model sheet's §5 friction

    τ_f,i = b_i q̇_i + (f_c,i + (f_s,i − f_c,i) exp(−(q̇_i/v_s)²)) tanh(q̇_i/ε)

to the position error q_sim − q_log over every sample after the first of every
log (the first is the initial condition, so its residual is zero by
construction). v_s and ε are the experiment's [plant.friction] values, fixed;
`--fit-stribeck` also fits one v_s shared by the joints.

Parametrisation: x = (b, f_c, Δ) per joint with f_s = f_c + Δ and bounds
x ≥ 0, so f_s ≥ f_c ≥ 0 holds at every trial point, not only at the solution.
Standard errors come from the Jacobian at the solution, cov_x = s² (JᵀJ)⁻¹ with
s² = RSS/(m − p), and are mapped to (b, f_c, f_s) through f_s = f_c + Δ.
The starting point is `--guess`, else the experiment's own friction (the
paper's "initial guess of the friction parameters"); zeros start from the logs'
step size instead, since trf cannot leave a bound it starts on.

A quantized encoder's first sample is up to half a count off the true start,
which biases the friction by a few percent (the standard errors, which assume
white residuals, do not show it). `--fit-start` fits each log's start as
nuisance parameters (the first sample then joins the residuals); their
Jacobian columns are differenced together, one replay per joint.
"""
from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from codegen.identification.logs import Log
from codegen.spec import experiment as experiment_mod
from codegen.runtime.ctypes_binding import Config, Library
from codegen.spec.errors import SpecError, number

DIFF_STEP = 1e-6        # finite-difference step of the Jacobian, relative (absolute below 1)
RANK_RTOL = 1e-9        # singular values of the column-scaled Jacobian below this (relative) are rank loss


@dataclass(frozen=True)
class Fit:
    """The identified friction and how well it explains the logs."""

    viscous: np.ndarray
    coulomb: np.ndarray
    static: np.ndarray
    stribeck_velocity: float
    smoothing_velocity: float
    viscous_std: np.ndarray
    coulomb_std: np.ndarray
    static_std: np.ndarray
    stribeck_velocity_std: float | None     # None: held fixed
    names: tuple[str, ...]                  # parameter labels, in the order of `correlation`
    correlation: np.ndarray
    rms: float                              # rad (or m)
    max_abs: float
    residual_std: float                     # s = sqrt(RSS/(m − p))
    rms_initial: float
    samples: int                            # residuals m
    parameters: int                         # p
    iterations: int                         # Jacobian evaluations (one per accepted step, and the first)
    function_evaluations: int
    simulations: int                        # plant_run calls, finite differences included
    seconds: float
    message: str
    at_bound: tuple[str, ...]               # parameters the solution holds at their lower bound
    rank_deficient: bool
    start_offsets: np.ndarray | None        # fitted start − first logged q, per log and joint (None: not fitted)
    q_fit: tuple[np.ndarray, ...]           # simulated q per log at the solution
    q_initial: tuple[np.ndarray, ...]       # ... and at the starting point


class _Model:
    """Replays the logs through the compiled plant for given friction parameters."""

    def __init__(self, exp: experiment_mod.Experiment, lib: Library, logs: list[Log]) -> None:
        self.exp, self.lib, self.logs = exp, lib, logs
        self.m = sys.modules[type(lib).__module__]
        self.n = len(exp.mech.independent)
        if self.m.N != self.n:
            raise SpecError(f"{exp.source}: the compiled {exp.mechanism} library has {self.m.N} coordinates, "
                            f"the mechanism {self.n}; regenerate it")
        self.simulations = 0

    def config(self, b, fc, fs, vs: float, eps: float) -> Config:
        arr = lambda xs: [float(x) for x in xs]  # noqa: E731 - an array field, checked by the binding's struct
        return self.m.PlantConfig(period_s=self.exp.period_s, step_s=self.exp.step_s, viscous=arr(b),
                                  coulomb=arr(fc), static_friction=arr(fs), stribeck_velocity=float(vs),
                                  smoothing_velocity=float(eps))

    def run(self, cfg: Config, log: Log, q0: np.ndarray) -> tuple[np.ndarray, int, int]:
        """(q at each sample, padded with the last valid one after a failure; status; rows simulated)."""
        self.simulations += 1
        states, st = self.lib.plant_run(cfg, q0, np.zeros(self.n), log.u)
        done = states.shape[0]
        q = np.empty_like(log.q)
        if done:
            q[:done] = states[:, :self.n]
            q[done:] = states[done - 1, :self.n]
        else:
            q[:] = q0
        return q, st, done


class _Problem:
    """x = (b, f_c, Δ = f_s − f_c per joint[, v_s][, start offset per log and joint]) and its residuals.

    Residuals are q_sim − q_log at every sample after the first of every log; with
    the start offsets fitted, the first sample too (it then measures the start).
    """

    def __init__(self, model: _Model, fit_stribeck: bool, fit_start: bool) -> None:
        self.model, self.fit_stribeck, self.fit_start = model, fit_stribeck, fit_start
        self.n, self.logs = model.n, model.logs
        self.fr = model.exp.friction
        self.n_friction = 3 * self.n + (1 if fit_stribeck else 0)
        self.p = self.n_friction + (len(self.logs) * self.n if fit_start else 0)
        self.first = 0 if fit_start else 1
        self.m = sum((lg.q.shape[0] - self.first) * self.n for lg in self.logs)
        self._cache: tuple[bytes, np.ndarray] | None = None

    def friction(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        n = self.n
        b, fc, delta = x[:n], x[n:2 * n], x[2 * n:3 * n]
        vs = float(x[3 * n]) if self.fit_stribeck else self.fr.stribeck_velocity
        return b, fc, fc + delta, vs

    def starts(self, x: np.ndarray) -> list[np.ndarray]:
        off = x[self.n_friction:].reshape(-1, self.n) if self.fit_start else np.zeros((len(self.logs), self.n))
        return [lg.q[0] + d for lg, d in zip(self.logs, off)]

    def simulate(self, x: np.ndarray) -> tuple[list[np.ndarray], list[tuple[int, int]]]:
        cfg = self.model.config(*self.friction(x), self.fr.smoothing_velocity)
        out, status = [], []
        for lg, q0 in zip(self.logs, self.starts(x)):
            q, st, done = self.model.run(cfg, lg, q0)
            out.append(q)
            status.append((st, done))
        return out, status

    def stack(self, qs: list[np.ndarray]) -> np.ndarray:
        f = self.first
        return np.concatenate([(q[f:] - lg.q[f:]).ravel() for q, lg in zip(qs, self.logs)])

    def residuals(self, x: np.ndarray) -> np.ndarray:
        key = x.tobytes()
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, self.stack(self.simulate(x)[0]))
        return self._cache[1]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Forward differences: one replay of every log per friction parameter, and one per joint for all
        the start offsets at once (a log's residuals depend only on its own start)."""
        r0 = self.residuals(x)
        J = np.zeros((self.m, self.p))
        h = DIFF_STEP * np.maximum(1.0, np.abs(x))
        for j in range(self.n_friction):
            xj = x.copy()
            xj[j] += h[j]
            J[:, j] = (self.stack(self.simulate(xj)[0]) - r0) / h[j]
        if self.fit_start:
            sizes = [(lg.q.shape[0] - self.first) * self.n for lg in self.logs]
            rows = np.cumsum([0] + sizes)
            for i in range(self.n):
                cols = self.n_friction + np.arange(len(self.logs)) * self.n + i
                xi = x.copy()
                xi[cols] += h[cols]
                d = self.stack(self.simulate(xi)[0]) - r0
                for k, c in enumerate(cols):
                    J[rows[k]:rows[k + 1], c] = d[rows[k]:rows[k + 1]] / h[c]
        return J


def step_scale(lib: Library, logs: list[Log]) -> np.ndarray:
    """Per joint, the largest torque step of the logs: max |u(t0) - g(q(t0))|."""
    q0 = np.array([lg.q[0] for lg in logs])
    g, st = lib.gravity(q0)
    steps = np.abs(np.array([lg.u[0] for lg in logs]) - g)[st == 0]
    out = steps.max(axis=0) if steps.size else np.zeros(q0.shape[1])
    out[~np.isfinite(out)] = 0.0
    overall = float(out.max()) if out.max() > 0 else 1.0
    return np.where(out > 0, out, overall)     # a joint never stepped: the largest step of any joint


def fit(exp: experiment_mod.Experiment, lib: Library, logs: list[Log], guess: Sequence[ArrayLike] | None = None,
        fit_stribeck: bool = False, fit_start: bool = False, max_nfev: int | None = None) -> Fit:
    """Fit (b, f_c, f_s) per joint (and v_s, and each log's start, if asked) to the logs.

    SpecError if a log cannot be replayed at the starting point.
    """
    from scipy.optimize import least_squares

    model = _Model(exp, lib, logs)
    prob = _Problem(model, fit_stribeck, fit_start)
    n, p = model.n, prob.p
    fr = exp.friction
    if guess is None:
        b0, fc0, fs0 = (np.array(v, dtype=float) for v in (fr.viscous, fr.coulomb, fr.static))
    else:
        b0, fc0, fs0 = (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for v in guess)
    fs0 = np.maximum(fs0, fc0)     # the parametrisation needs f_s >= f_c
    delta0 = fs0 - fc0
    # trf cannot leave a bound it starts on (its scaled gradient vanishes there): a zero in the
    # guess - the default of a frictionless experiment - starts instead from the logs' step size.
    step = step_scale(lib, logs)
    for v, k in ((b0, 0.3), (fc0, 0.3), (delta0, 0.1)):
        v[v <= 0] = (k * step)[v <= 0]
    parts: list[np.ndarray | list[float]] = [b0, fc0, delta0]
    lb_parts: list[np.ndarray | list[float]] = [np.zeros(3 * n)]
    if fit_stribeck:
        parts.append([fr.stribeck_velocity])
        lb_parts.append([1e-6 * fr.stribeck_velocity])    # the plant needs v_s > 0
    if fit_start:
        parts.append(np.zeros(len(logs) * n))
        lb_parts.append(np.full(len(logs) * n, -np.inf))
    x0 = np.concatenate([np.asarray(v, dtype=float) for v in parts])
    lb = np.concatenate([np.asarray(v, dtype=float) for v in lb_parts])
    if prob.m <= p:
        raise SpecError(f"{prob.m} position residuals for {p} parameters: the logs are too short")

    q_initial, status0 = prob.simulate(x0)
    for lg, (st, done) in zip(logs, status0):
        if st:
            _fail(model, lg, st, done, "at the initial friction guess")

    t0 = time.perf_counter()
    res = least_squares(prob.residuals, x0, jac=prob.jacobian, bounds=(lb, np.inf),
                        method="trf", x_scale="jac", max_nfev=max_nfev)
    seconds = time.perf_counter() - t0
    q_fit, status = prob.simulate(res.x)
    for lg, (st, done) in zip(logs, status):
        if st:
            _fail(model, lg, st, done, "at the fitted friction")
    r = prob.stack(q_fit)
    rss = float(r @ r)
    s2 = rss / (prob.m - p)

    # Covariance from the Jacobian at the solution, column-scaled for conditioning. Parameters the
    # residuals do not determine (a zero column, or a part in the Jacobian's null space) get infinite
    # variance; the rest come from the pseudo-inverse.
    J = prob.jacobian(res.x)
    scale = np.linalg.norm(J, axis=0)
    live = scale > 0
    undetermined = ~live
    cov_x = np.zeros((p, p))
    if np.any(live):
        Js = J[:, live] / scale[live]
        _, sv, vt = np.linalg.svd(Js, full_matrices=False)
        null = vt[sv <= RANK_RTOL * sv[0]]
        if null.size:
            undetermined[np.flatnonzero(live)[np.any(np.abs(null) > 1e-2, axis=0)]] = True
        cov_x[np.ix_(live, live)] = s2 * np.linalg.pinv(Js.T @ Js) / np.outer(scale[live], scale[live])
    rank_deficient = bool(np.any(undetermined))
    # The physical parameters (b, f_c, f_s[, v_s]) = T x, f_s = f_c + Δ.
    T = np.eye(prob.n_friction, p)
    T[2 * n:3 * n, n:2 * n] = np.eye(n)
    cov = T @ cov_x @ T.T
    var = np.diag(cov).copy()
    var[np.abs(T[:, undetermined]).sum(axis=1) > 0] = np.inf
    std = np.sqrt(np.maximum(var, 0.0))
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.sqrt(np.diag(cov))
        corr = cov / np.outer(d, d)
    corr[~np.isfinite(corr) | ~np.isfinite(np.outer(std, std))] = np.nan

    b, fc, fs, vs = prob.friction(res.x)
    coords = exp.mech.independent
    names = tuple([f"viscous[{c}]" for c in coords] + [f"coulomb[{c}]" for c in coords]
                  + [f"static[{c}]" for c in coords] + (["stribeck_velocity"] if fit_stribeck else []))
    xnames = names[:2 * n] + tuple(f"static-coulomb[{c}]" for c in coords) + names[3 * n:]
    at_bound = tuple(nm for nm, xi, lo, act in zip(xnames, res.x, lb, res.active_mask)
                     if act != 0 or xi <= lo)
    r0 = prob.stack(q_initial)
    offsets = res.x[prob.n_friction:].reshape(-1, n) if fit_start else None
    return Fit(
        viscous=np.array(b), coulomb=np.array(fc), static=np.array(fs), stribeck_velocity=float(vs),
        smoothing_velocity=float(fr.smoothing_velocity), viscous_std=std[:n], coulomb_std=std[n:2 * n],
        static_std=std[2 * n:3 * n], stribeck_velocity_std=float(std[3 * n]) if fit_stribeck else None,
        names=names, correlation=corr, rms=math.sqrt(rss / prob.m), max_abs=float(np.max(np.abs(r))),
        residual_std=math.sqrt(s2), rms_initial=math.sqrt(float(r0 @ r0) / prob.m), samples=prob.m,
        parameters=p, iterations=int(res.njev or 0), function_evaluations=int(res.nfev),
        simulations=model.simulations, seconds=seconds, message=str(res.message), at_bound=at_bound,
        rank_deficient=rank_deficient, start_offsets=offsets, q_fit=tuple(q_fit), q_initial=tuple(q_initial))


def _fail(model: _Model, lg: Log, st: int, done: int, when: str) -> None:
    text = model.m.status_text(st)
    if done == 0:
        q = ", ".join(number(x) for x in lg.q[0])
        raise SpecError(f"{lg.path}: the plant cannot start at the log's first q = ({q}): {text}")
    raise SpecError(f"{lg.path}: the plant replaying this log fails {when} after t = {number(lg.t[done - 1])} s "
                    f"(line {done + 1}): {text}; check the log's torques, or start from another --guess")

