"""identify.py - `ccgen identify`: fit the plant's joint friction to step-response logs (the paper's §4.1).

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

import argparse
import io
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError, shown
from codegen.files.outputs import check_output, image_format, write_file
from codegen.files.table import read_columns

UNIFORM_RTOL = 1e-3     # each sample spacing must equal the control period to this relative accuracy
DIFF_STEP = 1e-6        # finite-difference step of the Jacobian, relative (absolute below 1)
RANK_RTOL = 1e-9        # singular values of the column-scaled Jacobian below this (relative) are rank loss


@dataclass(frozen=True)
class Log:
    """One step-response log: t (s), q (rad or m), u (N m or N) at each sample."""

    path: Path
    t: np.ndarray
    q: np.ndarray
    u: np.ndarray

    @property
    def name(self) -> str:
        return self.path.name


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


# ---- reading the logs ----------------------------------------------------------

def read_log(path: Path, n: int, period_s: float, warn=None) -> Log:
    """A log with columns t, q1..qn, u1..un; SpecError naming the file on anything malformed.

    Other columns than those and a simulate log's qd1..qdn and status are ignored and listed through `warn`.
    """
    qcols, ucols = [f"q{i + 1}" for i in range(n)], [f"u{i + 1}" for i in range(n)]
    known = [*(f"qd{i + 1}" for i in range(n)), "status"]        # the rest of a `ccgen simulate` log
    data = read_columns(path, ["t", *qcols, *ucols], known, warn)
    if data.shape[0] < 2:
        raise SpecError(f"{shown(path)}: {data.shape[0]} sample(s); a step response needs at least 2")
    bad = np.flatnonzero(~np.all(np.isfinite(data), axis=1))
    if bad.size:
        raise SpecError(f"{shown(path)}: line {bad[0] + 2}: a value is NaN or infinite")
    t = data[:, 0]
    dt = np.diff(t)
    off = np.flatnonzero(np.abs(dt - period_s) > UNIFORM_RTOL * period_s)
    if off.size:
        k = off[0]
        raise SpecError(f"{shown(path)}: samples are not uniformly spaced at the experiment's control period "
                        f"1/rate_hz = {period_s!r} s: t goes from {t[k]!r} to {t[k + 1]!r} s "
                        f"(lines {k + 2}-{k + 3}), a step of {dt[k]!r} s")
    c_ = np.ascontiguousarray   # the binding takes only contiguous float64 rows
    return Log(Path(path), c_(t), c_(data[:, 1:1 + n]), c_(data[:, 1 + n:1 + 2 * n]))


# ---- simulating and fitting ------------------------------------------------------

class _Model:
    """Replays the logs through the compiled plant for given friction parameters."""

    def __init__(self, exp: experiment_mod.Experiment, lib: Any, logs: list[Log]) -> None:
        self.exp, self.lib, self.logs = exp, lib, logs
        self.m = sys.modules[type(lib).__module__]
        self.n = len(exp.mech.independent)
        if self.m.N != self.n:
            raise SpecError(f"{exp.source}: the compiled {exp.mechanism} library has {self.m.N} coordinates, "
                            f"the mechanism {self.n}; regenerate it")
        self.simulations = 0

    def config(self, b, fc, fs, vs: float, eps: float) -> Any:
        arr = lambda xs: (self.m._D * self.m.N)(*(float(x) for x in xs))  # noqa: E731
        return self.m.PlantConfig(period_s=self.exp.period_s, step_s=self.exp.step_s, viscous=arr(b),
                                  coulomb=arr(fc), static_friction=arr(fs), stribeck_velocity=float(vs),
                                  smoothing_velocity=float(eps))

    def run(self, cfg: Any, log: Log, q0: np.ndarray) -> tuple[np.ndarray, int, int]:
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


def step_scale(lib: Any, logs: list[Log]) -> np.ndarray:
    """Per joint, the largest torque step of the logs: max |u(t0) - g(q(t0))|."""
    q0 = np.array([lg.q[0] for lg in logs])
    g, st = lib.gravity(q0)
    steps = np.abs(np.array([lg.u[0] for lg in logs]) - g)[st == 0]
    out = steps.max(axis=0) if steps.size else np.zeros(q0.shape[1])
    out[~np.isfinite(out)] = 0.0
    overall = float(out.max()) if out.max() > 0 else 1.0
    return np.where(out > 0, out, overall)     # a joint never stepped: the largest step of any joint


def fit(exp: experiment_mod.Experiment, lib: Any, logs: list[Log], guess: tuple[np.ndarray, ...] | None = None,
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
    parts = [b0, fc0, delta0]
    lb_parts = [np.zeros(3 * n)]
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
        q = ", ".join(f"{x!r}" for x in lg.q[0])
        raise SpecError(f"{lg.path}: the plant cannot start at the log's first q = ({q}): {text}")
    raise SpecError(f"{lg.path}: the plant replaying this log fails {when} after t = {lg.t[done - 1]!r} s "
                    f"(line {done + 1}): {text}; check the log's torques, or start from another --guess")


# ---- output ------------------------------------------------------------------------

def _units(mech) -> list[tuple[str, str, str]]:
    """(position, viscous, force) units of each independent coordinate."""
    out = []
    for c in mech.independent:
        lin = mech.joints[mech.coordinates.index(c)].kind == "prismatic"
        out.append(("m", "N·s/m", "N") if lin else ("rad", "N·m·s/rad", "N·m"))
    return out


def _num(x: float, digits: int) -> str:
    x = float(x)
    if not math.isfinite(x):
        return repr(x)
    return repr(float(f"{x:.{digits}g}"))


def _vec(xs, digits: int) -> str:
    return "[" + ", ".join(_num(x, digits) for x in xs) + "]"


def _str(s: str) -> str:
    """A TOML basic string (JSON's string escapes are TOML's)."""
    return json.dumps(s, ensure_ascii=False, allow_nan=False)


def friction_toml(f: Fit, exp: experiment_mod.Experiment, logs: list[Log]) -> str:
    """The output file: [plant.friction] to paste into an experiment, [uncertainty] and [fit]."""
    units = _units(exp.mech)
    vu = "/".join(sorted({u[1] for u in units}))
    fu = "/".join(sorted({u[2] for u in units}))
    pu = "/".join(sorted({u[0] for u in units}))
    stribeck_note = "fitted" if f.stribeck_velocity_std is not None else "fixed, from the experiment"
    lines = [
        f"# Joint friction of {exp.mechanism} identified by `ccgen identify` from {len(logs)} step-response log(s),",
        f"# with the plant of {exp.source} (step_s = {exp.step_s!r} s, period {exp.period_s!r} s).",
        "# Paste [plant.friction] into an experiment file; the other tables are for the record.",
        "# Model (§5 of the model sheet): tau_f = b qdot + (f_c + (f_s - f_c) exp(-(qdot/v_s)^2)) tanh(qdot/eps).",
        "",
        "[plant.friction]",
        f"viscous = {_vec(f.viscous, 6)}    # {vu}",
        f"coulomb = {_vec(f.coulomb, 6)}    # {fu}",
        f"static = {_vec(f.static, 6)}    # {fu}",
        f"stribeck_velocity = {_num(f.stribeck_velocity, 6)}    # {pu}/s, {stribeck_note}",
        f"smoothing_velocity = {_num(f.smoothing_velocity, 6)}    # {pu}/s, fixed, from the experiment",
        "",
        "[uncertainty]",
        "# One standard error, from cov = s^2 (J^T J)^-1 at the solution, s^2 = RSS/(m - p);",
        "# inf: the logs do not determine the parameter.",
        f"viscous_std = {_vec(f.viscous_std, 3)}",
        f"coulomb_std = {_vec(f.coulomb_std, 3)}",
        f"static_std = {_vec(f.static_std, 3)}",
    ]
    if f.stribeck_velocity_std is not None:
        lines.append(f"stribeck_velocity_std = {_num(f.stribeck_velocity_std, 3)}")
    i, j, c = _max_correlation(f)
    lines += [
        f"max_correlation = {_num(c, 3)}",
        f"max_correlation_between = [{_str(f.names[i]) if c == c else _str('')}, "
        f"{_str(f.names[j]) if c == c else _str('')}]",
        "",
        "[fit]",
        f"rms_position_error = {_num(f.rms, 4)}    # {pu}, over every sample "
        f"{'' if f.start_offsets is not None else 'after the first '}of every log",
        f"max_position_error = {_num(f.max_abs, 4)}    # {pu}",
        f"rms_position_error_initial = {_num(f.rms_initial, 4)}    # {pu}, at the starting point",
        f"residual_std = {_num(f.residual_std, 4)}    # s, {pu}",
        f"residuals = {f.samples}",
        f"start_fitted = {'true' if f.start_offsets is not None else 'false'}",
        f"parameters = {f.parameters}",
        f"iterations = {f.iterations}    # Jacobian evaluations",
        f"function_evaluations = {f.function_evaluations}",
        f"simulations = {f.simulations}",
        f"seconds = {_num(f.seconds, 3)}",
        f"converged = {_str(f.message)}",
        f"at_lower_bound = [{', '.join(_str(s) for s in f.at_bound)}]",
        f"logs = [{', '.join(_str(shown(lg.path)) for lg in logs)}]",    # escaped: TOML holds no raw control
        f"samples_per_log = [{', '.join(str(lg.q.shape[0]) for lg in logs)}]",
    ]
    if f.start_offsets is not None:
        lines.append(f"start_offsets = [{', '.join(_vec(o, 4) for o in f.start_offsets)}]    "
                     f"# {pu}, fitted start - first logged q, per log")
    lines.append("")
    return "\n".join(lines)


def _max_correlation(f: Fit) -> tuple[int, int, float]:
    c = np.abs(np.nan_to_num(f.correlation, nan=0.0))
    np.fill_diagonal(c, 0.0)
    if c.size == 0 or not np.any(c):
        return 0, 0, float("nan")
    i, j = np.unravel_index(np.argmax(c), c.shape)
    return int(i), int(j), float(f.correlation[i, j])


def plot_fit(f: Fit, exp: experiment_mod.Experiment, logs: list[Log], out: Path, what: str = "--plot") -> None:
    """Measured against fitted q for each log (a row) and joint (a column), and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(exp.mech.independent)
    units = _units(exp.mech)
    fig, axes = plt.subplots(len(logs), n + 1, figsize=(4.2 * (n + 1), 2.6 * len(logs) + 0.6), squeeze=False,
                             constrained_layout=True)
    for row, (lg, qf, qi) in enumerate(zip(logs, f.q_fit, f.q_initial)):
        t = lg.t - lg.t[0]
        for j in range(n):
            deg = units[j][0] == "rad"
            k = (180.0 / math.pi) if deg else 1.0
            ax = axes[row, j]
            ax.plot(t, k * lg.q[:, j], ".", color="0.35", markersize=2.0, label="measured")
            ax.plot(t, k * qi[:, j], "--", color="tab:orange", linewidth=1.0, label="initial guess")
            ax.plot(t, k * qf[:, j], "-", color="tab:blue", linewidth=1.3, label="fitted")
            ax.set_ylabel(f"q{j + 1} ({'deg' if deg else 'm'})")
            ax.ticklabel_format(axis="y", useOffset=False)
            ax.set_title(lg.name, fontsize=9)
            ax.grid(True, alpha=0.3)
        ax = axes[row, n]
        for j in range(n):
            k = 1e3
            ax.plot(t, k * (qf[:, j] - lg.q[:, j]), linewidth=1.0, label=f"q{j + 1}")
        ax.set_ylabel(f"fitted − measured (m{units[0][0]})")
        ax.set_title(f"{lg.name}: residual", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[0, 0].legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"{exp.mechanism}: friction identified from {len(logs)} step response(s); "
                 f"rms error {f.rms:.3g} {units[0][0]}", fontsize=10)
    png = io.BytesIO()
    try:
        fig.savefig(png, format=image_format(out, what), dpi=110)
    finally:
        plt.close(fig)
    write_file(out, png.getvalue(), what)


