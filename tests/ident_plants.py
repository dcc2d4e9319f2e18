"""ident_plants.py - issue 25's test plants, their logs and the validation metric: the oracle of identification.

The interface (for the `fit` and `reg` parts and the merged `ccgen identify --inertial` tests):

- `make_plant(which, directory, seed=PLANT_SEED) -> Plant`, which = "rpdr" or "delta". The built-in's
  masses, centres of mass, inertias and motor inertias each changed by a seeded factor 1 +- U(5%, 25%)
  (`perturbation`), and a payload (PAYLOAD_KG). Writes `<directory>/<which>_plant.toml`, a mechanism file
  ccgen reads (name `<which>_plant`), written from the built-in's file with the changed numbers:
  - RPDR: each link's com gets a lateral offset (5-25% of its distance along the link) and the along-link
    distance, mass and inertia a factor. The payload, a point mass at the end effector (the tip E of
    link3, where the loop closes), is folded into link3 as the exact combined rigid body (mass m3 + mp,
    com (m3 c3 + mp E) / M, inertia by the parallel-axis theorem): the planar file has no point masses.
  - Delta: arms and forearms become general rigid bodies (`com`, `inertia` 3x3 instead of `rod = true`):
    the com moved along and across the link; the inertia a thickened rod: principal moments (eps j, f_y j,
    f_z j) for the rod's (0, j, j), eps and |f - 1| in 5-25% (drawn again until the triangle inequality
    holds), the principal axes turned by 0.05-0.25 rad. The payload, a point mass at the
    platform's P, adds to the platform's mass (exact: the platform only translates).
  `Plant.model` is the independent model of the same plant (tests/ident_models.py: numpy, not ccgen's
  code); in the RPDR's the payload is a separate point mass, not the folded body. `Plant.nominal` is the
  built-in's name (the controller's model, and the prior of an identification).
- `reference(plant)` and `validation_reference(plant)`: `MultiSine`s (three sines per joint, whole periods of
  10 s, inside the certify box: the RPDR's paper box D, the Delta's [-15, 45]^3 deg); `ms(t) -> (q, qd, qdd)`.
- `make_runs(plant, plant_lib, nominal_lib) -> {"exact": RunLog, "noisy": RunLog}` (RunLog: t, q, qd, u as
  logged, and q_true, qd_true, u_applied) and `write_logs(plant, directory, runs=None) -> dict[str, Path]`:
  runs the plant under PD plus gravity compensation of the
  NOMINAL model, u = Kp (q_r - q^) + Kv (qd_r - qd^) + g_nominal(q_r), along `reference(plant)` for
  DURATION_S at 1 kHz with zero-order hold, and writes, in `ccgen simulate`'s layout
  (t, q1..qn, qd1..qdn, u1..un, status; row k: the state at t_k and the torque held on [t_k, t_k + 1 ms)):
  - "exact": `<which>_exact.csv`: controller and log see the true q and qd; u is the applied torque.
  - "noisy": `<which>_noisy.csv`: q quantized to ENCODER_COUNTS per revolution (rounded: a mid-tread
    encoder, error uniform in +-half a count) in the controller and in the log; qd in the log is the
    controller's estimate (backward differences of the quantized q through a first-order 50 Hz low-pass:
    lagged, so a fit should differentiate q instead); the logged u is the applied torque plus white noise
    of TORQUE_NOISE (1%) of each joint's RMS torque (the plant gets the commanded torque exactly).
  - "validation": `<which>_validation.csv`: the held-out multi-sine (a different one), sampled at
    VALIDATION_RATE_HZ, columns t, q1..qn, qd1..qdn, qdd1..qddn (`ccgen eval`'s input with accelerations),
    exact values of the reference, not a run.
  - "experiment": `<which>_experiment.toml`: an experiment file on the NOMINAL mechanism with the loop's
    rate, gains and encoder, the file `ccgen identify EXPERIMENT.toml --data LOG.csv` takes.
  The runs' plant is the compiled plant file (ccgen's RK4 at 0.1 ms), driven sample by sample from Python:
  the numpy oracle costs ~1.7 ms an evaluation, 700 s for one 10 s run at 0.1 ms; the file agrees with the
  oracle to rounding (`agreement`), and `replay_error` re-integrates stretches of a log with the oracle.
- `differentiate(log, cutoff_hz=20, half_sample=True)` and `residual_floor(plant_lib, log)`: the zero-phase
  filtering a fit would do, and the true plant's residual on it. Measured (edges of 1 s cut, 20 Hz): the
  exact logs 5.4e-6 (RPDR) and 3.4e-6 (Delta) with the half-sample alignment of u, but 1.4e-3 and 5.9e-4
  without it: under the zero-order hold u_k acts on [t_k, t_k + T), so a fit that pairs the logged u_k with
  the state at t_k misses the issue's 0.05% on the exact log by the ZOH's half-period lag alone. The noisy
  logs: 4.3e-3 / 4.2e-3 at 10 Hz, 2.3e-2 / 2.2e-2 at 20 Hz (quantization noise differentiated twice), per sample,
  before the least squares averages it down.
- `validation_error(identified, plant, directory, u_true=None) -> float`: relative RMS
  ||u_id - u_true|| / ||u_true|| over the validation trajectory's samples and joints, u_id from the compiled
  `identified` (a path, or a built-in name: the nominal baseline), u_true from the independent model
  (`true_torque(plant)`, ~2 s; pass it in to reuse it). Measured nominal baselines: RPDR 22%, Delta 24%
  (the issue: 20-30%); the plant's own file: 3e-16.
- tests/ident_refit.py: a plain least squares with the independent models' regressor, the yardstick for
  ccgen's: 2.6e-6 / 2.2e-6 from the exact logs, 2.2e-4 / 3.5e-4 from the noisy ones (10 Hz), RPDR / Delta,
  and the base parameter counts, RPDR 11, Delta 34.
- `bad_logs(log, directory)`: broken copies of a log (a u column missing, a time stamp off, a NaN, a
  renamed column, one row) for the refusals `ccgen identify --inertial` owes; today's reader refuses each.
Helpers: `library(file_or_builtin, workdir)` compiles; `box_states`, `model_torque`, `relative_rms`.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import ident_models as im
import numeric_spatial as ns
from helpers import ROOT, binding_of, frictionless_plant, vec, write_toml

PLANT_SEED = 25
PAYLOAD_KG = {"rpdr": 0.12, "delta": 0.40}    # kg: the nominal models then miss u by 22% and 24%
DURATION_S = 10.0
RATE_HZ = 1000.0
ENCODER_COUNTS = 4096
TORQUE_NOISE = 0.01
FILTER_HZ = 50.0
VALIDATION_RATE_HZ = 100.0
BOX_DEG = {"rpdr": ((-30.0, 30.0), (120.0, 180.0)), "delta": ((-15.0, 45.0),) * 3}
GAINS = {"rpdr": (20.0, 0.8), "delta": (20.0, 1.5)}       # Kp N m/rad, Kv N m s/rad per joint
Array = np.ndarray


@dataclass(frozen=True)
class Plant:
    which: str                 # "rpdr" or "delta"
    nominal: str               # the built-in the controller models
    toml: Path                 # the plant's mechanism file
    model: im.RpdrModel | im.DeltaModel
    box: tuple[tuple[float, float], ...]     # rad

    @property
    def n(self) -> int:
        return self.model.n


def _factor(rng) -> float:
    """1 +- U(0.05, 0.25), the sign at random."""
    return float(1.0 + rng.choice((-1.0, 1.0)) * rng.uniform(0.05, 0.25))


def _rot3(rng) -> Array:
    """A rotation by 0.05 to 0.25 rad about a random axis (Rodrigues)."""
    ax = rng.normal(size=3)
    ax /= np.linalg.norm(ax)
    return ns._exp_so3(ax * rng.uniform(0.05, 0.25))


def perturbation(which: str, seed: int = PLANT_SEED) -> im.RpdrInertia | im.DeltaInertia:
    """The plant's inertial parameters: the built-in's, each changed 5-25%, and the payload (see the docstring)."""
    rng = np.random.default_rng(seed)
    if which == "rpdr":
        p = im.RPDR_NOMINAL
        com = tuple((c[0] * _factor(rng), c[0] * (_factor(rng) - 1.0)) for c in p.com)
        return im.RpdrInertia(tuple(m * _factor(rng) for m in p.mass), com,
                              tuple(i * _factor(rng) for i in p.inertia),
                              tuple(j * _factor(rng) for j in p.motor),
                              payload=(PAYLOAD_KG["rpdr"], 2, (im.P.a3, 0.0)))
    if which != "delta":
        raise ValueError(which)
    d = im._D

    def body(m0: float, length: float):
        m = m0 * _factor(rng)
        half = length / 2
        com = (half * _factor(rng), half * (_factor(rng) - 1.0), half * (_factor(rng) - 1.0))
        j = m0 * length ** 2 / 12               # the rod's (0, j, j) about its centre
        while True:                              # principal moments (eps j, f_y j, f_z j): a physical body
            moments = j * np.array([rng.uniform(0.05, 0.25), _factor(rng), _factor(rng)])
            if np.all(moments < (np.sum(moments) - moments) * (1 - 1e-3)):
                break
        r = _rot3(rng)
        inertia = r @ np.diag(moments) @ r.T
        return m, com, tuple(tuple(float(x) for x in row) for row in inertia)

    arms = [body(d["m_a"], d["L_a"]) for _ in range(3)]
    fores = [body(d["m_f"], d["L_f"]) for _ in range(3)]
    return im.DeltaInertia(tuple(a[0] for a in arms), tuple(a[1] for a in arms), tuple(a[2] for a in arms),
                           tuple(f[0] for f in fores), tuple(f[1] for f in fores), tuple(f[2] for f in fores),
                           d["m_p"] * _factor(rng), tuple(d["J_m"] * _factor(rng) for _ in range(3)),
                           payload=PAYLOAD_KG["delta"])


def fold_point_mass(m: float, c, inertia: float, mp: float, r) -> tuple[float, tuple[float, float], float]:
    """A planar body (m, com c, Izz about c) with a point mass mp at r, as one body: (M, c', I')."""
    c, r = np.asarray(c, dtype=float), np.asarray(r, dtype=float)
    M = m + mp
    cn = (m * c + mp * r) / M
    return M, (float(cn[0]), float(cn[1])), float(inertia + m * np.sum((c - cn) ** 2) + mp * np.sum((r - cn) ** 2))


def _builtin_file(which: str) -> dict:
    return tomllib.loads((ROOT / "codegen" / "mechanisms" / f"{which}.toml").read_text(encoding="utf-8"))


def plant_file(which: str, p, path: Path) -> Path:
    """The built-in's mechanism file with p's inertial numbers (and payload folded), written to path."""
    data = _builtin_file(which)
    data["name"] = f"{which}_plant"
    data["description"] = f"issue 25's test plant: the built-in {which} with changed inertial parameters and a payload"
    links = {l["name"]: l for l in data["link"]}
    joints = {j["name"]: j for j in data["joint"]}
    if which == "rpdr":
        for k in range(4):
            m, c, i = p.mass[k], p.com[k], p.inertia[k]
            if k == p.payload[1]:
                m, c, i = fold_point_mass(m, c, i, p.payload[0], p.payload[2])
            links[f"link{k + 1}"].update(mass=m, com=list(c), inertia=i)
        for j in range(2):
            joints[f"q{j + 1}"]["motor_inertia"] = p.motor[j]
    else:
        for i in range(3):
            for key, m, c, inertia in ((f"arm{i + 1}", p.arm_mass[i], p.arm_com[i], p.arm_inertia[i]),
                                       (f"forearm{i + 1}", p.fore_mass[i], p.fore_com[i], p.fore_inertia[i])):
                links[key].pop("rod", None)
                links[key].update(mass=m, com=list(c), inertia=[list(row) for row in inertia])
            joints[f"theta{i + 1}"]["motor_inertia"] = p.motor[i]
        links["platform"]["mass"] = p.platform_mass + p.payload
    return write_toml(data, path)


def make_plant(which: str, directory: Path, seed: int = PLANT_SEED) -> Plant:
    """The test plant `which` ("rpdr" or "delta"): its file written into directory, and its independent model."""
    p = perturbation(which, seed)
    toml = plant_file(which, p, Path(directory) / f"{which}_plant.toml")
    model = im.RpdrModel(p) if which == "rpdr" else im.DeltaModel(p)
    box = tuple((math.radians(lo), math.radians(hi)) for lo, hi in BOX_DEG[which])
    return Plant(which, which, toml, model, box)


def library(mech: str | Path, workdir: Path):
    """The compiled library of a mechanism file or built-in name (generated and built under workdir)."""
    from codegen.pipeline import library_for
    from codegen.spec.mechanism import load
    return library_for(load(str(mech)), workdir=Path(workdir))


def box_states(plant: Plant, n: int, seed: int, speed: float = 3.0, accel: float = 20.0):
    """n random (q, qd, qdd) with q in the plant's box, |qd| <= speed rad/s, |qdd| <= accel rad/s^2."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(plant.box).T
    return (rng.uniform(lo, hi, (n, plant.n)), rng.uniform(-speed, speed, (n, plant.n)),
            rng.uniform(-accel, accel, (n, plant.n)))


