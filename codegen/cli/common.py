"""common.py - what every `ccgen` command shares: the exit codes, the one message printer, interrupts, the parser.

Exit codes: EXIT_OK 0; EXIT_FAILED 1 (a failed run, a build failure, an uncertified
region, a stale tree); EXIT_BAD_INPUT 2 (a SpecError: bad input, before any work
where it can be); EXIT_INTERRUPTED 130 (Ctrl-C, or SIGTERM while a command
writes). `run(command, func, args)` maps the library's errors to them, once: a SpecError
prints one `ccgen COMMAND: error: ...` line per blocker it lists.
"""
from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from types import FrameType
from typing import IO, NoReturn, Protocol

from codegen.files import destinations
from codegen.spec.errors import BuildError, SpecError, shown

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def say(msg: str, lines: bool = False) -> None:
    """One message on stderr, every control character escaped (newlines kept only with `lines`)."""
    print(shown(msg, lines=lines), file=sys.stderr, flush=True)


def out(text: str, end: str = "\n") -> None:
    """Text on stdout (a command's result: a table, a JSON object), flushed."""
    print(text, end=end, flush=True)


def warner(command: str) -> Callable[[str], None] | None:
    """`<command>: warning: ...` on stderr (None without a command: no warnings)."""
    return (lambda m: say(f"{command}: warning: {m}")) if command else None


def atomic_write(path: Path, write: Callable[[IO[str]], object], what: str = "--output") -> None:
    """Write `path` from `write(stream)` (a text stream), by destinations.open_output's rules."""
    with destinations.open_output(path, what) as f:
        write(f)


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt   # a terminated command cleans up as an interrupted one: no temporary left


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt inside the block, so a terminated run or sweep stops as an interrupted
    one (a run's temporary removed, a sweep's whole chunks kept) and exits EXIT_INTERRUPTED."""
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run(command: str, func: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """`func(args)`'s exit code; a SpecError (one line per blocker in its `lines`), BuildError, OSError or
    interrupt as one line and its exit code."""
    try:
        return func(args)
    except SpecError as exc:
        for line in exc.lines:
            say(f"ccgen {command}: error: {line}")
        return EXIT_BAD_INPUT
    except BuildError as exc:
        say(f"ccgen {command}: build failed: {exc}", lines=True)
        return EXIT_FAILED
    except OSError as exc:      # not foreseen by a check: one line, not a traceback
        say(f"ccgen {command}: error: {exc}")
        return EXIT_FAILED
    except KeyboardInterrupt:
        say(f"ccgen {command}: interrupted")
        return EXIT_INTERRUPTED


class Parser(argparse.ArgumentParser):
    """argparse, with its usage errors printed safely (a hostile argument cannot carry terminal escapes)."""

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {shown(message)}\n")


class Subparsers(Protocol):
    """What a command's add_* function registers its subparser on: a Parser's add_subparsers() (argparse's
    class for it is private), as far as the commands use it."""

    def add_parser(self, name: str, *, help: str | None = ..., description: str | None = ...) -> Parser: ...
