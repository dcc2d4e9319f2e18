"""rtloop.py - `ccgen rt-loop`: the controller against the plant simulator in real time, as a POSIX program.

The program `build/<m>_rt_loop` stands in for the dSPACE board: it runs the
generated controller against the generated plant at a fixed rate, paced by
clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) on an absolute schedule, under
SCHED_FIFO with mlockall where the system permits (and says so where it does
not). It logs the wake-up jitter and the execution time of every step, counts
deadline misses, and prints their statistics at the end.

It reads the experiment from a plain text file, one `key v1 v2 ...` a line,
that `export_config` writes from an experiment TOML; `KEYS` below is the one
list both the exporter and the template's parser follow.
"""
from __future__ import annotations

import argparse
import hashlib
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from codegen import __version__
from codegen.spec import experiment as experiment_mod
from codegen.runtime.compile import CFLAGS, c_sources, compiler
from codegen.emit.template_context import Options, comment_text, context
from codegen.spec.errors import BuildError, SpecError, shown
from codegen.spec.experiment import Experiment
from codegen.spec.mechanism import Mechanism
from codegen.files.locks import folder_lock
from codegen.files.outputs import check_output, check_output_dir, write_file

TEMPLATE = "rt_loop.c.j2"
POSIX = ["-D_POSIX_C_SOURCE=200809L"]   # clock_nanosleep, sched_setscheduler, mlockall under -std=c99
RT_PRIORITY = 80             # SCHED_FIFO priority asked for (clamped to the system's range)
MAX_STEPS = 10_000_000       # steps per run, at most: bounds the log arrays (3 x 8 bytes a step)
MIN_RATE_HZ = 1.0            # --rate below this is refused
MAX_RATE_HZ = 100_000.0      # --rate beyond this is refused (a period under 10 us)
SUBSTEP_SLACK = 1e-6         # period / step_s within this above a whole number counts as that number
LINE_MAX = 512               # characters per config line, newline included
MAX_LINES = 10_000           # lines per config file
MAX_TOKENS = 64              # a key and its values, per line
STACK_PREFAULT = 64 * 1024   # bytes of stack touched before the loop


@dataclass(frozen=True)
class Key:
    """One line of the exported config: its key, how the program reads it, where it goes."""

    key: str
    kind: str           # "mechanism", "real", "integer", or a choice: "law", "velocity", "safe_action"
    vector: bool        # n values (one per coordinate) rather than one
    field: str          # the member of the program's setup struct it fills
    value: Callable[[Experiment], Any]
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


def program_name(mech: Mechanism) -> str:
    """The program's file name: <m>_rt_loop."""
    return f"{mech.name}_rt_loop"


def _format(key: Key, value: Any) -> str:
    if key.kind == "real":
        return repr(float(value))           # round-trips through strtod; inf and -inf included
    if key.kind == "integer":
        return str(int(value))
    return str(value)


def export_config(exp: Experiment) -> str:
    """The experiment as the program's config text: `key v1 v2 ...` a line, SI units (rad, s, N m)."""
    lines = [
        f"# {comment_text(f'Generated by ccgen {__version__} from experiment {exp.source!r}; do not edit.')}",
        f"# The experiment for {program_name(exp.mech)} --config: a key, then its value(s); '#' starts a comment.",
    ]
    for key in KEYS:
        values = key.value(exp)
        text = " ".join(_format(key, v) for v in values) if key.vector else _format(key, values)
        lines.append(f"{key.key} {text}" + (f"    # {key.doc}" if key.doc else ""))
    return "\n".join(lines) + "\n"


def _c_string(text: str) -> str:
    """A C string literal of printable ASCII text."""
    clean = "".join(c if " " <= c <= "~" else "?" for c in text)
    return '"' + clean.replace("\\", "\\\\").replace('"', '\\"').replace("?", "\\?") + '"'