def summary(f: Fit, exp: experiment_mod.Experiment, logs: list[Log]) -> str:
    units = _units(exp.mech)
    rows = [f"identify: {exp.mechanism}, {len(logs)} log(s), {f.samples} residuals, {f.parameters} parameters; "
            f"{f.iterations} iterations, {f.simulations} simulations, {f.seconds:.2f} s",
            f"{'joint':<8}{'viscous':>26}{'coulomb':>24}{'static':>24}"]
    for j, c in enumerate(exp.mech.independent):
        cells = [f"{v[j]:.5g} ± {s[j]:.2g}" for v, s in ((f.viscous, f.viscous_std), (f.coulomb, f.coulomb_std),
                                                           (f.static, f.static_std))]
        rows.append(f"{c:<8}{cells[0]:>26}{cells[1]:>24}{cells[2]:>24}    ({units[j][1]}, {units[j][2]})")
    vs = f"v_s = {f.stribeck_velocity:.4g}" + (f" ± {f.stribeck_velocity_std:.2g} (fitted)"
                                                 if f.stribeck_velocity_std is not None else " (fixed)")
    rows.append(f"{vs}, eps = {f.smoothing_velocity:.4g} (fixed)")
    u = units[0][0]
    rows.append(f"rms position error {f.rms:.3g} {u} (max {f.max_abs:.3g} {u}; {f.rms_initial:.3g} {u} at the start)")
    if f.start_offsets is not None:
        rows.append(f"start offsets fitted: largest |fitted start - first logged q| = "
                    f"{np.max(np.abs(f.start_offsets)):.3g} {u}")
    return "\n".join(rows)


