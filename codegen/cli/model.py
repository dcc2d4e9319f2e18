"""model.py - `ccgen generate`, `ccgen build` and `ccgen eval`: the mechanism's C written, compiled and evaluated."""
from __future__ import annotations

import argparse
import csv
import difflib
import sys
import time
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

from codegen.cli.common import EXIT_FAILED, EXIT_OK, atomic_write, say, warner
from codegen.files import destinations
from codegen.files.table import header as csv_header
from codegen.files.table import read_columns
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError, shown

if TYPE_CHECKING:
    from codegen.cli.common import Subparsers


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
        progress = None if args.quiet else (lambda line, m=mech.name: say(f"  {m}: {line}"))
        t0 = time.perf_counter()
        if args.check:
            stale += _check(mech.name, tree(mech, options, progress), out_root / mech.name)
            continue
        changed = generate(mech, options, out_root, progress)
        if not args.quiet:
            what = ", ".join(changed) if changed else "unchanged"
            say(f"generated {shown(out_root / mech.name)} in {time.perf_counter() - t0:.2f} s ({what})")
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
    say(f"check-generated: {name}: {'STALE (run `make generate`)' if stale else 'current'}")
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
        say(f"built {shown(lib)}")
    return EXIT_OK


# ---- eval ------------------------------------------------------------------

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
    from codegen.runtime.binding import passive_force

    mech = mechanism_mod.load(args.mechanism)
    destinations.check_output([("--output", args.output)], [("--input", args.input), *mech.inputs])
    n = len(mech.independent)
    qcols = [f"q{i + 1}" for i in range(n)]
    qdcols = [f"qd{i + 1}" for i in range(n)]
    qddcols = _qdd_columns(Path(args.input), n) if Path(args.input).is_file() else []
    if args.regressor and not qddcols:
        need = ",".join(f"qdd{i + 1}" for i in range(n))
        raise SpecError(f"{shown(args.input)}: --regressor needs q̈, the columns {need}")
    data = read_columns(Path(args.input), qcols + qdcols + qddcols, (), warner("eval"))
    options = mechanism_mod.Options(assembly=args.assembly)
    lib = library_for(mech, progress=say, options=options)
    q, qd = np.ascontiguousarray(data[:, :n]), np.ascontiguousarray(data[:, n:2 * n])
    res = lib.model(q, qd)
    # the joints' springs and dampers (zeros, exactly, for a mechanism with none: its C has no passive term)
    springs, spring_status = passive_force(lib, q, qd)
    status, u = np.where(res["status"] != 0, res["status"], spring_status), None
    if qddcols:
        # the row's status is inverse dynamics' (the model's, or a refused q̈ or a non-finite u), and a
        # non-zero one comes with every output of the row zero
        u, status = lib.inverse_dynamics(q, qd, np.ascontiguousarray(data[:, 2 * n:]))
        bad_rows = status != 0
        for key in ("qp", "D", "Cqdot", "g"):
            res[key][bad_rows] = 0.0
        springs[bad_rows] = 0.0
    passive = [mech.coordinates.index(c) for c in mech.passive]
    header = qcols + qdcols + list(mech.passive_columns)
    header += [f"D{i + 1}{j + 1}" for i in range(n) for j in range(n)]
    header += [f"Cqd{i + 1}" for i in range(n)] + [f"g{i + 1}" for i in range(n)]
    header += [f"passive{i + 1}" for i in range(n)] + ["status"]
    header += [f"u{i + 1}" for i in range(n)] if qddcols else []
    # the file's `outputs` after the existing columns; a row whose model, inverse dynamics or outputs
    # failed has zeros in all of them
    poses = None
    if mech.outputs:
        poses, pose_status = lib.outputs(q)
        status = np.where(status != 0, status, pose_status)
        poses[status != 0] = 0.0
        header += list(mech.output_columns)
    # then B(q) (row-major, B11..Bnm) for a file with [[actuator]] tables, zero where the row failed
    acts = None
    if mech.actuators:
        acts, _, act_status = lib.actuation(q)
        status = np.where(status != 0, status, act_status)
        acts[status != 0] = 0.0
        header += [f"B{i + 1}{a + 1}" for i in range(n) for a in range(len(mech.actuators))]

    # then the regressor Y (u = Y pi) row by row, Y<i>_<column> (e.g. Y1_link2.mcx), zero where the row failed
    Y = None
    if args.regressor:
        Y, reg_status = lib.regressor(q, qd, np.ascontiguousarray(data[:, 2 * n:]))
        status = np.where(status != 0, status, reg_status)
        Y[status != 0] = 0.0
        header += [f"Y{i + 1}_{c}" for i in range(n) for c in lib.regressor_columns]

    def write(f: IO[str]) -> None:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(header)
        for k in range(data.shape[0]):
            model = list(res["qp"][k, passive]) + list(res["D"][k].ravel()) + list(res["Cqdot"][k]) \
                + list(res["g"][k]) + list(springs[k])
            vals = list(data[k, :2 * n]) + ([0.0] * len(model) if status[k] else model)
            tail = ([0.0] * n if status[k] else list(u[k]) if u is not None else []) if qddcols else []
            tail += list(poses[k]) if poses is not None else []
            tail += list(acts[k].ravel()) if acts is not None else []
            tail += list(Y[k].ravel()) if Y is not None else []
            w.writerow([_fmt(v) for v in vals] + [int(status[k])] + [_fmt(v) for v in tail])

    atomic_write(Path(args.output), write)
    what = " with inverse dynamics" if qddcols else ""
    say(f"eval: {mech.name}, assembly mode {options.assembly}: {data.shape[0]} points{what} -> {shown(args.output)}")
    bad = int(np.count_nonzero(status))
    if bad:
        say(f"eval: {bad} of {data.shape[0]} points returned a non-zero status (see the status column)")
    return EXIT_OK


# ---- the parsers ---------------------------------------------------------------

def add_generate(sub: Subparsers) -> None:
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


def add_build(sub: Subparsers) -> None:
    b = sub.add_parser("build", help="compile generated C into build/lib<mechanism>.so")
    b.add_argument("--mechanism", action="append", metavar="NAME", help="default: everything generated")
    b.add_argument("--generated", help="the generated tree (default: ./generated if present, else the built-ins')")
    b.add_argument("--build-dir", default="build", help="output directory (default: build)")
    b.add_argument("--force", action="store_true", help="rebuild even if up to date")
    b.set_defaults(func=cmd_build)


def add_eval(sub: Subparsers) -> None:
    e = sub.add_parser("eval", help="evaluate sigma, D, C qdot, g and the springs' passive force at points, with "
                                    "the compiled C")
    e.add_argument("mechanism", metavar="MECHANISM")
    e.add_argument("--input", required=True, metavar="IN.csv",
                   help="columns q1..qn, qd1..qdn (rad, rad/s), and optionally qdd1..qddn (rad/s^2) for u1..un")
    e.add_argument("--output", required=True, metavar="OUT.csv")
    e.add_argument("--assembly", choices=("default", "mirror"), default="default",
                   help="assembly mode: the mechanism's default branch, or its mirror")
    e.add_argument("--regressor", action="store_true",
                   help="also write the regressor Y (u = Y pi) as Y<i>_<parameter> columns (needs qdd1..qddn)")
    e.set_defaults(func=cmd_eval)
