"""trajectory_file.py - the [trajectory] file: read, check, differentiate, interpolate.

A trajectory file is a CSV table with a header row: `t,q1..qn`, and optionally both `qd1..qdn` and
`qdd1..qddn`, in s and in the coordinates' units (rad, or m for a prismatic coordinate; rad/s, m/s;
rad/s², m/s²). It is what `ccgen excite` writes (identification.excitation.trajectory_csv). Read through
table.read_columns (line_of re-reads it with the csv module only to name a line), it is refused with a
SpecError naming the file, and the line for a bad row (1-based, the header line 1, blank lines counted),
unless: it has at least MIN_ROWS rows; t starts at exactly 0 and increases strictly; every value is finite;
its columns are those of n coordinates (no q<k>, qd<k> or qdd<k> beyond n; qd with qdd, both or neither).

Interpolation (Trajectory.at), for the controller's samples between the file's:

- **Without qd, qdd** the file's q is interpolated by a cubic spline (scipy.interpolate.CubicSpline,
  one per coordinate, C² continuous) with the 'not-a-knot' end condition, and qd, qdd are its first and
  second derivatives. 'not-a-knot' assumes nothing about the ends (a 'clamped' spline forces qd = 0 there,
  wrong by the true end velocity for a trajectory that does not start or end at rest). Its error is
  O(h⁴) in q, O(h³) in qd, O(h²) in qdd (h the sample spacing). Measured on q = A sin(2π f t) with
  A = 0.5 rad, f = 1 Hz over 2 s (tests/test_trajectory_file.py; the worst error on a 10x finer grid,
  relative to A, A ω, A ω² with ω = 2π f), in the first and last 0.1 s / inside:
  h = 1 ms: q 4e-11 / 4e-12, qd 4e-8 / 2e-9, qdd 3e-5 / 3.3e-6;
  h = 10 ms: q 4e-7 / 4e-8, qd 4e-5 / 2e-6, qdd 3e-3 / 3.3e-4.
  Inside, qdd's error is (ω h)²/12 of A ω²; near the ends about ten times that. Sample a trajectory
  densely, or give qd and qdd, where its acceleration matters (computed torque feeds qdd forward).
- **With qd, qdd** each interval is the quintic Hermite polynomial matching q, qd and qdd at both of
  its samples (scipy.interpolate.BPoly.from_derivatives), so the file's values are met at the samples
  (to rounding: within 100 eps |q| / h^d in the d-th derivative) and the interpolant is C² continuous.
  On the same sine, h = 1 ms: q 2e-15, qd 4e-13, qdd 2e-10; h = 10 ms: q 1e-12, qd 7e-11, qdd 8e-9
  (O(h⁶), O(h⁵), O(h⁴)).

Past the end, at(t) holds the last sample's q with qd = qdd = 0; t < 0 or a non-finite t is a
ValueError (a run starts at t = 0). check_assembly evaluates det ψ_q' at σ(q) (the compiled library's
batch `det`, which solves σ) at every sample and every interval's midpoint of the interpolant, and refuses
the first one where the mechanism does not assemble or |det ψ_q'| is below the controller's guard.
"""
from __future__ import annotations

import csv
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import BPoly, CubicSpline

from codegen.files.table import header, read_columns
from codegen.spec.errors import SpecError, number, shown

MIN_ROWS = 2                # a spline (and a quintic) needs two samples
SPLINE_BC = "not-a-knot"    # CubicSpline's end condition (the module's docstring says why)
_COLUMN = re.compile(r"(q|qd|qdd)([0-9]+)", re.ASCII)


class AssemblyLibrary(Protocol):
    """What check_assembly needs of a compiled library (runtime.ctypes_binding.Library has it)."""

    def det(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]: ...

    def status_text(self, code: int) -> str: ...


