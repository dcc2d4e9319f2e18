"""dyad_det.py - det φ_p of a closed-form σ from σ's own square roots: the fused model kernels' divisor.

Where every loop is a dyad of two revolute sides, σ already computes each dyad's
root_k = ±√m_k (m_k = A²+B²−C²), and 2 ℓ_o ℓ_r |sin(ψ_o − ψ_r)| = √m_k, which is the
dyad's |det φ_p|; φ_p is block-diagonal over the loops (each dyad's elbows move with the
independent coordinates only), so det φ_p = ± Π_k root_k / 2. The model divides by det φ_p
(ρ = φ_p⁻¹ φ_q and the velocity products), and the product of σ's unit vectors that gives it
otherwise waits for the division by A²+B²: from the root it is ready as soon as √m is, which
shortens the model's longest chain of dependent operations. The identity is not taken on
trust: `matching_sign` compares both forms at sample points of the generated σ and the
root form is used only when they agree to rounding, with one sign everywhere.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import sympy as sp

from codegen.derive.sigma import Sigma, def_name

_SAMPLES = 512        # sample points of q tried (fixed seed: generation stays deterministic)
_MIN_VALID = 32       # of those, where the loops close clear of singularity, at least this many
# the two forms agree to rounding: a few ulps of the operands' scale (the products of unit vectors
# carry ~1e-16 relative; √m carries ~1e-16 |r2| / √m, at most ~1e-13 relative where |det| is
# clear of 1e-3 of its largest value, the points kept)
_REL_TOL = 1e-10


def root_product(sig: Sigma, n_loops: int) -> sp.Expr | None:
    """Π_k root_k / 2 in σ's definitions, when every loop has a root (a revolute–revolute dyad), else None."""
    if sig.kind != "closed" or n_loops < 1:
        return None
    roots = {sym.name: sym for sym, _ in sig.trig_defs}
    names = [def_name(f"root_{k}") for k in range(n_loops)]
    if not all(name in roots for name in names):
        return None
    return sp.Mul(*[roots[name] / 2 for name in names])


def matching_sign(q: ca.SX, cq: ca.SX, revolute: list[bool], reach: ca.SX, margin: ca.SX, det: ca.SX,
                  candidate: ca.SX) -> int | None:
    """s in {+1, -1} with det = s · candidate at every sample q where the loops close (reach > 0, margin > 0)
    and |det| is clear of zero, to rounding; None when they differ anywhere or too few points close."""
    check = ca.Function("det_check", [q, cq], [reach, margin, det, candidate])
    rng = np.random.default_rng(0)
    n = q.numel()
    rows = []
    for _ in range(_SAMPLES):
        x = rng.uniform(-math.pi, math.pi, n)
        c = np.zeros(2 * n)
        for i in range(n):
            if revolute[i]:
                c[2 * i], c[2 * i + 1] = math.cos(x[i]), math.sin(x[i])
        r, m, d, alt = (np.asarray(v, dtype=float).ravel() for v in check(x, c))
        if np.all(r > 0) and np.all(m > 0) and np.isfinite(d[0]) and np.isfinite(alt[0]):
            rows.append((float(d[0]), float(alt[0])))
    if not rows:
        return None
    scale = max(abs(d) for d, _ in rows)
    kept = [(d, a) for d, a in rows if abs(d) >= 1e-3 * scale]
    if len(kept) < _MIN_VALID:
        return None
    sign = 1 if kept[0][0] * kept[0][1] > 0 else -1
    if all(abs(d - sign * a) <= _REL_TOL * abs(d) for d, a in kept):
        return sign
    return None
