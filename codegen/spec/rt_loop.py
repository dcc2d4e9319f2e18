"""rt_loop.py - the rt-loop program's contract: its file names, the keys of its config file, and its limits.

The program `<m>_rt_loop` stands in for the dSPACE board (see runtime/rt_loop.py).
It reads the experiment from a plain text file, one `key v1 v2 ...` a line, that
runtime.rtloop.export_config writes from an experiment TOML; `KEYS` below is the
one list both the exporter and the program's parser (templates/rt_loop.c.j2,
through emit/template_context.py) follow. Data only: nothing here computes.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from codegen.spec.experiment import Experiment

PROGRAM = "{name}_rt_loop"      # the program's file name in the build folder
# The program's C, generated into generated/<m>/ beside the library's files. Not a .c name: it has
# a main() and needs POSIX, so no build of the library (which compiles generated/<m>/*.c) may take it.
SOURCE = "{name}_rt_loop.c.txt"
RT_PRIORITY = 80             # SCHED_FIFO priority asked for (clamped to the system's range)
MAX_STEPS = 10_000_000       # steps per run, at most: bounds the log arrays (3 x 8 bytes a step)
MIN_RATE_HZ = 1.0            # --rate below this is refused
MAX_RATE_HZ = 100_000.0      # --rate beyond this is refused (a period under 10 us)
SUBSTEP_SLACK = 1e-6         # period / step_s within this above a whole number counts as that number
LINE_MAX = 512               # characters per config line, newline included
MAX_LINES = 10_000           # lines per config file
MAX_TOKENS = 64              # a key and its values, per line
STACK_PREFAULT = 64 * 1024   # bytes of stack touched before the loop


# What a key's value is: a name (the mechanism, a choice), a number, or one number per coordinate.
KeyValue = str | float | Sequence[float]


@dataclass(frozen=True)
class Key:
    """One line of the exported config: its key, how the program reads it, where it goes."""

    key: str
    kind: str           # "mechanism", "real", "integer", or a choice: "law", "velocity", "safe_action"
    vector: bool        # n values (one per coordinate) rather than one
    field: str          # the member of the program's setup struct it fills
    value: Callable[[Experiment], KeyValue]
    doc: str
    limit: str = ""     # integers: the C macro of the largest accepted value


KEYS = (
    Key("mechanism", "mechanism", False, "", lambda e: e.mechanism, "the mechanism the program was built for"),
    Key("rate_hz", "real", False, "rate_hz", lambda e: e.rate_hz, "control rate, Hz (--rate overrides)"),
    Key("duration_s", "real", False, "duration_s", lambda e: e.duration_s, "run length, s (--duration overrides)"),
    Key("q0", "real", True, "q0", lambda e: e.q0, "initial q, rad"),
    Key("qdot0", "real", True, "qdot0", lambda e: e.qdot0, "initial qdot, rad/s"),
    Key("law", "law", False, "ccfg.law", lambda e: e.law, "control law"),
    Key("velocity", "velocity", False, "ccfg.velocity", lambda e: e.velocity, "velocity estimate"),
    Key("filter_cutoff_hz", "real", False, "ccfg.filter_cutoff_hz", lambda e: e.filter_cutoff_hz,
        "velocity filter cutoff, Hz"),
    Key("encoder_counts", "integer", False, "ccfg.encoder_counts", lambda e: e.encoder_counts,
        "encoder counts per revolution; 0 = ideal", "LONG_MAX"),
    Key("goal", "real", True, "ccfg.goal", lambda e: e.goal, "q_d, rad"),
    Key("kp", "real", True, "ccfg.kp", lambda e: e.kp, "N m/rad"),
    Key("kv", "real", True, "ccfg.kv", lambda e: e.kv, "N m s/rad"),
    Key("coulomb_feedforward", "real", True, "ccfg.coulomb_feedforward", lambda e: e.coulomb_feedforward, "N m"),
    Key("torque_limit", "real", True, "ccfg.torque_limit", lambda e: e.torque_limit, "N m; inf for none"),
    Key("region_min", "real", True, "ccfg.region_min", lambda e: [lo for lo, _ in e.safety.region],
        "safe region, rad; -inf for none"),
    Key("region_max", "real", True, "ccfg.region_max", lambda e: [hi for _, hi in e.safety.region],
        "safe region, rad; inf for none"),
    Key("region_hysteresis", "real", False, "ccfg.region_hysteresis", lambda e: e.safety.region_hysteresis, "rad"),
    Key("safety_det_min", "real", False, "ccfg.safety_det_min", lambda e: e.safety.det_min,
        "|det psi_q'| below this: safe mode; 0 = off"),
    Key("det_hysteresis", "real", False, "ccfg.det_hysteresis", lambda e: e.safety.det_hysteresis, ""),
    Key("safe_action", "safe_action", False, "ccfg.safe_action", lambda e: e.safety.action, "action in safe mode"),
    Key("max_jitter_s", "real", False, "ccfg.max_jitter_s", lambda e: e.safety.max_jitter_s,
        "|dt - period| beyond this is a late sample, s (not rescaled by --rate)"),
    Key("watchdog_limit", "integer", False, "ccfg.watchdog_limit", lambda e: e.safety.watchdog_limit,
        "consecutive bad or late samples that trip the watchdog; 0 = off", "INT_MAX"),
    Key("step_s", "real", False, "step_s", lambda e: e.step_s,
        "RK4 step, s; the largest dividing the period is used when --rate changes it"),
    Key("viscous", "real", True, "pcfg.viscous", lambda e: e.friction.viscous, "N m s/rad"),
    Key("coulomb", "real", True, "pcfg.coulomb", lambda e: e.friction.coulomb, "N m"),
    Key("static_friction", "real", True, "pcfg.static_friction", lambda e: e.friction.static, "N m"),
    Key("stribeck_velocity", "real", False, "pcfg.stribeck_velocity", lambda e: e.friction.stribeck_velocity,
        "rad/s"),
    Key("smoothing_velocity", "real", False, "pcfg.smoothing_velocity", lambda e: e.friction.smoothing_velocity,
        "rad/s"),
)


def program_name(mechanism: str) -> str:
    """The program's file name for the mechanism called `mechanism`: <m>_rt_loop."""
    return PROGRAM.format(name=mechanism)


def source_name(mechanism: str) -> str:
    """The name of the program's generated C in generated/<m>/: <m>_rt_loop.c.txt."""
    return SOURCE.format(name=mechanism)
