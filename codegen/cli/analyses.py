"""analyses.py - `ccgen singularities`, `certify`, `figures`, `report` and `identify`: the analyses' commands."""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

from codegen.cli.common import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, out, say, warner
from codegen.files import destinations
from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError, shown

if TYPE_CHECKING:
    from codegen.cli.common import Subparsers


# ---- singularities ---------------------------------------------------------------

def cmd_singularities(args: argparse.Namespace) -> int:
    from codegen import api
    from codegen.certification import singularities
    from codegen.spec import mechanism as mechanism_mod

    t0 = time.perf_counter()
    mech = mechanism_mod.load(args.mechanism)
    destinations.check_output([("--output", args.output), ("--plot", args.plot)], mech.inputs)
    if args.plot:
        destinations.image_format(args.plot, "--plot")
    region = None if args.region is None else parse_region(args.region, mech.name)
    result = api.singularities(mech, plot=args.plot, region=region, step_deg=args.step,   # the figure into --plot
                               progress=None if args.quiet else say)
    wrote = f"wrote {shown(args.output)}{' and ' + shown(args.plot) if args.plot else ''}"
    if mech.dimension == 3:
        from codegen.certification.maps3d import delta as delta_map
        destinations.write_file(Path(args.output), delta_map.map_json(result), "--output")
        c = result.get("counts", {})
        if "gimbal_lock" in result:      # the Delta's map
            text = delta_map.summary(result)
        else:                            # the search (maps3d/search.py)
            text = (f"singularities: {mech.name}: {c['points']} points ({result['route']})"
                    + (f", {c['library_confirmed']} confirmed by the library, {c['library_disagrees']} disagreeing"
                       if "library_confirmed" in c else ""))
        if not args.quiet:
            say(f"{text}; {wrote} in {time.perf_counter() - t0:.2f} s")
        return EXIT_FAILED if c.get("library_disagrees") or c.get("not_singular") else EXIT_OK
    destinations.write_file(Path(args.output), singularities.map_json(result), "--output")
    c, r = result["counts"], result["residuals"]
    pts = ", ".join(f"({a:.3f}°, {b:.3f}°)" for a, b in result["type2_points"]) or "none"
    if not args.quiet:
        say(f"singularities: {mech.name}: {c['type1_curves']} type-1 polylines ({c['type1_vertices']} vertices, "
            f"max |f| {r['type1_max_abs_f_m2']:.2g} m^2); type-2 points {pts}; "
            f"{c['no_assembly_boundary_curves']} no-assembly boundary polylines; "
            f"{wrote} in {time.perf_counter() - t0:.2f} s")
    return EXIT_OK


def add_singularities(sub: Subparsers) -> None:
    """Register `ccgen singularities MECHANISM --output SING.json [--plot FIG.png] [--region ...]`."""
    s = sub.add_parser("singularities", help="map the singular configurations and the no-assembly region "
                       "over the whole joint range (the paper's Figure 6; in 3D for a Delta)")
    s.add_argument("mechanism", metavar="MECHANISM", help="a built-in name or a mechanism file")
    s.add_argument("--output", required=True, metavar="SING.json",
                   help="the singular sets (degrees; m for leg lengths), their counts, residuals and the method")
    s.add_argument("--plot", metavar="FIG.png", help="also draw the map (Figure 6 with the box D in the plane)")
    s.add_argument("--region", metavar="LO,HI[,...]",
                   help="spatial mechanisms: the Delta's min,max per motor angle in degrees (default -180..180 "
                   "each); Stewart's leg lengths in m (lo,hi for every leg, or 12 numbers); otherwise q (deg or m, "
                   "2 or 2n numbers)")
    s.add_argument("--step", type=float, metavar="DEG", help="the Delta's map: the grid's spacing in degrees "
                   "(default 1; finer for denser points, at cube-of-the-ratio cost; coarser for a quick picture)")
    s.add_argument("--quiet", action="store_true", help="no progress or summary on stderr")
    s.set_defaults(func=cmd_singularities)


