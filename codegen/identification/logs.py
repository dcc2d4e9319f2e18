"""logs.py - logs for `ccgen identify`: reading and checking them (t, q1..qn, u1..un), and preprocessing them.

preprocess(t, q, u) is inertial identification's front end: a zero-phase Butterworth low-pass (scipy.signal
butter + sosfiltfilt, filtfilt in second-order sections) of q and, identically, of u, so that the two stay
aligned; qd and qdd by central differences of the filtered q; the filter's edge transients cut (kept, they cost
0.5-1.6% of the fit, issue 25); decimation. The cutoff, unless given, is CUTOFF_FACTOR x the content's edge
(content_edge_hz: the frequency below which all but CONTENT_TAIL of q's power above the noise floor lies),
clamped to [MIN_CUTOFF_HZ, 0.2 x the sample rate]: a quantized encoder's noise is white, the motion is not.
The rule fails when the motion spans only tens of encoder counts: the quantization error of a slow motion is a
staircase whose harmonics then carry more than CONTENT_TAIL of the power, and the cutoff comes out far too high
(Prepared.cutoff_hz says so); give cutoff_hz then, or excite more.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.files.table import read_columns
from codegen.spec.errors import SpecError, number, shown

UNIFORM_RTOL = 1e-3     # each sample spacing must equal the control period to this relative accuracy
CUTOFF_FACTOR = 6.0     # cutoff = this x the content's edge: there filtfilt's |H|² = 1/(1+(f/fc)^8) is 1 - 6e-7
CONTENT_TAIL = 1e-5     # the content's edge: all but this fraction of q's power (above the noise floor) lies below
MIN_CUTOFF_HZ = 1.0
ORDER = 4               # Butterworth order (filtfilt doubles it: 8 poles, zero phase)
DECIMATED_RATE = 3.0    # the decimated sample rate, at least this x the cutoff (see preprocess)
EDGE_TAIL = 1e-9        # cut until the filter's impulse response has given all but this fraction of its energy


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


@dataclass(frozen=True)
class Prepared:
    """Filtered, differentiated, cut and decimated samples, ready for the regressor."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    u: np.ndarray
    rate_hz: float          # of the log
    cutoff_hz: float
    cutoff_given: bool
    edge_s: float           # cut at each end
    decimation: int


