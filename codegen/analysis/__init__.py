"""analysis - what an engineer checks before hardware: singularity maps, gain certification, friction, figures.

Each command module defines `add_parser(subparsers)`, which registers its `ccgen`
subcommand with a `func(args) -> exit status`; cli.py registers every module in
COMMANDS.
"""
from __future__ import annotations

COMMANDS = ("singularities", "certify", "figures", "identify", "report", "sweep_command", "mjcf_export",
            "animate")
