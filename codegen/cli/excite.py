"""excite.py - `ccgen excite`: a periodic excitation trajectory for inertial identification, written as a CSV.

The command builds identification/excitation.py's `Limits` from the experiment and its compiled library and calls
`excitation.design` on the mechanism's base regressor:

* the box: the certify region (certify.default_region, or --region; degrees, m for a prismatic coordinate);
* velocity: --qd-max (rad/s, m/s), default QD_FACTOR x the peak |q̇| of the plain multi-sine in the box;
* torque: the library's inverse dynamics u = D q̈ + C q̇ + g against --torque-max (N m), default the
  experiment's finite [controller].torque_limit, else TORQUE_FACTOR x the plain multi-sine's peak |u|;
* singularities: |det ψ_q'| (the library's det) above the experiment's safety_det_min, or the mechanism's
  singular_det_tol where that is 0.

`LibRegressor` adapts `lib.regressor` to inertial_fit's Regressor protocol for the design (it needs only the
call: Y, NaN on a row whose status is not OK, so the design's objective refuses it); `names` are the library's
column names ("link2.mcx"), `links` the link names in their order. (The "wire" part has an adapter of its own
for the fit; the merger unifies the two.)
"""
from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from codegen.cli.common import EXIT_OK, say
from codegen.files import destinations
from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError, shown

if TYPE_CHECKING:
    from codegen.cli.common import Subparsers
    from codegen.identification.excitation import Limits
    from codegen.runtime.ctypes_binding import Library

QD_FACTOR = 2.0          # default velocity limit: this times the plain multi-sine's peak |q̇|
TORQUE_FACTOR = 2.0      # default torque limit (no finite torque_limit): this times its peak |u|
BAD_TORQUE = 2.0         # |u| reported where the library fails (status not OK), times the limit: a bounded
                         # violation (margin -3) the optimizer can step back from, unlike an infinite one


class LibRegressor:
    """lib.regressor as the Regressor protocol: (N, n, p) with NaN rows where the status is not OK."""

    def __init__(self, lib: Library) -> None:
        self.lib = lib
        self.names = list(lib.regressor_columns)
        self.links = list(dict.fromkeys(c.split(".")[0] for c in self.names if not c.startswith("motor.")))

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        Y, st = self.lib.regressor(*(np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd)))
        Y = np.array(Y, dtype=float)
        Y[np.asarray(st) != 0] = np.nan
        return Y


def lib_torque(lib: Library, bad: np.ndarray | float = math.inf) -> Callable[[np.ndarray, np.ndarray, np.ndarray],
                                                                          np.ndarray]:
    """u = D q̈ + C q̇ + g by the library, (N, n); `bad` on a row whose status is not OK."""
    def torque(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        u, st = lib.inverse_dynamics(*(np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd)))
        u = np.array(u, dtype=float).reshape(len(q), -1)
        u[(np.asarray(st) != 0) | ~np.all(np.isfinite(u), axis=1)] = bad
        return u
    return torque


def lib_det(lib: Library) -> Callable[[np.ndarray], np.ndarray]:
    """det ψ_q' by the library, (N,); 0 on a row whose status is not OK (the loop does not close there)."""
    def det(q: np.ndarray) -> np.ndarray:
        d, st = lib.det(np.ascontiguousarray(q, dtype=float))
        d = np.array(d, dtype=float)
        d[(np.asarray(st) != 0) | ~np.isfinite(d)] = 0.0
        return d
    return det


def lib_limits(lib: Library, lower: np.ndarray, upper: np.ndarray, qd_max: np.ndarray | None,
               torque_max: np.ndarray | None, det_guard: float) -> Limits:
    """excitation.Limits with the library's inverse dynamics (when torque_max is given) and det."""
    from codegen.identification.excitation import Limits

    return Limits(lower, upper, qd_max, lib_torque(lib, BAD_TORQUE * torque_max) if torque_max is not None else None,
                  torque_max,
                  lib_det(lib), det_guard)


def _vector(values: list[float] | None, n: int, flag: str) -> np.ndarray | None:
    if values is None:
        return None
    v = np.array(values, dtype=float)
    if v.size == 1:
        v = np.full(n, v[0])
    if v.size != n or not np.all(np.isfinite(v) & (v > 0)):
        raise SpecError(f"{flag}: expected 1 or {n} finite positive numbers, got {values}")
    return v


def cmd_excite(args: argparse.Namespace) -> int:
    from codegen.certification.certify import region_si
    from codegen.cli.analyses import parse_region
    from codegen.identification import excitation
    from codegen.identification.base_params import mechanism_base_parameters
    from codegen.pipeline import library_for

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
    qd_max = _vector(args.qd_max, n, "--qd-max")
    torque_max = _vector(args.torque_max, n, "--torque-max")
    guard = exp.safety.det_min if exp.safety.det_min > 0 else mech.singular_det_tol
    lib = library_for(mech, progress=None if args.quiet else say)
    lo, hi = box[:, 0], box[:, 1]
    if qd_max is None or torque_max is None:     # the defaults: from the plain multi-sine in the box and guard
        plain = excitation.multisine(lib_limits(lib, lo, hi, None, None, guard), args.duration, args.harmonics, n)
        q, qd, qdd = plain.evaluate(plain.times(2000))
        if qd_max is None:
            qd_max = QD_FACTOR * np.max(np.abs(qd), axis=0)
        if torque_max is None:
            limit = np.array(exp.torque_limit, dtype=float)
            peak = TORQUE_FACTOR * np.max(np.abs(lib_torque(lib)(q, qd, qdd)), axis=0)
            torque_max = np.where(np.isfinite(limit), limit, peak)
    limits = lib_limits(lib, lo, hi, qd_max, torque_max, guard)
    bp = mechanism_base_parameters(mech, lib)
    d = excitation.design(LibRegressor(lib), bp.K, limits, duration=args.duration, harmonics=args.harmonics,
                          samples=args.samples, maxiter=args.maxiter)
    t, q, qd, qdd = excitation.sample(d.series, rate)
    excitation.write_trajectory(output, t, q, qd, qdd)
    if not args.quiet:
        say(f"excite: {mech.name}: {args.harmonics} harmonics over {args.duration:g} s, {bp.rank} base parameters; "
            f"condition number {d.condition:.4g} (the plain multi-sine of the same amplitude: "
            f"{d.baseline_condition:.4g}){'' if d.improved else '; ' + d.message}")
        say(f"excite: limits |qd| <= {np.array2string(qd_max, precision=4)}, |u| <= "
            f"{np.array2string(torque_max, precision=4)}, |det psi_q'| >= {guard:.3g}; "
            f"{d.iterations} iterations; wrote {len(t)} rows at {rate:g} Hz to {shown(output)} "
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
