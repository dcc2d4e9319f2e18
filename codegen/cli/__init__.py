"""cli - the `ccgen` command line: parse, call the stage, report; exit 0, 1 on a failed run, 2 on bad input.

Each command group is one module here (model, runs, analyses, sweeps, mjcf) with a
cmd_<name>(args) -> exit code and an add_<name>(subparsers) registering its
parser; COMMANDS lists them all, in the order `ccgen --help` shows them. The
exit codes, the message printer and the mapping of errors and interrupts to
exit codes are common.py's. The library below prints nothing and parses no
argument: a command reads its flags, calls plain functions, and says what they
return.
"""
from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from codegen.version import __version__
from codegen.cli import analyses, excite, mjcf, model, runs, sweeps
from codegen.cli.common import Parser
from codegen.cli.common import run as run_command

if TYPE_CHECKING:
    from codegen.cli.common import Subparsers

# (name, add function): every subcommand of `ccgen`, in the order of its help
COMMANDS: tuple[tuple[str, Callable[[Subparsers], None]], ...] = (
    ("generate", model.add_generate),
    ("build", model.add_build),
    ("eval", model.add_eval),
    ("simulate", runs.add_simulate),
    ("plot", runs.add_plot),
    ("sweep-plot", sweeps.add_sweep_plot),
    ("import", mjcf.add_import),
    ("singularities", analyses.add_singularities),
    ("certify", analyses.add_certify),
    ("figures", analyses.add_figures),
    ("identify", analyses.add_identify),
    ("excite", excite.add_excite),
    ("report", analyses.add_report),
    ("sweep", sweeps.add_sweep),
    ("export", mjcf.add_export),
    ("animate", runs.add_animate),
    ("rt-loop", runs.add_rt_loop),
)


def parser() -> argparse.ArgumentParser:
    """`ccgen`'s parser: --version, and one subparser per entry of COMMANDS (each must register its name)."""
    ap = Parser(prog="ccgen", description="Symbolic code generation for closed-chain mechanisms.")
    ap.add_argument("--version", action="version", version=f"ccgen {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, add in COMMANDS:
        add(sub)
        if name not in sub.choices:
            raise AssertionError(f"{add.__module__}.{add.__name__} did not register `ccgen {name}`")
    return ap


# Options whose value is a comma-separated list of numbers that may start with a minus sign ("-15,45,..."),
# which argparse would otherwise take for an option of its own.
NUMBER_LISTS = ("--region",)


def attach_negative_lists(argv: Sequence[str]) -> list[str]:
    """`--region -15,45,...` as `--region=-15,45,...`, so a region whose first bound is negative parses."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] in NUMBER_LISTS and re.match(r"-[0-9.]", arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Run `ccgen` with `argv` (default: sys.argv[1:]); the exit code (common.py's EXIT_*)."""
    args = parser().parse_args(attach_negative_lists(sys.argv[1:] if argv is None else argv))
    return run_command(args.command, args.func, args)
