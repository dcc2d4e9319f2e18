"""reduce_planar.py - the reduced model: φ, ψ_q', ρ, ρ̇ and the reduced D, C, g, built from small blocks."""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from codegen.derive.dynamics_planar import FreeDynamics
from codegen.derive.kinematics_planar import coupling_residuals
from codegen.derive.scale import length_scale
from codegen.derive.symbols import internal_name, lambdify, permutation_sign

Defs = tuple[tuple[sp.Symbol, sp.Expr], ...]
DET_PHI_P = internal_name("det", "phi_p")     # the name of det φ_p, the model's only divisor
# A loop adds less than 2 to the rank of φ_q' where its rows' remaining singular value is below this
# fraction of the largest (of φ_q' made dimensionless, see redundant_loop): rounding leaves ~1e-16
# there, a usable configuration ~1e-3 and more; a ratio, so the same at any size.
RANK_TOL = 1e-9


@dataclass(frozen=True)
class Reduced:
    """The reduced model D(q) q̈ + C(q, q̇) q̇ + g(q) = u on q' = σ(q).

    Every expression is in the free coordinates q' and the independent velocities
    q̇ (the q̇' symbols of the independent coordinates). `defs` are intermediate
    symbols (ρ, ρ̇, the dependent velocities, det φ_p) to be evaluated in order
    before the outputs; they keep each expression small and are shared, so no
    matrix is ever simplified or expanded.
    """

    free: FreeDynamics
    indep: tuple[int, ...]      # positions of q in q'
    passive: tuple[int, ...]    # positions of the dependent coordinates in q'
    phi: sp.Matrix              # loop closure φ(q') (m x 1), m
    phi_q: sp.Matrix            # ∂φ/∂q' (m x n')
    psi_q: sp.Matrix            # ψ_q' = [φ_q'; ∂α/∂q'] (n' x n')
    det_sign: int               # det ψ_q' = det_sign · det φ_p
    defs: Defs
    det: sp.Symbol              # det ψ_q' (a def)
    rho: sp.Matrix              # ρ (n' x n), entries in defs
    rho_dot: sp.Matrix          # ρ̇ (n' x n), entries in defs
    qdot: sp.Matrix             # independent velocities q̇ (n x 1)
    D: sp.Matrix
    C: sp.Matrix
    Cqd: sp.Matrix              # C(q, q̇) q̇, formed without C
    g: sp.Matrix
    V: sp.Expr


def reduce(free: FreeDynamics) -> Reduced:
    """ψ_q' = [φ_q'; selection], ρ = ψ_q'⁻¹[0; I], ρ̇ = −ψ_q'⁻¹ψ̇_q'ρ, then D = ρᵀD'ρ, C = ρᵀC'ρ + ρᵀD'ρ̇, g = ρᵀg'.

    The dependent block φ_p is inverted by its adjugate over its determinant, so
    the only division anywhere is by det φ_p.
    """
    kin = free.kin
    mech = kin.mechanism
    q, qd = kin.q, kin.qdot
    names = list(mech.coordinates)
    indep = tuple(names.index(c) for c in mech.independent)
    passive = tuple(i for i in range(len(names)) if i not in indep)
    n, n_full = len(indep), len(names)

    phi = sp.Matrix.vstack(*[kin.point(lp.a) - kin.point(lp.b) for lp in mech.loops])
    if mech.couplings:      # one row each, after the loops' (in joint coordinates: kin.joint in q')
        joint = kin.joint if kin.joint is not None else q
        phi = sp.Matrix.vstack(phi, sp.Matrix(coupling_residuals(kin.params, mech.couplings,
                                                                 lambda c: joint[names.index(c)])))
    phi_q = phi.jacobian(q)
    select = sp.zeros(n, n_full)
    for r, i in enumerate(indep):
        select[r, i] = 1
    psi_q = sp.Matrix.vstack(phi_q, select)
    # det ψ_q' from its block form: columns permuted to (q, p), then the n selection rows moved on top.
    det_sign = permutation_sign(list(indep) + list(passive)) * (-1) ** (n * len(passive))

    defs: list[tuple[sp.Symbol, sp.Expr]] = []

    def define(name: str, expr: sp.Expr) -> sp.Symbol:
        sym = sp.Symbol(name, real=True)
        defs.append((sym, expr))
        return sym

    def dname(kind: str, *parts: object) -> str:
        return internal_name(kind, *map(str, parts))

    phi_i = phi_q.extract(list(range(len(passive))), list(indep))
    phi_p = phi_q.extract(list(range(len(passive))), list(passive))
    adj = phi_p.adjugate()
    det_p = define(DET_PHI_P, phi_p.det(method="berkowitz"))
    det = define(dname("det", "psi"), det_sign * det_p)
    inv_p = adj / det_p     # (m x m) entries: small adjugate expressions over one symbol

    rho = sp.zeros(n_full, n)
    for r, i in enumerate(indep):
        rho[i, r] = 1
    rho_p = -inv_p * phi_i
    for a, i in enumerate(passive):
        for b in range(n):
            rho[i, b] = define(dname("rho", i, b), rho_p[a, b])
    qdot = sp.Matrix([qd[i] for i in indep])
    for a, i in enumerate(passive):
        define(qd[i].name, (rho[i, :] * qdot)[0])   # the dependent velocities q̇'_p = ρ_p q̇

    phi_q_dot = sp.zeros(*phi_q.shape)
    for k in range(n_full):
        phi_q_dot += phi_q.diff(q[k]) * qd[k]
    rho_dot_p = -inv_p * (phi_q_dot * rho)
    rho_dot = sp.zeros(n_full, n)
    for a, i in enumerate(passive):
        for b in range(n):
            rho_dot[i, b] = define(dname("rhodot", i, b), rho_dot_p[a, b])

    # ρ̇ q̇ as a vector: −ψ_q'⁻¹ ψ̇_q' q̇', the loop's velocity-product acceleration, without forming ρ̇
    acc_p = -inv_p * (phi_q_dot * qd)
    rho_dot_qd = sp.zeros(n_full, 1)
    for a, i in enumerate(passive):
        rho_dot_qd[i] = define(dname("acc", i), acc_p[a])
    Dp, Cp, gp = free.D, free.C, free.g
    D = rho.T * Dp * rho
    C = rho.T * Cp * rho + rho.T * Dp * rho_dot
    Cqd = rho.T * (Cp * qd + Dp * rho_dot_qd)
    g = rho.T * gp
    return Reduced(free, indep, passive, phi, phi_q, psi_q, det_sign, tuple(defs), det, rho, rho_dot,
                   qdot, D, C, Cqd, g, free.V)


