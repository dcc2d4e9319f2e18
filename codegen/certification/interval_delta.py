"""interval_delta.py - Theorem 2.1's (a) and (b) proved over a box for a translating platform on three legs (the Delta).

The mechanisms whose σ is derive/sigma_spatial_closed.py's closed form, with each leg's elbow B_i moved by
one independent coordinate θ_i, the masses on the arms (moved by θ only), on the forearms (centre of mass
on the segment B_i C_i) and on the platform (translating). With e_i = B_i(θ_i) − c_i and a_i = P − e_i
= C_i − B_i (the forearm), the loops are |a_i| = L_i, and

- σ: the three-sphere intersection P = e_1 + x0 + t d, t = s √disc / |d| (s the reference's branch),
  enclosed in outward-rounded interval arithmetic (interval.py), then narrowed by the mean-value form
  P(c) + Σ_l ∂P/∂θ_l(box) [−r_l, r_l]. It exists and stays on its branch over the box when disc > 0 and
  |d|² > 0 there (t keeps its sign), the universal joints reach (γ_i² > 0, |c''_i|² > 0) and the C's side
  rule holds: all proved on every box.
- det φ_p = ± det A · det[a_1; a_2; a_3] · Π_i (ω_1i × ω_2i)·a_i (block elimination: each universal's two
  columns span a_i^⊥), with det[a] = t |d|² = s √disc |d| and (ω_1 × ω_2)·a = γ |a_1 × a_2|² (the
  universal's axes, Paden-Kahan's γ); DET_SCALE maps it to ccgen's det ψ_q'.
- g = ∂V/∂θ with V = W(θ) + G·P: the arms and the B_i share of the forearms in W, the platform and the
  C_i share in G. ∂g/∂q = ∇²W + Σ_i λ_i r_i with λ = A⁻ᵀG (A's rows a_i, A⁻¹ = [a_2×a_3, a_3×a_1,
  a_1×a_2]/det), by implicit differentiation of a_i·a_i = L_i²: a_i·∂_jP = a_i·∂_je_i,
  a_i·∂_jkP = a_i·∂_jke_i − b_ik·b_ij (b_ij = ∂_jP − ∂_je_i), and one order higher for the mean-value form
  H(box) ⊂ H(c) + Σ_l ∂_lH(box) [−r_l, r_l], intersected with the natural enclosure.
- ‖H‖₂ ≤ ‖mid H‖₂ + ‖rad H‖₂ (eigenvalues of the two symmetric 3 × 3 matrices, widened by 1e-12 of
  their Frobenius norm for the eigensolver's rounding), boxes bisected until each is within the target.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from codegen.certification.interval import Evaluator, Interval
from codegen.derive.derivation import Derivation
from codegen.derive.sigma_planar import def_name
from codegen.derive.sigma_spatial_closed import platform_legs
from codegen.spec.mechanism_common import PointRef

DET_SCALE = 1.0         # ccgen's det ψ_q' = DET_SCALE · det A · det[a] · Π γ_i |n_i|² (tests/test_certify_delta.py checks it)
KAPPA_TOL = 1e-12       # a forearm's centre of mass off the line B_i C_i by more than this (relative): not covered
CONST_RTOL = 1e-12      # det A and |a1 x a2|^2 come from float solves and products, accurate to a few ulps
EIG_SLACK = 1e-12       # LAPACK's symmetric eigenvalues are backward stable: error << 1e-12 ‖M‖_F

Vec = tuple[Interval, Interval, Interval]


def _add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _scale(s: Interval, a: Vec) -> Vec:
    return (s * a[0], s * a[1], s * a[2])


def _dot(a: Vec, b: Vec) -> Interval:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _meet(a: Interval, b: Interval) -> Interval:
    """a ∩ b (both enclose the same value); a where they do not overlap (rounding at a point box)."""
    lo, hi = np.maximum(a.lo, b.lo), np.minimum(a.hi, b.hi)
    bad = lo > hi
    return Interval(np.where(bad, a.lo, lo), np.where(bad, a.hi, hi))


def _spread(x: Interval, r: np.ndarray) -> Interval:
    """x · [−r, r] (r ≥ 0 per box)."""
    return x * Interval(-r, r)


@dataclass
class DeltaModel:
    """The class's data, from the derivation: per leg its θ index, e_i and its θ-derivatives, L_i², γ's and
    |c''|²'s symbols; W's derivatives; G; the sign s; det A; the side rule."""

    d: Derivation
    theta: list[sp.Symbol]
    leg_theta: list[int]                 # leg i's coordinate index in q
    e: list[list[list[sp.Expr]]]         # e[i][order] = (x, y, z), order 0..3, in θ_{leg_theta[i]}
    L2: list[Interval]
    G: np.ndarray                        # V = W(θ) + G·P + const
    W: dict[tuple[int, ...], sp.Expr]    # nonzero partial derivatives of W, keyed by sorted index tuples
    s: float                             # the branch: t's sign
    det_A: float
    n2: list[float]                      # |a_1 × a_2|² per universal
    sym: dict[str, sp.Symbol]
    defs: tuple = ()
    rule: sp.Expr | None = None
    params: dict = field(default_factory=dict)


def model(d: Derivation) -> DeltaModel | str:
    """The class's model of `d`, or the reason (a sentence) it is not of the class covered here."""
    sig = d.sig
    if d.red is not None or sig.kind != "closed":
        return "sigma is not a spatial closed form"
    kin, free = d.spatial
    mech = kin.mechanism
    assert sig.qp is not None, "a closed-form sigma has its q'"
    legs = platform_legs(free)
    if legs is None:
        return "sigma is not the three-leg closed form"
    leg_coords, slides = legs
    sym = {s.name: s for s, _ in tuple(sig.defs) + tuple(sig.trig_defs)}
    full: dict[sp.Symbol, sp.Expr] = {}
    for s_, e_ in tuple(kin.defs) + tuple(sig.defs):
        full[s_] = e_.xreplace(full)
    theta = list(sig.q)
    names = list(mech.coordinates)
    indep = {names.index(c) for c in mech.independent}
    e_all, leg_theta = [], []
    for k in range(3):
        ek = [full[sym[def_name(f"e{k}_{a}")]].xreplace(kin.params) for a in "xyz"]
        used = set().union(*(x.free_symbols for x in ek)) & set(theta)
        if len(used) != 1:
            return "a leg's elbow moves with more than one coordinate"
        th = used.pop()
        leg_theta.append(theta.index(th))
        e_all.append([[sp.diff(x, th, o) for x in ek] for o in range(4)])
    if sorted(leg_theta) != [0, 1, 2]:
        return "two legs share a coordinate"
    # the platform: s = A⁻¹ P in sigma's q'
    Psym = [sym[def_name(f"P_{a}")] for a in "xyz"]
    Ainv = sp.Matrix([[sp.diff(sig.qp[i], p) for p in Psym] for i in slides])
    if Ainv.free_symbols:
        return "the platform's slides are not linear in P"
    A = np.linalg.inv(np.array(Ainv.tolist(), dtype=float))
    gvec = np.array(mech.gravity, dtype=float)
    G = np.zeros(3)
    W = sp.Integer(0)
    joints = {c: j for j in mech.joints for c in j.coordinates}
    forearms = {joints[names[idx[0]]].link: (k, joints[names[idx[0]]]) for k, idx in enumerate(leg_coords)}
    L2, n2 = [], []
    for k, idx in enumerate(leg_coords):
        j = joints[names[idx[0]]]
        link = mech.link(j.link)
        leg = next(r for lp in mech.loops for r in (lp.a, lp.b) if r.link == j.link)
        diff = [Interval.point(x) - Interval.point(y) for x, y in zip(link.point(leg.point), j.child_position)]
        L2.append(diff[0] * diff[0] + diff[1] * diff[1] + diff[2] * diff[2])
        a1, a2 = (np.array(x, dtype=float) for x in j.axes)
        n2.append(float(np.cross(a1, a2) @ np.cross(a1, a2)))
    for link in mech.links:
        if link.mass == 0.0:
            continue
        chain = set(kin.frames[link.name].chain)
        com = [kin.expand(x).xreplace(kin.params) for x in kin.point(PointRef(link.name, "com"))]
        if chain <= indep:
            W += -link.mass * sum(float(gvec[a]) * com[a] for a in range(3))
        elif chain == set(slides):
            J = np.array([[float(sp.diff(com[a], kin.q[i])) for i in slides] for a in range(3)])
            if np.max(np.abs(J - A)) > 1e-12:
                return f"link {link.name} does not translate with the platform"
            G += -link.mass * gvec
        elif link.name in forearms:
            k, j = forearms[link.name]
            leg = next(r for lp in mech.loops for r in (lp.a, lp.b) if r.link == j.link)
            v = np.array(link.point(leg.point)) - np.array(j.child_position)
            c = np.array(link.com) - np.array(j.child_position)
            kappa = float(c @ v / (v @ v))
            if np.linalg.norm(c - kappa * v) > KAPPA_TOL * np.linalg.norm(v):
                return f"link {link.name}'s centre of mass is off its forearm's line B C"
            B = [full[sym[def_name(f"e{k}_{a}")]].xreplace(kin.params) for a in "xyz"]   # B − c_k: c_k constant
            W += -link.mass * (1 - kappa) * sum(float(gvec[a]) * B[a] for a in range(3))
            G += -link.mass * kappa * gvec
        else:
            return f"link {link.name} has mass and moves with passive coordinates outside the covered legs"
    Wd: dict[tuple[int, ...], sp.Expr] = {}
    for key in [(a,) for a in range(3)] + [(a, b) for a in range(3) for b in range(a, 3)] + \
            [(a, b, c) for a in range(3) for b in range(a, 3) for c in range(b, 3)]:
        expr = sp.diff(W, *[theta[i] for i in key])
        if expr != 0:
            Wd[key] = expr
    ref = {th: float(v) for th, v in zip(theta, [sig.reference[names.index(c)] for c in mech.independent])}
    t_ref = float(full[sym[def_name("t")]].xreplace(kin.params).xreplace(ref))
    unabs = tuple((s_, e_.replace(sp.Abs, lambda x: x)) for s_, e_ in tuple(sig.defs) + tuple(sig.trig_defs))
    return DeltaModel(d, theta, leg_theta, e_all, L2, G, Wd, math.copysign(1.0, t_ref), float(np.linalg.det(A)),
                      n2, sym, unabs, None if sig.rule is None else sig.rule[0], dict(kin.params))