def model_torque(plant: Plant, q: Array, qd: Array, qdd: Array) -> Array:
    """u = D qdd + C qd + g of the independent model, per row (N m)."""
    return np.array([plant.model.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])


def agreement(plant: Plant, lib, n: int = 40, seed: int = 7) -> dict[str, float]:
    """Worst errors of the compiled plant file against the independent model at n random box states:
    D, C qd, g (relative to each's largest entry over the samples) and u (relative to max |u|)."""
    q, qd, qdd = box_states(plant, n, seed)
    out = lib.model(q, qd)
    ref = [plant.model.model(a, b) for a, b in zip(q, qd)]
    errs = {}
    for key, ckey in (("D", "D"), ("Cqd", "Cqdot"), ("g", "g")):
        r = np.array([x[key] for x in ref]).reshape(n, -1)
        errs[key] = float(np.max(np.abs(np.asarray(out[ckey]).reshape(n, -1) - r)) / np.max(np.abs(r)))
    u, st = lib.inverse_dynamics(q, qd, qdd)
    ur = model_torque(plant, q, qd, qdd)
    errs["u"] = float(np.max(np.abs(u - ur)) / np.max(np.abs(ur)))
    errs["status"] = float(np.max(np.abs(st)))
    return errs


# ---------------------------------------------------------------- references
@dataclass(frozen=True)
class MultiSine:
    """q_r(t) = centre + sum_k amp[j, k] sin(2 pi freq[j, k] t + phase[j, k]) per joint j (rad, Hz)."""

    centre: Array
    amp: Array
    freq: Array
    phase: Array

    def __call__(self, t) -> tuple[Array, Array, Array]:
        """(q, qd, qdd) at the times t (s), each (len(t), n)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None, None]
        w = 2 * np.pi * self.freq[None]
        arg = w * t + self.phase[None]
        a = self.amp[None]
        return (self.centre + np.sum(a * np.sin(arg), axis=2), np.sum(a * w * np.cos(arg), axis=2),
                -np.sum(a * w ** 2 * np.sin(arg), axis=2))


def _multisine(plant: Plant, harmonics: list[list[int]], seed: int, fill: float = 0.8) -> MultiSine:
    """Sines at harmonics x 0.1 Hz (whole periods in 10 s), amplitudes ~ 1/harmonic summing to fill x the half box."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array(plant.box).T
    h = np.array(harmonics, dtype=float)
    w = 1.0 / h
    amp = fill * ((hi - lo) / 2)[:, None] * w / np.sum(w, axis=1, keepdims=True)
    return MultiSine((lo + hi) / 2, amp, 0.1 * h, rng.uniform(0, 2 * np.pi, h.shape))


