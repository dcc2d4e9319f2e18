"""sigma_planar.py - the parameterization q' = σ(q): closed-form dyads where each loop is one, else a Newton specification."""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from codegen.spec.errors import SpecError
from codegen.spec.mechanism import POINT_AXES, AssemblyMode, PlanarMechanism, PointRef
from codegen.derive.reduce_planar import Defs, Reduced, closure_rank, closure_residual, redundant_loop
from codegen.derive.scale import length_scale, power
from codegen.derive.symbols import internal_name, lambdify

# A floor added to A²+B² (m⁴) where it divides, times L⁴ (L = scale.length_scale, m): A²+B² scales
# as L⁴, so a fixed 1e-30 m⁴ would be 1e-6 of it for a 1 µm mechanism. 1e-30 L⁴ is far below A²+B²'s
# last bit wherever it is not itself ~0, which is only where the two elbows coincide; there
# det ψ_q' = 0, so such a configuration is refused as singular anyway.
R2_FLOOR = 1e-30
# Generation-time checks, each relative to the mechanism's own scale (issue 21 §4):
# a branch-choice sample must close with margin/reach ≥ this: margin = reach sin²γ (revolute dyads,
# both m⁴) or ℓ_r² sin²γ (prismatic, m²), γ the elbow's angle from straight, so the elbow is at least
# 1 mrad from straight, and the two branches are told apart by far more than rounding, at any size;
MARGIN_RTOL = 1e-6
# the reference's dependent coordinates must be reproduced to this (rad, or times L for a slide, m):
# they are data typed to ~15 digits, and a branch off by less is the same branch;
MATCH_TOL = 1e-6
# the reference must close its loops to this times L (m): data typed to ~15 digits closes to ~1e-15 L.
CLOSURE_RTOL = 1e-9


def r2_floor(mech) -> sp.Float:
    """R2_FLOOR · L⁴ (m⁴), the floor added to a dyad's A²+B² (and the spatial |d|²) where it divides."""
    return sp.Float(R2_FLOOR * power(length_scale(mech), 4))


@dataclass(frozen=True)
class Sigma:
    """σ(q), either in closed form or as the data of a Newton continuation (the reference, det ψ_q''s sign).

    Closed form ("closed"): `defs` are evaluated in order, then the loops close iff
    every `reach` > 0 and every `margin` ≥ 0, and `qp` is q' with the dependent
    angles wrapped to (−π, π].

    Newton ("newton"): the dependent coordinates solve φ(q, p) = 0 (φ is red.phi,
    its Jacobian red.phi_q's dependent columns), starting from `reference` (q', SI)
    by continuation, on the branch where sign(det ψ_q') = `det_sign`.
    """

    kind: str
    q: sp.Matrix
    det_sign: int
    wrap: tuple[bool, ...]                  # per q' entry: a revolute angle to wrap
    defs: Defs = ()
    reach: tuple[sp.Expr, ...] = ()
    margin: tuple[sp.Expr, ...] = ()
    qp: sp.Matrix | None = None
    reference: tuple[float, ...] = ()
    # The same closed form without inverse trigonometry, for the C: (cos, sin) of every
    # revolute entry of q' (None for a prismatic one), from `defs` and `trig_defs`.
    trig: tuple[tuple[sp.Expr, sp.Expr] | None, ...] = ()
    trig_defs: Defs = ()
    # The assembly rule, checked at every evaluation: (expression in q', required sign) of a sign
    # condition's coordinate, or None for a rule on det psi_q' (whose sign is then `det_sign`).
    rule: tuple[sp.Expr, int] | None = None


def def_name(label: str) -> str:
    """The symbol name of σ's definition `label` (e.g. "dx_0"): in the internal namespace, see internal_name."""
    return internal_name("sig", label)


def wrap(angle: sp.Expr) -> sp.Expr:
    """`angle` wrapped to (−π, π]."""
    return angle - 2 * sp.pi * sp.ceiling((angle - sp.pi) / (2 * sp.pi))


@dataclass(frozen=True)
class Dyad:
    """One loop closed by two dependent joints whose elbows depend only on q."""

    index: int
    rev: PointRef                   # the revolute side's loop point
    other: PointRef                 # the other side's loop point (revolute or prismatic)
    i_rev: int                      # q' index of the revolute side's joint
    i_other: int
    prismatic: bool


