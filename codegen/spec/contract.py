"""contract.py - the C contract's constants: status codes, laws, modes, limits, the batch entry points, and the
rt-loop program's contract (its file names, config keys and limits).

The generated headers and bindings are rendered from these, and the experiment
file is validated against them; they are data, with no code, but for the one
rule of what text may go into a generated file's comments (comment_text).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

# (suffix, value, meaning): the status codes every generated entry point returns.
STATUSES = (
    ("OK", 0, "success"),
    ("NONFINITE_INPUT", 1, "an input is NaN, infinite or beyond +-INPUT_LIMIT; outputs are zero"),
    ("NO_ASSEMBLY", 2, "the loop cannot be closed at q (outside the workspace); outputs are zero"),
    ("NEAR_SINGULAR", 3, "|det psi_q'| is below the singularity threshold; outputs are zero"),
    ("NONFINITE_RESULT", 4, "a result overflowed to a non-finite value; outputs are zero"),
    ("BAD_CONFIG", 5, "a configuration value is invalid; see the header's comments"),
    ("NULL_POINTER", 6, "a required pointer argument is NULL"),
    ("NOT_CONVERGED", 7, "the Newton solve of sigma did not converge, or left the assembly branch; outputs are zero"),
    ("LATE_SAMPLE", 8, "the sample interval missed the period by more than the jitter bound; u is the law's"),
    ("SAFE_OUTSIDE_REGION", 9, "safe mode: q is outside the safe region; u is the safe action"),
    ("SAFE_NEAR_SINGULAR", 10, "safe mode: |det psi_q'| is below the safety threshold; u is the safe action"),
    ("SAFE_WATCHDOG", 11, "safe mode: too many consecutive bad or late samples; u is the safe action"),
    ("WRONG_BRANCH", 12, "the generated assembly branch breaks the mechanism's assembly rule at q; outputs are zero"),
    ("SINGULAR_INERTIA", 13, "D is numerically singular (an LDL^T pivot below PIVOT_MIN of its diagonal); qddot is zero"),
)
# The status of a mechanism whose loops drop rows (SpatialLoop.rows): listed only in such a mechanism's files.
DROPPED_ROW = ("DROPPED_ROW", 14, "sigma solved the loops' kept rows, but a dropped row exceeds the Newton tolerance "
               "(another branch of the kept equations); outputs are zero")
# The smallest LDL^T pivot of D, relative to its diagonal entry, that forward dynamics accepts: about
# 1/cond(D); below it qddot has lost more than ~1e-4 of its relative accuracy in double (eps 2.2e-16) and
# is meaningless in float (eps 1.2e-7), where the floor is set correspondingly higher.
PIVOT_MIN = {"double": 1e-12, "float": 1e-4}
# A spherical joint's chart (intrinsic Euler angles, codegen/spec/mechanism_spatial.py) is refused as NEAR_SINGULAR
# where |cos q2| of its middle angle is below this (gimbal lock): the chart's D has pivots ~ cos^2 q2 relative to
# its diagonal, so this is sqrt(PIVOT_MIN), the point where forward dynamics would refuse D anyway.
GIMBAL_COS_MIN = {"double": 1e-6, "float": 1e-2}
SAFE_ACTIONS = (("ZERO_TORQUE", 0, "zero_torque"), ("DAMPING", 1, "damping"))
INPUT_LIMIT = 1e6    # rad, m, s or N m: a larger input is refused as invalid
DT_MIN = 1e-9        # s: shorter sample intervals are refused (keeps a differenced velocity finite)
DEFAULT_REGION_HYSTERESIS_DEG = 1.0
DEFAULT_WATCHDOG_LIMIT = 10          # consecutive bad or late samples before the safe mode
LAWS = (("PD_SIMPLE_GRAVITY", 0, "pd_simple_gravity"), ("PD_FULL_GRAVITY", 1, "pd_full_gravity"))
# The law of a mechanism with [[actuator]] tables only, after LAWS (every other mechanism's C has only LAWS): the
# actuators' ctrl held constant, the plant applying B(q) f(ctrl, L, Ldot) at each of its RK4 stages.
ACTUATOR_LAWS = (("OPEN_LOOP", 2, "open_loop"),)
VELOCITY_MODES = (("EXACT", 0, "exact"), ("FILTERED", 1, "filtered"))
# The batch entry points: (function, inputs, outputs), each array row-major per point.
BatchTable = tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...]
BATCHES: BatchTable = (
    ("sigma", ("q",), ("qp",)),
    ("sigma_from", ("q", "guess"), ("qp", "residual")),
    ("model", ("q", "qdot"), ("qp", "D", "Cqdot", "g")),
    ("coriolis", ("q", "qdot"), ("C",)),
    ("gravity", ("q",), ("g",)),
    ("potential", ("q",), ("V",)),
    ("det", ("q",), ("det",)),
    ("forward_dynamics", ("q", "qdot", "u"), ("qddot",)),
    ("inverse_dynamics", ("q", "qdot", "qddot"), ("u",)),
    ("regressor", ("q", "qdot", "qddot"), ("Y",)),
)
# The batch entry points of a mechanism with [[actuator]] tables, after BATCHES (one without has none): B(q)
# and the actuators' lengths, tau = B f, and the force law f(ctrl, L, Ldot).
ACTUATOR_BATCHES: BatchTable = (
    ("actuation", ("q",), ("B", "L")),
    ("actuator_tau", ("q", "f"), ("tau",)),
    ("actuator_force", ("ctrl", "L", "Ldot"), ("f",)),
)
# The batch of a mechanism with a spring or damper only (every other mechanism's C has no such entry point,
# so its interface, and BINDING_API, stay as they were).
PASSIVE_BATCHES = (("passive", ("q", "qdot"), ("passive",)),)
# A float build's Newton tolerance is at least NEWTON_FLOAT_ULPS float epsilons times the sum of the
# link lengths (m): the residual of a loop whose terms are that large cannot be evaluated more finely.
FLT_EPSILON = 2.0 ** -23
NEWTON_FLOAT_ULPS = 16
MAX_SUBSTEPS = 100000   # plant substeps per control period: bounds the integration loop
# The Newton solve of sigma follows a path (docs/mechanisms.md#the-newton-continuation) and checks every step:
# the corrector's first step (the predictor, rho dq to first order) is at most CONTINUATION_STEP_MAX (rad; m
# per metre of the mechanism's size for a prismatic coordinate): a fold or another branch within reach of a
# Newton step is then within a quarter radian, where a rotation is still nearly linear (1 - cos 0.25 = 3 %).
# Its first correction is at most CONTINUATION_THETA_FIRST of the predictor: the affine-covariant
# Newton-Kantorovich bound (Deuflhard, Newton Methods for Nonlinear Problems, 2004, sec. 2.1 and 5.1), with
# theta = omega |dx_0| / 2 <= 1/4, gives convergence to the one solution within 2 |dx_0| of the step's start,
# so the step lands on the path's own point, not on a branch a gap away. Each later correction is at most
# CONTINUATION_THETA_NEXT of the one before (Newton's monitor of contraction); with them quadratic
# convergence from the largest accepted predictor reaches rounding in 6 iterations, so a step that needs more
# than CORRECTOR_ITERATIONS (two spare for rounding) is halved as well.
CONTINUATION_STEP_MAX = 0.25
CONTINUATION_THETA_FIRST = 0.25
CONTINUATION_THETA_NEXT = 0.5
CORRECTOR_ITERATIONS = 8
# Steps tried (accepted or refused) per path, at most, in units of continuation_steps: a cold start may take 8
# times the nominal steps (each refusal halves the step, easy steps double it back), a warm one from the guess
# 1 (then the cold start runs). These bound the work at compile time: (8 + 1) x continuation_steps x
# (CORRECTOR_ITERATIONS + 1) Newton-step evaluations.
COLD_BUDGET_STEPS = 8
WARM_BUDGET_STEPS = 1
# The interface a generated <m>_binding.py is written against (codegen.runtime.ctypes_binding checks it).
BINDING_API = 2


def comment_text(text: str) -> str:
    """Text safe inside a C block comment and a Python comment: printable ASCII, no comment terminator."""
    clean = "".join(c if " " <= c <= "~" else "_" for c in text)
    clean = clean.replace("*/", "*_").replace("/*", "_*")
    while "??" in clean:          # no trigraphs (??/ would splice the next line into the comment)
        clean = clean.replace("??", "?_")
    return clean


# ---- the rt-loop program's contract ----
# The program `<m>_rt_loop` stands in for the dSPACE board (see runtime/rt_loop.py).
# It reads the experiment from a plain text file, one `key v1 v2 ...` a line, that
# runtime.rtloop.export_config writes from an experiment TOML; `KEYS` below is the
# one list both the exporter and the program's parser (templates/rt_loop.c.j2,
# through emit/template_context.py) follow. Data only: nothing here computes.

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
    # of a spec.experiment.Experiment (Any: experiment imports this module, so no import back)
    value: Callable[[Any], KeyValue]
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