@dataclass
class Enclosure:
    """Per box: the existence conditions' lower bounds, det ψ_q' bounds, ‖∂g/∂q‖₂'s bound, P."""

    exists: np.ndarray
    det_lo: np.ndarray          # lower bound of |det ψ_q'|
    beta: np.ndarray            # upper bound of ‖∂g/∂q‖₂ (inf where σ is not proved)
    H: list[list[Interval]]
    g: list[Interval]
    det: Interval
    disc: Interval
    conditions: dict[str, np.ndarray]       # each condition of σ's existence, proved per box


def _legs(m: DeltaModel, lo: np.ndarray, hi: np.ndarray, orders: int):
    env = {th: Interval(lo[:, i], hi[:, i]) for i, th in enumerate(m.theta)}
    ev = Evaluator(env, m.params)
    e = [[tuple(ev(x) for x in m.e[i][o]) for o in range(orders)] for i in range(3)]
    W = {k: ev(x) for k, x in m.W.items()}
    return ev, e, W


def _sphere(m: DeltaModel, e) -> tuple[Vec, Interval, Interval]:
    """The closed form on intervals: (P, disc, |d|²)."""
    u, w = _sub(e[1][0], e[0][0]), _sub(e[2][0], e[0][0])
    d = _cross(u, w)
    r2 = _dot(d, d)
    h2 = _dot(u, u) + m.L2[0] - m.L2[1]
    h3 = _dot(w, w) + m.L2[0] - m.L2[2]
    inv = (Interval.point(2.0) * r2).reciprocal()
    x0 = _scale(inv, _add(_scale(h2, _cross(w, d)), _scale(h3, _cross(d, u))))
    disc = m.L2[0] - _dot(x0, x0)
    t = Interval.point(m.s) * disc.sqrt() / r2.sqrt()
    return _add(_add(e[0][0], x0), _scale(t, d)), disc, r2