def closed_form_possible(mech: PlanarMechanism) -> bool:
    """Whether every loop of `mech` is a dyad, so that σ has a closed form (from the kinematics alone)."""
    from codegen.derive.kinematics_planar import kinematics
    kin = kinematics(mech)
    names = list(mech.coordinates)
    indep = tuple(names.index(c) for c in mech.independent)
    return _loop_dyads(kin, indep, tuple(i for i in range(len(names)) if i not in indep)) is not None


def dyads(red: Reduced) -> list[Dyad] | None:
    """Every loop of the reduced model as a dyad (in loop order), or None when some loop is not one.

    A dyad's elbows depend on the independent coordinates only, so σ closes it by
    one circle-circle (or circle-line) intersection; the singularity analysis reads
    the dyad's points and joints from here.
    """
    return _loop_dyads(red.free.kin, red.indep, red.passive)


def _loop_dyads(kin, indep: tuple[int, ...], passive: tuple[int, ...]) -> list[Dyad] | None:
    mech = kin.mechanism
    if mech.couplings:      # the dyads' closed form knows point loops only: a coupling takes the Newton path
        return None
    names = list(mech.coordinates)
    allowed = {kin.q[i] for i in indep} | set(kin.params)
    out = []
    for k, loop in enumerate(mech.loops):
        ja, jb = mech.joint_of(loop.a.link), mech.joint_of(loop.b.link)
        ia, ib = names.index(ja.name), names.index(jb.name)
        if ia not in passive or ib not in passive or ia == ib:
            return None
        for j in (ja, jb):
            pose = kin.poses[j.link]
            if j.kind == "revolute":
                fixed = pose.origin.free_symbols | pose.theta.subs(kin.q[names.index(j.name)], 0).free_symbols
            else:
                fixed = (pose.origin.subs(kin.q[names.index(j.name)], 0)).free_symbols | pose.theta.free_symbols
            if not fixed <= allowed:
                return None
        if ja.kind == "prismatic" and jb.kind == "prismatic":
            return None
        if ja.kind == "prismatic":
            out.append(Dyad(k, loop.b, loop.a, ib, ia, True))
        else:
            out.append(Dyad(k, loop.a, loop.b, ia, ib, jb.kind == "prismatic"))
    return out


@dataclass(frozen=True)
class _Closed:
    defs: Defs
    reach: list
    margin: list
    qp: sp.Matrix
    trig: tuple[tuple[sp.Expr, sp.Expr] | None, ...]
    trig_defs: Defs


