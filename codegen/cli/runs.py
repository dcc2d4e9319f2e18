"""runs.py - `ccgen simulate`, `ccgen plot`, `ccgen rt-loop` and `ccgen animate`: an experiment run, drawn, moved."""
from __future__ import annotations

import argparse
import io
import math
import sys
from pathlib import Path
from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

from codegen.cli.common import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, say, sigterm_as_interrupt, warner
from codegen.files import destinations
from codegen.files.table import column_blocks
from codegen.files.table import header as csv_header
from codegen.spec import experiment as experiment_mod
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError, shown

if TYPE_CHECKING:
    from codegen.cli.common import Subparsers
    from codegen.runtime.ctypes_binding import Library
    from codegen.runtime.trajectory import PlotView
    from codegen.spec.mechanism import Mechanism


# ---- simulate / plot ---------------------------------------------------------

def cmd_simulate(args: argparse.Namespace) -> int:
    """Run in chunks, each chunk's rows appended to a temporary file renamed into place at the end."""
    from codegen.runtime import trajectory
    from codegen.pipeline import library_for
    from codegen.runtime.simulate import chunks, start

    exp = experiment_mod.load(args.experiment)     # every file it reads is an input: itself, its mechanism
    destinations.check_output([("--output", args.output), ("--plot", args.plot)], exp.inputs)
    if args.plot:
        destinations.image_format(args.plot, "--plot")
    lib = library_for(exp.mech, progress=say)
    run = start(exp, lib)    # checks q0 and the goal against the model first
    n = len(exp.mech.independent)
    out = Path(args.output)
    trajectory.check_space(out, exp.n_samples, n, exp.rate_hz)
    view = trajectory.PlotView(exp.n_samples) if args.plot else None
    nonzero = 0

    def blocks() -> Iterator[str]:
        nonlocal nonzero
        for log, status in chunks(run):
            nonzero += int(np.count_nonzero(status))
            if view is not None:
                view.add(log)
            yield from trajectory.text_blocks(log, status)

    with sigterm_as_interrupt():
        trajectory.write_streamed(out, trajectory.header_line(n), blocks())
    if view is not None:
        if view.decimated:
            say(f"simulate: the plot draws the run's {run.rows} samples as the min/max envelope of spans of "
                f"{view.stride}")
        _plot({exp.source: view.columns(n)}, Path(args.plot), exp.goal, "--plot", exp.mech, lib,
              {exp.source: view.states(n)})
    last_t = (run.rows - 1) / exp.rate_hz
    if run.status:
        say(f"simulate: the run stopped at t = {last_t:.4f} s of {exp.duration_s} s: "
            f"{sys.modules[type(lib).__module__].status_text(run.status)}; {run.rows} rows written")
        return EXIT_FAILED
    if nonzero:
        say(f"simulate: {nonzero} samples returned a non-zero controller status (see the status column)")
    return EXIT_OK


def _read_traj(path: Path) -> tuple[PlotView, int]:
    """A trajectory CSV (t, q1..qn, qd1..qdn, u1..un, ...): its PlotView (columns and states) and n."""
    from codegen.runtime.trajectory import PlotView, header

    if not path.is_file():
        raise SpecError(f"{shown(path)}: no such trajectory file")
    head = csv_header(path)
    n = 0
    while f"q{n + 1}" in head:
        n += 1
    if n == 0:
        raise SpecError(f"{shown(path)}: missing column(s) q1; expected t,q1..qn,qd1..qdn,u1..un")
    with open(path, "rb") as f:     # rows, to size the view: a long trajectory is read into its envelope
        lines = sum(block.count(b"\n") for block in iter(lambda: f.read(1 << 20), b""))
    view = PlotView(max(lines - 1, 1))
    for block in column_blocks(path, header(n)[:-1], ("status",), warner("plot")):
        view.add(block)
    return view, n


def _plot(runs: dict[str, dict[str, np.ndarray]], out: Path, goal: tuple[float, ...] | None = None,
          what: str = "--output", mech: Mechanism | None = None, lib: Library | None = None,
          states: dict[str, np.ndarray] | None = None) -> None:
    """Figure 8 of `runs` drawn in memory, then written to `out` by destinations.write_file (format from its name).

    With the mechanism: prismatic coordinates in m, and when its file has `outputs`, their path along each
    run's `states` (q rows) beside the joints, the goal's pose marked.
    """
    from codegen.figures.plot import figure8, output_paths
    from codegen.spec.mechanism import prismatic_joints

    prismatic = prismatic_joints(mech) if mech is not None else ()
    goal_drawn = None if goal is None else tuple(g if i + 1 in prismatic else math.degrees(g)
                                                 for i, g in enumerate(goal))
    paths, marks = None, None
    if mech is not None and mech.outputs and states:
        assert lib is not None, "a mechanism with outputs is drawn with its library"
        paths = {label: output_paths(mech, lib, q) for label, q in states.items()}
        if goal is not None:
            marks = {f"goal ({name})": xyz[0] for name, xyz in output_paths(mech, lib, np.array([goal])).items()}
    buf = io.BytesIO()
    figure8(runs, buf, goal_drawn, prismatic=prismatic, fmt=destinations.image_format(out, what), paths=paths,
            dim=mech.dimension if mech is not None else 2, marks=marks)
    destinations.write_file(out, buf.getvalue(), what)