def _rt_context(ctx: dict[str, Any], mech: Mechanism) -> dict[str, Any]:
    """The keys rt_loop.c.j2 adds to the standard context; every value pre-formatted."""
    choices = {"law": ctx["laws"], "velocity": ctx["velocity_modes"], "safe_action": ctx["safe_actions"]}
    return {
        "rt_program": program_name(mech),
        "rt_keys": [{"key": k.key, "kind": k.kind, "vector": k.vector, "field": k.field, "limit": k.limit,
                     "index": i, "choice_count": len(choices.get(k.kind, ()))} for i, k in enumerate(KEYS)],
        "rt_n_keys": len(KEYS),
        "rt_choices": [{"kind": kind, "entries": [{"key": it["key"], "name": it["name"]} for it in items],
                        "count": len(items)} for kind, items in choices.items()],
        "rt_priority": RT_PRIORITY,
        "rt_max_steps": MAX_STEPS,
        "rt_min_rate": repr(MIN_RATE_HZ),
        "rt_max_rate": repr(MAX_RATE_HZ),
        "rt_substep_slack": repr(SUBSTEP_SLACK),
        "rt_deg_per_rad": repr(math.degrees(1.0)),
        "rt_statuses": [{"name": s["name"], "suffix": s["suffix"], "text": _c_string(s["doc"])}
                        for s in ctx["statuses"]],
        "rt_line_max": LINE_MAX,
        "rt_max_lines": MAX_LINES,
        "rt_max_tokens": MAX_TOKENS,
        "rt_stack_prefault": STACK_PREFAULT,
        "rt_n_statuses": len(ctx["statuses"]),
    }


def render(mech: Mechanism) -> str:
    """The program's C text for `mech`; the same bytes on every run."""
    from codegen.analysis.symbolic import derive
    from codegen.emit.render import environment

    d = derive(mech)
    ctx = context(mech, d.registry, d.sig, Options())
    ctx.update(_rt_context(ctx, mech))
    return environment().get_template(TEMPLATE).render(ctx)


def _generated_dir(mech: Mechanism) -> Path:
    """generated/<m>, checked current (a user's mechanism is generated first, as `ccgen simulate` does)."""
    from codegen import pipeline

    with folder_lock(pipeline.work_roots(mech)[1]):
        return pipeline.ensure_generated(mech) / mech.name


def _write_if_changed(path: Path, text: str) -> None:
    """Write `path` atomically unless it already holds `text` (its modification time is then kept)."""
    if path.is_file() and path.read_text(encoding="utf-8") == text:
        return
    write_file(path, text)


def build(mech: Mechanism, out_dir: Path | str | None = None) -> Path:
    """Render out_dir/<m>_rt_loop.c and compile it with generated/<m>/*.c into out_dir/<m>_rt_loop.

    out_dir defaults to the mechanism's build directory (the project's build/ for
    a built-in). Skipped when an identical build is there already; the program
    is linked under a temporary name and renamed into place.
    """
    from codegen import pipeline

    out_dir = Path(out_dir) if out_dir is not None else pipeline.work_roots(mech)[1]
    src_dir = _generated_dir(mech)
    srcs = c_sources(src_dir)
    if not srcs:
        raise BuildError(f"{src_dir}: no generated C sources (run `ccgen generate`)")
    text = render(mech)
    name = program_name(mech)
    c_path, exe, stamp = out_dir / f"{name}.c", out_dir / name, out_dir / f"{name}.sha256"
    _write_if_changed(c_path, text)
    cmd_base = [*compiler(), *CFLAGS, *POSIX, f"-I{src_dir}"]
    h = hashlib.sha256("\0".join(cmd_base).encode() + b"\0" + text.encode())
    for p in sorted(src_dir.iterdir()):
        if p.suffix in (".c", ".h", ".inc"):
            h.update(p.name.encode() + b"\0" + p.read_bytes())
    if exe.is_file() and stamp.is_file() and stamp.read_text() == h.hexdigest():
        return exe
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", dir=out_dir)
    os.close(fd)
    cmd = [*cmd_base, "-o", tmp, str(c_path), *[str(s) for s in srcs], "-lm"]
    try:
        run = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        os.unlink(tmp)
        raise BuildError(f"cannot run the C compiler {cmd[0]!r}: {exc}") from None
    if run.returncode != 0 or run.stderr.strip():
        os.unlink(tmp)
        raise BuildError(f"compiling {c_path} failed:\n{run.stderr.strip()}")
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)
    os.replace(tmp, exe)
    write_file(stamp, h.hexdigest(), "--build-dir")
    return exe


