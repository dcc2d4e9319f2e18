"""gain_bounds.py - Theorem 2.1's bounds over a region by interval arithmetic: ‖∂g/∂q‖₂, det ψ_q', σ's existence.

Branch-and-bound: each box of a subdivision of the region gets outward-rounded
bounds, and boxes are split until the bound on ‖∂g/∂q‖₂ is within the target.
`ccgen certify` (certify.py) imports this module only when it runs, so the CLI
starts without SymPy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from codegen.certification.interval import Evaluator, Interval
from codegen.derive.derivation import Derivation
from codegen.derive.symbols import lambdify
from codegen.spec.errors import SpecError

MAX_BOXES = 400_000    # boxes evaluated in all, at most


@dataclass(frozen=True)
class Bounds:
    """What one subdivision proved: per-box bounds, and the boxes themselves (rad)."""

    lo: np.ndarray          # (k, n) box corners
    hi: np.ndarray
    beta_ub: np.ndarray     # upper bound of ‖∂g/∂q‖₂ per box
    det_lo: np.ndarray      # bounds of det ψ_q' per box
    det_hi: np.ndarray
    closes: np.ndarray      # the loop provably closes on the whole box
    evaluated: int


class Model:
    """The symbolic quantities certification needs, as interval and float evaluators."""

    def __init__(self, d: Derivation) -> None:
        if d.red is None:       # spatial: ρ is a numeric solve in the kernels, no reduced expressions to bound
            raise SpecError(f"{d.mech.source}: interval certification of a spatial mechanism (dimension 3) is not "
                            "implemented (its bounds need the planar reduced expressions; certify samples instead)")
        if d.sig.kind != "closed":
            raise SpecError(f"{d.mech.source}: certification needs a closed-form sigma (interval bounds "
                            "of a Newton solve are not implemented)")
        self.d = d
        red, kin = d.red, d.kin
        full: dict[sp.Symbol, sp.Expr] = {}
        for sym, expr in red.defs:
            full[sym] = expr.xreplace(full)
        g = red.g.xreplace(full)
        rho = red.rho.xreplace(full)
        self.dg = (g.jacobian(kin.q) * rho)          # ∂g/∂q = ∂g/∂q' · ∂σ/∂q, in q'
        self.det = full[red.det]
        self.n = len(red.indep)
        qp = list(kin.q)        # the derivation's own coordinates (link angles where it uses them)
        self._dg_float = lambdify(qp, self.dg.xreplace(kin.params), "numpy")

    def intervals(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, Interval, Interval, list[Interval]]:
        """Per box: (‖∂g/∂q‖₂ bound, det ψ_q', worst closure margin, [reach...])."""
        d, kin = self.d, self.d.kin
        assert d.sig.qp is not None, "a closed-form σ has its q'"
        q_env = {s: Interval(lo[:, i], hi[:, i]) for i, s in enumerate(d.sig.q)}
        ev_sigma = Evaluator(q_env, kin.params, d.sig.defs)
        qp = [ev_sigma(e) for e in d.sig.qp]
        margins = [ev_sigma(m) for m in d.sig.margin]
        reaches = [ev_sigma(r) for r in d.sig.reach]
        ev = Evaluator(dict(zip(kin.q, qp)), kin.params)
        det = ev(self.det)
        J = [[ev(self.dg[i, j]) for j in range(self.n)] for i in range(self.n)]
        return _norm2_bound(J), det, _min_all(margins), reaches

    def dg_at(self, qp: np.ndarray) -> np.ndarray:
        """∂g/∂q at rows of q' in joint coordinates (rad, m; as the compiled σ returns them), as (k, n, n)."""
        vals = self._dg_float(*self.d.to_own(qp).T)
        return np.moveaxis(np.array(np.broadcast_arrays(*[np.asarray(v, dtype=float) for row in vals
                                                         for v in row])).reshape(self.n, self.n, -1), 2, 0)


def _min_all(xs: list[Interval]) -> Interval:
    out = xs[0]
    for x in xs[1:]:
        out = out.minimum(x)
    return out


def _norm2_bound(J: list[list[Interval]]) -> np.ndarray:
    """An upper bound of the spectral norm of an interval matrix, per box.

    ∂g/∂q is the Hessian of V(σ(q)), so it is symmetric: both off-diagonal
    intervals enclose the same value and their intersection is used. 2×2:
    ‖A‖₂ = |a+d|/2 + √(((a−d)/2)² + b²), evaluated in interval arithmetic (exact,
    so tight on small boxes); otherwise min(‖·‖_F, √(‖·‖₁ ‖·‖_∞)) from entrywise
    magnitudes.
    """
    n = len(J)
    if n == 1:
        return np.maximum(np.abs(J[0][0].lo), np.abs(J[0][0].hi))
    if n == 2:
        a, dd = J[0][0], J[1][1]
        b = Interval(np.maximum(J[0][1].lo, J[1][0].lo), np.minimum(J[0][1].hi, J[1][0].hi))
        half = Interval.point(0.5)
        tr = (a + dd) * half
        s = ((a - dd) * half).power(2) + b.power(2)
        return np.nextafter(np.maximum(np.abs(tr.lo), np.abs(tr.hi)) + s.sqrt().hi, np.inf)
    mag = np.array([[np.maximum(np.abs(x.lo), np.abs(x.hi)) for x in row] for row in J])
    fro = np.sqrt((mag**2).sum(axis=(0, 1)))
    one, inf = mag.sum(axis=0).max(axis=0), mag.sum(axis=1).max(axis=0)
    return np.minimum(fro, np.sqrt(one * inf)) * (1 + 1e-15)


def bound(model: Model, region: np.ndarray, beta_target: float, progress=None) -> Bounds:
    """Subdivide `region` ((n, 2), rad) until every box's bound is ≤ beta_target or the budget runs out.

    Boxes whose closure or det bounds are inconclusive are split as well.
    """
    n = model.n
    per = 8
    axes = [np.linspace(region[i, 0], region[i, 1], per + 1) for i in range(n)]
    grids = np.meshgrid(*[np.arange(per)] * n, indexing="ij")
    idx = np.stack([g.ravel() for g in grids], axis=1)
    lo = np.stack([axes[i][idx[:, i]] for i in range(n)], axis=1)
    hi = np.stack([axes[i][idx[:, i] + 1] for i in range(n)], axis=1)
    done = []
    evaluated = 0
    while len(lo):
        nb, det, margin, reaches = model.intervals(lo, hi)
        evaluated += len(lo)
        closes = (margin.lo > 0) & np.all([r.lo > 0 for r in reaches], axis=0)
        det_ok = (det.lo > 0) | (det.hi < 0)
        settled = (nb <= beta_target) & closes & det_ok
        out_of_budget = evaluated + 2**n * int((~settled).sum()) > MAX_BOXES
        keep = settled | out_of_budget
        done.append((lo[keep], hi[keep], nb[keep], det.lo[keep], det.hi[keep], closes[keep]))
        if progress:
            progress(f"  {evaluated:7d} boxes evaluated, {int((~keep).sum()):6d} to split, "
                     f"bound so far {max(float(np.max(x[2])) if len(x[2]) else 0.0 for x in done):.6g}")
        lo, hi = lo[~keep], hi[~keep]
        if not len(lo):
            break
        mid = 0.5 * (lo + hi)
        new_lo, new_hi = [], []
        for corner in range(2**n):
            bits = [(corner >> i) & 1 for i in range(n)]
            new_lo.append(np.stack([np.where(bits[i], mid[:, i], lo[:, i]) for i in range(n)], axis=1))
            new_hi.append(np.stack([np.where(bits[i], hi[:, i], mid[:, i]) for i in range(n)], axis=1))
        lo, hi = np.concatenate(new_lo), np.concatenate(new_hi)
    cat = [np.concatenate([x[k] for x in done]) for k in range(6)]
    return Bounds(cat[0], cat[1], cat[2], cat[3], cat[4], cat[5].astype(bool), evaluated)