def cmd_plot(args: argparse.Namespace) -> int:
    mech = mechanism_mod.load(args.mechanism) if args.mechanism else None
    inputs = [("trajectory", args.trajectory)] + [("--overlay", p) for p in args.overlay]
    destinations.check_output([("--output", args.output)], inputs + list(mech.inputs if mech else ()))
    destinations.image_format(args.output, "--output")
    views = {Path(p).stem: _read_traj(Path(p)) for p in [args.trajectory, *args.overlay]}
    lib = None
    if mech is not None:
        from codegen.pipeline import library_for
        n = len(mech.independent)
        for (_, k), p in zip(views.values(), [args.trajectory, *args.overlay]):
            if k != n:
                raise SpecError(f"{shown(p)}: {k} coordinates (q1..q{k}), but {mech.name} has {n}")
        lib = library_for(mech, progress=say) if mech.outputs else None
    runs = {label: view.columns(k) for label, (view, k) in views.items()}
    _plot(runs, Path(args.output), mech=mech, lib=lib,
          states={label: view.states(k) for label, (view, k) in views.items()})
    say(f"wrote {shown(args.output)}")
    return EXIT_OK


# ---- rt-loop -------------------------------------------------------------------

def cmd_rt_loop(args: argparse.Namespace) -> int:
    """Export the config, build the program, run it with its output streamed; its exit status 2 is a SpecError."""
    from codegen.pipeline import rt_loop_for, work_roots
    from codegen.runtime import rt_loop as rtloop

    if args.build_dir:
        destinations.check_output_dir(args.build_dir, "--build-dir")
    exp = experiment_mod.load(args.experiment)
    out_dir = Path(args.build_dir) if args.build_dir else work_roots(exp.mech)[1]
    name = rtloop.program_name(exp.mech.name)
    cfg = out_dir / f"{name}.cfg"
    # --log is written by the program itself, directly (fopen "w": a symlink is followed, no node replaced)
    destinations.check_output([("--log", args.log), ("config", cfg)], exp.inputs)
    rtloop.write_config(exp, cfg)
    exe = rt_loop_for(exp.mech, out_dir)
    if args.build_only:
        say(f"rt-loop: built {exe}; run it with: {exe} --config {cfg}")
        return EXIT_OK
    rc = rtloop.run(exe, cfg, args.rate, args.duration, Path(args.log) if args.log else None)
    if rc == EXIT_BAD_INPUT:
        raise SpecError(f"{name} refused its options or configuration (exit status 2; its message is above)")
    if rc != 0:
        say(f"rt-loop: {name} failed (exit status {rc})")
        return EXIT_FAILED
    return EXIT_OK


# ---- animate -------------------------------------------------------------------

def _goal(args: argparse.Namespace, mech: Mechanism) -> tuple[float, ...] | None:
    """The goal pose from --experiment, --goal (SI) or --goal-deg; None without any."""
    given = [o for o, v in (("--experiment", args.experiment), ("--goal", args.goal), ("--goal-deg", args.goal_deg))
             if v is not None]
    if len(given) > 1:
        raise SpecError(f"give one of {', '.join(given)}: each sets the goal pose")
    if args.experiment is not None:
        exp = experiment_mod.load(args.experiment)
        if exp.mech.name != mech.name:
            raise SpecError(f"--experiment {shown(args.experiment)}: its mechanism is {exp.mech.name}, "
                            f"the trajectory's (--mechanism) is {mech.name}")
        return exp.goal
    text = args.goal if args.goal is not None else args.goal_deg
    if text is None:
        return None
    opt = "--goal" if args.goal is not None else "--goal-deg"
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise SpecError(f"{opt} {shown(text)}: expected {len(mech.independent)} comma-separated numbers") from None
    if len(vals) != len(mech.independent) or not all(map(math.isfinite, vals)):
        raise SpecError(f"{opt} {shown(text)}: expected {len(mech.independent)} finite numbers "
                        f"({', '.join(mech.independent)})")
    if opt == "--goal":
        return vals
    kinds = [mech.coordinate_kinds[mech.coordinates.index(c)] for c in mech.independent]
    if "prismatic" in kinds:
        raise SpecError(f"--goal-deg: {mech.name} has travels (m) among its coordinates; give --goal in SI units")
    return tuple(math.radians(x) for x in vals)


