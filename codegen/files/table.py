"""table.py - reading ccgen's CSV tables strictly: named columns once each, numbers as written, unknown columns reported."""
from __future__ import annotations

import csv
import os
import re
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np

from codegen.spec.errors import SpecError, shown

# A decimal number as C's strtod and Python's repr write it, ASCII digits only: no digit-group
# underscores ("1_0"), no other scripts' digits ("١"), no hexadecimal; surrounding spaces allowed.
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?", re.ASCII)
# The non-finite spellings ccgen itself writes (repr: nan, inf, -inf) and strtod reads.
_NON_FINITE = re.compile(r"[+-]?(?:inf|infinity|nan)", re.ASCII | re.IGNORECASE)


def number(text: str) -> float:
    """The value of one CSV field; ValueError unless it is a plain decimal number or inf/nan."""
    s = text.strip(" ")
    if _NUMBER.fullmatch(s) or _NON_FINITE.fullmatch(s):
        return float(s)
    raise ValueError(text)


def read_columns(path: Path, cols: list[str], known: Iterable[str] = (),
                 warn: Callable[[str], None] | None = None) -> np.ndarray:
    """The columns `cols` of a CSV file with a header row, as a (rows, len(cols)) float array (see column_blocks)."""
    blocks = list(column_blocks(path, cols, known, warn))
    return np.concatenate(blocks) if blocks else np.zeros((0, len(cols)))


def column_blocks(path: Path, cols: list[str], known: Iterable[str] = (),
                  warn: Callable[[str], None] | None = None, block_rows: int = 65536) -> Iterator[np.ndarray]:
    """The columns `cols` of a CSV file with a header row, at most block_rows rows at a time (float arrays).

    SpecError naming the file (and line and column) for: a missing file, text
    that is not UTF-8, a header naming a column twice, a missing column, a row
    with more or fewer fields than the header, or a field that is not a number
    (see `number`). A UTF-8 byte-order mark is accepted. Columns that are
    neither in `cols` nor in `known` are ignored and listed in one warning
    through `warn`. Non-finite values (nan, inf) are read as such: the caller
    decides (eval passes them to the C, which returns a status for them).
    """
    label = shown(path)
    if not Path(path).is_file():
        raise SpecError(f"{label}: no such input file")
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            header = next(reader, [])
            twice = [c for i, c in enumerate(header) if c in header[:i]]
            if twice:
                raise SpecError(f"{label}: column {shown(twice[0])} appears more than once in the header")
            missing = [c for c in cols if c not in header]
            if missing:
                raise SpecError(f"{label}: missing column(s) {', '.join(map(shown, missing))}; "
                                f"expected {','.join(cols)}")
            known = set(known)
            extra = [c for c in header if c not in cols and c not in known]
            if extra and warn is not None:
                warn(f"{label}: ignoring column(s) {', '.join(shown(c) if c else '(unnamed)' for c in extra)}")
            index = [header.index(c) for c in cols]
            rows = []
            for row in reader:
                if not row:
                    continue            # a blank line
                if len(row) < len(header):
                    raise SpecError(f"{label}: line {reader.line_num}: {len(row)} of {len(header)} fields; "
                                    f"no value for column {shown(header[len(row)])}")
                if len(row) > len(header):
                    raise SpecError(f"{label}: line {reader.line_num}: {len(row)} fields, more than the "
                                    f"header's {len(header)}")
                vals = []
                for c, i in zip(cols, index):
                    try:
                        vals.append(number(row[i]))
                    except ValueError:
                        raise SpecError(f"{label}: line {reader.line_num}, column {c}: expected a number, "
                                        f"got {shown(repr(row[i]))}") from None
                rows.append(vals)
                if len(rows) == block_rows:
                    yield np.array(rows, dtype=float)
                    rows = []
    except UnicodeDecodeError as exc:
        raise SpecError(f"{label}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except csv.Error as exc:
        raise SpecError(f"{label}: malformed CSV: {exc}") from None
    except OSError as exc:
        raise SpecError(f"{label}: cannot read: {exc.strerror}") from None
    if rows:
        yield np.array(rows, dtype=float)


def header(path: Path) -> list[str]:
    """The header row of a CSV file (a UTF-8 byte-order mark dropped); SpecError if unreadable."""
    try:
        with open(os.fspath(path), newline="", encoding="utf-8-sig") as f:
            return next(csv.reader(f), [])
    except (UnicodeDecodeError, csv.Error) as exc:
        raise SpecError(f"{shown(path)}: not a readable CSV: {exc}") from None
    except OSError as exc:
        raise SpecError(f"{shown(path)}: cannot read: {exc.strerror}") from None