def reference(plant: Plant) -> MultiSine:
    """The run's reference: three sines per joint, 0.3 to 1.5 Hz."""
    return _multisine(plant, [[3, 7, 13], [4, 9, 15], [5, 8, 11]][:plant.n], seed=101)


def validation_reference(plant: Plant) -> MultiSine:
    """The held-out validation trajectory: other frequencies and phases than `reference`."""
    return _multisine(plant, [[2, 6, 11], [3, 10, 14], [4, 7, 12]][:plant.n], seed=202)


# ---------------------------------------------------------------- runs and logs
@dataclass(frozen=True)
class RunLog:
    t: Array
    q: Array          # as logged (quantized in a noisy run)
    qd: Array         # as logged (the controller's estimate in a noisy run)
    u: Array          # as logged (with noise in a noisy run)
    q_true: Array
    qd_true: Array
    u_applied: Array


def run(plant: Plant, plant_lib, nominal_lib, ref: MultiSine, duration: float = DURATION_S,
        counts: int = 0, noise: float = 0.0, seed: int = 0, friction=None) -> RunLog:
    """The closed loop at RATE_HZ (zero-order hold) on the compiled plant (RK4 at 0.1 ms, no friction; or
    friction = (viscous, coulomb) per joint, static = coulomb, eps = helpers.frictionless_plant's 0.01 rad/s).

    counts = 0: exact q and qd in the controller; otherwise q rounded to 2 pi / counts and qd estimated
    by filtered differences. noise: the logged torque's white noise, as a fraction of each joint's RMS torque.
    """
    kp, kv = GAINS[plant.which]
    period = 1.0 / RATE_HZ
    nsamp = int(round(duration * RATE_HZ)) + 1
    t = np.arange(nsamp) * period
    qr, qdr, _ = ref(t)
    g_nom, st = nominal_lib.gravity(qr)
    if np.any(st):
        raise RuntimeError(f"nominal gravity failed along the reference ({plant.which})")
    b = binding_of(plant_lib)
    cfg = frictionless_plant(b)
    if friction is not None:
        cfg.viscous, cfg.coulomb, cfg.static_friction = vec(b, *friction[0]), vec(b, *friction[1]), vec(b, *friction[1])
    ph = plant_lib.plant(cfg, qr[0], qdr[0])
    res = 2 * np.pi / counts if counts else 0.0
    alpha = 1.0 - math.exp(-2 * math.pi * FILTER_HZ * period)
    n = plant.n
    q_true, qd_true = np.zeros((nsamp, n)), np.zeros((nsamp, n))
    q_log, qd_log, u = np.zeros((nsamp, n)), np.zeros((nsamp, n)), np.zeros((nsamp, n))
    v = qdr[0].copy()
    prev = None
    for k in range(nsamp):
        q, qd = ph.q, ph.qdot
        q_true[k], qd_true[k] = q, qd
        if counts:
            qm = np.round(q / res) * res
            if prev is not None:
                v = v + alpha * ((qm - prev) / period - v)
            prev = qm
        else:
            qm, v = q, qd
        q_log[k], qd_log[k] = qm, v
        u[k] = kp * (qr[k] - qm) + kv * (qdr[k] - v) + g_nom[k]
        if k + 1 < nsamp:
            s = ph.step(u[k])
            if s:
                raise RuntimeError(f"plant step failed at t = {t[k]} s: {plant_lib.status_text(s)}")
    rng = np.random.default_rng(seed)
    u_log = u + noise * np.sqrt(np.mean(u ** 2, axis=0)) * rng.standard_normal(u.shape) if noise else u.copy()
    return RunLog(t, q_log, qd_log, u_log, q_true, qd_true, u)