# ---- the command ---------------------------------------------------------------

def _say(msg: str) -> None:
    print(shown(msg), file=sys.stderr, flush=True)


def cmd_rt_loop(args: argparse.Namespace) -> int:
    """Export the config, build the program, run it with its output streamed; its exit status 2 is a SpecError."""
    from codegen import pipeline

    if args.build_dir:
        check_output_dir(args.build_dir, "--build-dir")
    if args.log:       # written by the program itself, directly (fopen "w": a symlink is followed, no node replaced)
        check_output([("--log", args.log)], [("--experiment", args.experiment)])
    exp = experiment_mod.load(args.experiment)
    out_dir = Path(args.build_dir) if args.build_dir else pipeline.work_roots(exp.mech)[1]
    name = program_name(exp.mech)
    cfg = out_dir / f"{name}.cfg"
    check_output([("--log", args.log)], [("config", cfg)])
    _write_if_changed(cfg, export_config(exp))
    exe = build(exp.mech, out_dir)
    if args.build_only:
        _say(f"rt-loop: built {exe}; run it with: {exe} --config {cfg}")
        return 0
    cmd = [str(exe), "--config", str(cfg)]
    if args.rate is not None:
        cmd += ["--rate", repr(args.rate)]
    if args.duration is not None:
        cmd += ["--duration", repr(args.duration)]
    if args.log:
        cmd += ["--log", str(args.log)]
    sys.stdout.flush()
    try:
        rc = subprocess.run(cmd).returncode     # stdout and stderr inherited: the output streams through
    except OSError as exc:
        raise BuildError(f"cannot run {exe}: {exc}") from None
    if rc == 2:
        raise SpecError(f"{name} refused its options or configuration (exit status 2; its message is above)")
    if rc != 0:
        _say(f"rt-loop: {name} failed (exit status {rc})")
        return 1
    return 0


def add_parser(sub: Any) -> None:
    """Register `ccgen rt-loop` on the subcommands `sub`."""
    r = sub.add_parser("rt-loop", help="run the controller against the plant in real time (a POSIX program)",
                       description="Build build/<m>_rt_loop from the experiment's mechanism and run it: the "
                                   "controller against the plant simulator, paced by clock_nanosleep, with "
                                   "SCHED_FIFO and mlockall where permitted; prints jitter, execution time "
                                   "and deadline-miss statistics.")
    r.add_argument("--experiment", required=True, metavar="FILE.toml")
    r.add_argument("--rate", type=float, metavar="HZ", help="control rate (default: the experiment's rate_hz)")
    r.add_argument("--duration", type=float, metavar="S", help="run length (default: the experiment's duration_s)")
    r.add_argument("--log", metavar="OUT.csv", help="also write each step's jitter, execution time, dt and status")
    r.add_argument("--build-dir", metavar="DIR", help="where the program and its config go (default: build)")
    r.add_argument("--build-only", action="store_true", help="export the config and build; do not run")
    r.set_defaults(func=cmd_rt_loop)


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m codegen.runtime.rtloop rt-loop ...`: the command on its own, with the ccgen exit statuses."""
    ap = argparse.ArgumentParser(prog="ccgen")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_parser(sub)
    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except SpecError as exc:
        _say(f"ccgen {args.command}: error: {exc}")
        return 2
    except BuildError as exc:
        print(shown(f"ccgen {args.command}: build failed: {exc}", lines=True), file=sys.stderr, flush=True)
        return 1
    except KeyboardInterrupt:
        _say(f"ccgen {args.command}: interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
