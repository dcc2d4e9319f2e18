"""cli.py - the `ccgen` command line: parse, call the stage, report; exit 0, 1 on a failed run, 2 on bad input."""
from __future__ import annotations

import argparse
import csv
import difflib
import io
import math
import signal
import sys
import time
from collections.abc import Sequence
from typing import Any
from pathlib import Path

import numpy as np

from codegen import __version__
from codegen.spec import experiment as experiment_mod
from codegen.spec import mechanism as mechanism_mod
from codegen.files import destinations
from codegen.spec.errors import BuildError, SpecError, shown
from codegen.files.table import header as csv_header
from codegen.files.table import column_blocks, read_columns

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _say(msg: str, lines: bool = False) -> None:
    """One message on stderr, every control character escaped (newlines kept only with `lines`)."""
    print(shown(msg, lines=lines), file=sys.stderr, flush=True)


def _atomic_write(path: Path, write, what: str = "--output") -> None:
    """Write `path` from `write(stream)` (a text stream), by outputs.open_output's rules."""
    with destinations.open_output(path, what) as f:
        write(f)


def _fmt(x: float) -> str:
    return repr(float(x))


# ---- generate / build ------------------------------------------------------

def cmd_generate(args: argparse.Namespace) -> int:
    from codegen.emit.generate import generate, tree
    from codegen.spec.mechanism import Options

    specs = args.mechanism or mechanism_mod.builtin_names()
    out_root = Path(args.output_dir)
    if not args.check:
        destinations.check_output_dir(out_root, "--output-dir")
    stale = 0
    for spec in specs:
        mech = mechanism_mod.load(spec)
        options = Options(assembly=args.assembly, real=args.real)
        progress = None if args.quiet else (lambda line, m=mech.name: _say(f"  {m}: {line}"))
        t0 = time.perf_counter()
        if args.check:
            stale += _check(mech.name, tree(mech, options, progress), out_root / mech.name)
            continue
        changed = generate(mech, options, out_root, progress)
        if not args.quiet:
            what = ", ".join(changed) if changed else "unchanged"
            _say(f"generated {shown(out_root / mech.name)} in {time.perf_counter() - t0:.2f} s ({what})")
    return EXIT_FAILED if stale else EXIT_OK


def _check(name: str, files: dict[str, str], committed: Path) -> int:
    """Print a unified diff of what generation would change; 1 if anything would."""
    old = {p.name: p.read_text(encoding="utf-8") for p in committed.iterdir() if p.is_file()} \
        if committed.is_dir() else {}
    stale = 0
    for fname in sorted(set(old) | set(files)):
        a, b = old.get(fname, ""), files.get(fname, "")
        if a != b:
            stale = 1
            sys.stdout.writelines(difflib.unified_diff(
                a.splitlines(keepends=True), b.splitlines(keepends=True),
                f"committed/{name}/{fname}", f"regenerated/{name}/{fname}"))
    _say(f"check-generated: {name}: {'STALE (run `make generate`)' if stale else 'current'}")
    return stale


def cmd_build(args: argparse.Namespace) -> int:
    from codegen.runtime.compile import shared_library

    from codegen.files import resources

    # ./generated when there is one (a user's mechanisms), else the built-ins' committed code
    gen = Path(args.generated or ("generated" if Path("generated").is_dir() else resources.generated()))
    destinations.check_output_dir(args.build_dir, "--build-dir")
    if not gen.is_dir():
        raise SpecError(f"{shown(gen)}: no such generated tree (run `ccgen generate`)")
    names = args.mechanism or sorted(p.name for p in gen.iterdir() if p.is_dir() and p.name[0] not in "._")
    if not names:
        raise SpecError(f"{shown(gen)}: nothing generated to build (run `ccgen generate`)")
    for name in names:
        if not (gen / name).is_dir():
            raise SpecError(f"{shown(gen / name)}: no generated code for {name!r}")
        lib = shared_library(gen / name, Path(args.build_dir), name, force=args.force)
        _say(f"built {shown(lib)}")
    return EXIT_OK


