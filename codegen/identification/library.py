"""library.py - the compiled library as identification's regressor, torque and det functions.

The one adapter of the generated code to identification (issue 25), used by `ccgen identify --inertial`
(identification/inertial.py) and `ccgen excite` (identification/excitation.py's `excite`):

* `LibRegressor(lib, keep=None, nan_on_failure=False)`: `lib.regressor` as inertial_fit's Regressor protocol.
  `names` are the kinds ("m", "mcx", ..., "Izz"; "Im" for a motor inertia), `links` their owners (the link's
  name, or the joint's for a motor: lib.regressor_columns "link2.mcx" -> ("mcx", "link2"), "motor.q1.Ia" ->
  ("Im", "q1")), restricted to `keep` (indices into lib.regressor_columns; default all); `columns` are the
  library's column names, all of them. `evaluate(q, qd, qdd) -> (Y, status)`. The call: Y (N, n, p_kept); a
  row whose status is not OK (its Y is 0) is refused with a SpecError, or, with `nan_on_failure`, set to
  NaN (what the excitation design wants: its objective refuses a non-finite Y and steps back).
* `lib_torque(lib, bad=inf)`: u = D q̈ + C q̇ + g (N m; N on a prismatic coordinate) by the library, (N, n),
  `bad` on a failed row; `lib_det(lib)`: det ψ_q' (N,), 0 on a failed row (the loop does not close there);
  `lib_limits(lib, lower, upper, qd_max, torque_max, det_guard)`: excitation.Limits with both.
* `excite(exp, box, ...) -> excitation.ExciteResult`: what `ccgen excite` and `cg.excite` do between reading
  their arguments and writing the file: the limits from the experiment and its library, excitation.design on
  the mechanism's base regressor (base_params.mechanism_base_parameters), the trajectory sampled at the rate:
  - the box: (n, 2) SI (rad; m for a prismatic coordinate); the callers default it to the certify region;
  - velocity: `qd_max` (rad/s, m/s), default QD_FACTOR x the peak |q̇| of the plain multi-sine in the box;
  - torque: `torque_max` (N m, N), default the experiment's finite [controller].torque_limit, else
    TORQUE_FACTOR x the plain multi-sine's peak |u| (the library's inverse dynamics);
  - singularities: |det ψ_q'| above the experiment's safety_det_min, or the mechanism's singular_det_tol
    where that is 0.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from codegen.spec.errors import SpecError

if TYPE_CHECKING:
    from codegen.identification.excitation import ExciteResult, Limits
    from codegen.runtime.ctypes_binding import Library
    from codegen.spec.experiment import Experiment

BAD_TORQUE = 2.0         # |u| reported where the library fails (status not OK), times the limit: a bounded
                         # violation (margin -3) the optimizer can step back from, unlike an infinite one


class LibRegressor:
    """The compiled library's regressor as inertial_fit's Regressor (see the module docstring)."""

    def __init__(self, lib: Library, keep: Sequence[int] | None = None, *, nan_on_failure: bool = False) -> None:
        self.lib = lib
        self.nan_on_failure = nan_on_failure
        self.columns = tuple(lib.regressor_columns)
        self.keep = np.arange(len(self.columns)) if keep is None else np.asarray(keep, dtype=int)
        self.names: list[str] = []
        self.links: list[str] = []
        for k in self.keep:
            nm = self.columns[k]
            parts = nm.split(".")
            if parts[0] == "motor" and len(parts) == 3 and parts[2] == "Ia":
                self.names.append("Im")
                self.links.append(parts[1])
            else:
                owner, kind = nm.rsplit(".", 1)
                self.names.append(kind)
                self.links.append(owner)

    def evaluate(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(Y (N, n, p_kept), status (N,)); q in rad (m), q̇ rad/s, q̈ rad/s²."""
        c = np.ascontiguousarray
        Y, st = self.lib.regressor(c(q, dtype=float), c(qd, dtype=float), c(qdd, dtype=float))
        return np.array(Y[:, :, self.keep], dtype=float), np.asarray(st)

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        Y, st = self.evaluate(q, qd, qdd)
        bad = st != 0
        if np.any(bad):
            if not self.nan_on_failure:
                raise SpecError(f"regressor: {int(np.count_nonzero(bad))} state(s) fail to assemble")
            Y[bad] = np.nan
        return Y


