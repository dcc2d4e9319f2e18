"""sigma_spatial_closed.py - σ of a spatial mechanism in closed form where it is a translating platform on three legs.

A spatial mechanism qualifies when

(a) its loops close three point pairs whose platform-side points all move with one
    "platform" chain of three prismatic passive joints with independent axes (the chain's
    parent fixed), so each such point is C_i = A s + c_i with A (3 x 3) and c_i constant
    (s the three slides; P = A s is the platform's translation);
(b) each loop's other side is a "leg": a point on the child link of a universal joint
    whose two coordinates are passive and whose parent chain moves with the independent
    coordinates only, so that the joint's centre B_i and its parent's rotation R_i follow
    from q, and |C_i − B_i| = L_i is the constant length of the offset from B_i to the point;
(c) the passive coordinates are exactly the three slides and the three universals' six angles.

Then, with e_i = B_i − c_i, P solves |P − e_i| = L_i (three spheres). Subtracting the first
from the others gives two planes: with u = e_2 − e_1, w = e_3 − e_1, d = u × w and
h_j = |e_j − e_1|² + L_1² − L_j², x = P − e_1 = x_0 + t d, x_0 = (h_2 (w × d) + h_3 (d × u))/(2|d|²)
(x_0 ⊥ d), and |x| = L_1 gives t = ±√(L_1² − |x_0|²)/|d|. The loops close iff |d|² > 0 (the
centres span a plane) and the margin L_1² − |x_0|² ≥ 0. The branch (the sign of t) is the one
that reproduces the [assembly] reference.

Each universal joint's angles then follow from the forearm direction in its parent frame,
y_i = R_iᵀ(C_i − B_i) = Rot(a_1, θ_1) Rot(a_2, θ_2) v_i, v_i the offset at rest: Paden–Kahan
subproblem 2. The cross's axis a_2 carries v_i to c = α a_1 + β a_2 + γ a_1 × a_2 with
α, β from a_1·y and a_2·v (linear) and γ = ±√γ² (γ² ≥ 0 iff the joint reaches y, here part of
reach), then each angle by subproblem 1 as (cos, sin) without inverse trigonometry:
cos θ_2 = p'·c/|p'|², sin θ_2 = (a_2 × p')·c/|p'|² with p' = v − a_2(a_2·v) constant, and
cos θ_1 = (c·y − (a_1·c)(a_1·y))/|c''|², sin θ_1 = a_1·(c × y)/|c''|², |c''|² = |c|² − (a_1·c)².
γ's sign too is the reference's. If the reference is not reproduced on any branch, or the
mechanism is not of this form, σ stays the Newton solve (closed_parameterization returns None).
"""
from __future__ import annotations

import math

import sympy as sp

from codegen.derive.dynamics_spatial import FreeDynamics3D
from codegen.derive.kinematics_spatial import Kinematics3D
from codegen.derive.scale import length_scale, power
from codegen.derive.sigma_planar import Sigma, def_name, r2_floor
from codegen.derive.symbols import evaluate
from codegen.spec.mechanism_spatial import SpatialJoint

# The reference must be reproduced to this (rad for angles; times L = scale.length_scale for slides, m): it
# is data typed to ~15 digits and closes to 1e-9 relative (spatial_sigma.REFERENCE_RTOL); a branch off by
# less is the same branch.
MATCH_TOL = 1e-6
# Structural tolerances on numbers derived from the file's (unit) axes and offsets: well above rounding,
# far below any real geometry.
AFFINE_TOL = 1e-12       # (ratios, so the same at any size) a platform point's slide coefficients must agree across loops to this (m/m)
RANK_TOL = 1e-9          # |det A| and |p'|/L_i below this: the axes are dependent, the closed form does not apply
# Times L² (m²), added to |c''|² (∝ L²) where it divides: far below its last bit except at a universal's gimbal
# lock (|c''| = 0, where det = 0 and the C refuses); relative, so the same at any size. The sphere part's
# floor on |d|² (∝ L⁴) is sigma.R2_FLOOR times L⁴.
FLOOR = 1e-30


def _exact(x) -> sp.Matrix:
    """A vector or matrix of floats (the file's numbers, or SymPy Floats) as the exact rationals they denote.

    The closed form's constants are computed from these in exact arithmetic, never by NumPy or a BLAS:
    the last bits of a BLAS dot product or inverse depend on the CPU's kernel (OpenBLAS picks one per
    machine), and they would end up as literals in the generated C, which must be the same bytes on
    every machine (docs/pipeline.md, "Byte-identical on every machine").
    """
    rows = x.tolist() if isinstance(x, sp.MatrixBase) else [list(r) if isinstance(r, (list, tuple)) else r
                                                             for r in x]
    return sp.Matrix([[sp.Rational(v) for v in r] if isinstance(r, list) else sp.Rational(r) for r in rows])


