"""sigma.py - the parameterization q' = σ(q) in closed form, by circle intersection for a two-link dyad."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .errors import SpecError
from .reduce import Defs, Reduced

ASSEMBLY_MODES = ("default", "mirror")


@dataclass(frozen=True)
class Sigma:
    """σ(q) as expressions in the independent coordinates q, with its closure test.

    `defs` are evaluated in order first. The loop closes iff every `reach` > 0 and
    every `margin` ≥ 0; σ is only meaningful then. `qp` is q' with the dependent
    angles wrapped to (−π, π].
    """

    q: sp.Matrix
    defs: Defs
    reach: tuple[sp.Expr, ...]      # A² + B² per loop
    margin: tuple[sp.Expr, ...]     # A² + B² − C² per loop
    qp: sp.Matrix


def wrap(angle: sp.Expr) -> sp.Expr:
    """`angle` wrapped to (−π, π]."""
    return angle - 2 * sp.pi * sp.ceiling((angle - sp.pi) / (2 * sp.pi))


def closed_form(red: Reduced, assembly: str = "default") -> Sigma:
    """Solve each loop as a dyad: the tips of links a and b meet, their last joints being the dependent ones.

    With d = E_b − E_a the vector between the dyad's elbows, the tip P = E_b + a_b e(θ_b)
    lies at a_a from E_a, so A cos θ_b + B sin θ_b = C with A = 2 a_b d_x, B = 2 a_b d_y,
    C = a_a² − a_b² − |d|². Then θ_b = atan2(B, A) ∓ acos(C/√(A²+B²)) and
    θ_a = atan2(d_y + a_b sin θ_b, d_x + a_b cos θ_b). The branch "−" gives
    sin(θ_a − θ_b) ≥ 0, which with the column order of φ_p fixes the sign of det ψ_q';
    `assembly` picks the mechanism's default sign or its mirror.
    """
    if assembly not in ASSEMBLY_MODES:
        raise SpecError(f"assembly mode: expected one of {', '.join(ASSEMBLY_MODES)}, got {assembly!r}")
    kin = red.free.kin
    mech = kin.mechanism
    names = list(mech.coordinates)
    indep_syms = {kin.q[i] for i in red.indep}
    want = mech.assembly_sign * (1 if assembly == "default" else -1)
    defs: list[tuple[sp.Symbol, sp.Expr]] = []
    reach, margin = [], []
    solved: dict[int, sp.Expr] = {}

    def define(name: str, expr: sp.Expr) -> sp.Symbol:
        sym = sp.Symbol(name, real=True)
        defs.append((sym, expr))
        return sym

    for k, loop in enumerate(mech.loops):
        ja, jb = mech.joint_of(loop.a), mech.joint_of(loop.b)
        ia, ib = names.index(ja.name), names.index(jb.name)
        ea, eb = kin.poses[loop.a].joint, kin.poses[loop.b].joint
        if ia not in red.passive or ib not in red.passive or not (ea.free_symbols | eb.free_symbols) <= (
                indep_syms | set(kin.params)):
            raise SpecError(
                f"{mech.source}: loop {k} ({loop.a}-{loop.b}) is not a dyad closed by two dependent "
                "revolute joints whose elbows depend only on the independent coordinates; "
                "no closed-form σ is known for it")
        la = sp.Symbol(f"a_{loop.a}", real=True)
        lb = sp.Symbol(f"a_{loop.b}", real=True)
        dx = define(f"dx_{k}", eb[0] - ea[0])
        dy = define(f"dy_{k}", eb[1] - ea[1])
        A = define(f"A_{k}", 2 * lb * dx)
        B = define(f"B_{k}", 2 * lb * dy)
        Cc = define(f"C_{k}", la**2 - lb**2 - dx**2 - dy**2)
        r2 = define(f"reach_{k}", A**2 + B**2)
        reach.append(r2)
        margin.append(r2 - Cc**2)
        # sin(θ_a − θ_b) ≥ 0 on the "−" branch; det φ_p = ± a_a a_b sin(θ_a − θ_b) by column order.
        column_sign = 1 if red.passive.index(ia) < red.passive.index(ib) else -1
        branch = -1 if want == red.det_sign * column_sign else 1
        gamma = sp.acos(sp.Max(-1, sp.Min(1, Cc / sp.sqrt(r2))))
        tb = define(f"theta_{loop.b}", sp.atan2(B, A) + branch * gamma)
        ta = define(f"theta_{loop.a}", sp.atan2(dy + lb * sp.sin(tb), dx + lb * sp.cos(tb)))
        solved[ia] = wrap(ta - (kin.poses[loop.a].theta - kin.q[ia]))
        solved[ib] = wrap(tb - (kin.poses[loop.b].theta - kin.q[ib]))
    if set(solved) != set(red.passive):
        raise SpecError(f"{mech.source}: the loops do not determine every dependent coordinate")
    qp = sp.Matrix([solved.get(i, kin.q[i]) for i in range(len(names))])
    q = sp.Matrix([kin.q[i] for i in red.indep])
    return Sigma(q, tuple(defs), tuple(reach), tuple(margin), qp)