@dataclass(frozen=True, eq=False)      # numpy fields: identity, not an ambiguous array ==
class Trajectory:
    """A trajectory file's samples (t (rows,), q, qd, qdd (rows, n)) and their interpolant.

    `derived` says whether qd and qdd were differentiated from q by the spline (the file had no qd, qdd
    columns) or read from the file (then the interpolant is the quintic Hermite of q, qd, qdd).
    """

    path: Path
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    derived: bool
    _pieces: tuple[Callable[[np.ndarray, int], np.ndarray], ...] = field(repr=False, compare=False, default=())

    @property
    def n(self) -> int:
        return self.q.shape[1]

    @property
    def duration(self) -> float:
        """The last sample's time, s."""
        return float(self.t[-1])

    def line(self, row: int) -> int:
        """The file's line (1-based, the header line 1) of sample `row` (0-based), blank lines counted."""
        return line_of(self.path, row)

    def at(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_d, qd_d, qdd_d) at time(s) t (s): shapes (n,) for a scalar t, (len(t), n) for an array.

        The interpolant (the spline or the quintic Hermite, see the module's docstring) up to the last
        sample, and that sample's q with zero velocity and acceleration after it. ValueError for a
        negative or non-finite t."""
        tt = np.asarray(t, dtype=float)
        flat = np.atleast_1d(tt)
        if flat.ndim != 1:
            raise ValueError(f"t: expected a number or a 1-d array of times, got shape {tt.shape}")
        if not np.all(np.isfinite(flat)) or np.any(flat < 0.0):
            raise ValueError("t: every time must be finite and >= 0 (a run starts at t = 0)")
        past = flat > self.t[-1]
        inside = np.minimum(flat, self.t[-1])
        out = [np.column_stack([p(inside, d) for p in self._pieces]) for d in range(3)]
        q, qd, qdd = out
        q[past] = self.q[-1]
        qd[past] = 0.0
        qdd[past] = 0.0
        if tt.ndim == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd


def line_of(path: Path, row: int) -> int:
    """The line (1-based) of data row `row` (0-based) in the CSV file at `path`, as the csv module counts them
    (table.read_columns skips blank lines, so row + 2 only when there are none). Read again only for a
    message; row + 2 if the file changed meanwhile and has fewer rows."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.reader(f)
            next(reader, None)                  # the header
            k = -1
            for record in reader:
                k += bool(record)
                if k == row:
                    return reader.line_num
    except (OSError, UnicodeDecodeError, csv.Error):
        pass
    return row + 2


def _spline(t: np.ndarray, y: np.ndarray) -> Callable[[np.ndarray, int], np.ndarray]:
    s = CubicSpline(t, y, bc_type=SPLINE_BC)
    return lambda x, d: np.asarray(s(x, d), dtype=float)


def _quintic(t: np.ndarray, y: np.ndarray, yd: np.ndarray, ydd: np.ndarray) -> Callable[[np.ndarray, int],
                                                                                         np.ndarray]:
    b = BPoly.from_derivatives(t, np.column_stack([y, yd, ydd]), orders=5)
    return lambda x, d: np.asarray(b(x, d), dtype=float)


def _columns(path: Path, n: int) -> bool:
    """Whether the file has qd and qdd columns; SpecError for columns of another n, or qd without qdd."""
    label = shown(path)
    names = header(path)
    beyond = [c for c in names if (m := _COLUMN.fullmatch(c)) and not 1 <= int(m.group(2)) <= n]
    if beyond:
        raise SpecError(f"{label}: column {shown(beyond[0])} is not one of the mechanism's {n} coordinates "
                        f"(expected t,q1..q{n}, optionally qd1..qd{n},qdd1..qdd{n})")
    has = {kind: [f"{kind}{i + 1}" in names for i in range(n)] for kind in ("qd", "qdd")}
    if not any(has["qd"] + has["qdd"]):
        return False
    if not all(has["qd"] + has["qdd"]):
        missing = [f"{k}{i + 1}" for k in ("qd", "qdd") for i in range(n) if not has[k][i]]
        raise SpecError(f"{label}: derivative column(s) {', '.join(missing)} missing; give all of "
                        f"qd1..qd{n} and qdd1..qdd{n}, or none (ccgen then differentiates q by a spline)")
    return True


def read_trajectory(path: Path | str, n: int, warn: Callable[[str], None] | None = None) -> Trajectory:
    """The trajectory file at `path` for a mechanism of n independent coordinates, checked (module docstring).

    Columns other than t, q, qd, qdd are ignored and listed through `warn`."""
    path = Path(path)
    label = shown(path)
    if n < 1:
        raise ValueError(f"n: expected at least one coordinate, got {n}")
    given = _columns(path, n)
    cols = ["t", *(f"q{i + 1}" for i in range(n))]
    if given:
        cols += [*(f"qd{i + 1}" for i in range(n)), *(f"qdd{i + 1}" for i in range(n))]
    data = read_columns(path, cols, (), warn)
    if data.shape[0] < MIN_ROWS:
        raise SpecError(f"{label}: {data.shape[0]} sample(s); a trajectory needs at least {MIN_ROWS}")
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        row, col = bad[0]
        raise SpecError(f"{label}: line {line_of(path, row)}, column {cols[col]}: {number(data[row, col])} "
                        f"is not finite")
    t = data[:, 0]
    if t[0] != 0.0:
        raise SpecError(f"{label}: line {line_of(path, 0)}: t starts at {number(t[0])} s; a trajectory starts at t = 0")
    step = np.flatnonzero(np.diff(t) <= 0.0)
    if step.size:
        k = step[0]
        raise SpecError(f"{label}: line {line_of(path, k + 1)}: t = {number(t[k + 1])} s does not increase from "
                        f"the row before's {number(t[k])} s; t must increase strictly")
    q = np.ascontiguousarray(data[:, 1:1 + n])
    if given:
        qd = np.ascontiguousarray(data[:, 1 + n:1 + 2 * n])
        qdd = np.ascontiguousarray(data[:, 1 + 2 * n:1 + 3 * n])
        pieces = tuple(_quintic(t, q[:, i], qd[:, i], qdd[:, i]) for i in range(n))
    else:
        pieces = tuple(_spline(t, q[:, i]) for i in range(n))
        qd = np.column_stack([p(t, 1) for p in pieces])
        qdd = np.column_stack([p(t, 2) for p in pieces])
    return Trajectory(path, np.ascontiguousarray(t), q, qd, qdd, not given, pieces)


def check_assembly(traj: Trajectory, lib: AssemblyLibrary, det_guard: float) -> None:
    """SpecError naming the file and the first sample (its line) or interval (between two lines) where the
    mechanism does not assemble at q, or |det ψ_q'| there is below `det_guard` (the controller's guard; the
    library's own singularity threshold applies too, as the status NEAR_SINGULAR).

    det ψ_q' is evaluated at σ(q) (the library's batch `det`) at every sample and at every interval's
    midpoint of the interpolant (the path the controller follows between samples). ValueError for a
    negative or non-finite det_guard, or a library of another n."""
    if not (np.isfinite(det_guard) and det_guard >= 0.0):
        raise ValueError(f"det_guard: expected a finite number >= 0, got {number(det_guard)}")
    mid = 0.5 * (traj.t[:-1] + traj.t[1:])
    q_mid = traj.at(mid)[0]
    times = np.concatenate([traj.t, mid])
    q = np.concatenate([traj.q, q_mid])
    det, status = lib.det(np.ascontiguousarray(q))
    if det.shape[0] != q.shape[0]:
        raise ValueError(f"lib.det returned {det.shape[0]} rows for {q.shape[0]}")
    bad = (status != 0) | ~(np.abs(det) >= det_guard)
    if not bad.any():
        return
    k = int(np.flatnonzero(bad)[np.argmin(times[bad])])    # the first in time
    rows = traj.t.shape[0]
    where = (f"line {traj.line(k)}" if k < rows
             else f"between lines {traj.line(k - rows)} and {traj.line(k - rows + 1)}")
    at = f"{where} (t = {number(float(times[k]))} s, q = {[float(x) for x in q[k]]})"
    if status[k] != 0:
        raise SpecError(f"{shown(traj.path)}: {at}: sigma(q) fails there, "
                        f"{lib.status_text(int(status[k]))}")
    raise SpecError(f"{shown(traj.path)}: {at}: |det psi_q'| = {number(abs(float(det[k])))} is below the "
                    f"controller's guard {number(det_guard)}: the trajectory passes too close to a singularity")