# ---- command ---------------------------------------------------------------------

def cmd_identify(args: argparse.Namespace) -> int:
    from codegen.pipeline import library_for

    def _say(msg: str) -> None:
        print(shown(msg), file=sys.stderr, flush=True)

    output = Path(args.output)
    plot = None if args.no_plot else Path(args.plot) if args.plot else output.with_suffix(".png")
    check_output([("--output", output), ("--plot", plot)],
                 [("experiment", args.experiment), *(("--data", p) for p in args.data)])
    if plot is not None:
        image_format(plot, "--plot")
    exp = experiment_mod.load(args.experiment)
    guess = None
    if args.guess is not None:
        b, fc, fs = args.guess
        if not all(math.isfinite(v) and v >= 0 for v in args.guess):
            raise SpecError(f"--guess {b!r} {fc!r} {fs!r}: expected finite values >= 0")
        guess = (b, fc, fs)
    if args.max_nfev is not None and args.max_nfev < 1:
        raise SpecError(f"--max-nfev {args.max_nfev}: expected a positive integer")
    n = len(exp.mech.independent)
    logs = [read_log(Path(p), n, exp.period_s, lambda m: _say(f"identify: warning: {m}")) for p in args.data]
    lib = library_for(exp.mech, progress=_say)
    f = fit(exp, lib, logs, guess, fit_stribeck=args.fit_stribeck, fit_start=args.fit_start, max_nfev=args.max_nfev)
    text = friction_toml(f, exp, logs)
    write_file(output, text, "--output")
    if plot is not None:
        plot_fit(f, exp, logs, plot)
    print(summary(f, exp, logs), flush=True)
    if f.rank_deficient:
        _say("identify: warning: the logs do not determine every parameter (the Jacobian is rank deficient); "
             "add steps on every joint, near break-away and at larger torques")
    if exp.encoder_counts and not args.fit_start:
        _say(f"identify: note: the experiment's encoder has {exp.encoder_counts} counts per revolution; if the "
             f"logs are quantized, each first q, taken as the start, may be up to half a count "
             f"({math.pi / exp.encoder_counts:.2g} rad) off and bias the friction: --fit-start fits the starts")
    if f.at_bound:
        _say(f"identify: warning: {', '.join(f.at_bound)} at the lower bound 0; their standard errors are not "
             "meaningful")
    _say(f"wrote {shown(output)}" + (f" and {shown(plot)}" if plot is not None else ""))
    return 0


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "identify", help="fit the plant's viscous, Coulomb and static friction to step-response logs",
        description="Replay step-response logs (t, q1..qn, u1..un at the control period, starting at rest) "
                    "through the generated plant and fit each joint's viscous, Coulomb and static friction "
                    "by least squares on the position error; v_s and eps come from the experiment.")
    p.add_argument("experiment", metavar="EXPERIMENT.toml",
                   help="the mechanism, control period, plant step_s, v_s and eps (and the default initial guess)")
    p.add_argument("--data", required=True, nargs="+", metavar="LOG.csv",
                   help="step-response logs: columns t,q1..qn,u1..un; u held over the period after its sample")
    p.add_argument("--output", required=True, metavar="FRICTION.toml",
                   help="the fitted [plant.friction], its [uncertainty] and [fit] statistics")
    p.add_argument("--plot", metavar="FIG.png", help="measured vs fitted q (default: the output with .png)")
    p.add_argument("--no-plot", action="store_true", help="draw no figure")
    p.add_argument("--guess", nargs=3, type=float, metavar=("B", "FC", "FS"),
                   help="initial viscous, Coulomb and static friction for every joint (default: the "
                        "experiment's [plant.friction]; zeros start from the logs' largest torque step)")
    p.add_argument("--fit-stribeck", action="store_true",
                   help="also fit the Stribeck velocity v_s (one for all joints); eps stays fixed")
    p.add_argument("--fit-start", action="store_true",
                   help="also fit each log's starting position (nuisance parameters) instead of taking its first "
                        "logged q as exact: use it with quantized encoders, whose first sample is off by up to "
                        "half a count, which biases the friction")
    p.add_argument("--max-nfev", type=int, metavar="N", help="at most N function evaluations of the fit")
    p.set_defaults(func=cmd_identify)