# ---- certify ---------------------------------------------------------------------

def parse_region(text: str | None, mech_name: str) -> tuple[float, ...]:
    """--region's numbers (degrees; m for a prismatic coordinate), or the mechanism's default region."""
    from codegen.certification.certify import default_region

    if text is None:
        return default_region(mech_name)
    try:
        vals = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise SpecError(f"--region: expected comma-separated numbers in degrees, got {text!r}") from None
    if not all(math.isfinite(v) for v in vals):
        raise SpecError(f"--region: expected finite numbers, got {text!r}")
    return vals


def cmd_certify(args: argparse.Namespace) -> int:
    from codegen.certification import certify

    exp = experiment_mod.load(args.experiment)
    region = parse_region(args.region, exp.mech.name)
    report = certify.certify(exp, region, trials=args.trials, seed=args.seed, progress=None if args.json else say)
    if args.json:
        out(certify.json_report(report), end="")
    else:
        out(certify.text_report(report, exp))
    return EXIT_OK if report["certified"] else EXIT_FAILED


def add_certify(sub: Subparsers) -> None:
    p = sub.add_parser("certify", help="check Theorem 2.1 (PD + simple gravity) over a region: proved by "
                                       "interval arithmetic where possible, else on samples (not a proof)")
    p.add_argument("experiment", metavar="EXPERIMENT.toml")
    p.add_argument("--region", metavar="q1min,q1max,q2min,q2max",
                   help="degrees (m for a prismatic coordinate); default: the paper's box D for the RPDR, "
                        "-15..45 deg per motor for the Delta")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--trials", type=int, default=20, help="random closed-loop runs in the level set (default 20)")
    p.add_argument("--seed", type=int, default=1)
    p.set_defaults(func=cmd_certify)


# ---- figures / report -------------------------------------------------------------

def cmd_figures(args: argparse.Namespace) -> int:
    from codegen.figures import paper

    summary = paper.figures(Path(args.experiment), Path(args.ideal), Path(args.output_dir), say)
    out(shown(paper.table(summary), lines=True))
    return EXIT_OK


def add_figures(sub: Subparsers) -> None:
    from codegen.figures.paper import DEFAULT_EXPERIMENT, DEFAULT_IDEAL

    p = sub.add_parser("figures", help="the paper's Figures 6, 7, 8 and the settling numbers (summary.json)")
    p.add_argument("--output-dir", required=True, metavar="DIR")
    p.add_argument("--experiment", default=str(DEFAULT_EXPERIMENT), metavar="FILE.toml",
                   help="the realistic loop, standing in for the experiment (default: experiments/paper.toml)")
    p.add_argument("--ideal", default=str(DEFAULT_IDEAL), metavar="FILE.toml",
                   help="the ideal loop, the simulation (default: experiments/paper_ideal.toml)")
    p.set_defaults(func=cmd_figures)


def cmd_report(args: argparse.Namespace) -> int:
    from codegen.figures import report

    exp = experiment_mod.load(args.experiment)     # every file it reads is an input: itself, its mechanism
    destinations.check_output([("--output", args.output)], [*exp.inputs, ("--sweep", args.sweep)])
    sweep = None
    if args.sweep is not None:      # read and checked before the long part: a bad file or column exits 2 at once
        from codegen.cli.sweeps import sweep_axes
        from codegen.sweep import plot as sweep_plot
        res = sweep_plot.read(args.sweep)
        x, y = sweep_axes(res, args.x, args.y)
        sweep_plot.aggregate(res, x, y, args.metric)
        sweep = (res, x, y, args.metric)
    elif args.x or args.y or args.metric != "settle_time_s":
        raise SpecError("--x, --y and --metric draw a sweep: give its results with --sweep RESULTS.parquet")
    text = report.build(exp, trials=args.trials, progress=say, sweep=sweep)
    destinations.write_file(Path(args.output), text, "--output")
    say(f"wrote {shown(args.output)}")
    return EXIT_OK


