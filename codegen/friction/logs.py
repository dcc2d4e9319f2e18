"""logs.py - step-response logs for `ccgen identify`: reading and checking them (t, q1..qn, u1..un)."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.files.table import read_columns
from codegen.spec.errors import SpecError, number, shown

UNIFORM_RTOL = 1e-3     # each sample spacing must equal the control period to this relative accuracy


@dataclass(frozen=True)
class Log:
    """One step-response log: t (s), q (rad or m), u (N m or N) at each sample."""

    path: Path
    t: np.ndarray
    q: np.ndarray
    u: np.ndarray

    @property
    def name(self) -> str:
        return self.path.name



def read_log(path: Path, n: int, period_s: float, warn=None) -> Log:
    """A log with columns t, q1..qn, u1..un; SpecError naming the file on anything malformed.

    Other columns than those and a simulate log's qd1..qdn and status are ignored and listed through `warn`.
    """
    qcols, ucols = [f"q{i + 1}" for i in range(n)], [f"u{i + 1}" for i in range(n)]
    known = [*(f"qd{i + 1}" for i in range(n)), "status"]        # the rest of a `ccgen simulate` log
    data = read_columns(path, ["t", *qcols, *ucols], known, warn)
    if data.shape[0] < 2:
        raise SpecError(f"{shown(path)}: {data.shape[0]} sample(s); a step response needs at least 2")
    bad = np.flatnonzero(~np.all(np.isfinite(data), axis=1))
    if bad.size:
        raise SpecError(f"{shown(path)}: line {bad[0] + 2}: a value is NaN or infinite")
    t = data[:, 0]
    dt = np.diff(t)
    off = np.flatnonzero(np.abs(dt - period_s) > UNIFORM_RTOL * period_s)
    if off.size:
        k = off[0]
        raise SpecError(f"{shown(path)}: samples are not uniformly spaced at the experiment's control period "
                        f"1/rate_hz = {number(period_s)} s: t goes from {number(t[k])} to {number(t[k + 1])} s "
                        f"(lines {k + 2}-{k + 3}), a step of {number(dt[k])} s")
    c_ = np.ascontiguousarray   # the binding takes only contiguous float64 rows
    return Log(Path(path), c_(t), c_(data[:, 1:1 + n]), c_(data[:, 1 + n:1 + 2 * n]))