def _closed_form(red: Reduced, dyads: list[Dyad], branches: list[int]) -> _Closed:
    """σ for the given branch (±1) of every dyad: circle–circle or circle–line intersection.

    Revolute side: P = E + ℓ e(ψ), ψ = θ + δ, with (ℓ, δ) the loop point in polar
    form in its link frame. Two revolute sides: with d = E_o − E_r,
    A cos ψ_o + B sin ψ_o = C, A = 2ℓ_o d_x, B = 2ℓ_o d_y, C = ℓ_r² − ℓ_o² − |d|²,
    so ψ_o = atan2(B, A) + branch·acos(C/√(A²+B²)). A prismatic side: P = L0 + s u,
    s = w·u + branch·√(ℓ_r² − (w·n)²) with w = E_r − L0, n ⊥ u.

    The same intersection also gives every unit vector e(ψ) without inverse
    trigonometry: e(ψ_o) = (A C − branch·B·√m, B C + branch·A·√m)/(A² + B²) with
    m = A² + B² − C², and e(ψ_r) = (P − E_r)/ℓ_r. A joint angle sense·(ψ − δ − θ_parent)
    then has (cos, sin) by the angle-sum rule; these are `trig`, for the C kernels.
    """
    kin = red.free.kin
    mech = kin.mechanism
    q = kin.q
    defs: list[tuple[sp.Symbol, sp.Expr]] = []
    trig_defs: list[tuple[sp.Symbol, sp.Expr]] = []
    reach, margin = [], []
    solved: dict[int, sp.Expr] = {}
    trig: dict[int, tuple[sp.Expr, sp.Expr]] = {}

    def define(name: str, expr: sp.Expr, into: list | None = None) -> sp.Symbol:
        sym = sp.Symbol(def_name(name), real=True)
        (defs if into is None else into).append((sym, expr))
        return sym

    def joint_unit(i: int, name: str, c_psi: sp.Expr, s_psi: sp.Expr, offset: sp.Expr) -> None:
        """(cos, sin) of q'_i = sense·(ψ − offset), from e(ψ)."""
        co, so = sp.cos(offset), sp.sin(offset)
        sin = s_psi * co - c_psi * so
        trig[i] = (define(f"c_{name}", c_psi * co + s_psi * so, trig_defs),
                   define(f"s_{name}", -sin if mech.joints[i].sense == -1 else sin, trig_defs))

    def own(i: int, turn: sp.Expr) -> sp.Expr:
        """q'_i from the turn of its link past the joint's zero (ψ − δ − base): times the joint's sense."""
        return wrap(-turn if mech.joints[i].sense == -1 else turn)

    def polar(ref: PointRef) -> tuple[sp.Float, sp.Float]:
        x, y = mech.link(ref.link).point(ref.point)
        return sp.Float(math.hypot(x, y)), sp.Float(math.atan2(y, x))

    def elbow(i: int) -> tuple[sp.Matrix, sp.Expr]:
        """The joint's position and its parent's angle, with the joint's own coordinate at zero."""
        pose = kin.poses[mech.joints[i].link]
        zero = {q[i]: 0}
        return pose.origin.subs(zero), pose.theta.subs(zero)

    for dy, branch in zip(dyads, branches):
        k = dy.index
        er, base_r = elbow(dy.i_rev)
        lr, dr = polar(dy.rev)
        if lr == 0:
            raise SpecError(f"{mech.source}: loop {k}: point {dy.rev} lies on its own joint, so the loop does "
                            "not determine that joint's angle")
        if dy.prismatic:
            joint = mech.joints[dy.i_other]
            eo, base_o = elbow(dy.i_other)
            rot = kin.poses[joint.link].rotation
            axis = sp.Matrix(joint.axis)
            u = rot * axis
            l0 = eo + rot * kin.locals[(dy.other.link, dy.other.point)]
            wu = define(f"wu_{k}", ((er - l0).T * u)[0])
            wn = define(f"wn_{k}", ((er - l0).T * sp.Matrix([-u[1], u[0]]))[0])
            reach.append(sp.Integer(1))
            gap = define(f"gap_{k}", lr**2 - wn**2)
            margin.append(gap)
            s = define(f"s_{k}", wu + branch * sp.sqrt(sp.Max(0, gap)))
            p = l0 + u * s
            psi_r = define(f"psi_{k}", sp.atan2(p[1] - er[1], p[0] - er[0]))
            solved[dy.i_other] = s
            c_r, s_r = (p[0] - er[0]) / lr, (p[1] - er[1]) / lr
        else:
            eo, base_o = elbow(dy.i_other)
            lo, do = polar(dy.other)
            dx = define(f"dx_{k}", eo[0] - er[0])
            dy_ = define(f"dy_{k}", eo[1] - er[1])
            A = define(f"A_{k}", 2 * lo * dx)
            B = define(f"B_{k}", 2 * lo * dy_)
            C = define(f"C_{k}", lr**2 - lo**2 - dx**2 - dy_**2)
            r2 = define(f"reach_{k}", A**2 + B**2)
            reach.append(r2)
            margin.append(r2 - C**2)
            gamma = sp.acos(sp.Max(-1, sp.Min(1, C / sp.sqrt(r2))))
            psi_o = define(f"psio_{k}", sp.atan2(B, A) + branch * gamma)
            psi_r = define(f"psi_{k}", sp.atan2(dy_ + lo * sp.sin(psi_o), dx + lo * sp.cos(psi_o)))
            solved[dy.i_other] = own(dy.i_other, psi_o - do - base_o)
            # |m| and r2 + floor rather than max(0, m) and max(r2, floor): the same wherever the loop
            # closes (m ≥ 0; the floor is far below r2's last bit), finite everywhere else (where the
            # status refuses the result), and free of the libm call fmax compiles to.
            root = define(f"root_{k}", branch * sp.sqrt(sp.Abs(r2 - C**2)), trig_defs)
            r2f = define(f"r2f_{k}", r2 + r2_floor(mech), trig_defs)
            c_o = define(f"cpo_{k}", (A * C - B * root) / r2f, trig_defs)
            s_o = define(f"spo_{k}", (B * C + A * root) / r2f, trig_defs)
            joint_unit(dy.i_other, f"{k}o", c_o, s_o, do + base_o)
            c_r, s_r = (dx + lo * c_o) / lr, (dy_ + lo * s_o) / lr
        solved[dy.i_rev] = own(dy.i_rev, psi_r - dr - base_r)
        joint_unit(dy.i_rev, f"{k}r", c_r, s_r, dr + base_r)
    qp = sp.Matrix([solved.get(i, q[i]) for i in range(len(q))])
    units = tuple(trig.get(i, (sp.cos(q[i]), sp.sin(q[i])) if mech.joints[i].kind == "revolute" else None)
                  for i in range(len(q)))
    return _Closed(tuple(defs), reach, margin, qp, units, tuple(trig_defs))