class _Solve:
    """A = rows a_i = P − e_i: A⁻¹ = [a_2×a_3, a_3×a_1, a_1×a_2]/D, and λ = A⁻ᵀG."""

    def __init__(self, m: DeltaModel, P: Vec, e, D: Interval) -> None:
        self.a = [_sub(P, e[i][0]) for i in range(3)]
        self.adj = [_cross(self.a[(i + 1) % 3], self.a[(i + 2) % 3]) for i in range(3)]
        self.invD = D.reciprocal()
        Gv: Vec = (Interval.point(m.G[0]), Interval.point(m.G[1]), Interval.point(m.G[2]))
        self.lam = [_dot(Gv, self.adj[i]) * self.invD for i in range(3)]

    def solve(self, rhs: list[Interval | None]) -> Vec:
        out: Vec | None = None
        for i, r in enumerate(rhs):
            if r is not None:
                term = _scale(r, self.adj[i])
                out = term if out is None else _add(out, term)
        assert out is not None, "a right-hand side with a nonzero entry"
        return _scale(self.invD, out)


def _first(m: DeltaModel, S: _Solve, e) -> list[Vec]:
    """∂P/∂θ_j (j in q order)."""
    out: list[Vec] = [S.a[0]] * 3
    for i in range(3):
        rhs: list[Interval | None] = [None, None, None]
        rhs[i] = _dot(S.a[i], e[i][1])
        out[m.leg_theta[i]] = S.solve(rhs)
    return out