def lib_torque(lib: Library, bad: np.ndarray | float = math.inf) -> Callable[[np.ndarray, np.ndarray, np.ndarray],
                                                                          np.ndarray]:
    """u = D q̈ + C q̇ + g by the library, (N, n); `bad` on a row whose status is not OK."""
    def torque(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        u, st = lib.inverse_dynamics(*(np.ascontiguousarray(x, dtype=float) for x in (q, qd, qdd)))
        u = np.array(u, dtype=float).reshape(len(q), -1)
        u[(np.asarray(st) != 0) | ~np.all(np.isfinite(u), axis=1)] = bad
        return u
    return torque


def lib_det(lib: Library) -> Callable[[np.ndarray], np.ndarray]:
    """det ψ_q' by the library, (N,); 0 on a row whose status is not OK (the loop does not close there)."""
    def det(q: np.ndarray) -> np.ndarray:
        d, st = lib.det(np.ascontiguousarray(q, dtype=float))
        d = np.array(d, dtype=float)
        d[(np.asarray(st) != 0) | ~np.isfinite(d)] = 0.0
        return d
    return det


def lib_limits(lib: Library, lower: np.ndarray, upper: np.ndarray, qd_max: np.ndarray | None,
               torque_max: np.ndarray | None, det_guard: float) -> Limits:
    """excitation.Limits with the library's inverse dynamics (when torque_max is given) and det."""
    from codegen.identification.excitation import Limits

    torque = lib_torque(lib, BAD_TORQUE * torque_max) if torque_max is not None else None
    return Limits(lower, upper, qd_max, torque, torque_max, lib_det(lib), det_guard)


def excite(exp: Experiment, box: np.ndarray, *, lib: Library | None = None, duration: float = 10.0,
           harmonics: int = 5, qd_max: Sequence[float] | np.ndarray | float | None = None,
           torque_max: Sequence[float] | np.ndarray | float | None = None, samples: int = 200, maxiter: int = 200,
           rate: float | None = None, progress: Callable[[str], None] | None = None) -> ExciteResult:
    """The excitation trajectory of `exp`'s mechanism in `box` (module docstring); `rate` Hz, default the
    experiment's. SpecError: a bad duration, harmonics, rate, box or limit; no multi-sine meets the limits."""
    from codegen.identification.base_params import mechanism_base_parameters
    from codegen.identification.excitation import (QD_FACTOR, TORQUE_FACTOR, ExciteResult, design, multisine,
                                                   per_joint, sample)

    mech = exp.mech
    n = len(mech.independent)
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise SpecError(f"duration: expected a positive number of seconds, got {duration!r}")
    def whole(x: object) -> bool:
        return isinstance(x, (int, np.integer)) and not isinstance(x, bool)

    if not (whole(harmonics) and harmonics >= 1):
        raise SpecError(f"harmonics: expected an integer of at least 1, got {harmonics!r}")
    if not (whole(samples) and samples >= 2 and whole(maxiter) and maxiter >= 1):
        raise SpecError(f"samples {samples!r}, maxiter {maxiter!r}: expected integers, at least 2 and 1")
    rate_hz = exp.rate_hz if rate is None else float(rate)
    if not (math.isfinite(rate_hz) and rate_hz > 0 and rate_hz * duration >= 2):
        raise SpecError(f"rate: expected a positive rate giving at least 2 samples in {duration:g} s, "
                        f"got {rate_hz!r} Hz")
    b = np.asarray(box, dtype=float)
    if b.shape != (n, 2):
        raise SpecError(f"box: expected {n} (min, max) pairs for {mech.name}'s {n} joints, got shape {b.shape}")
    lo, hi = b[:, 0], b[:, 1]
    if not np.all(np.isfinite(lo) & np.isfinite(hi) & (hi > lo)):
        raise SpecError(f"box {b.tolist()}: expected finite (min, max) pairs, every max above its min")
    qd_lim = per_joint(qd_max, n, "qd_max")
    u_lim = per_joint(torque_max, n, "torque_max")
    guard = exp.safety.det_min if exp.safety.det_min > 0 else mech.singular_det_tol
    if lib is None:
        from codegen.pipeline import library_for
        lib = library_for(mech, progress=progress)
    if qd_lim is None or u_lim is None:     # the defaults: from the plain multi-sine in the box and guard
        plain = multisine(lib_limits(lib, lo, hi, None, None, guard), duration, harmonics, n)
        q, qd, qdd = plain.evaluate(plain.times(2000))
        if qd_lim is None:
            qd_lim = QD_FACTOR * np.max(np.abs(qd), axis=0)
        if u_lim is None:
            limit = np.array(exp.torque_limit, dtype=float)
            peak = TORQUE_FACTOR * np.max(np.abs(lib_torque(lib)(q, qd, qdd)), axis=0)
            u_lim = np.where(np.isfinite(limit), limit, peak)
    limits = lib_limits(lib, lo, hi, qd_lim, u_lim, guard)
    bp = mechanism_base_parameters(mech, lib)
    if progress is not None:
        progress(f"excite: designing {harmonics} harmonics per joint over {duration:g} s for {bp.rank} base "
                 "parameters")
    d = design(LibRegressor(lib, nan_on_failure=True), bp.K, limits, duration=duration, harmonics=harmonics,
               samples=samples, maxiter=maxiter)
    t, q, qd, qdd = sample(d.series, rate_hz)
    return ExciteResult(d, t, q, qd, qdd, rate_hz, qd_lim, u_lim, guard, bp.rank, bp.text)
