"""simulate.py - closed-loop runs of a compiled model on numpy arrays: configurations, chunked runs, the Run."""
from __future__ import annotations

import sys
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
import ctypes
from collections.abc import Mapping
from types import ModuleType

import numpy as np

from codegen.runtime import trajectory
from codegen.runtime.ctypes_binding import Config, Library, SimulationHandle
from codegen.spec import plant_params
from codegen.spec.errors import SpecError
from codegen.spec.experiment import OPEN_LOOP, Experiment, underactuated_text

CHUNK_ROWS = 65536   # samples per C call of a run taken in chunks (a 2-DOF chunk's log is 3.7 MB)


def _floats(xs) -> list[float]:
    """An array field's values as floats (the binding's struct checks them)."""
    return [float(x) for x in xs]


def configs(exp: Experiment, lib: Library, plant: Mapping[str, object] | None = None) -> tuple[Config, Config]:
    """The C controller and plant configurations of an experiment.

    `plant`: run-time plant parameters as codegen.spec.sweep.apply gives them
    (payload.*, scale.*, link.<name>.*, motor.<joint>.inertia); None or empty: the nominal plant.
    """
    m = sys.modules[type(lib).__module__]
    c = m.ControllerConfig(
        law=m.LAWS[exp.law], velocity=m.VELOCITY_MODES[exp.velocity], rate_hz=exp.rate_hz,
        filter_cutoff_hz=exp.filter_cutoff_hz, encoder_counts=exp.encoder_counts, goal=_floats(exp.goal),
        kp=_floats(exp.kp), kv=_floats(exp.kv), coulomb_feedforward=_floats(exp.coulomb_feedforward),
        torque_limit=_floats(exp.torque_limit),
        region_min=_floats([lo for lo, _ in exp.safety.region]), region_max=_floats([hi for _, hi in exp.safety.region]),
        region_hysteresis=exp.safety.region_hysteresis, safety_det_min=exp.safety.det_min,
        det_hysteresis=exp.safety.det_hysteresis, safe_action=m.SAFE_ACTIONS[exp.safety.action],
        max_jitter_s=exp.safety.max_jitter_s, watchdog_limit=exp.safety.watchdog_limit)
    f = exp.friction
    p = m.PlantConfig(
        period_s=exp.period_s, step_s=exp.step_s, viscous=_floats(f.viscous), coulomb=_floats(f.coulomb),
        static_friction=_floats(f.static), stribeck_velocity=f.stribeck_velocity,
        smoothing_velocity=f.smoothing_velocity)
    if plant:
        p.inertial, p.params = 1, plant_struct(m, plant_params.resolve(exp.mech, plant, exp.source))
    if exp.law == OPEN_LOOP:        # the plant applies the servo law at each RK4 stage (docs/experiments.md)
        p.open_loop, p.ctrl = 1, _floats(exp.ctrl)
    return c, p


def plant_struct(binding: ModuleType, pp: plant_params.PlantParams) -> ctypes.Structure:
    """The binding's PlantParams (the C <name>_plant_params) holding `pp`."""
    return binding.PlantParams(mass=_floats(pp.mass), com=_floats(x for c in pp.com for x in c),
                               inertia=_floats(x for i in pp.inertia for x in i), motor_inertia=_floats(pp.motor_inertia),
                               payload_mass=pp.payload_mass, payload_link=pp.payload_link,
                               payload_point=_floats(pp.payload_point))