def closure_residual(red: Reduced, qp: Sequence[float]) -> float:
    """max |φ(q')|, m, at the free-system configuration q' (in red's own coordinates)."""
    kin = red.free.kin
    fn = lambdify(list(kin.q), list(red.phi.xreplace(kin.params)), "math")
    return max(abs(float(x)) for x in fn(*qp))


def closure_rank(red: Reduced, qp: Sequence[float]) -> int:
    """The rank of φ_q' at q' (every row: the loops' and the couplings'), made dimensionless as in
    redundant_loop."""
    kin = red.free.kin
    fn = lambdify(list(kin.q), red.phi_q.xreplace(kin.params).tolist(), "math")
    J = np.array(fn(*qp), dtype=float).reshape(red.phi_q.shape)
    L = length_scale(kin.mechanism)
    J = J / np.array([L if j.kind == "revolute" else 1.0 for j in kin.mechanism.joints])
    if not J.size:
        return 0
    # a coupling row's entries are dimensionless (1 and -P'), so the scale is at least 1
    scale = max(float(np.linalg.norm(J, 2)), 1.0)
    return int(np.sum(np.linalg.svd(J, compute_uv=False) > RANK_TOL * scale))


def redundant_loop(red: Reduced, qp: Sequence[float]) -> tuple[int, int] | None:
    """(k, rank) for the first loop whose two closure rows add less than 2 to the rank of φ_q' at q'.

    At a closed q' that loop's equations are implied, to first order, by the loops before it
    (rank is then the rank of φ_q' up to and including loop k, below 2(k + 1)): the loop is
    redundant there, so the loops do not determine every dependent coordinate. None if the
    loops' rows are independent at q'.
    """
    kin = red.free.kin
    fn = lambdify(list(kin.q), red.phi_q.xreplace(kin.params).tolist(), "math")
    J = np.array(fn(*qp), dtype=float)
    # Dimensionless before the rank test: a revolute column of φ_q' is in m (∝ the mechanism's size L), a
    # prismatic one in m/m, so the revolute columns are divided by L and the threshold is relative to the
    # largest singular value, with no absolute floor (max(1, |J|) made it absolute below 1 m).
    L = length_scale(kin.mechanism)
    J = J / np.array([L if j.kind == "revolute" else 1.0 for j in kin.mechanism.joints])
    scale = float(np.linalg.norm(J, 2))
    if not scale > 0.0:
        return None
    for k in range(len(kin.mechanism.loops)):
        rows = J[:2 * (k + 1)]
        rank = int(np.sum(np.linalg.svd(rows, compute_uv=False) > RANK_TOL * scale))
        if rank < rows.shape[0]:
            return k, rank
    return None
