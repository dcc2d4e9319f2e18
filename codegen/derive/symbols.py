"""symbols.py - the namespace of the derivation's own symbols, and plain evaluation of expressions that use it."""
from __future__ import annotations

from collections.abc import Callable, Collection, Sequence
from typing import Any

import sympy as sp

SEPARATOR = ":"     # not a C identifier character: see internal_name
MAX_MULTIPLE = 4    # the largest integer multiple of an angle expanded by the angle-sum rule (angle_sum)


def internal_name(kind: str, *parts: str) -> str:
    """The name of an internal symbol: "kind:part:...".

    ':' is not a C identifier character, so no user name (mechanism.check_identifier keeps
    those to C identifiers) equals an internal name; and the parts come back by splitting at
    ':', so two different (kind, parts) never give one name. Coordinates alone keep their
    user names as symbol names.
    """
    return SEPARATOR.join((kind, *parts))


def symbol(kind: str, *parts: str) -> sp.Symbol:
    """The real internal symbol internal_name(kind, *parts)."""
    return sp.Symbol(internal_name(kind, *parts), real=True)


def angle_sum(angle: sp.Expr, angles: Collection[sp.Basic],
              constants: Collection[sp.Basic]) -> list[tuple[int | None, sp.Expr]] | None:
    """`angle` as the angle-sum rule's terms, or None when it is not such a sum: (k, a) for a term k·a with
    a one of `angles` and k an integer, 0 < |k| <= MAX_MULTIPLE, (None, term) for a term in `constants` only.

    The kernels build the sine and cosine of such an angle from the (cos, sin) of its angles
    (emit.to_casadi.Translator.unit); the one derivation asks the same question of the model
    (derivation.reads_dependent_angle), so both follow this one rule.
    """
    terms: list[tuple[int | None, sp.Expr]] = []
    for term in sp.Add.make_args(angle):
        coeff, rest = term.as_coeff_Mul()
        if rest in angles and coeff.is_Integer and 0 < abs(int(coeff)) <= MAX_MULTIPLE:
            terms.append((int(coeff), rest))
        elif term.free_symbols <= set(constants):
            terms.append((None, term))
        else:
            return None
    return terms


def evaluate(defs, env: dict[sp.Symbol, float]) -> dict[sp.Symbol, float]:
    """env extended by every intermediate symbol of `defs`, evaluated in order (floats)."""
    out = dict(env)
    for sym, e in defs:
        out[sym] = float(e.xreplace(out))
    return out


def permutation_sign(order: Sequence[int]) -> int:
    """The sign of the permutation `order` of 0..n-1."""
    sign, seen = 1, list(order)
    for i in range(len(seen)):
        while seen[i] != i:
            j = seen[i]
            seen[i], seen[j] = seen[j], seen[i]
            sign = -sign
    return sign


# What lambdify gives: a plain function of numbers (floats, or numpy arrays), whose results SymPy does not type.
NumericFunction = Callable[..., Any]


def lambdify(args: Sequence[sp.Symbol], expr: object, modules: str = "math", cse: bool = False) -> NumericFunction:
    """sympy.lambdify of `expr` (an expression, a matrix or nested lists of them) in `args`, with
    every argument renamed to a positional name first.

    Neither an internal name (not a Python identifier) nor a user coordinate named like a
    function of `modules` (a joint called `cos` or `math`) then reaches the generated Python,
    and the renaming is one substitution per expression, where lambdify's own substitutes
    once per argument. Every free symbol of `expr` must be an argument. `cse` prints common
    subexpressions once (for expressions whose trees share subtrees, such as kinematics3d's chains).
    """
    positional = [sp.Symbol(f"_x{i}") for i in range(len(args))]
    mapping = dict(zip(args, positional))
    free: set[sp.Basic] = set()

    def rename(e: object) -> object:
        if isinstance(e, (list, tuple)):
            return [rename(x) for x in e]
        ex: sp.Basic = e if isinstance(e, (sp.Basic, sp.MatrixBase)) else sp.sympify(e)
        out = ex.xreplace(mapping)
        free.update(out.free_symbols)
        return out

    renamed = rename(expr)
    if not free <= set(positional):
        raise ValueError(f"lambdify: free symbols that are not arguments: {sorted(map(str, free - set(positional)))}")
    return sp.lambdify(positional, renamed, modules, cse=cse)
