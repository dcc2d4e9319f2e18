"""inertial_friction.py - joint friction in the inertial fit's solve (`ccgen identify --inertial --friction`).

The plant's friction (§5 of the model sheet, the generated plant's friction_core) is
tau_f = b v + (f_c + (f_s - f_c) exp(-(v/v_s)²)) tanh(v/eps) on each joint's row, and u = D q̈ + C q̇ + g + tau_f.
With f_s = f_c it is linear in (b_j, f_c,j) given eps: two columns per joint, v_j and tanh(v_j/eps) on joint j's
row, zero elsewhere. Static friction and the Stribeck velocity enter nonlinearly and are not fitted here: the
output writes static = coulomb (the friction route, `ccgen identify` without --inertial, fits them).

`columns`: the 2n columns at a log's preprocessed samples, filtered like u. The viscous column is the
preprocessed q̇ (smooth: the filter leaves it). The smooth sign is not: tanh(v/eps) steps at every velocity
reversal, and the logged u carries that step filtered by logs.preprocess's low-pass; tanh of the filtered v
would be a sharp step where u has a smeared one. So tanh(v/eps) is taken at the log's full rate (v the central
difference of the same zero-phase filtered q) and then passed through the same filter, as u is. Its own
transient reaches one more filter edge into the log: `valid` marks the kept samples clear of it. Measured on
the oracle's RPDR with friction (tests/test_identify_inertial_friction.py), validation error exact / noisy log:
this way 1.6e-4 / 2.7e-4; tanh of the preprocessed q̇ instead 8.6e-4 / 5.0e-4, the friction 10% off. The v
inside tanh is filtered at the same cutoff as q: at 10x it the exact log reaches 5e-6, but the noisy one's
differentiated quantization then biases f_c by 10% (1.1e-3); the same cutoff is the robust choice.
At each reversal the friction steps, and so does the plant's q̈; the filter smears both, and the nonlinear
model (D(q) q̈, tanh) does not commute with it: `valid` also leaves out the samples within REVERSAL_GUARD /
cutoff of a reversal of any joint's velocity. Measured, validation error exact / noisy log, without the guard
-> with it: the RPDR along `ccgen excite`'s trajectory (more reversals than the oracle's multi-sine;
bench/identify_run.py) 1.1e-3 / 1.5e-3 -> 1.3e-4 / 1.2e-3; the oracle's Delta 2.2e-4 / 4.4e-4 -> 4.8e-5 /
7.9e-4. A guard of 0.5 / cutoff brings the RPDR's exact log to 6e-5 but keeps only 63 of the Delta's 211
samples, and its noisy viscous friction goes 7.5% off: 0.25 is the balance.

`split`: the fit's parameters are [friction (2n); base (r)], friction first, so that in the upper-triangular
R of the weighted LS, [[R_ff, R_fb], [0, R_bb]], minimising over the friction for a given base vector leaves
||R_bb (β - β̂)||²: the inertial part handed to the consistent fit is (β̂, R_bb), the exact marginal; and the
friction that goes with the consistent β_c is φ̂ - R_ff⁻¹ R_fb (β_c - β̂) (`adjust`).

Negative values (`adjust`): the experiment file refuses negative friction. An estimate below 0 within
NEG_SIGMAS standard errors is written as 0, with a warning; beyond that it is refused (SpecError): the data
then say the model is wrong (a spring, a sign convention, a torque offset), and a clipped number would hide it.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from codegen.identification.inertial_fit import BaseFit
from codegen.identification.logs import ORDER, Prepared, edge_samples
from codegen.spec.errors import SpecError

NEG_SIGMAS = 3.0        # a negative estimate within this many standard errors of 0 is written as 0
REVERSAL_GUARD = 0.25   # samples within this / cutoff (s) of a velocity reversal are left out (see columns)


@dataclass(frozen=True)
class FrictionEstimate:
    """Per joint: viscous b and Coulomb f_c (static = f_c), their standard errors, eps used."""

    viscous: np.ndarray
    coulomb: np.ndarray
    viscous_std: np.ndarray
    coulomb_std: np.ndarray
    smoothing_velocity: float
    stribeck_velocity: float
    clipped: tuple[str, ...]        # "viscous q1", ...: negative within NEG_SIGMAS, written as 0


def columns(t: np.ndarray, q: np.ndarray, p: Prepared, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """(F (N, n, 2n), valid (N,)) at p's samples: F[:, j, j] = q̇_j, F[:, j, n + j] = the filtered
    tanh(q̇_j/eps) (see the module docstring); valid: the samples clear of the second filter's edge."""
    from scipy.signal import butter, sosfiltfilt

    n = q.shape[1]
    sos = butter(ORDER, p.cutoff_hz, fs=p.rate_hz, output="sos")
    dt = 1.0 / p.rate_hz
    v = np.gradient(sosfiltfilt(sos, np.asarray(q, dtype=float), axis=0), dt, axis=0)
    s = sosfiltfilt(sos, np.tanh(v / eps), axis=0)
    edge = edge_samples(sos) + 1
    k0 = int(round((p.t[0] - t[0]) / dt))           # p's first sample's index in the log
    idx = k0 + p.decimation * np.arange(p.t.size)
    F = np.zeros((p.t.size, n, 2 * n))
    for j in range(n):
        F[:, j, j] = p.qd[:, j]
        F[:, j, n + j] = s[idx, j]
    valid = (idx >= 2 * edge) & (idx < t.size - 2 * edge) & ~near_reversal(p.t, p.qd, REVERSAL_GUARD / p.cutoff_hz)
    return F, valid


