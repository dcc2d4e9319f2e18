"""ivp_rpdr.py - the paper experiment's closed loop on the numpy model, integrated with scipy.integrate.solve_ivp.

The same loop as the generated C simulator (`rpdr_simulate`: templates/controller.c.j2,
templates/plant.c.j2, codegen/runtime.py), with the plant's fixed-step RK4 replaced
by one adaptive `solve_ivp` (RK45) call per control period:

- sample k at t_k = k / rate_hz: the controller reads (q, qdot) of the plant;
  encoder quantization qm = quantum * floor(q / quantum + 0.5), quantum = 2 pi / counts
  (none when counts = 0); velocity qdot ("exact") or the filtered difference
  v = v_filt + alpha * ((qm - q_prev) / T * primed - v_filt), alpha = 1 - exp(-2 pi fc T);
  u = sat(-Kp (qm - q_d) - Kv v + g(q_d) (simple) or g(qm) (full) + Coulomb feed-forward);
- the log row k is (t_k, q, qdot, u), as the C log (t, q1, q2, qdot1, qdot2, u1, u2);
- u is held over [t_k, t_k + T] (zero-order hold) and the plant
  D qddot + C qdot + g = u - tau_f(qdot) is integrated over the period, except
  after the last sample (the C simulator logs n = floor(duration * rate) + 1 rows).

The controller's safe mode (a finite safe region or safety_det_min > 0) is not
modelled: such an experiment is refused (neither paper file uses it).

rtol and atol are solve_ivp's. The defaults, rtol = 1e-10 and atol = 1e-12, are where
the paper.toml run has converged: against rtol = 1e-13 it is off by 2e-12 rad (1e-8:
2e-9 rad; 1e-6: encoder counts flip, 2e-5 rad), at ~1.6 s for the 2 s run. On
paper_ideal.toml the tolerance hardly matters: RK45 takes one step per 1 ms period and
agrees with the C plant (RK4 at 1e-4 s) to ~5e-14 rad for any rtol from 1e-6 to 1e-12.

    python bench/ivp_rpdr.py [experiment.toml ...] [--rtol R] [--atol A] [--compare]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(Path(__file__).resolve().parent), str(ROOT)]
import numpy_rpdr as nm  # noqa: E402
from codegen.spec import experiment  # noqa: E402
from codegen.spec.experiment import Experiment  # noqa: E402
TWO_PI = 6.283185307179586   # the C controller's constant (2 pi rounded to double)

RTOL = 1e-10
ATOL = 1e-12



def load(path: str | Path) -> Experiment:
    """An rpdr experiment file, read by codegen.spec.experiment (its schema, defaults and errors)."""
    e = experiment.load(path)
    if e.mechanism != "rpdr":
        raise ValueError(f"{path}: only mechanism = \"rpdr\" is modelled")
    if any(math.isfinite(lo) or math.isfinite(hi) for lo, hi in e.safety.region) or e.safety.det_min > 0.0:
        raise ValueError(f"{path}: the controller's safe mode is not modelled here")
    return e


def gravity(q: np.ndarray) -> np.ndarray:
    """g(q) of the numpy model."""
    return nm.model(q, np.zeros(2))[3]


class Controller:
    """The sampled PD controller of templates/controller.c.j2 (`rpdr__advance`, nominal path, on time)."""

    def __init__(self, s: Experiment) -> None:
        self.s = s
        self.T = 1.0 / s.rate_hz
        self.alpha = 1.0 - math.exp(-TWO_PI * s.filter_cutoff_hz * self.T)
        self.quantum = TWO_PI / s.encoder_counts if s.encoder_counts > 0 else 0.0
        self.goal = np.array(s.goal)
        self.kp, self.kv = np.array(s.kp), np.array(s.kv)
        self.ff, self.limit = np.array(s.coulomb_feedforward), np.array(s.torque_limit)
        self.g_goal = gravity(self.goal)          # off-line, as in the paper
        self.q_prev = np.zeros(2)
        self.v_filt = np.zeros(2)
        self.primed = 0.0

    def step(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        qm = self.quantum * np.floor(q / self.quantum + 0.5) if self.quantum > 0.0 else q
        if self.s.velocity == "filtered":
            v = self.v_filt + self.alpha * ((qm - self.q_prev) / self.T * self.primed - self.v_filt)
            self.v_filt = v
        else:
            v = qdot
        bias = gravity(qm) if self.s.law == "pd_full_gravity" else self.g_goal
        u = -self.kp * (qm - self.goal) - self.kv * v + bias + self.ff
        u = np.minimum(u, self.limit)
        u = np.maximum(u, -self.limit)
        self.q_prev = qm
        self.primed = 1.0
        return u


def friction(s: Experiment, qdot: np.ndarray) -> np.ndarray:
    """tau_f per joint (templates/plant.c.j2, `rpdr__friction_core`; the sheet's section 5)."""
    f = s.friction
    b, fc, fs = np.array(f.viscous), np.array(f.coulomb), np.array(f.static)
    r = qdot / f.stribeck_velocity
    return b * qdot + (fc + (fs - fc) * np.exp(-r * r)) * np.tanh(qdot / f.smoothing_velocity)


def run(exp_path: str | Path, rtol: float = RTOL, atol: float = ATOL, method: str = "RK45",
        max_step: float = math.inf) -> dict:
    """The experiment's closed loop with one solve_ivp call per control period (max_step: solve_ivp's).

    Returns t (n,), q (n, 2), qdot (n, 2), u (n, 2) sampled like the C log, wall_s
    (the loop only, not loading), nfev (right-hand-side evaluations), status ("ok" or
    why the run stopped early), n_expected, rtol, atol.
    """
    s = load(exp_path)
    n = s.n_samples
    T = s.period_s
    frictionless = not any(s.friction.viscous + s.friction.coulomb + s.friction.static)

    def rhs(_t: float, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        q, qdot = y[:2], y[2:]
        tau = u if frictionless else u - friction(s, qdot)
        return np.concatenate((qdot, nm.forward_dynamics(q, qdot, tau)))

    t_log = np.empty(n)
    x_log = np.empty((n, 4))
    u_log = np.empty((n, 2))
    nfev = 0
    status = "ok"
    t0 = time.perf_counter()
    ctl = Controller(s)
    nm.sigma(np.array(s.q0))                      # the C plant refuses a start it cannot assemble
    y = np.array(s.q0 + s.qdot0)
    done = 0
    for k in range(n):
        try:
            u = ctl.step(y[:2], y[2:])
        except ValueError as exc:                 # full law: g(qm) where the loop cannot close (C refuses it)
            status = f"controller refused sample {k}: {exc}"
            break
        t_log[k] = k / s.rate_hz
        x_log[k] = y
        u_log[k] = u
        done = k + 1
        if k + 1 < n:
            try:
                sol = solve_ivp(rhs, (0.0, T), y, method=method, rtol=rtol, atol=atol, args=(u,),
                                max_step=max_step)
            except ValueError as exc:             # the loop cannot close at a stage state
                status = f"stopped at sample {k}: {exc}"
                break
            nfev += sol.nfev
            if not sol.success:
                status = f"stopped at sample {k}: {sol.message}"
                break
            y = sol.y[:, -1].copy()
            try:
                nm.sigma(y[:2])                   # as the C plant: sigma of the new state once per period
            except ValueError as exc:
                status = f"stopped at sample {k}: {exc}"
                break
    wall = time.perf_counter() - t0
    return {"t": t_log[:done], "q": x_log[:done, :2], "qdot": x_log[:done, 2:], "u": u_log[:done],
            "wall_s": wall, "nfev": nfev, "status": status, "n_expected": n, "rtol": rtol, "atol": atol,
            "method": method}


def settling_time(t: np.ndarray, q: np.ndarray, goal: np.ndarray, tol_rad: float) -> float | None:
    """The first time after which every joint stays within tol_rad of the goal to the end (None: never), s.

    The same definition as codegen/figures/paper.py.
    """
    outside = np.nonzero(np.max(np.abs(q - goal), axis=1) > tol_rad)[0]
    if not len(outside):
        return 0.0
    if outside[-1] + 1 >= len(t):
        return None
    return float(t[outside[-1] + 1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("experiments", nargs="*",
                    default=[str(ROOT / "experiments" / "paper_ideal.toml"), str(ROOT / "experiments" / "paper.toml")])
    ap.add_argument("--rtol", type=float, default=RTOL)
    ap.add_argument("--atol", type=float, default=ATOL)
    ap.add_argument("--compare", action="store_true", help="also run the generated C simulator and compare")
    args = ap.parse_args(argv)
    for path in args.experiments:
        r = run(path, rtol=args.rtol, atol=args.atol)
        s = load(path)
        goal = np.array(s.goal)
        err = np.degrees(r["q"][-1] - goal)
        print(f"{Path(path).name}: {len(r['t'])}/{r['n_expected']} samples, status {r['status']}, "
              f"RK45 rtol {r['rtol']:g} atol {r['atol']:g}, {r['nfev']} rhs evaluations, "
              f"loop wall time {r['wall_s']:.3f} s")
        print(f"  final q = ({math.degrees(r['q'][-1, 0]):.5f}, {math.degrees(r['q'][-1, 1]):.5f}) deg, "
              f"error ({err[0]:+.4f}, {err[1]:+.4f}) deg; settling to 2 deg "
              f"{settling_time(r['t'], r['q'], goal, math.radians(2.0))} s, to 1 deg "
              f"{settling_time(r['t'], r['q'], goal, math.radians(1.0))} s")
        if args.compare:
            sys.path.insert(0, str(ROOT))
            from codegen import pipeline
            from codegen.runtime import simulate as runtime
            exp = experiment.load(path)
            lib = pipeline.library_for(exp.mech)
            t0 = time.perf_counter()
            c = runtime.simulate(exp, lib)
            wall = time.perf_counter() - t0
            print(f"  C simulator: {wall * 1e3:.2f} ms; max |q_ivp - q_C| = {np.abs(r['q'] - c.q).max():.3e} rad, "
                  f"max |u_ivp - u_C| = {np.abs(r['u'] - c.u).max():.3e} N m")
    return 0


if __name__ == "__main__":
    sys.exit(main())