def _evaluator(red: Reduced, defs: Defs, outputs: list[sp.Expr]) -> Callable[[list[float]], list[float] | None]:
    """A plain-float evaluator of `outputs` at q (used only to choose branches at generation time)."""
    kin = red.free.kin
    qsyms = [kin.q[i] for i in red.indep]
    fns = []
    names = list(qsyms)
    for sym, expr in defs:
        fns.append(lambdify(names, expr.xreplace(kin.params), "math"))
        names.append(sym)
    outs = [lambdify(names, o.xreplace(kin.params), "math") for o in outputs]

    def run(qv: list[float]) -> list[float] | None:
        vals = list(qv)
        try:
            for f in fns:
                vals.append(f(*vals))
            return [float(o(*vals)) for o in outs]
        except (ValueError, ZeroDivisionError):
            return None   # the loop does not close here
    return run


def _det_function(red: Reduced) -> Callable[[list[float]], float]:
    """det ψ_q' as a plain-float function of q' (generation-time branch choice only)."""
    kin = red.free.kin
    full: dict[sp.Symbol, sp.Expr] = {}
    for sym, expr in red.defs:
        full[sym] = expr.xreplace(full)
    fn = lambdify(list(kin.q), full[red.det].xreplace(kin.params), "math")
    return lambda qp: float(fn(*qp))


def _sample_points(red: Reduced, count: int = 400) -> list[list[float]]:
    """Deterministic sample configurations of q, for choosing branches."""
    import random
    rng = random.Random(12345)
    mech = red.free.kin.mechanism
    scale = max(link.length for link in mech.links) or 1.0
    pts = []
    for _ in range(count):
        pts.append([rng.uniform(-math.pi, math.pi) if mech.joints[i].kind == "revolute"
                    else rng.uniform(-2 * scale, 2 * scale) for i in red.indep])
    return pts


