"""command.py - `ccgen sweep SWEEP.toml --output RESULTS.parquet`: the command line of the engine (sweep_run).

Exit status: 0 when every run was computed and the output written, whatever the
runs did (an unsettled run, or one a plant error stopped, is data: `settled`
and `worst_status` say so); 2 on bad input, before any run (the sweep file,
the paths, the options, a chunk folder of another sweep, an unreachable
scheduler); 1 when the sweep could not finish (a build failure, a worker lost,
an error inside a task that is not bad input). An interrupted sweep (Ctrl-C, SIGTERM) exits 130 and keeps its
finished chunks: the same command resumes it.
"""
from __future__ import annotations

import argparse
import signal
import sys
from types import FrameType
from typing import Any

from codegen.spec.errors import BuildError, SpecError, shown

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def _say(msg: str) -> None:
    print(shown(msg), file=sys.stderr, flush=True)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt      # a terminated sweep stops as an interrupted one: whole chunks kept, no temporary


def cmd_sweep(args: argparse.Namespace) -> int:
    from codegen.sweep.engine import run_sweep

    from codegen.sweep import certify as sweep_certify
    from codegen.sweep.engine import Certify

    extras = (lambda sweep, lib: [Certify()]) if args.certify else None
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        s = run_sweep(args.sweep, args.output, workers=args.workers, scheduler=args.scheduler,
                      chunk_size=args.chunk_size, keep=args.keep_trajectories, extras=extras, quiet=args.quiet,
                      say=(lambda msg: None) if args.quiet else _say)     # progress (generation, resuming)
    except (SpecError, BuildError, KeyboardInterrupt):
        raise
    except Exception as exc:     # noqa: BLE001 - a task or the cluster failed: one line, exit 1
        _say(f"ccgen sweep: failed: {type(exc).__name__}: {exc}")
        return EXIT_FAILED
    finally:
        signal.signal(signal.SIGTERM, previous)
    if not args.quiet:
        done = s.n_runs - s.resumed
        _say(f"sweep: {s.n_runs} runs ({done} computed, {s.resumed} resumed) in {s.seconds:.2f} s, "
             f"{s.rate:.1f} runs/s ({s.engine}); {s.settled} settled, {s.flagged} with a non-zero status; "
             f"wrote {shown(args.output)}")
        if args.certify:
            st = sweep_certify.stats()
            each = f" ({st['seconds_per_set']:.2f} s each)" if st["sets"] else ""
            _say(f"sweep: --certify computed beta for {st['sets']} distinct plant parameter sets in "
                 f"{st['seconds']:.2f} s{each}, for {done} runs")
    return EXIT_OK


def add_parser(sub: Any) -> None:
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