def cmd_animate(args: argparse.Namespace) -> int:
    from codegen.figures import animate
    from codegen.pipeline import library_for

    mech = mechanism_mod.load(args.mechanism)     # every file it reads is an input: the experiment's too
    exp_inputs = experiment_mod.load(args.experiment).inputs if args.experiment is not None else ()
    destinations.check_output([("--output", args.output)], [("trajectory", args.trajectory), *mech.inputs,
                                                            *exp_inputs])
    suffix = animate.check_format(args.output)
    if not (math.isfinite(args.fps) and 0.1 <= args.fps <= 100.0):
        raise SpecError(f"--fps {args.fps!r}: expected 0.1 to 100 frames per second")
    if args.every is not None and args.every < 1:
        raise SpecError(f"--every {args.every}: expected a whole number of samples, 1 or more")
    goal = _goal(args, mech)
    t, q = animate.read_trajectory(Path(args.trajectory), mech, warn=warner("animate"))
    every = args.every or animate.default_every(t, args.fps)
    frames = len(animate.frame_rows(len(t), every))
    if suffix == ".gif" and frames > animate.MAX_GIF_FRAMES:
        need = math.ceil(len(t) / animate.MAX_GIF_FRAMES)
        raise SpecError(f"--output {shown(args.output)}: {frames} frames; a GIF holds at most "
                        f"{animate.MAX_GIF_FRAMES} (Pillow keeps every frame in memory): use --every {need} or "
                        f"more, or an .mp4")
    lib = library_for(mech, progress=say)
    say(f"animate: {mech.name}, {len(t)} samples, every {every}: {frames} frames at {args.fps:g} fps")
    data = animate.animation_bytes(mech, lib, t, q, suffix, every=every, fps=args.fps, goal=goal, progress=say,
                                   title=f"{mech.name}: {Path(args.trajectory).name}")
    destinations.write_file(Path(args.output), data, "--output")
    say(f"wrote {shown(args.output)} ({len(data) / 1e3:.0f} kB)")
    return EXIT_OK


# ---- the parsers ---------------------------------------------------------------

def add_simulate(sub: Subparsers) -> None:
    s = sub.add_parser("simulate", help="run an experiment: controller and plant in closed loop")
    s.add_argument("--experiment", required=True, metavar="FILE.toml")
    s.add_argument("--output", required=True, metavar="OUT.csv", help="columns t,q1..qn,qd1..qdn,u1..un,status")
    s.add_argument("--plot", metavar="FIG.png",
                   help="also draw Figure 8 (and, for a mechanism with outputs, their path)")
    s.set_defaults(func=cmd_simulate)


def add_plot(sub: Subparsers) -> None:
    p = sub.add_parser("plot", help="draw the six panels of the paper's Figure 8 from a trajectory CSV")
    p.add_argument("trajectory", metavar="TRAJ.csv")
    p.add_argument("--overlay", action="append", default=[], metavar="TRAJ2.csv", help="another run to overlay")
    p.add_argument("--output", required=True, metavar="FIG.png")
    p.add_argument("--mechanism", metavar="NAME|FILE.toml",
                   help="the runs' mechanism: prismatic coordinates drawn in m, and its outputs' path beside")
    p.set_defaults(func=cmd_plot)


def add_rt_loop(sub: Subparsers) -> None:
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


def add_animate(sub: Subparsers) -> None:
    from codegen.figures.animate import FPS

    p = sub.add_parser("animate", help="the mechanism moving along a trajectory CSV, as a GIF or an MP4",
                       description="Draw the mechanism at the logged samples of a `ccgen simulate` CSV (2D for a "
                                   "planar mechanism, 3D for a spatial one): links as segments between their "
                                   "joints, the end effector in magenta, the goal pose as a faint ghost, the time "
                                   "and the coordinates in a corner.")
    p.add_argument("trajectory", metavar="TRAJ.csv")
    p.add_argument("--mechanism", required=True, metavar="NAME|FILE.toml", help="the trajectory's mechanism")
    p.add_argument("--output", required=True, metavar="RUN.gif|RUN.mp4", help="GIF by Pillow; MP4 needs ffmpeg")
    p.add_argument("--fps", type=float, default=FPS, help=f"frames per second (default {FPS})")
    p.add_argument("--every", type=int, metavar="K",
                   help="draw every K-th sample, and the last (default: real time, the samples 1/fps apart)")
    p.add_argument("--experiment", metavar="FILE.toml|NAME", help="draw this experiment's goal as a ghost")
    p.add_argument("--goal", metavar="Q1,Q2,...", help="the goal pose to draw, SI units (rad, m)")
    p.add_argument("--goal-deg", metavar="Q1,Q2,...", help="the goal pose to draw, degrees")
    p.set_defaults(func=cmd_animate)