def _choose_branches(red: Reduced, dyads: list[Dyad], mech: PlanarMechanism, assembly: AssemblyMode,
                     det_at: Callable[[list[float]], float]) -> tuple[list[int], int]:
    """Pick each dyad's branch from the mechanism's assembly rule; return it and the det ψ_q' sign."""
    rule = mech.assembly
    n_loops = len(dyads)
    flip = -1 if assembly == "mirror" else 1
    if rule.reference is not None:
        from codegen.derive.kinematics_planar import to_link
        ref = to_link(red.free.kin, list(rule.reference))
        qref = [ref[i] for i in red.indep]
        tols = [MATCH_TOL * (length_scale(mech) if j.kind == "prismatic" else 1.0) for j in mech.joints]
        branches = []
        for dy in dyads:
            chosen = None
            for b in (1, -1):
                trial = [1] * n_loops
                trial[dyads.index(dy)] = b
                cf = _closed_form(red, dyads, trial)
                defs, reach, margin, qp = cf.defs, cf.reach, cf.margin, cf.qp
                ev = _evaluator(red, defs, list(qp) + list(reach) + list(margin))
                row = ev(qref)
                if row is None:
                    continue
                got = row[:len(qp)]
                if all(abs(got[i] - ref[i] if mech.joints[i].kind == "prismatic"
                           else math.remainder(got[i] - ref[i], 2 * math.pi)) < tols[i]
                       for i in (dy.i_rev, dy.i_other)):
                    chosen = b
            if chosen is None:
                raise SpecError(f"{mech.source}: [assembly].reference does not close loop {dy.index} "
                                f"({dy.rev} - {dy.other}) on either branch")
            branches.append(chosen * flip)
        cf = _closed_form(red, dyads, branches)
        qpv = _evaluator(red, cf.defs, list(cf.qp))(qref)
        assert qpv is not None, "every loop closed at the reference on the branch chosen for it"
        return branches, 1 if det_at(qpv) > 0 else -1
    if n_loops != 1:
        raise SpecError(f"{mech.source}: [assembly]: with {n_loops} loops, choose the mode by a reference "
                        "configuration (reference = [...])")
    # Find a sample q where both branches close with margin, then compare them there.
    evals: dict[int, tuple[Callable[[list[float]], list[float] | None], int]] = {}
    for b in (1, -1):
        cf = _closed_form(red, dyads, [b])
        defs, reach, margin, qp = cf.defs, cf.reach, cf.margin, cf.qp
        extra = []
        if rule.condition is not None:
            at = dict(zip(red.free.kin.q, qp))
            extra = [c.xreplace(at) for c in red.free.kin.point(rule.condition[0])]
        evals[b] = (_evaluator(red, defs, list(qp) + list(reach) + list(margin) + extra), len(qp))
    closes_somewhere = False
    # what margin is relative to (MARGIN_RTOL): the sample's own reach (A²+B², m⁴), or ℓ_r² (m²) for a prismatic
    # dyad, whose reach is the constant 1; no absolute floor, which at a 7.5 mm crank refused every sample
    if dyads[0].prismatic:
        lr2 = sum(x * x for x in mech.link(dyads[0].rev.link).point(dyads[0].rev.point))
        unit: Callable[[float], float] = lambda reach: lr2          # noqa: E731
    else:
        unit = lambda reach: reach                                  # noqa: E731
    votes: dict[int, int] = {1: 0, -1: 0}     # distinguishing samples where each branch obeys the rule
    first_dets: dict[int, float] = {}         # det psi_q' of each branch at the first of them
    for qs in _sample_points(red):
        maybe = {b: ev(qs) for b, (ev, _) in evals.items()}
        n = evals[1][1]
        vals = {b: v for b, v in maybe.items() if v is not None}
        if len(vals) < len(maybe):
            continue
        if not all(v[n] > 0 and v[n + 1] > MARGIN_RTOL * unit(v[n]) for v in vals.values()):
            continue
        closes_somewhere = True
        dets = {b: det_at(vals[b][:n]) for b in vals}
        if min(abs(d) for d in dets.values()) < 10 * mech.singular_det_tol:
            continue
        if rule.condition is not None:
            _, axis, sign = rule.condition
            coord = {b: vals[b][n + 2 + (0 if axis == "x" else 1)] for b in vals}
            if coord[1] * coord[-1] >= 0:
                continue   # both on one side here: not a distinguishing sample
            votes[1 if (coord[1] > 0) == (sign > 0) else -1] += 1
        else:
            assert rule.det_sign is not None, "the rule is a det sign when it is neither a condition nor a reference"
            votes[1 if (dets[1] > 0) == (rule.det_sign > 0) else -1] += 1
        first_dets = first_dets or dets
    if votes[1] and votes[-1]:
        what = (f"{rule.condition[0]}'s {rule.condition[1]} {'> 0' if rule.condition[2] > 0 else '< 0'}"
                if rule.condition is not None else f"sign(det psi_q') = {rule.det_sign:+d}")
        raise SpecError(f"{mech.source}: [assembly]: no single branch of the closed-form sigma satisfies "
                        f"{what} throughout the workspace: one branch does at {votes[1]} of "
                        f"{votes[1] + votes[-1]} sampled configurations that tell the branches apart, the "
                        f"other at {votes[-1]}; choose the mode by det_sign or a reference configuration")
    if first_dets:
        b = (1 if votes[1] else -1) * flip
        return [b], 1 if first_dets[b] > 0 else -1
    if not closes_somewhere:
        loop = mech.loops[dyads[0].index]
        raise SpecError(f"{mech.source}: loop 0 ({loop.a} = {loop.b}) cannot close: no configuration of the "
                        "independent coordinates assembles it (the links are too short or too long)")
    raise SpecError(f"{mech.source}: [assembly]: found no configuration where the two assembly modes "
                    "can be told apart; give a reference configuration instead")


