"""identify.py - `ccgen identify`: fit the plant's joint friction to step-response logs (the paper's §4.1).

The paper identified Coulomb, viscous and static friction by comparing measured
step responses with simulated ones; this does that with the generated plant.
The stages live beside this command: friction_logs.py reads and checks the logs,
friction_fit.py replays them through the compiled plant and fits the friction
(its docstring gives the model, the parametrisation and the standard errors),
friction_report.py writes the TOML, the figure and the summary.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from codegen.friction.fit import Fit, fit
from codegen.friction.logs import Log, read_log
from codegen.friction.report import friction_toml, plot_fit, summary
from codegen.files.destinations import check_output, image_format, write_file
from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError, shown

__all__ = ["Fit", "Log", "add_parser", "cmd_identify", "fit", "friction_toml", "plot_fit", "read_log", "summary"]


def cmd_identify(args: argparse.Namespace) -> int:
    from codegen.pipeline import library_for

    def _say(msg: str) -> None:
        print(shown(msg), file=sys.stderr, flush=True)

    output = Path(args.output)
    plot = None if args.no_plot else Path(args.plot) if args.plot else output.with_suffix(".png")
    exp = experiment_mod.load(args.experiment)     # every file it reads is an input: itself, its mechanism
    check_output([("--output", output), ("--plot", plot)], [*exp.inputs, *(("--data", p) for p in args.data)])
    if plot is not None:
        image_format(plot, "--plot")
    guess = None
    if args.guess is not None:
        b, fc, fs = args.guess
        if not all(math.isfinite(v) and v >= 0 for v in args.guess):
            raise SpecError(f"--guess {b!r} {fc!r} {fs!r}: expected finite values >= 0")
        guess = (b, fc, fs)
    if args.max_nfev is not None and args.max_nfev < 1:
        raise SpecError(f"--max-nfev {args.max_nfev}: expected a positive integer")
    n = len(exp.mech.independent)
    logs = [read_log(Path(p), n, exp.period_s, lambda m: _say(f"identify: warning: {m}")) for p in args.data]
    lib = library_for(exp.mech, progress=_say)
    f = fit(exp, lib, logs, guess, fit_stribeck=args.fit_stribeck, fit_start=args.fit_start, max_nfev=args.max_nfev)
    text = friction_toml(f, exp, logs)
    write_file(output, text, "--output")
    if plot is not None:
        plot_fit(f, exp, logs, plot)
    print(summary(f, exp, logs), flush=True)
    if f.rank_deficient:
        _say("identify: warning: the logs do not determine every parameter (the Jacobian is rank deficient); "
             "add steps on every joint, near break-away and at larger torques")
    if exp.encoder_counts and not args.fit_start:
        _say(f"identify: note: the experiment's encoder has {exp.encoder_counts} counts per revolution; if the "
             f"logs are quantized, each first q, taken as the start, may be up to half a count "
             f"({math.pi / exp.encoder_counts:.2g} rad) off and bias the friction: --fit-start fits the starts")
    if f.at_bound:
        _say(f"identify: warning: {', '.join(f.at_bound)} at the lower bound 0; their standard errors are not "
             "meaningful")
    _say(f"wrote {shown(output)}" + (f" and {shown(plot)}" if plot is not None else ""))
    return 0


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "identify", help="fit the plant's viscous, Coulomb and static friction to step-response logs",
        description="Replay step-response logs (t, q1..qn, u1..un at the control period, starting at rest) "
                    "through the generated plant and fit each joint's viscous, Coulomb and static friction "
                    "by least squares on the position error; v_s and eps come from the experiment.")
    p.add_argument("experiment", metavar="EXPERIMENT.toml",
                   help="the mechanism, control period, plant step_s, v_s and eps (and the default initial guess)")
    p.add_argument("--data", required=True, nargs="+", metavar="LOG.csv",
                   help="step-response logs: columns t,q1..qn,u1..un; u held over the period after its sample")
    p.add_argument("--output", required=True, metavar="FRICTION.toml",
                   help="the fitted [plant.friction], its [uncertainty] and [fit] statistics")
    p.add_argument("--plot", metavar="FIG.png", help="measured vs fitted q (default: the output with .png)")
    p.add_argument("--no-plot", action="store_true", help="draw no figure")
    p.add_argument("--guess", nargs=3, type=float, metavar=("B", "FC", "FS"),
                   help="initial viscous, Coulomb and static friction for every joint (default: the "
                        "experiment's [plant.friction]; zeros start from the logs' largest torque step)")
    p.add_argument("--fit-stribeck", action="store_true",
                   help="also fit the Stribeck velocity v_s (one for all joints); eps stays fixed")
    p.add_argument("--fit-start", action="store_true",
                   help="also fit each log's starting position (nuisance parameters) instead of taking its first "
                        "logged q as exact: use it with quantized encoders, whose first sample is off by up to "
                        "half a count, which biases the friction")
    p.add_argument("--max-nfev", type=int, metavar="N", help="at most N function evaluations of the fit")
    p.set_defaults(func=cmd_identify)