def _derivatives(m: DeltaModel, S: _Solve, e, W, third: bool):
    """(g, H, dH): g_j, H_jk (j ≤ k) and ∂_l H_jk (j ≤ k ≤ l, all orders equal by symmetry)."""
    Pj = _first(m, S, e)
    leg = {m.leg_theta[i]: i for i in range(3)}
    b = [[_sub(Pj[j], e[i][1]) if leg[j] == i else Pj[j] for j in range(3)] for i in range(3)]
    Gv: Vec = (Interval.point(m.G[0]), Interval.point(m.G[1]), Interval.point(m.G[2]))
    g = [_dot(Gv, Pj[j]) + (W[(j,)] if (j,) in W else Interval.point(0.0)) for j in range(3)]
    r2: dict[tuple[int, int], list[Interval]] = {}
    H: dict[tuple[int, int], Interval] = {}
    for j in range(3):
        for k in range(j, 3):
            rows = []
            for i in range(3):
                x = -_dot(b[i][k], b[i][j])
                if j == k == m.leg_theta[i]:
                    x = x + _dot(S.a[i], e[i][2])
                rows.append(x)
            r2[(j, k)] = rows
            h = S.lam[0] * rows[0] + S.lam[1] * rows[1] + S.lam[2] * rows[2]
            H[(j, k)] = h + W[(j, k)] if (j, k) in W else h
    if not third:
        return g, H, None
    Pjk = {key: S.solve(list(rows)) for key, rows in r2.items()}

    def bb(i: int, j: int, k: int) -> Vec:
        key = (min(j, k), max(j, k))
        return _sub(Pjk[key], e[i][2]) if j == k == m.leg_theta[i] else Pjk[key]
    dH: dict[tuple[int, int, int], Interval] = {}
    for j in range(3):
        for k in range(j, 3):
            for l in range(k, 3):
                acc = None
                for i in range(3):
                    x = -(_dot(b[i][l], bb(i, j, k)) + _dot(bb(i, k, l), b[i][j]) + _dot(b[i][k], bb(i, j, l)))
                    if j == k == l == m.leg_theta[i]:
                        x = x + _dot(S.a[i], e[i][3])
                    x = S.lam[i] * x
                    acc = x if acc is None else acc + x
                assert acc is not None
                dH[(j, k, l)] = acc + W[(j, k, l)] if (j, k, l) in W else acc
    return g, H, dH


def _full(H: dict[tuple[int, int], Interval]) -> list[list[Interval]]:
    return [[H[(min(j, k), max(j, k))] for k in range(3)] for j in range(3)]


def _norm_bound(H: list[list[Interval]]) -> np.ndarray:
    """‖M‖₂ ≤ ‖mid‖₂ + ‖rad‖₂ over the symmetric interval matrix (rad ≥ |M − mid| entrywise, ‖·‖₂ monotone on
    nonnegative matrices), each eigenvalue bound widened by EIG_SLACK of the Frobenius norm."""
    lo = np.stack([np.stack([x.lo for x in row], -1) for row in H], -2)
    hi = np.stack([np.stack([x.hi for x in row], -1) for row in H], -2)
    with np.errstate(invalid="ignore", over="ignore"):
        mid = 0.5 * (lo + hi)
        rad = np.nextafter(np.maximum(hi - mid, mid - lo), np.inf)
        finite = np.all(np.isfinite(lo) & np.isfinite(hi), axis=(-1, -2))
        mid, rad = np.where(finite[:, None, None], mid, 0.0), np.where(finite[:, None, None], rad, 0.0)
    out = np.zeros(len(lo))
    for M in (mid, rad):
        ev = np.max(np.abs(np.linalg.eigvalsh(M)), axis=-1)
        out += ev + EIG_SLACK * np.sqrt(np.sum(M * M, axis=(-1, -2)))
    return np.where(finite, np.nextafter(out * (1 + 1e-15), np.inf), np.inf)