# ---- eval ------------------------------------------------------------------

def _read_points(path: Path, cols: list[str], known: tuple[str, ...] = (), command: str = "") -> np.ndarray:
    """The columns `cols` of a CSV table (table.read_columns); unknown columns are listed in a warning."""
    return read_columns(path, cols, known, _warner(command))


def _warner(command: str):
    return (lambda m: _say(f"{command}: warning: {m}")) if command else None


def _qdd_columns(path: Path, n: int) -> list[str]:
    """The q̈ columns qdd1..qddn when the input has all of them, [] when it has none; SpecError naming the
    missing ones for a partial set (an unreadable file is left to the table reader's error)."""
    qddcols = [f"qdd{i + 1}" for i in range(n)]
    try:
        present = set(csv_header(path))
    except SpecError:
        return []
    have = [c for c in qddcols if c in present]
    if have and len(have) < n:
        missing = [c for c in qddcols if c not in present]
        raise SpecError(f"{shown(path)}: missing column(s) {', '.join(missing)}; inverse dynamics needs all "
                        f"of {','.join(qddcols)} ({', '.join(have)} given)")
    return qddcols if have else []


def cmd_eval(args: argparse.Namespace) -> int:
    from codegen.pipeline import library_for

    mech = mechanism_mod.load(args.mechanism)
    destinations.check_output([("--output", args.output)], [("--input", args.input), *mech.inputs])
    n = len(mech.independent)
    qcols = [f"q{i + 1}" for i in range(n)]
    qdcols = [f"qd{i + 1}" for i in range(n)]
    qddcols = _qdd_columns(Path(args.input), n) if Path(args.input).is_file() else []
    data = _read_points(Path(args.input), qcols + qdcols + qddcols, command="eval")
    options = mechanism_mod.Options(assembly=args.assembly)
    lib = library_for(mech, progress=_say, options=options)
    q, qd = np.ascontiguousarray(data[:, :n]), np.ascontiguousarray(data[:, n:2 * n])
    res = lib.model(q, qd)
    status, u = res["status"], None
    if qddcols:
        # the row's status is inverse dynamics' (the model's, or a refused q̈ or a non-finite u), and a
        # non-zero one comes with every output of the row zero
        u, status = lib.inverse_dynamics(q, qd, np.ascontiguousarray(data[:, 2 * n:]))
        bad_rows = status != 0
        for key in ("qp", "D", "Cqdot", "g"):
            res[key][bad_rows] = 0.0
    passive = [mech.coordinates.index(c) for c in mech.passive]
    header = qcols + qdcols + list(mech.passive_columns)
    header += [f"D{i + 1}{j + 1}" for i in range(n) for j in range(n)]
    header += [f"Cqd{i + 1}" for i in range(n)] + [f"g{i + 1}" for i in range(n)] + ["status"]
    header += [f"u{i + 1}" for i in range(n)] if qddcols else []
    # the file's `outputs` after the existing columns; a row whose model, inverse dynamics or outputs
    # failed has zeros in all of them
    poses = None
    if mech.outputs:
        poses, pose_status = lib.outputs(q)
        status = np.where(status != 0, status, pose_status)
        poses[status != 0] = 0.0
        header += list(mech.output_columns)

    def write(f) -> None:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for k in range(data.shape[0]):
            model = list(res["qp"][k, passive]) + list(res["D"][k].ravel()) + list(res["Cqdot"][k]) \
                + list(res["g"][k])
            vals = list(data[k, :2 * n]) + ([0.0] * len(model) if status[k] else model)
            tail = ([0.0] * n if status[k] else list(u[k])) if qddcols else []
            tail += list(poses[k]) if poses is not None else []
            w.writerow([_fmt(v) for v in vals] + [int(status[k])] + [_fmt(v) for v in tail])

    _atomic_write(Path(args.output), write)
    what = " with inverse dynamics" if qddcols else ""
    _say(f"eval: {mech.name}, assembly mode {options.assembly}: {data.shape[0]} points{what} -> {shown(args.output)}")
    bad = int(np.count_nonzero(status))
    if bad:
        _say(f"eval: {bad} of {data.shape[0]} points returned a non-zero status (see the status column)")
    return EXIT_OK