@dataclass(frozen=True)
class Run:
    """A closed-loop run: t (s), q (rad), qdot (rad/s), u (N m), status per sample, and the run's status."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    u: np.ndarray
    status: np.ndarray
    run_status: int
    n_expected: int

    def to_csv(self, path: str | Path) -> int:
        """Write the run as `ccgen simulate` does (t, q1.., qd1.., u1.., status; SI units), atomically; the bytes."""
        n = self.q.shape[1]
        log = np.column_stack([self.t, self.q, self.qdot, self.u]).reshape(-1, 1 + 3 * n)
        status = np.asarray(self.status, dtype=np.intc)
        return trajectory.write_streamed(Path(path), trajectory.header_line(n),
                                         trajectory.text_blocks(log, status), "path")


def check(exp: Experiment, lib: Library) -> None:
    """Refuse an experiment whose start or goal the model cannot evaluate (outside the workspace, singular)."""
    m = sys.modules[type(lib).__module__]
    mech = exp.mech
    travel = [mech.coordinate_kinds[mech.coordinates.index(c)] == "prismatic" for c in mech.independent]
    for key, q in (("[initial].q", exp.q0), ("[controller].goal", exp.goal)):
        _, status = lib.sigma(list(q))
        if status[0]:      # each coordinate in its unit: a travel in m, never converted to "degrees"
            at = ", ".join(f"{x:.6g} m" if lin else f"{np.degrees(x):.6g} deg" for x, lin in zip(q, travel))
            key += "" if any(travel) else "_deg"
            raise SpecError(f"{exp.source}: {key}: the mechanism cannot be at ({at}): {m.status_text(status[0])}")
    if lib.actuators and exp.law != OPEN_LOOP:      # a PD law needs rank B = n (spec.experiment refuses what the file alone tells)
        B, _, status = lib.actuation([list(exp.q0)])
        if status[0] == 0 and np.linalg.matrix_rank(B[0]) < len(mech.independent):
            raise SpecError(f"{exp.source}: [controller].law: {exp.law!r}: "
                            f"{underactuated_text(len(mech.independent), len(lib.actuators))} (B(q) has rank "
                            f"{np.linalg.matrix_rank(B[0])} at [initial].q)")


def start(exp: Experiment, lib: Library, plant: Mapping[str, object] | None = None) -> SimulationHandle:
    """The experiment's run, initialised in C, to be taken in chunks (`chunks`); nothing is computed yet.

    SpecError if its start or goal is not a valid configuration, or C rejects the configuration.
    """
    check(exp, lib)
    c, p = configs(exp, lib, plant)
    try:
        return lib.simulation(c, p, exp.q0, exp.qdot0, exp.n_samples)
    except RuntimeError as exc:
        raise SpecError(f"{exp.source}: the C controller or plant rejected the configuration ({exc})") from None


def chunks(run: SimulationHandle, rows: int | None = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """The rest of a started run, at most `rows` (default CHUNK_ROWS) samples at a time: (log: t, q, q̇, u; status).

    The next chunk is computed in C (which runs without the GIL) while the caller
    handles this one, so at most two chunks are held. Read `run.status` only after
    the iteration: it is the run's status, non-zero if a plant error stopped it.
    """
    rows = rows or CHUNK_ROWS
    with ThreadPoolExecutor(max_workers=1) as pool:
        ahead = None if run.over else pool.submit(run.chunk, rows)
        while ahead is not None:
            log, status = ahead.result()
            ahead = None if run.over else pool.submit(run.chunk, rows)
            yield log, status


def simulate(exp: Experiment, lib: Library, rows: int | None = None, plant: Mapping[str, object] | None = None) -> Run:
    """The experiment's whole run, held in memory (60 bytes a sample for n = 2); SpecError as for `start`.

    The run is taken from C in chunks of `rows` samples, straight into its columns:
    the same numbers, bit for bit, as one call of the binding's `simulate`.
    """
    run = start(exp, lib, plant)
    m = sys.modules[type(lib).__module__]
    total, n = exp.n_samples, m.N
    t, status = np.empty(total, dtype=m.REAL), np.empty(total, dtype=np.intc)
    q, qdot, u = (np.empty((total, n), dtype=m.REAL) for _ in range(3))
    k = 0
    for log, st in chunks(run, rows):
        r = log.shape[0]
        t[k:k + r], q[k:k + r], qdot[k:k + r], u[k:k + r] = (
            log[:, 0], log[:, 1:1 + n], log[:, 1 + n:1 + 2 * n], log[:, 1 + 2 * n:])
        status[k:k + r] = st
        k += r
    return Run(t[:k], q[:k], qdot[:k], u[:k], status[:k], run.status, total)