def enclose(m: DeltaModel, lo: np.ndarray, hi: np.ndarray, third: bool = True) -> Enclosure:
    """Theorem 2.1's quantities over the boxes [lo, hi] ((k, 3), rad): a point box (lo = hi) gives a sample."""
    ev, e, W = _legs(m, lo, hi, 4 if third else 3)
    P, disc, r2 = _sphere(m, e)
    D = Interval.point(m.s) * disc.sqrt() * r2.sqrt()         # det[a] = t |d|²
    if third:                                                  # the mean-value form of P around the centre
        c = 0.5 * (lo + hi)
        _, ec, Wc = _legs(m, c, c, 3)
        Pc, discc, r2c = _sphere(m, ec)
        Sc = _Solve(m, Pc, ec, Interval.point(m.s) * discc.sqrt() * r2c.sqrt())
        r = np.nextafter(np.maximum(hi - c, c - lo), np.inf)
        for _ in range(2):
            Pl = _first(m, _Solve(m, P, e, D), e)
            P = tuple(_meet(P[a], Pc[a] + _spread(Pl[0][a], r[:, 0]) + _spread(Pl[1][a], r[:, 1])
                            + _spread(Pl[2][a], r[:, 2])) for a in range(3))     # type: ignore[assignment]
        S = _Solve(m, P, e, D)
        D = _meet(D, _dot(S.a[0], S.adj[0]))
        S = _Solve(m, P, e, D)
        g, Hn, dH = _derivatives(m, S, e, W, True)
        _, Hc, _ = _derivatives(m, Sc, ec, Wc, False)
        assert dH is not None
        H = {}
        for (j, k), h in Hn.items():
            mv = Hc[(j, k)]
            for l in range(3):
                mv = mv + _spread(dH[tuple(sorted((j, k, l)))], r[:, l])
            H[(j, k)] = _meet(h, mv)
    else:
        S = _Solve(m, P, e, D)
        g, H, _ = _derivatives(m, S, e, W, False)
    # the universal joints and the C's side rule, from σ's own expressions with P bound to its enclosure
    env = {th: Interval(lo[:, i], hi[:, i]) for i, th in enumerate(m.theta)}
    env.update({m.sym[def_name(f"P_{a}")]: P[i] for i, a in enumerate("xyz")})
    evs = Evaluator(env, m.params, m.defs)
    gam2 = [evs(m.sym[def_name(f"gamma2_{k}")]) for k in range(3)]
    cc = [evs(m.sym[def_name(f"cc{k}")]) for k in range(3)]
    rule_lo = evs(m.rule).lo if m.rule is not None else np.full(len(lo), np.inf)
    conditions = {"three-sphere discriminant > 0": disc.lo > 0, "|d|^2 > 0": r2.lo > 0,
                  "the side rule (platform on the reference's side)": rule_lo > 0,
                  "a universal joint reaches (gamma^2 > 0)": np.all([x.lo > 0 for x in gam2], axis=0),
                  "a universal joint's |c''|^2 > 0": np.all([x.lo > 0 for x in cc], axis=0)}
    exists = np.all(list(conditions.values()), axis=0)
    const = abs(m.det_A) * m.n2[0] * m.n2[1] * m.n2[2]        # from floats (a few ulps): widened by CONST_RTOL
    univ = Interval(const * (1 - CONST_RTOL), const * (1 + CONST_RTOL))
    for x in gam2:
        univ = univ * x.sqrt()
    det = Interval.point(DET_SCALE * math.copysign(1.0, m.det_A)) * D * univ      # up to the γ_i's signs
    det_lo = np.where(exists, np.minimum(np.abs(det.lo), np.abs(det.hi)), 0.0)
    det_lo = np.where(det.contains_zero(), 0.0, det_lo)
    Hf = _full(H)
    beta = np.where(exists, _norm_bound(Hf), np.inf)
    return Enclosure(exists, det_lo, beta, Hf, g, det, disc, conditions)


def sample(m: DeltaModel, q: np.ndarray) -> Enclosure:
    """The quantities at points (rows of q, rad): their point enclosures (widths of a few ulps)."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):     # inf - inf where σ fails: flagged
        return enclose(m, q, q, third=False)


@np.errstate(invalid="ignore", over="ignore", divide="ignore")
def det_signs(m: DeltaModel, q: np.ndarray) -> np.ndarray:
    """det ψ_q' at points, with γ's signs: the reference's branch of each universal (σ's defs), for checks."""
    env = {th: Interval(q[:, i]) for i, th in enumerate(m.theta)}
    ev = Evaluator(env, m.params, m.defs)
    sgn = np.ones(len(q))
    for k in range(3):
        sgn = sgn * np.sign(ev(m.sym[def_name(f"gamma{k}")]).mid())
    return sample(m, q).det.mid() * sgn
