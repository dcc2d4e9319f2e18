"""experiment.py - the experiment file: its schema, validation and defaults (units are in the key names)."""
from __future__ import annotations

import math
from importlib import resources
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from codegen.spec import mechanism as mechanism_mod
from codegen.spec.contract import (ACTUATOR_LAWS, DEFAULT_REGION_HYSTERESIS_DEG, DEFAULT_WATCHDOG_LIMIT, LAWS,
                                   MAX_SUBSTEPS, SAFE_ACTIONS, VELOCITY_MODES)
from codegen.spec.errors import SpecError
from codegen.spec.toml_schema import Table, read_toml

DEFAULT_FILTER_CUTOFF_HZ = 50.0
DEFAULT_STRIBECK_VELOCITY = 0.05    # rad/s
DEFAULT_SMOOTHING_VELOCITY = 0.01   # rad/s
MAX_SAMPLES = 1e8                   # samples in one run, at most (a log of 1e8 rows is already 5.6 GB)
DIVIDES_RTOL = 1e-9                 # step_s must divide the period to this relative accuracy


@dataclass(frozen=True)
class Friction:
    """Per-joint friction of the plant (§5 of the model sheet); zero by default."""

    viscous: tuple[float, ...]          # N m s/rad
    coulomb: tuple[float, ...]          # N m
    static: tuple[float, ...]           # N m
    stribeck_velocity: float            # rad/s
    smoothing_velocity: float           # rad/s


@dataclass(frozen=True)
class Safety:
    """The controller's safe mode and loop monitoring (C: the *_controller_config safety fields)."""

    region: tuple[tuple[float, float], ...]   # rad per coordinate; (-inf, inf) for none
    region_hysteresis: float            # rad
    det_min: float                      # |det psi_q'| below this: safe mode (0: off)
    det_hysteresis: float
    action: str                         # "zero_torque" or "damping"
    max_jitter_s: float                 # None in the file: half a period
    watchdog_limit: int                 # consecutive bad or late samples; 0: off


@dataclass(frozen=True)
class Experiment:
    """One closed-loop experiment; angles in rad once loaded."""

    source: str
    mechanism: str
    mech: mechanism_mod.Mechanism
    q0: tuple[float, ...]               # rad
    qdot0: tuple[float, ...]            # rad/s
    law: str
    goal: tuple[float, ...]             # rad
    kp: tuple[float, ...]               # N m/rad
    kv: tuple[float, ...]               # N m s/rad
    rate_hz: float
    velocity: str
    filter_cutoff_hz: float
    encoder_counts: int
    coulomb_feedforward: tuple[float, ...]  # N m
    torque_limit: tuple[float, ...]     # N m (inf: none)
    safety: Safety
    step_s: float
    friction: Friction
    duration_s: float
    # the file it was read from (absolute), set by `load` (and a sweep's load); not part of the description
    path: Path | None = field(default=None, repr=False, compare=False)
    # open_loop: the actuators' ctrl, held constant (one per [[actuator]] table, in their order); () otherwise
    ctrl: tuple[float, ...] = ()

    @property
    def inputs(self) -> tuple[tuple[str, Path], ...]:
        """Every file this experiment was read from, as (label, path): itself and its mechanism's file.

        What no output of a command that reads the experiment may overwrite (files/outputs.check_output).
        """
        own = (("experiment", self.path),) if self.path is not None else ()
        return own + tuple((f"{label} of {self.source}", p) for label, p in self.mech.inputs)

    @property
    def period_s(self) -> float:
        """The control period, s."""
        return 1.0 / self.rate_hz

    @property
    def n_samples(self) -> int:
        """Controller samples from t = 0 to the duration inclusive."""
        return int(math.floor(self.duration_s * self.rate_hz + 1e-9)) + 1


OPEN_LOOP = ACTUATOR_LAWS[0][2]


def underactuated_text(n: int, m: int) -> str:
    """Why a PD law of Theorem 2.1 is refused for a mechanism without an actuator per independent coordinate."""
    return (f"the law of Theorem 2.1 needs an actuator per independent coordinate; this mechanism has {n} independent "
            f"coordinates and {m} actuators")


def _short_of_actuators(mech: mechanism_mod.Mechanism) -> bool:
    """Whether rank B(q) < n everywhere, from the file alone: fewer actuators than independent coordinates, or
    moment arms of rank below n (B = rho^T b has at most b's rank; runtime.simulate checks B itself at the start)."""
    n = len(mech.independent)
    arms = np.array([a.moment(mech.coordinates) for a in mech.actuators])
    return len(mech.actuators) < n or int(np.linalg.matrix_rank(arms)) < n

