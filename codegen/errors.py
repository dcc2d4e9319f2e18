"""errors.py - the exceptions ccgen raises for bad input (the command line maps them to exit status 2)."""
from __future__ import annotations


class SpecError(ValueError):
    """A mechanism or experiment file, or an option, is malformed; the message names the file and key."""


class BuildError(RuntimeError):
    """Compiling the generated C failed; the message carries the compiler's output."""
