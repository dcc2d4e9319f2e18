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

The model's 1/det φ_p is then ±2ⁿ / (Π root_k ± DET_FLOOR): one division straight after the
roots, the floor (of Π root_k's constant sign) keeping it finite where a root is zero (a
singular q, refused by the C; a zero divisor would trip -fsanitize=float-divide-by-zero), and
far below the last bit of Π root_k wherever |det φ_p| ≥ DET_TOL.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import sympy as sp

from codegen.derive.reduce_planar import Reduced
from codegen.derive.sigma_planar import Sigma, def_name
from codegen.emit.linalg import row_major, spd_solve
from codegen.emit.to_casadi import Translator

_SAMPLES = 512        # sample points of q tried (fixed seed: generation stays deterministic)
_MIN_VALID = 32       # of those, where the loops close clear of singularity, at least this many
# the two forms agree to rounding: a few ulps of the operands' scale (the products of unit vectors
# carry ~1e-16 relative; √m carries ~1e-16 |r2| / √m, at most ~1e-13 relative where |det| is
# clear of 1e-3 of its largest value, the points kept)
_REL_TOL = 1e-10
DET_FLOOR = 1e-30     # m^(2n): as sigma.R2_FLOOR, representable in a float build too


def root_product(sig: Sigma, n_loops: int) -> sp.Expr | None:
    """Π_k root_k in σ's definitions, when every loop has a root (a revolute–revolute dyad), else None;
    |det φ_p| is this over 2^n_loops."""
    if sig.kind != "closed" or n_loops < 1:
        return None
    roots = {sym.name: sym for sym, _ in sig.trig_defs}
    names = [def_name(f"root_{k}") for k in range(n_loops)]
    if not all(name in roots for name in names):
        return None
    return sp.Mul(*[roots[name] for name in names])


def matching_sign(q: ca.SX, cq: ca.SX, revolute: list[bool], reach: ca.SX, margin: ca.SX, det: ca.SX,
                  roots: ca.SX, n_loops: int) -> tuple[int, int] | None:
    """(s, r): det = s · roots / 2^n_loops at every sample q where the loops close (reach > 0, margin > 0) and
    |det| is clear of zero, to rounding, and r the sign `roots` has at all of them; None when the two forms
    differ anywhere, a sign changes, or too few points close."""
    check = ca.Function("det_check", [q, cq], [reach, margin, det, roots / 2 ** n_loops])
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
    root_sign = 1 if kept[0][1] > 0 else -1
    if all(abs(d - sign * a) <= _REL_TOL * abs(d) and a * root_sign > 0 for d, a in kept):
        return sign, root_sign
    return None


def divided_model(red: Reduced, inputs: dict, params: dict, trig: dict, det_p: sp.Symbol,
                  tau: ca.SX) -> tuple[list[ca.SX], ca.SX, ca.SX]:
    """The model (D row-major, C q̇, g, q̈, pivots) with det φ_p and its reciprocal as the free symbols it returns
    (to be substituted by `root_values`); D symmetric by construction (its upper triangle)."""
    det_in, inv_in = ca.SX.sym("det_p"), ca.SX.sym("inv_det_p")
    # each definition with its common factors taken out (ρ's two terms share a1 a4 / det φ_p: one product
    # of the constants and the reciprocal, then the angle difference), a few multiplications fewer
    # of the parameters' values, so that like terms merge (g's two terms in cos q1: one product)
    defs = [(sym, common_factor(expr.xreplace(params))) for sym, expr in red.defs]
    t = Translator({**inputs, det_p: det_in, 1 / det_p: inv_in}, params, defs, trig, [det_p])
    n = len(red.indep)
    D = ca.reshape(t.matrix(red.D.xreplace(params)), n, n).T
    D = ca.triu(D) + ca.triu(D, False).T
    Cqd, g = t.matrix(red.Cqd.xreplace(params)), t.matrix(red.g.xreplace(params))
    return [row_major(D), Cqd, g, *spd_solve(D, tau - Cqd - g)], det_in, inv_in


def common_factor(expr: sp.Expr) -> sp.Expr:
    """A sum with the factors every term shares taken out, one level deep (sympy's factor_terms recurses and
    costs seconds on a long chain): x a/d + y a/d -> (a/d) (x + y), and a numeric coefficient shared up to its
    sign: 2 x - 2 y -> 2 (x - y)."""
    if not isinstance(expr, sp.Add):
        return expr
    split = [t.as_coeff_Mul() for t in expr.args]
    terms = [sp.Mul.make_args(rest) for _, rest in split]
    shared = set(terms[0]).intersection(*terms[1:])
    c0 = abs(split[0][0])
    scale = c0 if c0 != 0 and all(abs(c) == c0 for c, _ in split) else sp.Integer(1)
    if not shared and scale == 1:
        return expr
    return scale * sp.Mul(*shared) * sp.Add(*[(c / scale) * sp.Mul(*[f for f in t if f not in shared])
                                              for (c, _), t in zip(split, terms)])


def root_values(roots: ca.SX, signs: tuple[int, int], n_loops: int) -> tuple[ca.SX, ca.SX]:
    """det φ_p and 1/det φ_p from Π root_k (`matching_sign`'s signs), the reciprocal floored (DET_FLOOR)."""
    s, r = signs
    scale = 2.0 ** n_loops
    return (s / scale) * roots, (s * scale) / (roots + r * DET_FLOOR)