def write_log(log: RunLog, path: Path) -> Path:
    """The run in `ccgen simulate`'s CSV layout (t, q1..qn, qd1..qdn, u1..un, status)."""
    from codegen.runtime.simulate import Run
    Run(log.t, log.q, log.qd, log.u, np.zeros(log.t.shape[0], dtype=np.intc), 0, log.t.shape[0]).to_csv(path)
    return path


def validation_samples(plant: Plant) -> tuple[Array, Array, Array, Array]:
    """(t, q, qd, qdd) of the validation trajectory at VALIDATION_RATE_HZ over DURATION_S."""
    t = np.arange(int(round(DURATION_S * VALIDATION_RATE_HZ)) + 1) / VALIDATION_RATE_HZ
    return (t, *validation_reference(plant)(t))


def write_validation(plant: Plant, path: Path) -> Path:
    t, q, qd, qdd = validation_samples(plant)
    n = plant.n
    head = ["t"] + [f"{c}{i + 1}" for c in ("q", "qd", "qdd") for i in range(n)]
    np.savetxt(path, np.column_stack([t, q, qd, qdd]), delimiter=",", header=",".join(head), comments="",
               fmt="%.17g")
    return path


def write_experiment(plant: Plant, path: Path) -> Path:
    """An experiment on the nominal mechanism with the runs' loop (rate, gains, encoder); goal: the box centre."""
    kp, kv = GAINS[plant.which]
    centre = [math.degrees((lo + hi) / 2) for lo, hi in plant.box]
    data = {"mechanism": plant.nominal,
            "initial": {"q_deg": centre, "qdot": [0.0] * plant.n},
            "controller": {"law": "pd_simple_gravity", "goal_deg": centre, "kp": [kp] * plant.n, "kv": [kv] * plant.n,
                           "rate_hz": RATE_HZ, "velocity": "filtered", "filter_cutoff_hz": FILTER_HZ,
                           "encoder_counts": ENCODER_COUNTS},
            "plant": {"step_s": 1e-4}, "run": {"duration_s": DURATION_S}}
    return write_toml(data, path)