def _lit(x: sp.Rational) -> sp.Expr:
    """An exact number as the literal the expressions carry: its double, correctly rounded (0 stays exact)."""
    return sp.Integer(0) if x == 0 else sp.Float(float(x))


def _vec(x: sp.Matrix) -> sp.Matrix:
    """An exact vector or matrix as literals (_lit)."""
    return x.applyfunc(_lit)


def _cross(a: sp.Matrix, b: sp.Matrix) -> sp.Matrix:
    return sp.Matrix([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _dot(a: sp.Matrix, b: sp.Matrix) -> sp.Expr:
    return (a.T * b)[0]


def _legs(kin: Kinematics3D):
    """The structure (a)-(c) of the module doc, or None: per loop (leg ref, platform ref, universal joint), the slides."""
    mech = kin.mechanism
    names = list(mech.coordinates)
    kinds = mech.coordinate_kinds
    indep = {names.index(c) for c in mech.independent}
    if len(mech.loops) != 3 or any(lp.kind != "point" for lp in mech.loops) or mech.couplings:
        return None
    legs, slides = [], None
    for lp in mech.loops:
        found = None
        for leg, plat in ((lp.a, lp.b), (lp.b, lp.a)):
            j = mech.joint_of(leg.link)
            parent_chain = () if j.parent == "base" else kin.frames[j.parent].chain
            chain = set(kin.frames[plat.link].chain)
            if (j.kind == "universal" and set(parent_chain) <= indep and len(chain) == 3
                    and all(kinds[i] == "prismatic" and i not in indep for i in chain)):
                found = (leg, plat, j, tuple(sorted(chain)))
                break
        if found is None:
            return None
        if slides is not None and found[3] != slides:
            return None
        slides = found[3]
        legs.append(found[:3])
    if len({j.name for _, _, j in legs}) != 3:
        return None
    assert slides is not None, "three legs, each with the platform's slides"
    used = set(slides) | {names.index(c) for _, _, j in legs for c in j.coordinates}
    if used != {names.index(c) for c in mech.passive}:
        return None
    return legs, slides


def platform_legs(free: FreeDynamics3D) -> tuple[list[tuple[int, ...]], tuple[int, ...]] | None:
    """Per loop (in order) the q' indices of its leg's universal joint, and the platform's three slides;
    None unless the mechanism has the structure of the module doc (the kernels solve its loops by blocks)."""
    found = _legs(free.kin) if not any(lp.reduced for lp in free.kin.mechanism.loops) else None
    if found is None:
        return None
    names = list(free.kin.mechanism.coordinates)
    legs, slides = found
    return [tuple(names.index(c) for c in j.coordinates) for _, _, j in legs], slides


def _platform_points(kin: Kinematics3D, legs, slides):
    """(A, [c_i]) with C_i = A s + c_i (numbers), or None if a platform point is not affine in the slides."""
    s = [kin.q[i] for i in slides]
    A, cs = None, []
    for _, plat, _ in legs:
        expr = kin.expand(kin.point(plat)).xreplace(kin.params)
        if not expr.free_symbols <= set(s):
            return None
        J = expr.jacobian(s)
        if J.free_symbols:
            return None
        Jn = _exact(J)
        if A is None:
            A = Jn
        elif max(abs(x) for x in Jn - A) > AFFINE_TOL:
            return None
        cs.append(_exact(expr.xreplace({v: 0 for v in s})))
    assert A is not None, "three legs, each with a platform point"
    if abs(A.det()) < RANK_TOL:
        return None
    return A, cs


def _offset(mech, leg, j) -> sp.Matrix:
    """v_i, the leg point's offset from its universal joint's centre in the joint's frame at rest (exact)."""
    point, centre = _exact(mech.link(leg.link).point(leg.point)), _exact(j.child_position)
    return _exact(j.orientation) * (point - centre)


def _needed_defs(kin, exprs) -> list[tuple[sp.Symbol, sp.Expr]]:
    """The kinematics' intermediate definitions that `exprs` use, in their order."""
    need = set().union(*(e.free_symbols for e in exprs))
    out = []
    for sym, e in reversed(kin.defs):
        if sym in need:
            out.append((sym, e))
            need |= e.free_symbols
    return out[::-1]


def _build(free: FreeDynamics3D, legs, slides, A: sp.Matrix, cs: list[sp.Matrix], branch: sp.Expr,
           gammas: list[sp.Expr]):
    """The closed form with branch signs `branch` (the sphere root) and `gammas` (per universal joint),
    numbers or symbols: (defs, trig_defs, reach, margin, qp, trig). `A` and `cs` are exact (_exact), and
    every constant below is computed from them and the file's numbers exactly, then rounded once (_lit)."""
    kin = free.kin
    mech = kin.mechanism
    names = list(mech.coordinates)
    defs: list[tuple[sp.Symbol, sp.Expr]] = []
    trig_defs: list[tuple[sp.Symbol, sp.Expr]] = []

    def define(label: str, expr, into=None):
        if isinstance(expr, sp.Matrix):
            return sp.Matrix([define(f"{label}_{a}", e, into) for a, e in zip("xyz", expr)])
        sym = sp.Symbol(def_name(label), real=True)
        (defs if into is None else into).append((sym, expr))
        return sym

    centres, lengths2, frames = [], [], []
    for k, ((leg, _, j), c) in enumerate(zip(legs, cs)):
        k1 = names.index(j.coordinates[0])
        B = kin.screws[k1].point
        R = sp.eye(3) if j.parent == "base" else kin.frames[j.parent].rotation
        v = _offset(mech, leg, j)
        frames.append((B, R, v))
        centres.append(B - _vec(c))
        lengths2.append(v.dot(v))
    defs += _needed_defs(kin, [x for B, R, _ in frames for x in list(B) + list(R)])
    e = [define(f"e{k}", centres[k]) for k in range(3)]
    L2 = [_lit(x) for x in lengths2]
    u = define("u", e[1] - e[0])
    w = define("w", e[2] - e[0])
    d = define("d", _cross(u, w))
    r2 = define("r2", _dot(d, d))
    h2, h3 = _dot(u, u) + L2[0] - L2[1], _dot(w, w) + L2[0] - L2[2]
    r2f = r2_floor(mech)
    x0 = define("x0", (h2 * _cross(w, d) + h3 * _cross(d, u)) / (2 * (r2 + r2f)))
    margin = define("margin", L2[0] - _dot(x0, x0))
    t = define("t", branch * sp.sqrt(sp.Abs(margin)) / sp.sqrt(r2 + r2f))
    P = define("P", e[0] + x0 + t * d)
    s = _vec(A.inv()) * P
    solved: dict[int, sp.Expr] = {i: s[r] for r, i in enumerate(slides)}
    trig: dict[int, tuple[sp.Expr, sp.Expr]] = {}
    reach = []
    for k, ((_, _, j), (B, R, v), c) in enumerate(zip(legs, frames, cs)):
        a1, a2 = (_exact(x) for x in j.axes)
        cphi, n = a1.dot(a2), a1.cross(a2)
        pv = v - a2 * a2.dot(v)                     # p', constant
        pp = pv.dot(pv)
        y = define(f"y{k}", R.T * (P + _vec(c) - B))      # the forearm in the parent frame
        a1y = define(f"a1y{k}", _dot(_vec(a1), y))
        a2v = a2.dot(v)
        den = cphi * cphi - 1
        alpha = define(f"alpha{k}", (_lit(cphi * a2v) - a1y) / _lit(den))
        beta = define(f"beta{k}", (_lit(cphi) * a1y - _lit(a2v)) / _lit(den))
        g2 = define(f"gamma2_{k}", (L2[k] - alpha**2 - beta**2 - 2 * _lit(cphi) * alpha * beta) / _lit(n.dot(n)))
        reach.append(r2 * g2)
        gam = define(f"gamma{k}", gammas[k] * sp.sqrt(sp.Abs(g2)), trig_defs)
        cvec = define(f"c{k}", alpha * _vec(a1) + beta * _vec(a2) + gam * _vec(n), trig_defs)
        c2 = define(f"cos2_{k}", _dot(_vec(pv / pp), cvec), trig_defs)
        s2 = define(f"sin2_{k}", _dot(_vec(a2.cross(pv) / pp), cvec), trig_defs)
        a1c = alpha + beta * _lit(cphi)
        cc = define(f"cc{k}", _dot(cvec, cvec) - a1c**2 + sp.Float(FLOOR * power(length_scale(mech), 2)), trig_defs)
        c1 = define(f"cos1_{k}", (_dot(cvec, y) - a1c * a1y) / cc, trig_defs)
        s1 = define(f"sin1_{k}", _dot(_vec(a1), _cross(cvec, y)) / cc, trig_defs)
        i1, i2 = (names.index(x) for x in j.coordinates)
        trig[i1], trig[i2] = (c1, s1), (c2, s2)
        solved[i1], solved[i2] = sp.atan2(s1, c1), sp.atan2(s2, c2)
    q = kin.q
    qp = sp.Matrix([solved.get(i, q[i]) for i in range(len(q))])
    units = tuple(trig.get(i, (sp.cos(q[i]), sp.sin(q[i]))) if mech.coordinate_kinds[i] == "revolute" else None
                  for i in range(len(q)))
    return tuple(defs), tuple(trig_defs), tuple(reach), (margin,) * 3, qp, units


def _evaluate(kin, defs, exprs, env) -> list[float]:
    """`exprs` as floats, `defs` evaluated in order from `env` (generation-time checks only)."""
    vals = evaluate(defs, env)
    return [float(x.xreplace(vals)) for x in exprs]


def _structure(kin: Kinematics3D):
    """(legs, slides, A, [c_i]) of the module doc's structure (_legs, _platform_points), or None."""
    found = _legs(kin) if not any(lp.reduced for lp in kin.mechanism.loops) else None    # three rows per loop
    if found is None:
        return None
    legs, slides = found
    plat = _platform_points(kin, legs, slides)
    return None if plat is None else (legs, slides, *plat)


def closed_parameterization(free: FreeDynamics3D, newton: Sigma, mirror: bool = False) -> Sigma | None:
    """σ in closed form (module doc) on the branch of the [assembly] reference, or None where it does not apply.

    `newton` is the Newton data (the reference, checked closed, and the sign of det ψ_q' there).
    `mirror`: the other root of the sphere intersection (the platform mirrored in the plane of the
    sphere centres), each universal joint on the reference's branch; its det_sign is then the
    caller's to set (spatial_sigma), since det ψ_q' changes sign with the root.
    """
    kin = free.kin
    mech = kin.mechanism
    found = _structure(kin)
    if found is None:
        return None
    legs, slides, A, cs = found
    for (leg, _, j) in legs:
        v, a2 = _offset(mech, leg, j), _exact(j.axes[1])
        pv = v - a2 * a2.dot(v)
        if pv.dot(pv) < RANK_TOL**2 * v.dot(v):
            return None                 # the offset lies along the cross's axis: θ_2 is undetermined
    ref = list(newton.reference)
    names = list(mech.coordinates)
    env = {**kin.params, **{kin.q[names.index(c)]: ref[names.index(c)] for c in mech.independent}}
    signs = [sp.Symbol(f"branch{k}") for k in range(4)]
    defs, trig_defs, reach, margin, qp, trig = _build(free, legs, slides, A, cs, signs[0], signs[1:])

    def matches(i: int, got: float) -> bool:
        diff = got - ref[i]
        if mech.coordinate_kinds[i] == "revolute":
            return abs(math.remainder(diff, 2 * math.pi)) < MATCH_TOL
        return abs(diff) < MATCH_TOL * length_scale(mech)

    chosen = []
    for b in (1, -1):
        vals = _evaluate(kin, defs + trig_defs, list(qp) + list(reach) + list(margin),
                         {**env, **{sg: b for sg in signs}})
        if all(matches(i, vals[i]) for i in slides) and all(x > 0 for x in vals[len(qp):len(qp) + 3]) \
                and vals[-1] >= 0:
            chosen.append(b)
    if len(chosen) != 1:
        return None                     # no root (or both: a singular reference) reproduces the reference
    branches = {signs[0]: chosen[0]}
    for k, (_, _, j) in enumerate(legs):
        ok = []
        for b in (1, -1):
            vals = _evaluate(kin, defs + trig_defs, list(qp), {**env, signs[0]: chosen[0],
                                                                **{sg: b for sg in signs[1:]}})
            if all(matches(names.index(c), vals[names.index(c)]) for c in j.coordinates):
                ok.append(b)
        if len(ok) != 1:
            return None
        branches[signs[k + 1]] = ok[0]
    defs, trig_defs, reach, margin, qp, trig = _build(free, legs, slides, A, cs, branches[signs[0]],
                                                      [branches[sg] for sg in signs[1:]])
    got = _evaluate(kin, defs + trig_defs, list(qp), env)
    if not all(matches(i, got[i]) for i in range(len(ref))):
        return None
    if mirror:
        defs, trig_defs, reach, margin, qp, trig = _build(free, legs, slides, A, cs, -branches[signs[0]],
                                                          [branches[sg] for sg in signs[1:]])
    return Sigma("closed", newton.q, newton.det_sign, newton.wrap, defs, reach, margin, qp,
                 reference=newton.reference, trig=trig, trig_defs=trig_defs,
                 rule=_side_rule(kin, legs, defs, env))


def _side_rule(kin, legs, defs, env) -> tuple[sp.Expr, int] | None:
    """The assembly rule checked at run time, or None for the rule of the branch itself, sign(det ψ_q') = the
    reference's (the C's side is then det_sign · det, as for a planar det_sign rule).

    The branch is the reference's by construction: the sphere root is the one on the reference's side of the
    centres' plane, t along d with the reference's sign (det[P − e_i] = t |d|², so the sign of det ψ_q' too),
    and each universal joint's γ has the reference's sign; both are continuous in q wherever the loops close
    and det ψ_q' ≠ 0. No fixed plane enters, so a linear Delta whose carriages lift the platform above any
    plane (z = 0) stays on its branch (issue 21 §13).

    Where the legs hang from fixed revolute pivots (a rotary Delta's motors), the base is the plane of those
    pivots, and the reference declares the platform's side of it: there, the platform on the reference's side
    of the base plane and the centres' normal d on the reference's side of the base's normal (the root along d
    is the reference's side of the base only while d keeps its sense; it tips where an arm swings past the
    base). Where either fails the C refuses (WRONG_BRANCH) rather than return the pose of the other side of
    the base: the rotary Delta's "platform below the base" (issue 13). (expression, +1): it holds where
    expression >= 0.
    """
    plane = _base_plane(kin, legs)
    if plane is None:
        return None
    normal, offset = plane
    by_name = {sym.name: sym for sym, _ in defs}

    def along(label: str) -> sp.Expr:
        return sum((c * by_name[def_name(f"{label}_{a}")] for a, c in zip("xyz", normal) if c != 0), sp.Integer(0))

    terms = []
    for expr in (along("P") - offset, along("d")):
        value = _evaluate(kin, defs, [expr], env)[0]
        if value != 0.0:
            terms.append(expr if value > 0 else -expr)
    if not terms:
        return None
    return (terms[0] if len(terms) == 1 else sp.Min(*terms)), 1


def _base_plane(kin, legs) -> tuple[list[sp.Expr], sp.Expr] | None:
    """(n, n·A_1): the plane of the legs' base pivots A_i, where each leg's parent chain starts at a revolute
    joint on the base and the three span a plane; else None (a prismatic rail has no fixed pivot). Exact
    arithmetic on the file's numbers, n scaled so that its largest entry is ±1 (only its sign is used, and
    an axis-aligned normal gives plain coordinates), each coefficient then one correctly rounded float."""
    mech = kin.mechanism
    names = list(mech.coordinates)
    pivots = []
    for _, _, j in legs:
        chain = () if j.parent == "base" else kin.frames[j.parent].chain
        roots = [r for r in mech.joints if r.parent == "base" and names.index(r.coordinates[0]) in chain]
        if len(roots) != 1 or roots[0].kind != "revolute":
            return None
        pivots.append(sp.Matrix([sp.Rational(x) for x in roots[0].position]))
    n = _cross(pivots[1] - pivots[0], pivots[2] - pivots[0])
    big = max(abs(x) for x in n)
    # collinear pivots (to RANK_TOL of L², n's size) span no plane
    if not big > RANK_TOL * sp.Rational(length_scale(mech)) ** 2:
        return None
    n = n / big
    coeff = [x if x in (0, 1, -1) else sp.Float(float(x)) for x in n]
    offset = _dot(n, pivots[0])
    return coeff, (offset if offset == 0 else sp.Float(float(offset)))


def closed_qp(free: FreeDynamics3D, sig: Sigma, q: list[float]) -> list[float]:
    """q' = σ(q) of a closed-form `sig` as floats (generation-time checks only)."""
    env = {**free.kin.params, **dict(zip(sig.q, q))}
    assert sig.qp is not None, "a closed-form σ has its q'"
    return _evaluate(free.kin, sig.defs + sig.trig_defs, list(sig.qp), env)


def sphere_legs(kin: Kinematics3D) -> tuple[list[tuple[SpatialJoint, sp.Matrix]], tuple[int, ...], sp.Matrix,
                                             list[sp.Matrix]] | None:
    """For the analyses (the 3D singularity map): per loop (in order) its universal joint and the forearm's offset
    v_i (|v_i| = L_i), the platform's slides, A and the c_i (C_i = A s + c_i, exact); None unless the mechanism has
    the structure of the module doc."""
    found = _structure(kin)
    if found is None:
        return None
    legs, slides, A, cs = found
    return [(j, _offset(kin.mechanism, leg, j)) for leg, _, j in legs], slides, A, cs
