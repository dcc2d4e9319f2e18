"""to_casadi.py - SymPy expressions to CasADi SX graphs: the project's only translation between the two."""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import casadi as ca
import sympy as sp

from codegen.derive.symbols import angle_sum

_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan, sp.asin: ca.asin, sp.acos: ca.acos,
    sp.atan: ca.atan, sp.exp: ca.exp, sp.log: ca.log, sp.tanh: ca.tanh, sp.sinh: ca.sinh,
    sp.cosh: ca.cosh, sp.Abs: ca.fabs, sp.ceiling: ca.ceil, sp.floor: ca.floor, sp.sign: ca.sign,
}


def exact_value(expr: sp.Expr) -> float:
    """A constant SymPy expression as a double, evaluated by mpmath (30 digits) and rounded once.

    Every literal of the generated C is made this way or is a double of the file (docs/pipeline.md,
    "Byte-identical on every machine"): CasADi folds a function of constants with the C library (libm's
    sin, pow, atan2: glibc chooses an FMA variant per CPU), and math.cos is libm's too, so their last bit
    may differ between machines; mpmath's is pure Python, the same everywhere.
    """
    return float(sp.N(expr, 30))


def _fold(fn, sym_fn, args: list[ca.SX]) -> ca.SX:
    """fn(*args), with a function of constants evaluated by exact_value instead of CasADi's libm folding."""
    if all(a.is_constant() for a in args):
        return ca.SX(exact_value(sym_fn(*[sp.Float(float(a)) for a in args], evaluate=False)))
    return fn(*args)


def nonzero(d: ca.SX) -> ca.SX:
    """d, or 1 where d is exactly zero: a divisor that never divides by zero and is d itself elsewhere."""
    return d + ca.eq(d, 0)


def reciprocal(d: ca.SX) -> ca.SX:
    """1/d as a node that products keep: CasADi rewrites x * (1/d) as x / d, one division per product, where
    0.5 * (2/d) (the same value: scaling by powers of two is exact) stays one division, each product a
    multiplication, and the division can start as soon as d is known, before the numerators are."""
    return 0.5 * (2.0 / d)


class Translator:
    """Translate SymPy trees into one SX graph; identical subtrees map to the same SX node.

    `inputs` maps SymPy symbols to SX; `constants` maps parameter symbols to their
    numeric values (substituted as literals); `defs` are (symbol, expression)
    pairs, translated in order on first use, so later expressions may refer to them.

    `guarded` holds divisor symbols d whose reciprocal 1/d becomes 1/(d + (d == 0)):
    the very same value wherever d ≠ 0, and no division by zero where d = 0. The reciprocal
    of a definition (or a guarded divisor) is computed once and multiplied (`reciprocal`).

    `trig` maps angle symbols to SX (cos, sin) pairs. A sine or cosine of an integer
    combination of those angles plus a constant is then built by the angle-sum rule
    from the pairs, so the C calls no libm function for it (a few multiplications
    instead of a sin or cos call each); any other argument falls back to sin/cos.
    """

    def __init__(self, inputs: Mapping[sp.Symbol, ca.SX], constants: Mapping[sp.Symbol, float],
                 defs: Iterable[tuple[sp.Symbol, sp.Expr]] = (),
                 trig: Mapping[sp.Symbol, tuple[ca.SX, ca.SX]] | None = None,
                 guarded: Iterable[sp.Symbol] = ()) -> None:
        self.memo: dict[sp.Basic, ca.SX] = dict(inputs)
        self.constants = dict(constants)
        for sym, value in constants.items():
            self.memo.setdefault(sym, ca.SX(float(value)))
        self.defs = dict(defs)
        self.trig = dict(trig or {})
        self.guarded = set(guarded)
        self.units: dict[sp.Basic, tuple[ca.SX, ca.SX] | None] = {}

    def __call__(self, expr: sp.Basic) -> ca.SX:
        hit = self.memo.get(expr)
        if hit is not None:
            return hit
        out = self._translate(expr)
        self.memo[expr] = out
        return out

    def matrix(self, exprs: Iterable[sp.Basic]) -> ca.SX:
        """A column SX of the translated expressions."""
        return ca.vertcat(*[self(e) for e in exprs])

    def unit(self, angle: sp.Expr) -> tuple[ca.SX, ca.SX] | None:
        """(cos, sin) of `angle` by the angle-sum rule from `trig`, or None when it is not such a sum."""
        if angle in self.units:
            return self.units[angle]
        terms = angle_sum(angle, self.trig, self.constants)
        out: tuple[ca.SX, ca.SX] | None = None
        if terms is not None:
            c, s = ca.SX(1.0), ca.SX(0.0)
            for coeff, term in terms:
                if coeff is not None:
                    tc, ts = self.trig[term]
                    if coeff < 0:
                        ts = -ts
                    for _ in range(abs(coeff)):
                        c, s = c * tc - s * ts, s * tc + c * ts
                else:
                    value = term.xreplace(self.constants)
                    tc, ts = ca.SX(exact_value(sp.cos(value))), ca.SX(exact_value(sp.sin(value)))
                    c, s = c * tc - s * ts, s * tc + c * ts
            out = (c, s)
        self.units[angle] = out
        return out

    def _translate(self, e: sp.Basic) -> ca.SX:
        if isinstance(e, sp.Symbol):
            if e in self.defs:
                return self(self.defs[e])
            raise KeyError(f"to_casadi: symbol {e} is neither an input, a parameter nor a definition")
        if e.is_Number or e in (sp.pi, sp.E):
            return ca.SX(float(e))
        if isinstance(e, sp.Add):
            terms = [self(a) for a in e.args]
            out = terms[0]
            for t in terms[1:]:
                out = out + t
            return out
        if isinstance(e, sp.Mul):
            factors = [self(a) for a in e.args]
            out = factors[0]
            for f in factors[1:]:
                out = out * f
            return out
        if isinstance(e, sp.Pow):
            base, ex = e.args
            b = self(base)
            if ex == -1 and base in self.guarded:
                return reciprocal(nonzero(b))
            if ex == -1 and base in self.defs:
                return reciprocal(b)
            if ex == sp.Rational(1, 2):
                return ca.sqrt(b)
            if ex == -sp.Rational(1, 2):
                return 1 / ca.sqrt(b)
            if ex.is_Integer:
                k = int(ex)
                p = {1: b, 2: b * b, 3: b * (b * b), 4: (b * b) * (b * b)}.get(abs(k))
                if p is None:
                    p = ca.power(b, abs(k))
                return p if k > 0 else 1 / p
            return _fold(ca.power, sp.Pow, [b, self(ex)])
        if isinstance(e, sp.atan2):
            return _fold(ca.atan2, sp.atan2, [self(e.args[0]), self(e.args[1])])
        if isinstance(e, (sp.Min, sp.Max)):
            op = ca.fmin if isinstance(e, sp.Min) else ca.fmax
            args = [self(a) for a in e.args]
            out = args[0]
            for a in args[1:]:
                out = op(out, a)
            return out
        if isinstance(e, (sp.sin, sp.cos)) and self.trig:
            pair = self.unit(e.args[0])
            if pair is not None:
                return pair[0] if isinstance(e, sp.cos) else pair[1]
        fn = _UNARY.get(type(e))
        if fn is not None:
            return _fold(fn, type(e), [self(e.args[0])])
        raise NotImplementedError(f"to_casadi: no translation for {type(e).__name__}: {e}")