def make_runs(plant: Plant, plant_lib, nominal_lib, friction=None) -> dict[str, RunLog]:
    """The exact and the noisy run along `reference(plant)` (the noise seeded: deterministic); friction: run's."""
    ref = reference(plant)
    return {"exact": run(plant, plant_lib, nominal_lib, ref, friction=friction),
            "noisy": run(plant, plant_lib, nominal_lib, ref, counts=ENCODER_COUNTS, noise=TORQUE_NOISE, seed=303,
                         friction=friction)}


def write_logs(plant: Plant, directory: Path, plant_lib=None, nominal_lib=None,
               runs: dict[str, RunLog] | None = None) -> dict[str, Path]:
    """The exact and noisy runs (`make_runs`, or `runs`), the validation trajectory and the experiment file."""
    d = Path(directory)
    if runs is None:
        runs = make_runs(plant, plant_lib or library(plant.toml, d), nominal_lib or library(plant.nominal, d))
    w = plant.which
    return {"exact": write_log(runs["exact"], d / f"{w}_exact.csv"),
            "noisy": write_log(runs["noisy"], d / f"{w}_noisy.csv"),
            "validation": write_validation(plant, d / f"{w}_validation.csv"),
            "experiment": write_experiment(plant, d / f"{w}_experiment.toml")}