def _safety(ctl: Table, n: int, rate: float, prismatic: list[str]) -> Safety:
    if prismatic and "safe_region_deg" in ctl.data:     # degrees of a travel would be silently wrong
        ctl.raw("safe_region_deg", None)
        raise SpecError(f"{ctl.where}.safe_region_deg: {', '.join(prismatic)} is a travel, not an angle; a safe "
                        "region in degrees is not available for a mechanism with a prismatic coordinate")
    flat = ctl.vector("safe_region_deg", 2 * n, (-math.inf, math.inf) * n, allow_inf=True)
    region = tuple((math.radians(flat[2 * i]), math.radians(flat[2 * i + 1])) for i in range(n))
    for i, (lo, hi) in enumerate(region):
        if not lo < hi:
            raise SpecError(f"{ctl.where}.safe_region_deg: coordinate {i + 1}: min {flat[2 * i]!r} must be "
                            f"below max {flat[2 * i + 1]!r}")
    return Safety(
        region=region,
        region_hysteresis=math.radians(ctl.number("region_hysteresis_deg", DEFAULT_REGION_HYSTERESIS_DEG,
                                                  nonneg=True)),
        det_min=ctl.number("safety_det_min", 0.0, nonneg=True),
        det_hysteresis=ctl.number("det_hysteresis", 0.0, nonneg=True),
        action=ctl.choice("safe_action", tuple(key for _, _, key in SAFE_ACTIONS), "zero_torque"),
        max_jitter_s=ctl.number("max_jitter_s", 0.5 / rate, positive=True),
        watchdog_limit=ctl.integer("watchdog_limit", DEFAULT_WATCHDOG_LIMIT, nonneg=True),
    )


def _position(t: Table, key: str, mech: mechanism_mod.Mechanism, n: int) -> tuple[float, ...]:
    """`<key>_deg` (angles in degrees) or `<key>` (SI: rad, or m for a prismatic coordinate); exactly one."""
    prismatic = [c for c in mech.independent if mech.coordinate_kinds[mech.coordinates.index(c)] == "prismatic"]
    if f"{key}_deg" in t.data and key in t.data:
        raise SpecError(f"{t.where}: give {key}_deg or {key}, not both")
    if key in t.data:
        return t.vector(key, n)
    if prismatic:
        t.raw(f"{key}_deg", None)
        raise SpecError(f"{t.where}.{key}_deg: {', '.join(prismatic)} is a travel, not an angle; "
                        f"give {key} = [...] in SI units (rad, m)")
    return tuple(math.radians(x) for x in t.vector(f"{key}_deg", n))


def shipped() -> dict[str, Path]:
    """The experiments shipped with ccgen (package data codegen.experiments), by name."""
    folder = Path(str(resources.files("codegen.experiments")))
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def resolve(spec: str | Path) -> Path:
    """The experiment file for `spec`: a path to a TOML file, or the name of a shipped experiment ("paper")."""
    path = Path(spec)
    if path.is_file():
        return path
    if path.suffix != ".toml" and path.name == str(spec) and str(spec) in shipped():
        return shipped()[str(spec)]
    if path.suffix == ".toml" or path.exists() or path.name != str(spec):
        raise SpecError(f"{path}: no such experiment file")
    raise SpecError(f"unknown experiment {str(spec)!r}: not a file, nor a shipped experiment "
                    f"({', '.join(shipped())})")


def load(spec: str | Path) -> Experiment:
    """Load and validate an experiment: a TOML file or a shipped experiment's name; errors name the file and key."""
    path = resolve(spec)
    return replace(parse(read_toml(path), path.name, path.parent), path=path.absolute())