# ---- simulate / plot ---------------------------------------------------------

def _traj_header(n: int) -> list[str]:
    from codegen.runtime.trajectory import header
    return header(n)


def _interrupt(signum: int, frame) -> None:
    raise KeyboardInterrupt   # a terminated run cleans up as an interrupted one: no temporary left


def cmd_simulate(args: argparse.Namespace) -> int:
    """Run in chunks, each chunk's rows appended to a temporary file renamed into place at the end."""
    from codegen.runtime import trajectory
    from codegen.pipeline import library_for
    from codegen.runtime.simulate import chunks, start

    exp = experiment_mod.load(args.experiment)     # every file it reads is an input: itself, its mechanism
    destinations.check_output([("--output", args.output), ("--plot", args.plot)], exp.inputs)
    if args.plot:
        destinations.image_format(args.plot, "--plot")
    lib = library_for(exp.mech, progress=_say)
    run = start(exp, lib)    # checks q0 and the goal against the model first
    n = len(exp.mech.independent)
    out = Path(args.output)
    trajectory.check_space(out, exp.n_samples, n, exp.rate_hz)
    view = trajectory.PlotView(exp.n_samples) if args.plot else None
    nonzero = 0

    def blocks():
        nonlocal nonzero
        for log, status in chunks(run):
            nonzero += int(np.count_nonzero(status))
            if view is not None:
                view.add(log)
            yield from trajectory.text_blocks(log, status)

    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        trajectory.write_streamed(out, trajectory.header_line(n), blocks())
    finally:
        signal.signal(signal.SIGTERM, previous)
    if view is not None:
        if view.decimated:
            _say(f"simulate: the plot draws the run's {run.rows} samples as the min/max envelope of spans of "
                 f"{view.stride}")
        _plot({exp.source: view.columns(n)}, Path(args.plot), exp.goal, "--plot", exp.mech, lib,
              {exp.source: view.states(n)})
    last_t = (run.rows - 1) / exp.rate_hz
    if run.status:
        _say(f"simulate: the run stopped at t = {last_t:.4f} s of {exp.duration_s} s: "
             f"{sys.modules[type(lib).__module__].status_text(run.status)}; {run.rows} rows written")
        return EXIT_FAILED
    if nonzero:
        _say(f"simulate: {nonzero} samples returned a non-zero controller status (see the status column)")
    return EXIT_OK


def _read_traj(path: Path) -> tuple[Any, int]:
    """A trajectory CSV (t, q1..qn, qd1..qdn, u1..un, ...): its PlotView (columns and states) and n."""
    if not path.is_file():
        raise SpecError(f"{shown(path)}: no such trajectory file")
    header = csv_header(path)
    n = 0
    while f"q{n + 1}" in header:
        n += 1
    if n == 0:
        raise SpecError(f"{shown(path)}: missing column(s) q1; expected t,q1..qn,qd1..qdn,u1..un")
    from codegen.runtime.trajectory import PlotView
    with open(path, "rb") as f:     # rows, to size the view: a long trajectory is read into its envelope
        lines = sum(block.count(b"\n") for block in iter(lambda: f.read(1 << 20), b""))
    view = PlotView(max(lines - 1, 1))
    for block in column_blocks(path, _traj_header(n)[:-1], ("status",), _warner("plot")):
        view.add(block)
    return view, n


