"""excite.py - `ccgen excite`: a periodic excitation trajectory for inertial identification, written as a CSV.

The command reads its arguments (the box from --region or the certify region, in degrees, m for a prismatic
coordinate; the limits), calls identification/excitation.py's `excite` (the limits' defaults, the design on
the base regressor, the sampling: see its docstring) and writes the trajectory, `t,q1..qn,qd1..qdn,
qdd1..qddn`, by the house's output rules, never over an input.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from codegen.cli.common import EXIT_OK, say
from codegen.files import destinations
from codegen.identification.excitation import QD_FACTOR, TORQUE_FACTOR
from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError, shown

if TYPE_CHECKING:
    from codegen.cli.common import Subparsers


def cmd_excite(args: argparse.Namespace) -> int:
    from codegen.certification.certify import region_si
    from codegen.cli.analyses import parse_region
    from codegen.identification import excitation, library

    t0 = time.perf_counter()
    exp = experiment_mod.load(args.experiment)
    mech = exp.mech
    n = len(mech.independent)
    output = Path(args.output)
    destinations.check_output([("--output", output)], exp.inputs)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise SpecError(f"--duration: expected a positive number of seconds, got {args.duration!r}")
    if args.harmonics < 1:
        raise SpecError(f"--harmonics: expected at least 1, got {args.harmonics!r}")
    rate = exp.rate_hz if args.rate is None else args.rate
    if not (math.isfinite(rate) and rate > 0 and rate * args.duration >= 2):
        raise SpecError(f"--rate: expected a positive rate giving at least 2 samples in {args.duration:g} s, "
                        f"got {rate!r} Hz")
    region_deg = parse_region(args.region, mech.name)
    if len(region_deg) != 2 * n:
        raise SpecError(f"--region: expected {2 * n} numbers (min,max per coordinate), got {len(region_deg)}")
    box = region_si(mech, region_deg)
    if not np.all(box[:, 1] > box[:, 0]):
        raise SpecError(f"--region: every max must exceed its min, got {list(region_deg)}")
    qd_max = excitation.per_joint(args.qd_max, n, "--qd-max")
    torque_max = excitation.per_joint(args.torque_max, n, "--torque-max")
    res = library.excite(exp, box, duration=args.duration, harmonics=args.harmonics, qd_max=qd_max,
                         torque_max=torque_max, samples=args.samples, maxiter=args.maxiter, rate=rate,
                         progress=None if args.quiet else say)
    excitation.write_trajectory(output, res.t, res.q, res.qd, res.qdd)
    if not args.quiet:
        d = res.design
        say(f"excite: {mech.name}: {args.harmonics} harmonics over {args.duration:g} s, {res.rank} base parameters; "
            f"condition number {d.condition:.4g} (the plain multi-sine of the same amplitude: "
            f"{d.baseline_condition:.4g}){'' if d.improved else '; ' + d.message}")
        say(f"excite: limits |qd| <= {np.array2string(res.qd_max, precision=4)}, |u| <= "
            f"{np.array2string(res.torque_max, precision=4)}, |det psi_q'| >= {res.det_guard:.3g}; "
            f"{d.iterations} iterations; wrote {len(res.t)} rows at {rate:g} Hz to {shown(output)} "
            f"in {time.perf_counter() - t0:.1f} s")
    return EXIT_OK


def add_excite(sub: Subparsers) -> None:
    """Register `ccgen excite EXPERIMENT.toml --output TRAJ.csv [--duration S] [--harmonics K] [--rate HZ] ...`."""
    p = sub.add_parser("excite", help="design a periodic excitation trajectory (Fourier series of least base-"
                                      "regressor condition number) for inertial identification",
                       description="A finite Fourier series per joint (Swevers et al.) minimising the base "
                                   "regressor's condition number inside the certify box, under velocity, torque "
                                   "and singularity limits; written as t,q1..qn,qd1..qdn,qdd1..qddn (SI units).")
    p.add_argument("experiment", metavar="EXPERIMENT.toml",
                   help="the mechanism, the rate, torque_limit and safety_det_min")
    p.add_argument("--output", required=True, metavar="TRAJ.csv", help="one period: t,q1..qn,qd1..qdn,qdd1..qddn")
    p.add_argument("--duration", type=float, default=10.0, metavar="S", help="the period in s (default 10)")
    p.add_argument("--harmonics", type=int, default=5, metavar="K", help="harmonics per joint (default 5)")
    p.add_argument("--rate", type=float, metavar="HZ", help="the file's sample rate (default the experiment's)")
    p.add_argument("--region", metavar="LO,HI[,...]",
                   help="the joint box, min,max per coordinate in degrees (m for a prismatic one); default the "
                        "certify region: the paper's box D for the RPDR, -15..45 deg per motor for the Delta")
    p.add_argument("--qd-max", type=float, nargs="+", metavar="V",
                   help=f"velocity limit, one or one per joint (rad/s; default {QD_FACTOR:g}x the plain "
                        "multi-sine's peak)")
    p.add_argument("--torque-max", type=float, nargs="+", metavar="U",
                   help="torque limit, one or one per joint (N m; default the experiment's torque_limit, else "
                        f"{TORQUE_FACTOR:g}x the plain multi-sine's peak)")
    p.add_argument("--samples", type=int, default=200, metavar="N",
                   help="points per period the condition number and limits are evaluated at (default 200; the "
                        "result is re-checked on a grid 10x finer)")
    p.add_argument("--maxiter", type=int, default=200, metavar="N", help="optimizer iterations (default 200)")
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    p.set_defaults(func=cmd_excite)