def near_reversal(t: np.ndarray, v: np.ndarray, guard_s: float) -> np.ndarray:
    """(N,) True at the samples within guard_s of a sign change of any joint's velocity v (N, n)."""
    near = np.zeros(t.size, dtype=bool)
    for j in range(v.shape[1]):
        zc = np.flatnonzero(np.signbit(v[1:, j]) != np.signbit(v[:-1, j]))
        for tz in 0.5 * (t[zc] + t[zc + 1]):
            near |= np.abs(t - tz) < guard_s
    return near


def split(fit: BaseFit, n: int) -> BaseFit:
    """The inertial part of a fit whose parameters are [friction (2n); base]: see the module docstring."""
    k = 2 * n
    return replace(fit, beta=fit.beta[k:], std=fit.std[k:], cov=fit.cov[k:, k:], R=fit.R[k:, k:])


def adjust(fit: BaseFit, beta_c: np.ndarray, joints: list[str], smoothing_velocity: float,
           stribeck_velocity: float, warn: Callable[[str], None] | None = None) -> tuple[np.ndarray, FrictionEstimate]:
    """The friction that goes with the consistent base vector beta_c ([b; f_c] of length 2n) and the estimate
    to write, negatives handled as the module docstring says."""
    n = len(joints)
    k = 2 * n
    R = fit.R
    phi = fit.beta[:k] - np.linalg.solve(R[:k, :k], R[:k, k:] @ (beta_c - fit.beta[k:]))
    std = fit.std[:k]
    labels = [f"{w} {j}" for w in ("viscous", "coulomb") for j in joints]
    clipped = []
    for i in np.flatnonzero(phi < 0):
        if phi[i] < -NEG_SIGMAS * std[i]:
            raise SpecError(f"identify --friction: the {labels[i]} friction comes out negative, {phi[i]:.4g} +- "
                            f"{std[i]:.2g}, more than {NEG_SIGMAS:g} standard errors below 0: the friction model "
                            "does not fit these logs (a spring, a torque offset, a sign convention?); identify "
                            "without --friction")
        clipped.append(labels[i])
        if warn is not None:
            warn(f"identify: warning: {labels[i]} friction {phi[i]:.3g} +- {std[i]:.2g} is negative but within "
                 f"{NEG_SIGMAS:g} standard errors of 0: written as 0")
    out = np.maximum(phi, 0.0)
    return phi, FrictionEstimate(out[:n], out[n:], std[:n], std[n:], smoothing_velocity, stribeck_velocity,
                                 tuple(clipped))