def add_report(sub: Subparsers) -> None:
    p = sub.add_parser("report", help="one self-contained HTML page: parameters, certification, figures, numbers")
    p.add_argument("experiment", metavar="EXPERIMENT.toml")
    p.add_argument("--output", required=True, metavar="report.html")
    p.add_argument("--trials", type=int, default=10, help="certification runs in the level set (default 10)")
    p.add_argument("--sweep", metavar="RESULTS.parquet", help="a `ccgen sweep` results file (Parquet, or CSV by "
                                                              "its name): adds its table and heat maps")
    p.add_argument("--x", metavar="COLUMN", help="the sweep's map axis (default: its first swept numeric key)")
    p.add_argument("--y", metavar="COLUMN", help="the second axis (default: the second swept numeric key)")
    p.add_argument("--metric", default="settle_time_s", metavar="COLUMN",
                   help="the mapped metric (default settle_time_s), as `ccgen sweep-plot`")
    p.set_defaults(func=cmd_report)


# ---- identify ----------------------------------------------------------------------

def cmd_inertial(args: argparse.Namespace) -> int:
    """`identify --inertial`: with --explain, the mechanism's base parameters in words; with --data and --output,
    the inertial parameters fitted to the logs, written as an identified mechanism file."""
    from codegen.identification import inertial
    from codegen.identification.base_params import mechanism_base_parameters
    from codegen.pipeline import library_for

    exp = experiment_mod.load(args.experiment)
    if args.explain:
        lib = library_for(exp.mech, progress=say)
        bp = mechanism_base_parameters(exp.mech, lib, args.samples)
        out(f"{exp.mech.name}: the regressor at {args.samples} random states of the assembled set")
        out(bp.explain())
        return EXIT_OK
    if not args.data or not args.output:
        raise SpecError("identify --inertial: needs --data LOG.csv ... and --output IDENTIFIED.toml (or --explain)")
    output = Path(args.output)
    plot = None if args.no_plot else Path(args.plot) if args.plot else output.with_suffix(".png")
    fr_out = None
    if args.friction:
        fr_out = Path(args.friction_output) if args.friction_output else output.with_name(output.stem
                                                                                           + "_friction.toml")
    elif args.friction_output:
        raise SpecError("identify --inertial: --friction-output needs --friction")
    destinations.check_output([("--output", output), ("--friction-output", fr_out), ("--plot", plot)],
                              [*exp.inputs, *(("--data", p) for p in args.data)])
    if plot is not None:
        destinations.image_format(plot, "--plot")
    start = time.perf_counter()
    logs = [inertial.read_inertial_log(exp, Path(p), warner("identify")) for p in args.data]
    lib = library_for(exp.mech, progress=say)
    res = inertial.identify_inertial(exp, logs, lib=lib, cutoff_hz=args.cutoff, samples=args.samples,
                                     zoh=not args.no_zoh, friction=args.friction, progress=say)
    destinations.write_file(output, res.text, "--output")
    wrote = [output]
    if fr_out is not None and res.friction is not None:
        from codegen.identification.report import inertial_friction_toml
        destinations.write_file(fr_out, inertial_friction_toml(res.friction, exp, logs, res.fit.samples,
                                                               res.consistent_relative_rms, output),
                                "--friction-output")
        wrote.append(fr_out)
    if plot is not None:
        inertial.plot(res, exp, logs, plot)
        wrote.append(plot)
    for line in inertial.summary_lines(res):
        say(line)
    say(f"wrote {' and '.join(shown(w) for w in wrote)} in {time.perf_counter() - start:.1f} s")
    return EXIT_OK


