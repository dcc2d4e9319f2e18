"""mjcf.py - `ccgen import` and `ccgen export`: a MuJoCo MJCF model to a mechanism file, and back."""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from codegen.cli.common import EXIT_OK, atomic_write, say
from codegen.files import destinations
from codegen.spec.errors import shown

if TYPE_CHECKING:
    from codegen.cli.common import Subparsers


def cmd_import(args: argparse.Namespace) -> int:
    """An MJCF model (read by MuJoCo) as a mechanism file; refusals name the element, exit 2."""
    from codegen.mjcf import importer as mjcf_import
    from codegen.mjcf import sources as mjcf_sources
    out = Path(args.output)
    destinations.check_output([("--output", out)], mjcf_sources.sources(args.model))     # includes and assets too
    text, notes = mjcf_import.convert(Path(args.model), keyframe=args.keyframe, where=out.name,
                                      fix_base=args.fix_base)
    atomic_write(out, lambda f: f.write(text))
    for note in notes:
        say(f"ccgen import: note: {note}")
    say(f"ccgen import: wrote {out}")
    return EXIT_OK


def cmd_export(args: argparse.Namespace) -> int:
    """`ccgen export MECH --output MODEL.xml`: exit 0 written, 2 on bad input (a SpecError)."""
    from codegen.mjcf import exporter
    from codegen.spec import mechanism as mechanism_mod
    mech = mechanism_mod.load(args.mechanism)
    destinations.check_output([("--output", args.output)], mech.inputs)
    exporter.export(mech, args.output)
    say(f"ccgen export: wrote {shown(args.output)}: {len(mech.links)} bodies, {len(mech.coordinates)} joints, "
        f"{len(mech.loops)} connect equalities, "
        + (f"{len(mech.couplings)} joint equalities, " if mech.couplings else "")
        + f"keyframe {exporter.KEYFRAME!r}")
    return EXIT_OK


def add_import(sub: Subparsers) -> None:
    i = sub.add_parser("import", help="write a mechanism file from a MuJoCo MJCF model (hinges, slides, connects)")
    i.add_argument("model", metavar="MODEL.xml")
    i.add_argument("--output", required=True, metavar="MECH.toml")
    i.add_argument("--keyframe", metavar="NAME", help="take the assembly mode from this keyframe (default: qpos0)")
    i.add_argument("--fix-base", action="store_true",
                   help="hold the free joint's body at its keyframe (or qpos0) pose: a fixed-base mechanism (a "
                        "floating base is not modelled)")
    i.set_defaults(func=cmd_import)


def add_export(sub: Subparsers) -> None:
    """Register `ccgen export MECH --output MODEL.xml`."""
    s = sub.add_parser("export", help="write a mechanism as a MuJoCo MJCF model (bodies, hinge/slide joints, "
                       "connect equalities, motors, a reference keyframe)")
    s.add_argument("mechanism", metavar="MECHANISM", help="a built-in name or a mechanism file")
    s.add_argument("--output", required=True, metavar="MODEL.xml", help="the MJCF file (written atomically)")
    s.set_defaults(func=cmd_export)