def content_edge_hz(q: np.ndarray, rate_hz: float) -> float:
    """The frequency below which all but CONTENT_TAIL of q's power above its noise floor lies, for every joint.

    Periodogram of the whole record (Blackman-Harris window: sidelobes 92 dB down, so a strong low harmonic's
    leakage does not pass for content); the noise floor, the median of the upper half of the band, is subtracted.
    """
    from scipy.signal import periodogram

    f, pxx = periodogram(q - q.mean(axis=0), fs=rate_hz, window="blackmanharris", axis=0)
    edge = 0.0
    for j in range(q.shape[1]):
        p = np.maximum(pxx[:, j] - np.median(pxx[len(f) // 2:, j]), 0.0)
        c = np.cumsum(p)
        if c[-1] > 0:
            edge = max(edge, float(f[np.flatnonzero(c >= (1 - CONTENT_TAIL) * c[-1])[0]]))
    return edge


def edge_samples(sos: np.ndarray) -> int:
    """Samples until the filter's impulse response has delivered all but EDGE_TAIL of its energy."""
    from scipy.signal import sosfilt

    n = 1024
    while True:
        x = np.zeros(n)
        x[0] = 1.0
        h = sosfilt(sos, x)
        e = np.cumsum(h**2)
        if np.max(np.abs(h[-n // 8:])) < 1e-9 * np.max(np.abs(h)):     # the response has died out within n
            return int(np.flatnonzero(e >= (1 - EDGE_TAIL) * e[-1])[0]) + 1
        n *= 2


def preprocess(t: np.ndarray, q: np.ndarray, u: np.ndarray, *, cutoff_hz: float | None = None,
               decimation: int | None = None, zoh: bool = False, cutoff_factor: float = CUTOFF_FACTOR,
               where: str = "log") -> Prepared:
    """Zero-phase low-pass of q and u, central differences for qd and qdd, edges cut, decimated.

    zoh: the log is from a sampled loop whose u_k is held over [t_k, t_k + T) (a zero-order hold, as
    `ccgen simulate` and a real controller log it): the filtered u is then averaged over consecutive samples,
    (u_{k-1} + u_k) / 2, the torque that acts around t_k on average. Without it, pairing u_k with the state at
    t_k leaves a half-period lag that alone costs 1.4e-3 of the exact RPDR log's fit (5.4e-6 with it; issue 25's
    oracle, tests/ident_plants.differentiate). `ccgen identify --inertial` sets it.
    cutoff_factor: the automatic cutoff is this x content_edge_hz (CUTOFF_FACTOR by default).

    The cut at each end is 1 + edge_samples() samples (the forward pass's transient; filtfilt's backward pass has
    the mirror one at the other end) plus one for the second difference. The decimation (default) keeps the rate
    at least DECIMATED_RATE x the cutoff: the filtered noise is then nearly white at the kept samples (aliased
    power 1/(1 + 1.5^16) = 1.5e-3 down), so the fit's standard errors, which assume white residuals, hold;
    kept at 1 kHz, neighbouring residuals would be correlated and the errors too small. SpecError, naming
    `where`, for a log too short for its own cut.
    """
    from scipy.signal import butter, sosfiltfilt

    t, q, u = (np.asarray(a, dtype=float) for a in (t, q, u))
    if t.ndim != 1 or q.shape != u.shape or q.shape[0] != t.size or t.size < 3:
        raise SpecError(f"{where}: t {t.shape}, q {q.shape}, u {u.shape}: expected N samples of n joints each")
    dt = float(np.median(np.diff(t)))
    if not dt > 0 or np.max(np.abs(np.diff(t) - dt)) > UNIFORM_RTOL * dt:
        raise SpecError(f"{where}: the samples are not uniformly spaced in time (median step {dt!r} s)")
    rate = 1.0 / dt
    given = cutoff_hz is not None
    if cutoff_hz is None:
        cutoff_hz = min(max(cutoff_factor * content_edge_hz(q, rate), MIN_CUTOFF_HZ), 0.2 * rate)
    if not 0 < cutoff_hz < 0.5 * rate:
        raise SpecError(f"{where}: cutoff {number(cutoff_hz)} Hz: expected between 0 and the Nyquist frequency "
                        f"{number(0.5 * rate)} Hz")
    sos = butter(ORDER, cutoff_hz, fs=rate, output="sos")
    edge = edge_samples(sos) + 1
    if q.shape[0] <= 2 * edge + 10:
        raise SpecError(f"{where}: {q.shape[0]} samples; the filter's edge transients alone take {edge} at each "
                        f"end (cutoff {number(cutoff_hz)} Hz): log a longer run")
    qf = sosfiltfilt(sos, q, axis=0)
    uf = sosfiltfilt(sos, u, axis=0)
    if zoh:
        uf[1:] = 0.5 * (uf[1:] + uf[:-1])       # row 0 is inside the cut edge
    qd = np.gradient(qf, dt, axis=0)
    qdd = np.empty_like(qf)
    qdd[1:-1] = (qf[2:] - 2 * qf[1:-1] + qf[:-2]) / dt**2
    qdd[0], qdd[-1] = qdd[1], qdd[-2]
    k = decimation if decimation is not None else max(1, int(rate / (DECIMATED_RATE * cutoff_hz)))
    keep = slice(edge, q.shape[0] - edge, k)
    return Prepared(t[keep], qf[keep], qd[keep], qdd[keep], uf[keep], rate, float(cutoff_hz), given,
                    edge * dt, k)