def _plot(runs: dict[str, dict[str, np.ndarray]], out: Path, goal=None, what: str = "--output", mech=None,
          lib=None, states: dict[str, np.ndarray] | None = None) -> None:
    """Figure 8 of `runs` drawn in memory, then written to `out` by outputs.write_file (format from its name).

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
        lib = library_for(mech, progress=_say) if mech.outputs else None
    runs = {label: view.columns(k) for label, (view, k) in views.items()}
    _plot(runs, Path(args.output), mech=mech, lib=lib,
          states={label: view.states(k) for label, (view, k) in views.items()})
    _say(f"wrote {shown(args.output)}")
    return EXIT_OK


def cmd_sweep_plot(args: argparse.Namespace) -> int:
    """A sweep's results as heat maps: the median metric and the fraction settled per (x, y) cell."""
    from codegen.sweep import plot as sweep_plot

    destinations.check_output([("--output", args.output)], [("results", args.results)])
    fmt = destinations.image_format(args.output, "--output")
    res = sweep_plot.read(args.results)
    x, y = args.x, args.y
    if x is None:
        x, y_default = sweep_plot.default_axes(res)
        y = y if y is not None else y_default
    destinations.write_file(Path(args.output), sweep_plot.heat_map(res, x, y, args.metric, fmt), "--output")
    _say(f"sweep-plot: {res.rows} runs, {args.metric} over {x}" + (f" x {y}" if y else "")
         + f" -> {shown(args.output)}")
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
        _say(f"rt-loop: built {exe}; run it with: {exe} --config {cfg}")
        return EXIT_OK
    rc = rtloop.run(exe, cfg, args.rate, args.duration, Path(args.log) if args.log else None)
    if rc == EXIT_BAD_INPUT:
        raise SpecError(f"{name} refused its options or configuration (exit status 2; its message is above)")
    if rc != 0:
        _say(f"rt-loop: {name} failed (exit status {rc})")
        return EXIT_FAILED
    return EXIT_OK


def _add_rt_loop(sub) -> None:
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


# ---- import -------------------------------------------------------------------

def cmd_import(args: argparse.Namespace) -> int:
    """An MJCF model (read by MuJoCo) as a mechanism file; refusals name the element, exit 2."""
    from codegen.mjcf import importer as mjcf_import
    from codegen.mjcf import sources as mjcf_sources
    out = Path(args.output)
    destinations.check_output([("--output", out)], mjcf_sources.sources(args.model))     # includes and assets too
    text, notes = mjcf_import.convert(Path(args.model), keyframe=args.keyframe, where=out.name)
    _atomic_write(out, lambda f: f.write(text))
    for note in notes:
        _say(f"ccgen import: note: {note}")
    _say(f"ccgen import: wrote {out}")
    return EXIT_OK


# ---- entry point --------------------------------------------------------------

class _Parser(argparse.ArgumentParser):
    """argparse, with its usage errors printed safely (a hostile argument cannot carry terminal escapes)."""

    def error(self, message: str):
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {shown(message)}\n")


def parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="ccgen", description="Symbolic code generation for closed-chain mechanisms.")
    ap.add_argument("--version", action="version", version=f"ccgen {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    g = sub.add_parser("generate", help="derive and emit the C for mechanisms into generated/")
    g.add_argument("--mechanism", action="append", metavar="NAME|FILE.toml",
                   help="a built-in name or a mechanism file (repeatable; default: every built-in)")
    g.add_argument("--output-dir", default="generated", help="root of the generated tree (default: generated)")
    g.add_argument("--assembly", choices=("default", "mirror"), default="default",
                   help="assembly mode: the mechanism's default sign of det psi_q', or its mirror")
    g.add_argument("--real", choices=("double", "float"), default="double",
                   help="the C real type (float for single-precision FPUs such as the Cortex-M4F)")
    g.add_argument("--check", action="store_true", help="write nothing; exit 1 with a diff if out of date")
    g.add_argument("--quiet", action="store_true", help="no progress output")
    g.set_defaults(func=cmd_generate)

    b = sub.add_parser("build", help="compile generated C into build/lib<mechanism>.so")
    b.add_argument("--mechanism", action="append", metavar="NAME", help="default: everything generated")
    b.add_argument("--generated", help="the generated tree (default: ./generated if present, else the built-ins')")
    b.add_argument("--build-dir", default="build", help="output directory (default: build)")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")
    b.set_defaults(func=cmd_build)

    e = sub.add_parser("eval", help="evaluate sigma, D, C qdot and g at points, with the compiled C")
    e.add_argument("mechanism", metavar="MECHANISM")
    e.add_argument("--input", required=True, metavar="IN.csv",
                   help="columns q1..qn, qd1..qdn (rad, rad/s), and optionally qdd1..qddn (rad/s^2) for u1..un")
    e.add_argument("--output", required=True, metavar="OUT.csv")
    e.add_argument("--assembly", choices=("default", "mirror"), default="default",
                   help="assembly mode: the mechanism's default branch, or its mirror")
    e.set_defaults(func=cmd_eval)

    s = sub.add_parser("simulate", help="run an experiment: controller and plant in closed loop")
    s.add_argument("--experiment", required=True, metavar="FILE.toml")
    s.add_argument("--output", required=True, metavar="OUT.csv", help="columns t,q1..qn,qd1..qdn,u1..un,status")
    s.add_argument("--plot", metavar="FIG.png",
                   help="also draw Figure 8 (and, for a mechanism with outputs, their path)")
    s.set_defaults(func=cmd_simulate)

    p = sub.add_parser("plot", help="draw the six panels of the paper's Figure 8 from a trajectory CSV")
    p.add_argument("trajectory", metavar="TRAJ.csv")
    p.add_argument("--overlay", action="append", default=[], metavar="TRAJ2.csv", help="another run to overlay")
    p.add_argument("--output", required=True, metavar="FIG.png")
    p.add_argument("--mechanism", metavar="NAME|FILE.toml",
                   help="the runs' mechanism: prismatic coordinates drawn in m, and its outputs' path beside")
    p.set_defaults(func=cmd_plot)

    sp_ = sub.add_parser("sweep-plot", help="heat maps of a sweep's results: median metric and fraction settled",
                         description="Aggregate a `ccgen sweep` results file (Parquet, or CSV by its name) per "
                                     "(x, y) cell over every draw and other swept key: the median of the metric "
                                     "over the runs that have a value (hatched where none has), beside the "
                                     "fraction of runs that settled.")
    sp_.add_argument("results", metavar="RESULTS.parquet")
    sp_.add_argument("--x", metavar="COLUMN", help="a swept column, e.g. controller.kp or controller.kp[1] "
                                                   "(default: the first swept numeric key)")
    sp_.add_argument("--y", metavar="COLUMN", help="a second swept column (default: the second swept numeric "
                                                   "key when --x is not given; none: one row)")
    sp_.add_argument("--metric", default="settle_time_s", metavar="COLUMN",
                     help="settle_time_s (default), overshoot_deg, peak_abs_u, final_error_deg, beta, certified")
    sp_.add_argument("--output", required=True, metavar="MAP.png")
    sp_.set_defaults(func=cmd_sweep_plot)
    i = sub.add_parser("import", help="write a mechanism file from a MuJoCo MJCF model (hinges, slides, connects)")
    i.add_argument("model", metavar="MODEL.xml")
    i.add_argument("--output", required=True, metavar="MECH.toml")
    i.add_argument("--keyframe", metavar="NAME", help="take the assembly mode from this keyframe (default: qpos0)")
    i.set_defaults(func=cmd_import)

    from codegen.certification import certify, singularities
    from codegen.figures import animate, paper, report
    from codegen.friction import identify
    from codegen.mjcf import exporter
    from codegen.sweep import command as sweep_command
    for module in (singularities, certify, paper, identify, report, sweep_command, exporter, animate):
        module.add_parser(sub)
    _add_rt_loop(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        return args.func(args)
    except SpecError as exc:
        _say(f"ccgen {args.command}: error: {exc}")
        return EXIT_BAD_INPUT
    except BuildError as exc:
        _say(f"ccgen {args.command}: build failed: {exc}", lines=True)
        return EXIT_FAILED
    except OSError as exc:      # not foreseen by a check: one line, not a traceback
        _say(f"ccgen {args.command}: error: {exc}")
        return EXIT_FAILED
    except KeyboardInterrupt:
        _say(f"ccgen {args.command}: interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
