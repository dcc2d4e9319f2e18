"""interval.py - outward-rounded interval arithmetic on numpy arrays, and SymPy expressions evaluated with it.

An Interval holds arrays `lo` and `hi` (one entry per box). Every operation
rounds outward by one ulp (IEEE +, −, ×, ÷ and sqrt are correctly rounded, so
one ulp covers them) and transcendental functions by two ulps (glibc's sin, cos,
atan2, acos and exp are accurate to under one ulp). A result that cannot be
bounded (division by an interval containing 0, say) is [−inf, inf].

Angles: an atan2 of a box is returned on the branch that keeps it contiguous,
and a `ceiling` (which only occurs in sigma's angle wrapping) is taken at the
box's midpoint. Both shift revolute coordinates by whole turns at most, which
leaves every quantity bounded here unchanged: the model depends on revolute
coordinates only through their sine and cosine.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import sympy as sp

_INF = np.inf


def _down(x: np.ndarray, ulps: int = 1) -> np.ndarray:
    for _ in range(ulps):
        x = np.nextafter(x, -_INF)
    return x


def _up(x: np.ndarray, ulps: int = 1) -> np.ndarray:
    for _ in range(ulps):
        x = np.nextafter(x, _INF)
    return x


class Interval:
    """A vector of closed intervals [lo, hi]."""

    __slots__ = ("lo", "hi")

    def __init__(self, lo, hi=None) -> None:
        lo = np.asarray(lo, dtype=float)
        hi = lo if hi is None else np.asarray(hi, dtype=float)
        bad = np.isnan(lo) | np.isnan(hi)
        self.lo = np.where(bad, -_INF, lo)
        self.hi = np.where(bad, _INF, hi)

    @staticmethod
    def point(x: float) -> Interval:
        """A constant, widened by one ulp each way (it may itself be rounded)."""
        return Interval(_down(np.asarray(float(x))), _up(np.asarray(float(x))))

    def mid(self) -> np.ndarray:
        return 0.5 * (self.lo + self.hi)

    def contains_zero(self) -> np.ndarray:
        return (self.lo <= 0) & (self.hi >= 0)

    def __add__(self, o: Interval) -> Interval:
        return Interval(_down(self.lo + o.lo), _up(self.hi + o.hi))

    def __sub__(self, o: Interval) -> Interval:
        return Interval(_down(self.lo - o.hi), _up(self.hi - o.lo))

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __mul__(self, o: Interval) -> Interval:
        with np.errstate(invalid="ignore"):
            p = np.stack([self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi])
        p = np.where(np.isnan(p), 0.0, p)   # 0 · inf: the bounded factor is exactly 0
        return Interval(_down(p.min(axis=0)), _up(p.max(axis=0)))

    def reciprocal(self) -> Interval:
        zero = self.contains_zero()
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            lo, hi = _down(1.0 / self.hi), _up(1.0 / self.lo)
        return Interval(np.where(zero, -_INF, lo), np.where(zero, _INF, hi))

    def __truediv__(self, o: Interval) -> Interval:
        return self * o.reciprocal()

    def power(self, k: int) -> Interval:
        if k < 0:
            return self.power(-k).reciprocal()
        if k == 0:
            return Interval(np.ones_like(self.lo))
        a, b = self.lo**k, self.hi**k
        if k % 2:
            return Interval(_down(a, k), _up(b, k))
        lo = np.where(self.contains_zero(), 0.0, np.minimum(a, b))
        return Interval(_down(lo, k), _up(np.maximum(a, b), k))

    def sqrt(self) -> Interval:
        return Interval(_down(np.sqrt(np.maximum(self.lo, 0.0))), _up(np.sqrt(np.maximum(self.hi, 0.0))))

    def sin(self) -> Interval:
        lo, hi = self.lo, self.hi
        wide = ~np.isfinite(lo) | ~np.isfinite(hi) | (hi - lo >= 2 * np.pi)
        slack = 4e-16 * (1.0 + np.abs(hi))   # never miss an extremum to rounding
        with np.errstate(invalid="ignore"):
            s_lo, s_hi = np.sin(lo), np.sin(hi)
            k_max = np.floor((hi + slack - np.pi / 2) / (2 * np.pi))
            k_min = np.floor((hi + slack + np.pi / 2) / (2 * np.pi))
        has_max = np.pi / 2 + 2 * np.pi * k_max >= lo - slack
        has_min = -np.pi / 2 + 2 * np.pi * k_min >= lo - slack
        out_lo = np.where(has_min | wide, -1.0, _down(np.minimum(s_lo, s_hi), 2))
        out_hi = np.where(has_max | wide, 1.0, _up(np.maximum(s_lo, s_hi), 2))
        return Interval(np.maximum(out_lo, -1.0), np.minimum(out_hi, 1.0))

    def cos(self) -> Interval:
        half_pi = Interval(_down(np.asarray(np.pi / 2)), _up(np.asarray(np.pi / 2)))
        return (self + half_pi).sin()

    def acos(self) -> Interval:
        lo, hi = np.clip(self.lo, -1.0, 1.0), np.clip(self.hi, -1.0, 1.0)
        return Interval(np.maximum(_down(np.arccos(hi), 2), 0.0), _up(np.arccos(lo), 2))

    def exp(self) -> Interval:
        return Interval(_down(np.exp(self.lo), 2), _up(np.exp(self.hi), 2))

    def minimum(self, o: Interval) -> Interval:
        return Interval(np.minimum(self.lo, o.lo), np.minimum(self.hi, o.hi))

    def maximum(self, o: Interval) -> Interval:
        return Interval(np.maximum(self.lo, o.lo), np.maximum(self.hi, o.hi))


def atan2(y: Interval, x: Interval) -> Interval:
    """The angles of the box y × x, on the branch through its centre's angle (contiguous).

    For a box that excludes the origin the extreme angles are at its corners and
    span less than π. A box containing the origin gets [−π, π] widened to a full turn.
    """
    centre = np.arctan2(y.mid(), x.mid())
    corners = [np.arctan2(yy, xx) for yy in (y.lo, y.hi) for xx in (x.lo, x.hi)]
    rel = np.stack([centre + np.remainder(a - centre + np.pi, 2 * np.pi) - np.pi for a in corners])
    origin = x.contains_zero() & y.contains_zero()
    lo = np.where(origin, centre - np.pi, _down(rel.min(axis=0), 2))
    hi = np.where(origin, centre + np.pi, _up(rel.max(axis=0), 2))
    return Interval(lo, hi)


_UNARY = {sp.sin: Interval.sin, sp.cos: Interval.cos, sp.acos: Interval.acos, sp.exp: Interval.exp}


class Evaluator:
    """Evaluate SymPy expressions on intervals; shared subexpressions are computed once."""

    def __init__(self, env: Mapping[sp.Symbol, Interval], constants: Mapping[sp.Symbol, float],
                 defs: Iterable[tuple[sp.Symbol, sp.Expr]] = ()) -> None:
        self.memo: dict[sp.Basic, Interval] = dict(env)
        for sym, value in constants.items():
            self.memo.setdefault(sym, Interval.point(value))
        self.defs = dict(defs)

    def __call__(self, e: sp.Basic) -> Interval:
        hit = self.memo.get(e)
        if hit is None:
            hit = self.memo[e] = self._eval(e)
        return hit

    def _eval(self, e: sp.Basic) -> Interval:
        if isinstance(e, sp.Symbol):
            if e in self.defs:
                return self(self.defs[e])
            raise KeyError(f"interval: unbound symbol {e}")
        if e.is_Number or e in (sp.pi, sp.E):
            return Interval.point(float(e))
        if isinstance(e, sp.Add):
            out = self(e.args[0])
            for a in e.args[1:]:
                out = out + self(a)
            return out
        if isinstance(e, sp.Mul):
            out = self(e.args[0])
            for a in e.args[1:]:
                out = out * self(a)
            return out
        if isinstance(e, sp.Pow):
            base, ex = e.args
            if ex == sp.Rational(1, 2):
                return self(base).sqrt()
            if ex == -sp.Rational(1, 2):
                return self(base).sqrt().reciprocal()
            if ex.is_Integer:
                return self(base).power(int(ex))
            raise NotImplementedError(f"interval: power {e}")
        if isinstance(e, sp.atan2):
            return atan2(self(e.args[0]), self(e.args[1]))
        if isinstance(e, (sp.Min, sp.Max)):
            vals = [self(a) for a in e.args]
            out = vals[0]
            for v in vals[1:]:
                out = out.minimum(v) if isinstance(e, sp.Min) else out.maximum(v)
            return out
        if isinstance(e, sp.ceiling):
            return Interval(np.ceil(self(e.args[0]).mid()))   # whole turns only: see the module note
        fn = _UNARY.get(type(e))
        if fn is not None:
            return fn(self(e.args[0]))
        raise NotImplementedError(f"interval: no rule for {type(e).__name__}")