def _check_redundancy(red: Reduced, dyads: list[Dyad] | None) -> None:
    """Refuse loops that cannot determine the dependent coordinates: rows of φ_q' that are dependent at
    the reference configuration, a dependent joint in no loop, or a dyad whose two joints coincide for
    every q (the last two structurally, with or without a reference)."""
    kin = red.free.kin
    mech = kin.mechanism
    if mech.assembly.reference is not None:
        from codegen.derive.kinematics_planar import to_link
        ref = to_link(kin, list(mech.assembly.reference))
        closed = closure_residual(red, ref) <= CLOSURE_RTOL * length_scale(mech)
        found = redundant_loop(red, ref) if closed else None   # else: reported later
        if found is not None:
            k, rank = found
            loop = mech.loops[k]
            raise SpecError(f"{mech.source}: loop {k} ({loop.a} = {loop.b}) is redundant at [assembly].reference: "
                            f"its closure equations follow from the loops before it (the loops' Jacobian has rank "
                            f"{rank}, not {2 * (k + 1)}), so they do not determine every dependent coordinate")
        if closed and found is None and mech.couplings and closure_rank(red, ref) < red.phi_q.rows:
            names = ", ".join(f"[[coupling]] {c.name}" for c in mech.couplings)
            raise SpecError(f"{mech.source}: the couplings' rows ({names}) depend on the loops' at "
                            f"[assembly].reference (the closure Jacobian has rank {closure_rank(red, ref)}, not "
                            f"{red.phi_q.rows}): a coupling repeats what the loops fix, so the closures do not "
                            "determine every dependent coordinate")
    for i in red.passive:
        if all(x == 0 for x in red.phi_q[:, i]):
            raise SpecError(f"{mech.source}: joint {mech.joints[i].name!r} is dependent but in no loop, so nothing "
                            "determines it; with this count of coordinates another loop must be redundant")
    for dy in dyads or ():
        if dy.prismatic:
            continue
        q = kin.q
        ends = [kin.poses[mech.joints[i].link].origin.subs(q[i], 0) for i in (dy.i_rev, dy.i_other)]
        if all(sp.expand(x) == 0 for x in (ends[0] - ends[1]).xreplace(kin.params)):
            loop = mech.loops[dy.index]
            raise SpecError(f"{mech.source}: loop {dy.index} ({loop.a} = {loop.b}) is redundant: both of its "
                            "joints turn about one point whatever q is, so it fixes only the difference of their "
                            "angles, not the angles")


def parameterization(red: Reduced, assembly: AssemblyMode = "default") -> Sigma:
    """σ for the mechanism: closed form when every loop is a dyad, otherwise the Newton data (`assembly` is
    checked where it is made, in Options)."""
    kin = red.free.kin
    mech = kin.mechanism
    q = sp.Matrix([kin.q[i] for i in red.indep])
    wraps = tuple(j.kind == "revolute" for j in mech.joints)
    loops = dyads(red)
    _check_redundancy(red, loops)
    if loops is not None:
        branches, det_sign = _choose_branches(red, loops, mech, assembly, _det_function(red))
        cf = _closed_form(red, loops, branches)
        rule = None
        if mech.assembly.condition is not None:
            point, axis, sign = mech.assembly.condition
            rule = (kin.point(point)[POINT_AXES.index(axis)], sign * (-1 if assembly == "mirror" else 1))
        return Sigma("closed", q, det_sign, wraps, cf.defs, tuple(cf.reach), tuple(cf.margin), cf.qp,
                     trig=cf.trig, trig_defs=cf.trig_defs, rule=rule)
    if mech.assembly.reference is None:
        raise SpecError(f"{mech.source}: no closed-form σ is known for this mechanism, so the Newton solve "
                        "needs a starting configuration: give [assembly] reference = [...]")
    if assembly == "mirror":
        raise SpecError(f"{mech.source}: the mirror mode needs a closed-form σ; give another reference "
                        "configuration for the other branch")
    ref = mech.assembly.reference
    sub = {**kin.params, **dict(zip(kin.q, ref))}
    residual = max(abs(float(x)) for x in red.phi.xreplace(sub))
    tol = CLOSURE_RTOL * length_scale(mech)
    if residual > tol:
        raise SpecError(f"{mech.source}: [assembly].reference does not close the loops: max |phi| = "
                        f"{residual:.3g} m (expected below {tol:.3g} m, {CLOSURE_RTOL:g} of the mechanism's size)")
    det = _det_function(red)(list(ref))
    if abs(det) < mech.singular_det_tol:
        raise SpecError(f"{mech.source}: [assembly].reference is singular: |det psi_q'| = {abs(det):.3g}")
    return Sigma("newton", q, 1 if det > 0 else -1, wraps, reference=tuple(ref))