def replay_error(plant: Plant, log: RunLog, samples, step: float = 1e-4) -> float:
    """Worst |state error| after re-integrating the log's intervals `samples` (k -> k + 1, the held u_k) with
    the independent model (numpy RK4 at `step`), from the log's true state, against the log's next state."""
    period = 1.0 / RATE_HZ
    nsub = int(round(period / step))
    worst = 0.0
    for k in samples:
        x = np.r_[log.q_true[k], log.qd_true[k]]
        n = plant.n

        def f(x):
            return np.r_[x[n:], plant.model.forward(x[:n], x[n:], log.u_applied[k])]

        for _ in range(nsub):
            k1 = f(x)
            k2 = f(x + step / 2 * k1)
            k3 = f(x + step / 2 * k2)
            k4 = f(x + step * k3)
            x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, float(np.max(np.abs(x - np.r_[log.q_true[k + 1], log.qd_true[k + 1]]))))
    return worst


def differentiate(log: RunLog, cutoff_hz: float = 20.0, order: int = 4, half_sample: bool = True):
    """(q, qd, qdd, u) of a log, zero-phase filtered the same way (Butterworth `order` at cutoff_hz, filtfilt)
    and differentiated by central differences (np.gradient twice); with half_sample, u is averaged over
    consecutive samples, (u_{k-1} + u_k) / 2, the torque a centred filter sees at t_k under a zero-order hold
    (u_k acts on [t_k, t_k + T), so the logged u leads the state by T/2 on average). The first row is kept."""
    from scipy.signal import butter, filtfilt
    b, a = butter(order, cutoff_hz / (RATE_HZ / 2))
    period = 1.0 / RATE_HZ
    qf = filtfilt(b, a, log.q, axis=0)
    uf = filtfilt(b, a, log.u, axis=0)
    if half_sample:
        uf[1:] = 0.5 * (uf[1:] + uf[:-1])
    qd = np.gradient(qf, period, axis=0)
    return qf, qd, np.gradient(qd, period, axis=0), uf