def parse(data: dict, where: str, base_dir: Path | None = None,
          mech: mechanism_mod.Mechanism | None = None) -> Experiment:
    """Validate a parsed experiment table; `where` names the file in messages.

    `mechanism` is a built-in name or a mechanism file, relative to `base_dir`
    (the experiment file's folder). `mech`, when given, is that mechanism already
    loaded (a sweep parses thousands of variants of one file): it is used as is.
    """
    top = Table(data, where)
    mech_name = top.string("mechanism")
    if mech_name.endswith(".toml") and base_dir is not None and not Path(mech_name).is_absolute():
        mech_name = str(base_dir / mech_name)
    if mech is None:
        try:
            mech = mechanism_mod.load(mech_name)
        except SpecError as exc:
            raise SpecError(f"{where}: mechanism: {exc}") from None
    n = len(mech.independent)

    ini = top.table("initial")
    q0 = _position(ini, "q", mech, n)
    qdot0 = ini.vector("qdot", n, (0.0,) * n)
    ini.done()

    ctl = top.table("controller")
    law = ctl.choice("law", tuple(key for _, _, key in LAWS + ACTUATOR_LAWS))
    ctrl: tuple[float, ...] = ()
    if law == OPEN_LOOP:
        if not mech.actuators:
            ctl.raw("law", None)
            raise SpecError(f"{ctl.at('law')}: 'open_loop' drives the mechanism's actuators, and "
                            f"{mech.name!r} has none: give its file [[actuator]] tables (ccgen import writes them "
                            "from an MJCF file's actuators)")
        ctrl = ctl.vector("ctrl", len(mech.actuators))
        # no feedback: the goal (default q0) only sets the C controller's g(q_d), and the gains default to 0
        goal = _position(ctl, "goal", mech, n) if "goal" in ctl.data or "goal_deg" in ctl.data else q0
        kp = ctl.vector("kp", n, (0.0,) * n, nonneg=True)
        kv = ctl.vector("kv", n, (0.0,) * n, nonneg=True)
    else:
        if mech.actuators and _short_of_actuators(mech):       # every law in LAWS is one of Theorem 2.1's
            raise SpecError(f"{ctl.at('law')}: {law!r}: {underactuated_text(n, len(mech.actuators))}")
        goal = _position(ctl, "goal", mech, n)
        kp = ctl.vector("kp", n, nonneg=True)
        kv = ctl.vector("kv", n, nonneg=True)
    rate = ctl.number("rate_hz", positive=True)
    if not 1e-3 <= rate <= 1e6:
        raise SpecError(f"{ctl.where}.rate_hz: expected 1e-3 to 1e6 Hz, got {rate!r}")
    velocity = ctl.choice("velocity", tuple(key for _, _, key in VELOCITY_MODES), "exact")
    cutoff = ctl.number("filter_cutoff_hz", DEFAULT_FILTER_CUTOFF_HZ, positive=True)
    counts = ctl.integer("encoder_counts", 0, nonneg=True)
    ff = ctl.vector("coulomb_feedforward", n, (0.0,) * n)
    limit = ctl.vector("torque_limit", n, (math.inf,) * n, allow_inf=True, positive=True)
    safety = _safety(ctl, n, rate, [c for c in mech.independent
                                    if mech.coordinate_kinds[mech.coordinates.index(c)] == "prismatic"])
    ctl.done()

    plant = top.table("plant")
    step = plant.number("step_s", positive=True)
    fr = plant.table("friction")
    friction = Friction(
        viscous=fr.vector("viscous", n, (0.0,) * n, nonneg=True),
        coulomb=fr.vector("coulomb", n, (0.0,) * n, nonneg=True),
        static=fr.vector("static", n, (0.0,) * n, nonneg=True),
        stribeck_velocity=fr.number("stribeck_velocity", DEFAULT_STRIBECK_VELOCITY, positive=True),
        smoothing_velocity=fr.number("smoothing_velocity", DEFAULT_SMOOTHING_VELOCITY, positive=True),
    )
    fr.done()
    plant.done()
    period = 1.0 / rate
    if step < 1e-9 or rate > 1e6:
        raise SpecError(f"{where}: [plant].step_s must be at least 1e-9 s and [controller].rate_hz at most 1e6 Hz, "
                        f"got {step!r} s and {rate!r} Hz")
    substeps = round(period / step)
    if substeps < 1 or abs(substeps * step - period) > DIVIDES_RTOL * period:
        raise SpecError(f"{where}: [plant].step_s: {step!r} s does not divide the control period "
                        f"1/rate_hz = {period!r} s into a whole number of steps")
    if substeps > MAX_SUBSTEPS:
        raise SpecError(f"{where}: [plant].step_s: {step!r} s makes {substeps} steps per control period; "
                        f"at most {MAX_SUBSTEPS} are allowed")

    run = top.table("run")
    duration = run.number("duration_s", positive=True)
    if duration * rate > MAX_SAMPLES:
        raise SpecError(f"{where}: [run].duration_s: {duration!r} s at {rate!r} Hz is more than {MAX_SAMPLES:g} "
                        "samples")
    run.done()
    top.done()
    return Experiment(where, mech.name, mech, q0, qdot0, law, goal, kp, kv, rate, velocity, cutoff, counts, ff,
                      limit, safety, step, friction, duration, ctrl=ctrl)
