"""sweeps.py - `ccgen sweep` and `ccgen sweep-plot`: many closed-loop runs on Dask, and their results as heat maps.

`ccgen sweep`'s exit status: 0 when every run was computed and the output written,
whatever the runs did (an unsettled run, or one a plant error stopped, is data:
`settled` and `worst_status` say so); 2 on bad input, before any run (the sweep
file, the paths, the options, a chunk folder of another sweep, an unreachable
scheduler); 1 when the sweep could not finish (a build failure, a worker lost, an
error inside a task that is not bad input). An interrupted sweep (Ctrl-C, SIGTERM)
exits 130 and keeps its finished chunks: the same command resumes it.
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from codegen.cli.common import EXIT_FAILED, EXIT_OK, say, sigterm_as_interrupt
from codegen.files import destinations
from codegen.spec.errors import BuildError, SpecError, shown

if TYPE_CHECKING:
    from codegen.cli.common import Subparsers
    from codegen.sweep.plot import Results


def cmd_sweep(args: argparse.Namespace) -> int:
    from codegen.sweep import certify as sweep_certify
    from codegen.sweep.engine import Certify, run_sweep

    extras = (lambda sweep, lib: [Certify()]) if args.certify else None
    try:
        with sigterm_as_interrupt():
            s = run_sweep(args.sweep, args.output, workers=args.workers, scheduler=args.scheduler,
                          chunk_size=args.chunk_size, keep=args.keep_trajectories, extras=extras, quiet=args.quiet,
                          say=(lambda msg: None) if args.quiet else say)     # progress (generation, resuming)
    except (SpecError, BuildError, KeyboardInterrupt):
        raise
    except Exception as exc:     # noqa: BLE001 - a task or the cluster failed: one line, exit 1
        say(f"ccgen sweep: failed: {type(exc).__name__}: {exc}")
        return EXIT_FAILED
    if not args.quiet:
        done = s.n_runs - s.resumed
        say(f"sweep: {s.n_runs} runs ({done} computed, {s.resumed} resumed) in {s.seconds:.2f} s, "
            f"{s.rate:.1f} runs/s ({s.engine}); {s.settled} settled, {s.flagged} with a non-zero status; "
            f"wrote {shown(args.output)}")
        if args.certify:
            st = sweep_certify.stats()
            each = f" ({st['seconds_per_set']:.2f} s each)" if st["sets"] else ""
            say(f"sweep: --certify computed beta for {st['sets']} distinct plant parameter sets in "
                f"{st['seconds']:.2f} s{each}, for {done} runs")
    return EXIT_OK


def sweep_axes(res: Results, x: str | None, y: str | None) -> tuple[str, str | None]:
    """The map's axes: --x and --y as given, or the results' first two swept numeric keys (--y only when
    --x is not given)."""
    from codegen.sweep import plot as sweep_plot

    if x is None:
        x, y_default = sweep_plot.default_axes(res)
        y = y if y is not None else y_default
    return x, y


def cmd_sweep_plot(args: argparse.Namespace) -> int:
    """A sweep's results as heat maps: the median metric and the fraction settled per (x, y) cell."""
    from codegen.sweep import plot as sweep_plot

    destinations.check_output([("--output", args.output)], [("results", args.results)])
    fmt = destinations.image_format(args.output, "--output")
    res = sweep_plot.read(args.results)
    x, y = sweep_axes(res, args.x, args.y)
    destinations.write_file(Path(args.output), sweep_plot.heat_map(res, x, y, args.metric, fmt), "--output")
    say(f"sweep-plot: {res.rows} runs, {args.metric} over {x}" + (f" x {y}" if y else "")
        + f" -> {shown(args.output)}")
    return EXIT_OK


def add_sweep(sub: Subparsers) -> None:
    p = sub.add_parser("sweep", help="run a sweep over gains and uncertainty (a sweep file) on Dask: one row of "
                                     "metrics per run, as Parquet or CSV")
    p.add_argument("sweep", metavar="SWEEP.toml")
    p.add_argument("--output", required=True, metavar="RESULTS.parquet",
                   help="the rows (Parquet; CSV when the name ends in .csv); finished chunks are kept in "
                        "RESULTS.parquet.chunks/ until it is written, so a killed sweep resumes")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the local Dask cluster (default: one per core); 1 runs in this "
                        "process, without a cluster")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="an existing Dask cluster's scheduler (its workers need this build folder at the same "
                        "path)")
    p.add_argument("--chunk-size", type=int, metavar="RUNS",
                   help="runs per task (default: about 64 chunks, at most 200 runs each)")
    p.add_argument("--keep-trajectories", metavar="DIR",
                   help="also write each run's trajectory as DIR/run-<run>.csv, as `ccgen simulate` writes it")
    p.add_argument("--certify", action="store_true",
                   help="add beta and certified (Theorem 2.1 on the plant's parameters, for the simple law)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar (it is drawn only when stderr is a terminal) and no summary line")
    p.set_defaults(func=cmd_sweep)


def add_sweep_plot(sub: Subparsers) -> None:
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