def cmd_identify(args: argparse.Namespace) -> int:
    from codegen.identification import identify

    if args.inertial:
        return cmd_inertial(args)
    if args.friction or args.friction_output:
        raise SpecError("identify: --friction and --friction-output go with --inertial (friction in the inertial "
                        "fit); without it, identify fits the friction alone, into --output")
    if not args.data or not args.output:
        raise SpecError("identify: friction needs --data LOG.csv ... and --output FRICTION.toml")
    output = Path(args.output)
    plot = None if args.no_plot else Path(args.plot) if args.plot else output.with_suffix(".png")
    exp = experiment_mod.load(args.experiment)     # every file it reads is an input: itself, its mechanism
    destinations.check_output([("--output", output), ("--plot", plot)],
                              [*exp.inputs, *(("--data", p) for p in args.data)])
    if plot is not None:
        destinations.image_format(plot, "--plot")
    guess = tuple(args.guess) if args.guess is not None else None
    logs = identify.read_logs(exp, args.data, warner("identify"))
    f = identify.identify(exp, logs, guess, fit_stribeck=args.fit_stribeck, fit_start=args.fit_start,
                          max_nfev=args.max_nfev, progress=say)
    destinations.write_file(output, identify.friction_toml(f, exp, logs), "--output")
    if plot is not None:
        identify.plot_fit(f, exp, logs, plot)
    out(identify.summary(f, exp, logs))
    for note in identify.notes(f, exp, args.fit_start):
        say(note)
    say(f"wrote {shown(output)}" + (f" and {shown(plot)}" if plot is not None else ""))
    return EXIT_OK


def add_identify(sub: Subparsers) -> None:
    p = sub.add_parser(
        "identify", help="fit the plant's viscous, Coulomb and static friction to step-response logs",
        description="Replay step-response logs (t, q1..qn, u1..un at the control period, starting at rest) "
                    "through the generated plant and fit each joint's viscous, Coulomb and static friction "
                    "by least squares on the position error; v_s and eps come from the experiment.")
    p.add_argument("experiment", metavar="EXPERIMENT.toml",
                   help="the mechanism, control period, plant step_s, v_s and eps (and the default initial guess)")
    p.add_argument("--data", nargs="+", metavar="LOG.csv",
                   help="step-response logs: columns t,q1..qn,u1..un; u held over the period after its sample")
    p.add_argument("--output", metavar="FRICTION.toml",
                   help="the fitted [plant.friction], its [uncertainty] and [fit] statistics")
    p.add_argument("--plot", metavar="FIG.png", help="measured vs fitted q; with --inertial, measured vs predicted "
                   "torque (default: the output with .png)")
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
    p.add_argument("--inertial", action="store_true",
                   help="the inertial parameters (issue 25): fit them to --data, writing --output IDENTIFIED.toml; "
                        "with --explain, print the mechanism's base parameters")
    p.add_argument("--explain", action="store_true",
                   help="with --inertial: the base parameters, each a combination of the standard ones, in words")
    p.add_argument("--samples", type=int, default=300, metavar="N",
                   help="with --inertial: random states the base parameters are found at (default 300)")
    p.add_argument("--cutoff", type=float, metavar="HZ",
                   help="with --inertial: the zero-phase low-pass's cutoff (default: from the logs' content)")
    p.add_argument("--no-zoh", action="store_true",
                   help="with --inertial: the logged u is not held over the sample (default: it is, as in "
                        "`ccgen simulate`'s and a sampled controller's logs)")
    p.add_argument("--friction", action="store_true",
                   help="with --inertial: also each joint's viscous and Coulomb friction in the same least squares "
                        "(static = coulomb; eps from the experiment), written to --friction-output")
    p.add_argument("--friction-output", metavar="FRICTION.toml",
                   help="with --inertial --friction: the friction's [plant.friction] (default: the output's stem "
                        "+ _friction.toml)")
    p.set_defaults(func=cmd_identify)
