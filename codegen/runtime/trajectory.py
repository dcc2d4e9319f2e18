"""trajectory.py - a run's trajectory CSV streamed to disk a chunk at a time: rows, size bound, atomic write, plot."""
from __future__ import annotations

import csv
import io
import math
import shutil
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from codegen.spec.errors import SpecError, number, shown

FLOAT_CHARS = 24          # the longest repr of a double: '-1.2345678901234567e-308'
STATUS_CHARS = 11         # the longest C int: '-2147483648'
PLOT_SAMPLES = 100_000    # a run up to this long is drawn sample by sample; a longer one as an envelope
FORMAT_ROWS = 8192        # rows formatted at a time (their text and Python floats take about 3 MB)


def header(n: int) -> list[str]:
    """The columns of a trajectory of n coordinates: t, q1..qn, qd1..qdn, u1..un, status."""
    return (["t"] + [f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)]
            + [f"u{i + 1}" for i in range(n)] + ["status"])


def header_line(n: int) -> str:
    """The header row as the csv module writes it, with its newline."""
    buf = io.StringIO(newline="")
    csv.writer(buf, lineterminator="\n").writerow(header(n))
    return buf.getvalue()


def format_rows(log: np.ndarray, status: np.ndarray) -> str:
    """CSV rows of log (rows, 1 + 3n) and status, each float as repr(float) and the status as an int.

    The same text as csv.writer over [repr(float(x)) ...] + [int(s)] (no field
    ever needs quoting), built a column at a time: about twice as fast.
    """
    if status.shape[0] == 0:
        return ""
    cols = [map(float.__repr__, col) for col in log.T.tolist()]
    cols.append(map(int.__repr__, status.tolist()))
    return "\n".join(map(",".join, zip(*cols))) + "\n"


def text_blocks(log: np.ndarray, status: np.ndarray, rows: int | None = None) -> Iterator[str]:
    """format_rows over slices of at most `rows` (default FORMAT_ROWS): a chunk's text, not all held at once."""
    rows = rows or FORMAT_ROWS
    for i in range(0, status.shape[0], rows):
        yield format_rows(log[i:i + rows], status[i:i + rows])


def row_bytes_bound(n: int) -> int:
    """The most bytes one row of n coordinates can take: 1 + 3n floats and a status, commas and the newline."""
    return (1 + 3 * n) * (FLOAT_CHARS + 1) + STATUS_CHARS + 1


def _existing_folder(path: Path) -> Path:
    """The nearest folder at or above path's parent that exists (where the file will be written)."""
    folder = path.absolute().parent
    while not folder.is_dir() and folder != folder.parent:
        folder = folder.parent
    return folder


def check_space(path: Path, n_samples: int, n: int, rate_hz: float) -> None:
    """Refuse (SpecError) a trajectory that might not fit the free space of the folder it goes in.

    The bound is the largest possible row (`row_bytes_bound`) times the rows;
    typical rows are about 0.7 of it. The previous output is not counted as
    free: it stays until the new one is complete.
    """
    from codegen.files.destinations import destination
    if destination(path, "--output").direct:
        return          # a FIFO or a character device (/dev/null) is written directly: no folder fills up
    need = row_bytes_bound(n) * n_samples + len(header_line(n))
    folder = _existing_folder(Path(path))
    free = shutil.disk_usage(folder).free
    if need > free:
        fit = max(free - len(header_line(n)), 0) // row_bytes_bound(n)
        limit = (f"at most {fit} samples fit: [run].duration_s must be at most {number((fit - 1) / rate_hz)} s "
                 f"at {rate_hz:g} Hz" if fit else "not one sample fits")
        raise SpecError(f"{shown(path)}: the run's {n_samples} rows need up to {need / 1e9:.3g} GB "
                        f"({row_bytes_bound(n)} bytes a row) and {shown(folder)} has {free / 1e9:.3g} GB free; "
                        f"{limit}, or free some space")


def write_streamed(path: Path, head: str, blocks: Iterable[str], what: str = "--output") -> int:
    """Write head, then each text block as it comes, to `path` by outputs.open_output's rules; return the bytes.

    A regular file is written as a temporary in its folder and renamed into place
    once complete, so a reader never sees part of a file and a failure or an
    interruption leaves the previous file whole; a symlink's target is written
    that way, and a FIFO or character device directly. Errors are SpecErrors.
    """
    from codegen.files.destinations import open_output
    written = 0
    with open_output(path, what) as f:
        written += f.write(head)
        for block in blocks:
            written += f.write(block)
    return written


class PlotView:
    """What a plot of a run needs, within PLOT_SAMPLES rows whatever the run's length.

    A run of at most PLOT_SAMPLES samples is kept whole. A longer one is cut
    into PLOT_SAMPLES / 2 spans of `stride` samples, and each span gives two rows
    at its first t: the minimum and the maximum of every column over the span.
    Drawn as a line, that is the envelope of the run: no peak is lost.
    """

    def __init__(self, n_samples: int) -> None:
        self.n_samples = n_samples
        self.stride = 1 if n_samples <= PLOT_SAMPLES else math.ceil(n_samples / (PLOT_SAMPLES // 2))
        self._parts: list[np.ndarray] = []
        self._firsts: list[np.ndarray] = []     # decimated: each span's first row, a real sample of the run
        self._rest: np.ndarray | None = None    # the samples of a span not yet complete

    @property
    def decimated(self) -> bool:
        """True when the view is an envelope rather than every sample."""
        return self.stride > 1

    def add(self, log: np.ndarray) -> None:
        """Take the next rows of the run's log (t, q, q̇, u)."""
        if not self.decimated:
            self._parts.append(np.array(log, copy=True))
            return
        data = log if self._rest is None else np.concatenate([self._rest, log])
        whole = data.shape[0] // self.stride * self.stride
        self._span(data[:whole])
        self._rest = data[whole:].copy()

    def _span(self, data: np.ndarray) -> None:
        if data.shape[0] == 0:
            return
        spans = data.reshape(-1, min(self.stride, data.shape[0]), data.shape[1])
        lo, hi = spans.min(axis=1), spans.max(axis=1)
        lo[:, 0] = hi[:, 0] = spans[:, 0, 0]
        self._firsts.append(spans[:, 0, :].copy())
        self._parts.append(np.stack([lo, hi], axis=1).reshape(-1, data.shape[1]))

    def _flush(self) -> None:
        if self._rest is not None:
            self._span(self._rest)
            self._rest = None

    def states(self, n: int) -> np.ndarray:
        """Positions q (rows, n) that the run really passed through: every sample, or for an envelope each
        span's first (a min/max row is no configuration, so a path drawn from q uses these)."""
        self._flush()
        parts = self._firsts if self.decimated else self._parts
        data = np.concatenate(parts) if parts else np.zeros((0, 1 + 3 * n))
        return np.ascontiguousarray(data[:, 1:1 + n])

    def columns(self, n: int) -> dict[str, np.ndarray]:
        """The view as columns t, q1.., qd1.., u1.. (the plot's input)."""
        self._flush()
        data = np.concatenate(self._parts) if self._parts else np.zeros((0, 1 + 3 * n))
        cols = {"t": data[:, 0]}
        for i in range(n):
            cols[f"q{i + 1}"], cols[f"qd{i + 1}"], cols[f"u{i + 1}"] = \
                data[:, 1 + i], data[:, 1 + n + i], data[:, 1 + 2 * n + i]
        return cols