def residual_floor(plant_lib, log: RunLog, edge_s: float = 1.0, **kw) -> float:
    """Relative RMS of the TRUE plant's u at a log's filtered (q, qd, qdd) against its filtered u, the first and
    last edge_s cut (filtfilt's transients): what an identification could not go below with that filter."""
    q, qd, qdd, u = differentiate(log, **kw)
    cut = slice(int(edge_s * RATE_HZ), -int(edge_s * RATE_HZ))
    c = np.ascontiguousarray
    up, st = plant_lib.inverse_dynamics(c(q[cut]), c(qd[cut]), c(qdd[cut]))
    if np.any(st):
        raise RuntimeError("inverse dynamics failed along the log")
    return relative_rms(up, u[cut])


def bad_logs(log_path: Path, directory: Path) -> dict[str, Path]:
    """Broken copies of a log, for the refusals an identification owes (each must fail with a message):
    "no_u": the last u column dropped; "jitter": one time stamp 0.4 periods off; "nan": a q set to NaN;
    "renamed": the q1 column called theta1; "one_row": the header and one sample."""
    text = Path(log_path).read_text(encoding="utf-8").splitlines()
    head, rows = text[0].split(","), [r.split(",") for r in text[1:]]
    d = Path(directory)
    out = {}

    def put(name: str, h: list[str], rs: list[list[str]]) -> None:
        out[name] = d / f"{Path(log_path).stem}_{name}.csv"
        out[name].write_text("\n".join(",".join(r) for r in [h, *rs]) + "\n", encoding="utf-8")

    ulast = max(i for i, c in enumerate(head) if c.startswith("u"))
    put("no_u", [c for i, c in enumerate(head) if i != ulast],
        [[x for i, x in enumerate(r) if i != ulast] for r in rows])
    jit = [r[:] for r in rows]
    jit[len(jit) // 2][0] = repr(float(jit[len(jit) // 2][0]) + 0.4 / RATE_HZ)
    put("jitter", head, jit)
    nan = [r[:] for r in rows]
    nan[10][1] = "nan"
    put("nan", head, nan)
    put("renamed", ["theta1" if c == "q1" else c for c in head], rows)
    put("one_row", head, rows[:1])
    return out


# ---------------------------------------------------------------- the metric
def true_torque(plant: Plant) -> Array:
    """The true plant's u along the validation trajectory (the independent model), (samples, n)."""
    _, q, qd, qdd = validation_samples(plant)
    return model_torque(plant, q, qd, qdd)


def relative_rms(u: Array, u_true: Array) -> float:
    return float(np.sqrt(np.sum((u - u_true) ** 2) / np.sum(u_true ** 2)))


def validation_error(identified: str | Path, plant: Plant, directory: Path, u_true: Array | None = None) -> float:
    """Relative RMS of `identified`'s u = D qdd + C qd + g (compiled under directory) against the true plant's
    along the validation trajectory; `identified` is a mechanism file or a built-in name."""
    lib = library(identified, directory)
    _, q, qd, qdd = validation_samples(plant)
    u, st = lib.inverse_dynamics(q, qd, qdd)
    if np.any(st):
        raise RuntimeError(f"{identified}: inverse dynamics failed along the validation trajectory")
    return relative_rms(u, true_torque(plant) if u_true is None else u_true)


__all__ = ["Plant", "make_plant", "perturbation", "plant_file", "reference", "validation_reference", "run",
           "write_logs", "validation_error", "true_torque", "agreement", "replay_error", "MultiSine", "make_runs",
           "differentiate", "residual_floor", "library", "bad_logs"]
