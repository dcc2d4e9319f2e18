"""sampled_bounds.py - Theorem 2.1's quantities on a grid of the region, from the compiled C: evidence, not a proof.

The route `ccgen certify` takes where the interval route (gain_bounds.py) cannot
bound the model: a spatial mechanism (its ρ is a numeric solve in the kernels,
no symbolic reduced model) or a σ by Newton. On a regular grid of the region it
evaluates, with the compiled library, σ's status, det ψ_q' and ∂g/∂q by central
differences of the compiled g(q). ∂g/∂q is the Hessian of V(σ(q)), so it is
symmetric: the largest asymmetry of the differenced matrix measures the
differencing error, and the norm is taken of its symmetric part. Between grid
points nothing is proved; the margins below (the largest change of each
quantity between neighbouring grid points, added to the sampled extreme) are
an estimate of how far it can move between samples, exact only if it is no
steeper between samples than between neighbours.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from typing import Protocol

import numpy as np


class SampledModel(Protocol):
    """What the sampled route evaluates: σ's status, det ψ_q' and g at rows of q (a compiled Library, or
    sweep.certify's PlantGravity for a perturbed plant); each returns (values, status per row)."""

    def sigma(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def det(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...
    def gravity(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]: ...

# grid points per axis, by the number of coordinates (the Delta: 31³ = 29,791 points, 2° apart on a 60° box)
PER_AXIS = {1: 2001, 2: 241, 3: 31, 4: 11, 5: 7}
PER_AXIS_MORE = 5
FD_STEP = 1e-5       # rad (m for a prismatic coordinate): truncation h²|g'''|/6 and rounding eps|g|/h both
                     # below 1e-8 of |∂g/∂q| for the built-ins (the measured asymmetry is reported)
FD_TRUST = 1e-6     # the differenced ∂g/∂q counts only if symmetric to this fraction of the sampled maximum
BATCH = 8192         # grid points evaluated at a time (2n + 1 gravity calls each)


@dataclass(frozen=True)
class Sampled:
    """What the grid showed (nothing between its points is proved)."""

    per_axis: int
    points: int
    spacing: tuple[float, ...]       # grid step per coordinate, rad (m)
    assembled: int                   # points where σ returned status 0
    beta_sampled: float              # max ‖∂g/∂q‖₂ over the points, N m/rad
    beta_step: float                 # largest change of ‖∂g/∂q‖₂ between neighbouring points
    beta_at: tuple[float, ...]       # where beta_sampled is, rad (m)
    fd_asymmetry: float              # max |∂g/∂q − (∂g/∂q)ᵀ| over the points: the differencing error
    min_abs_det: float
    det_step: float                  # largest change of det ψ_q' between neighbouring points
    det_signs: tuple[int, ...]       # the signs det ψ_q' takes on the grid

    @property
    def beta_estimate(self) -> float:
        """The sampled maximum plus one neighbour step: the bound the sampled route compares k_p with."""
        return self.beta_sampled + self.beta_step

    @property
    def det_estimate(self) -> float:
        """The sampled minimum of |det ψ_q'| less one neighbour step."""
        return self.min_abs_det - self.det_step


def grid(region: np.ndarray, per_axis: int) -> np.ndarray:
    """The grid's points, (per_axis**n, n), in C order of the axes."""
    axes = [np.linspace(region[i, 0], region[i, 1], per_axis) for i in range(region.shape[0])]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def gravity_jacobian(lib: SampledModel, q: np.ndarray, h: float = FD_STEP) -> tuple[np.ndarray, np.ndarray]:
    """∂g/∂q at rows of q by central differences of the compiled g: ((rows, n, n) [i, j] = ∂g_i/∂q_j, ok)."""
    n = q.shape[1]
    cols, ok = [], np.ones(q.shape[0], dtype=bool)
    for k in range(n):
        e = np.zeros(n)
        e[k] = h
        gp, sp = lib.gravity(np.ascontiguousarray(q + e))
        gm, sm = lib.gravity(np.ascontiguousarray(q - e))
        ok &= (sp == 0) & (sm == 0)
        cols.append((gp - gm) / (2 * h))
    return np.stack(cols, axis=2), ok


def _step(values: np.ndarray, shape: tuple[int, ...]) -> float:
    """The largest |difference| between neighbours along any axis of a grid of values (NaN where unknown)."""
    v = values.reshape(shape)
    steps = [np.nanmax(np.abs(np.diff(v, axis=i))) for i in range(len(shape)) if shape[i] > 1]
    return float(max(steps)) if steps else 0.0


def sample(lib: SampledModel, region: np.ndarray, progress=None) -> Sampled:
    """Evaluate the grid over `region` ((n, 2), rad or m) with the compiled library."""
    n = region.shape[0]
    per = PER_AXIS.get(n, PER_AXIS_MORE)
    pts = grid(region, per)
    norm = np.full(len(pts), np.nan)
    det = np.full(len(pts), np.nan)
    asym = 0.0
    assembled = 0
    for i in range(0, len(pts), BATCH):
        q = np.ascontiguousarray(pts[i:i + BATCH])
        _, st = lib.sigma(q)
        d, dst = lib.det(q)
        J, ok = gravity_jacobian(lib, q)
        ok &= st == 0
        assembled += int(np.count_nonzero(st == 0))
        det[i:i + len(q)] = np.where((dst == 0) & (st == 0), d, np.nan)
        if ok.any():
            asym = max(asym, float(np.max(np.abs(J[ok] - np.swapaxes(J[ok], 1, 2)))))
            sym = 0.5 * (J[ok] + np.swapaxes(J[ok], 1, 2))
            norm[i:i + len(q)][ok] = np.linalg.norm(sym, ord=2, axis=(1, 2))
        if progress and (i // BATCH) % 4 == 3:
            progress(f"  sampled {min(i + BATCH, len(pts))}/{len(pts)} points")
    shape = (per,) * n
    finite = np.isfinite(norm)
    where = pts[int(np.nanargmax(norm))] if finite.any() else np.full(n, np.nan)
    signs = tuple(sorted({int(s) for s in np.sign(det[np.isfinite(det)])}))
    return Sampled(
        per_axis=per, points=len(pts), spacing=tuple(float(x) for x in (region[:, 1] - region[:, 0]) / (per - 1)),
        assembled=assembled,
        beta_sampled=float(np.nanmax(norm)) if finite.all() else math.nan,
        beta_step=_step(norm, shape) if finite.all() else math.nan,
        beta_at=tuple(float(x) for x in where), fd_asymmetry=asym,
        min_abs_det=float(np.nanmin(np.abs(det))) if np.isfinite(det).any() else math.nan,
        det_step=_step(det, shape) if np.isfinite(det).all() else math.nan,
        det_signs=signs)
