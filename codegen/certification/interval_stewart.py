"""interval_stewart.py - Stewart's pose proved over a small box of leg lengths: a parametric Krawczyk test, and det psi_q'.

A 6-UPS platform (the built-in `stewart`): leg i runs from the base joint b_i (a universal joint) to the
platform point a_i (a spherical joint: three revolutes on leg 1, a point loop on the others), and its
length is the actuated coordinate s_i. The pose x = (p, w): the platform origin p and the rotation
R(w) = Rz(w3) Ry(w2) Rx(w1) (roll, pitch, yaw, absolute, so every w gives an exact rotation). With
    f_i(x, s) = |p + R(w) a_i - b_i|^2 - s_i^2,
the parametric Krawczyk operator over a box Q of leg lengths and a box X of poses,
    K(X, Q) = x_c - Y f(x_c, Q) + (I - Y J(X)) (X - x_c),   Y ~ J(x_c)^-1 (floats),
in outward-rounded interval arithmetic (interval.py), proves: if K(X, Q) lies in the interior of X, then
for every s in Q exactly one pose in X closes the six legs, and it lies in K(X, Q) (Krawczyk's theorem
applied at each s, since f(x_c, s) lies in f(x_c, Q); J does not depend on s). X grows from the
centre's pose by epsilon-inflation until K(X, Q) falls inside it or I - Y J(X) stops contracting.

From the pose enclosure: the leg directions n_i, the universal joints' angles (sin u_i2 = n_i . axis_1,
so |cos u_i2| is their chart's Jacobian factor; gimbal lock is cos u_i2 = 0), leg 1's wrist factor
|e1 x e3| = |cos r2| (its first and last axes), and
    |det psi_q'| = |det J6| |cos r2| prod_i s_i^2 |cos u_i2|,   J6 rows (n_i^T, (R a_i x n_i)^T),
the twist Jacobian of the leg lengths (row operations on phi_p: the point loops' rows along n_i hold J6
times leg 1's chain Jacobian, whose determinant is s_1^2 |cos u_12| |cos r2|; the rows across n_i hold
s_i^2 |cos u_i2|). det J6 is enclosed by Ostrowski's bounds on the midpoint-preconditioned interval matrix
Y6 J6(X) (strictly diagonally dominant: J6 is nonsingular on the enclosure, and det(Y6 J6) > 0), enclosed
by interval elimination, divided by det Y6 enclosed the same way.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from codegen.certification.interval import Interval, atan2
from codegen.files.destinations import JsonObject

INFLATE = 0.1          # epsilon-inflation: a failed X grows to K's hull widened by this fraction of its width
ITERATIONS = 12        # Krawczyk steps before the box is given up
TIGHTEN = 2            # Krawczyk steps after success (each K(K) is again an enclosure, intersected)


@dataclass(frozen=True)
class Geometry:
    """The platform's numbers from the mechanism file (rows: legs in the order of s_1..s_6)."""

    b: np.ndarray       # (6, 3) base joints, world
    a: np.ndarray       # (6, 3) platform joints, platform frame
    x0: np.ndarray      # (6, 3) each leg's direction at zero universal angles
    ax1: np.ndarray     # (6, 3) the universal joints' first axes (base-fixed)
    ax2: np.ndarray     # (6, 3) their second axes at u_i1 = 0
    k3: np.ndarray      # (3,) leg 1's wrist last axis, platform frame
    platform: str
    legs: tuple[str, ...]
    universal: tuple[str, ...]
    wrist: tuple[str, ...]
    # the potential V(x) = -gravity . (m_p (p + R c_p) + sum_i (kappa_i n_i + m_piston,i l_i)) + constant
    gravity: np.ndarray     # (3,) m/s^2
    m_p: float              # platform mass, kg
    c_p: np.ndarray         # (3,) its centre of mass, platform frame
    kappa: np.ndarray       # (6,) m_cyl com_cyl + m_piston (com_piston - length_piston), kg m
    m_piston: np.ndarray    # (6,)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def geometry(mech) -> Geometry | None:
    """The platform's numbers if `mech` has this form (six U-P legs from the base, a wrist of three revolutes
    on leg 1 carrying the platform, point loops from the other legs' tips to platform points), else None."""
    if getattr(mech, "dimension", 2) != 3 or len(mech.independent) != 6 or getattr(mech, "outputs", ()) == ():
        return None
    joints = {j.link: j for j in mech.joints}
    by_name = {j.name: j for j in mech.joints}
    rows: list[tuple] = []
    for s in mech.independent:
        pj = by_name.get(s)
        if pj is None or pj.kind != "prismatic" or not pj.actuated:
            return None
        uj = joints.get(pj.parent)
        if uj is None or uj.kind != "universal" or uj.parent != "base" or uj.actuated:
            return None
        o = np.array(uj.orientation, dtype=float)
        x0, a1, a2 = o[:, 0], _unit(uj.axes[0]), _unit(uj.axes[1])
        tip = mech.link(pj.link).length
        ok = (np.allclose(_unit(pj.axes[0]), [1, 0, 0], atol=1e-12)
              and np.allclose(np.array(pj.position) + [tip, 0, 0], 0, atol=1e-12)
              and np.allclose(pj.orientation, np.eye(3), atol=1e-12)
              and np.allclose(uj.child_position, 0) and np.allclose(pj.child_position, 0)
              and abs(x0 @ a1) < 1e-12 and abs(x0 @ a2) < 1e-12 and abs(a1 @ a2) < 1e-12
              and np.allclose(np.cross(x0, a1), a2, atol=1e-12))
        if not ok:
            return None
        cyl, pis = mech.link(uj.link), mech.link(pj.link)
        if not (np.allclose(cyl.com[1:], 0) and np.allclose(pis.com[1:], 0)):
            return None
        kappa = cyl.mass * cyl.com[0] + pis.mass * (pis.com[0] - tip)
        rows.append((np.array(uj.position, dtype=float), x0, a1, a2, pj.link, uj.name, kappa, pis.mass))
    # leg 1's wrist: three revolutes piston -> platform, axes x, y, z of identity-placed frames at the tip
    w1 = next((j for j in mech.joints if j.parent == rows[0][4]), None)
    w2 = joints.get(next((j.link for j in mech.joints if w1 and j.parent == w1.link), ""))
    w3 = next((j for j in mech.joints if w2 and j.parent == w2.link), None)
    if w1 is None or w2 is None or w3 is None or any(j.kind != "revolute" for j in (w1, w2, w3)):
        return None
    if not (np.allclose(w1.axes[0], [1, 0, 0]) and np.allclose(w2.axes[0], [0, 1, 0]) and np.allclose(w3.axes[0], [0, 0, 1])
            and np.allclose(w1.position, [mech.link(rows[0][4]).length, 0, 0]) and np.allclose(w2.position, 0)
            and np.allclose(w3.position, 0) and np.allclose(w1.orientation, np.eye(3))
            and np.allclose(w2.orientation, np.eye(3)) and np.allclose(w1.child_position, 0)
            and np.allclose(w2.child_position, 0)):
        return None
    platform = w3.link
    if mech.link(w1.link).mass != 0 or mech.link(w2.link).mass != 0 or len(mech.links) != 15:
        return None
    o3 = np.array(w3.orientation, dtype=float)
    a = [np.array(w3.child_position, dtype=float)]
    for piston in [r[4] for r in rows[1:]]:
        lp = next((lp for lp in mech.loops if lp.kind == "point" and lp.a.link == piston and lp.a.point == "tip"
                   and lp.b.link == platform and lp.frame == "base" and len(lp.rows) == 3), None)
        if lp is None:
            return None
        a.append(np.array(mech.link(platform).point(lp.b.point), dtype=float))
    if len(mech.loops) != 5:
        return None
    return Geometry(b=np.stack([r[0] for r in rows]), a=np.stack(a), x0=np.stack([r[1] for r in rows]),
                    ax1=np.stack([r[2] for r in rows]), ax2=np.stack([r[3] for r in rows]),
                    k3=o3.T @ np.array([0.0, 0.0, 1.0]), platform=platform,
                    legs=tuple(mech.independent), universal=tuple(r[5] for r in rows), wrist=(w1.name, w2.name, w3.name),
                    gravity=np.array(mech.gravity, dtype=float), m_p=mech.link(platform).mass,
                    c_p=np.array(mech.link(platform).com, dtype=float), kappa=np.array([r[6] for r in rows]),
                    m_piston=np.array([r[7] for r in rows]))


# ---------------------------------------------------------------- interval vectors (last axis: x, y, z)
def comp(v: Interval, k) -> Interval:
    return Interval(v.lo[..., k], v.hi[..., k])


def stack(parts: list[Interval]) -> Interval:
    return Interval(np.stack([p.lo for p in parts], axis=-1), np.stack([p.hi for p in parts], axis=-1))


def dot(u: Interval, v: Interval) -> Interval:
    return comp(u, 0) * comp(v, 0) + comp(u, 1) * comp(v, 1) + comp(u, 2) * comp(v, 2)


def cross(u: Interval, v: Interval) -> Interval:
    return stack([comp(u, 1) * comp(v, 2) - comp(u, 2) * comp(v, 1), comp(u, 2) * comp(v, 0) - comp(u, 0) * comp(v, 2),
                   comp(u, 0) * comp(v, 1) - comp(u, 1) * comp(v, 0)])


def rot(axis: int, c: Interval, s: Interval, v: Interval) -> Interval:
    """Rot(e_axis, angle) v with c, s the angle's cosine and sine."""
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out = [comp(v, 0), comp(v, 1), comp(v, 2)]
    vi, vj = out[i], out[j]
    out[i], out[j] = c * vi - s * vj, s * vi + c * vj
    return stack(out)


def axis_of(axis: int, like: Interval) -> Interval:
    e = np.zeros(like.lo.shape)
    e[..., axis] = 1.0
    return Interval(e)


def matvec(A: Interval, v: Interval) -> Interval:
    """(n, m) interval matrix times (m,) interval vector."""
    out = Interval(A.lo[:, 0], A.hi[:, 0]) * Interval(v.lo[0], v.hi[0])
    for k in range(1, A.lo.shape[1]):
        out = out + Interval(A.lo[:, k], A.hi[:, k]) * Interval(v.lo[k], v.hi[k])
    return out


def matmul(A: Interval, B: Interval) -> Interval:
    out = Interval(A.lo[:, :1], A.hi[:, :1]) * Interval(B.lo[:1, :], B.hi[:1, :])
    for k in range(1, A.lo.shape[1]):
        out = out + Interval(A.lo[:, k:k + 1], A.hi[:, k:k + 1]) * Interval(B.lo[k:k + 1, :], B.hi[k:k + 1, :])
    return out


def mag(v: Interval) -> np.ndarray:
    return np.maximum(np.abs(v.lo), np.abs(v.hi))


# ---------------------------------------------------------------- the legs
def trig(X: Interval) -> tuple[list[Interval], list[Interval]]:
    w = [Interval(X.lo[k], X.hi[k]) for k in range(3, 6)]
    return [x.cos() for x in w], [x.sin() for x in w]


def rotate(X: Interval, v: np.ndarray) -> Interval:
    """R(w) v over poses X, for rows v (k, 3) in the platform frame."""
    c, s = trig(X)
    return rot(2, c[2], s[2], rot(1, c[1], s[1], rot(0, c[0], s[0], Interval(v))))


def legs(geo: Geometry, X: Interval) -> tuple[Interval, Interval, list[Interval]]:
    """Over poses X (6,): l_i = p + R a_i - b_i (6, 3), R a_i (6, 3), and d(R a_i)/dw_k for k = 1..3."""
    p = Interval(X.lo[:3], X.hi[:3])
    c, s = trig(X)
    a = Interval(geo.a)
    u1 = rot(0, c[0], s[0], a)
    u2 = rot(1, c[1], s[1], u1)
    Ra = rot(2, c[2], s[2], u2)
    d1 = rot(2, c[2], s[2], rot(1, c[1], s[1], cross(axis_of(0, a), u1)))
    d2 = rot(2, c[2], s[2], cross(axis_of(1, a), u2))
    d3 = cross(axis_of(2, a), Ra)
    l = stack([comp(Ra, k) + Interval(np.full(6, p.lo[k]), np.full(6, p.hi[k])) - Interval(geo.b[:, k])
                for k in range(3)])
    return l, Ra, [d1, d2, d3]


def residual(geo: Geometry, x: Interval, s: Interval) -> Interval:
    """f(x, s) (6,): |l_i|^2 - s_i^2."""
    l, _, _ = legs(geo, x)
    return dot(l, l) - s.power(2)


def jacobian(geo: Geometry, X: Interval) -> Interval:
    """df/dx over X (6, 6): columns p (2 l_i), then w_k (2 l_i . d(R a_i)/dw_k)."""
    l, _, d = legs(geo, X)
    two = Interval(2.0)
    cols = [two * comp(l, k) for k in range(3)] + [two * dot(l, dk) for dk in d]
    return Interval(np.stack([c.lo for c in cols], axis=1), np.stack([c.hi for c in cols], axis=1))


def pose_of(R: np.ndarray) -> np.ndarray:
    """(w1, w2, w3) with R = Rz(w3) Ry(w2) Rx(w1) (floats; |w2| < 90 deg)."""
    return np.array([math.atan2(R[2, 1], R[2, 2]), -math.asin(max(-1.0, min(1.0, R[2, 0]))),
                     math.atan2(R[1, 0], R[0, 0])])


def newton(geo: Geometry, x: np.ndarray, s: np.ndarray, steps: int = 8) -> np.ndarray:
    """A few float Newton steps on f(., s) from x (the centre's pose refined; not part of the proof)."""
    for _ in range(steps):
        xi = Interval(x)
        dx = np.linalg.solve(jacobian(geo, xi).mid(), -residual(geo, xi, Interval(s)).mid())
        x = x + dx
        if np.max(np.abs(dx)) < 1e-15:
            break
    return x


@dataclass
class Enclosure:
    """The Krawczyk test's outcome on one box Q."""

    proved: bool
    pose: Interval | None      # (6,) the enclosure K (p, w) when proved
    steps: int
    contraction: float         # ||I - Y J(X)||_inf at the last X tried (< 1 is needed)
    reason: str


def krawczyk(geo: Geometry, x_c: np.ndarray, Q: Interval) -> Enclosure:
    """The parametric Krawczyk test over the leg-length box Q, around the pose x_c."""
    xc = Interval(x_c)
    try:
        Y = np.linalg.inv(jacobian(geo, xc).mid())
    except np.linalg.LinAlgError:
        return Enclosure(False, None, 0, math.inf, "the Jacobian at the centre's pose is singular")
    Yi = Interval(Y)
    fc = residual(geo, xc, Q)
    eye = Interval(np.eye(6))
    r = (1 + INFLATE) * np.abs(Y) @ np.maximum(np.abs(fc.lo - fc.mid()), np.abs(fc.hi - fc.mid())) + 1e-15
    X = Interval(x_c - r, x_c + r)
    base = xc - matvec(Yi, fc)
    contraction = math.nan
    for step in range(1, ITERATIONS + 1):
        C = eye - matmul(Yi, jacobian(geo, X))
        contraction = float(np.max(np.sum(np.maximum(np.abs(C.lo), np.abs(C.hi)), axis=1)))
        K = base + matvec(C, X - xc)
        if np.all(K.lo > X.lo) and np.all(K.hi < X.hi):
            for _ in range(TIGHTEN):       # K(K) is an enclosure too: intersect
                C = eye - matmul(Yi, jacobian(geo, K))
                K2 = base + matvec(C, K - xc)
                K = Interval(np.maximum(K.lo, K2.lo), np.minimum(K.hi, K2.hi))
            return Enclosure(True, K, step, contraction, "")
        if not np.isfinite(contraction) or contraction >= 1.0:
            return Enclosure(False, None, step, contraction,
                             f"I - Y J(X) does not contract (||.||_inf = {contraction:.3g} >= 1) at step {step}")
        w = K.hi - K.lo
        X = Interval(K.lo - INFLATE * w - 1e-300, K.hi + INFLATE * w + 1e-300)
    return Enclosure(False, None, ITERATIONS, contraction,
                     f"K(X) did not fall inside X in {ITERATIONS} steps (||I - Y J(X)||_inf = {contraction:.3g})")


def det_enclosure(A: Interval) -> Interval:
    """det of every matrix in the interval matrix A, enclosed: Gaussian elimination in interval arithmetic,
    pivots chosen on the midpoints (an enclosure whatever the choice; [-inf, inf] if a pivot holds 0)."""
    n = A.lo.shape[0]
    rows = [[Interval(A.lo[i, j], A.hi[i, j]) for j in range(n)] for i in range(n)]
    det = Interval(1.0)
    for k in range(n):
        piv = max(range(k, n), key=lambda i: abs(float(rows[i][k].mid())))
        if piv != k:
            rows[k], rows[piv] = rows[piv], rows[k]
            det = -det
        pk = rows[k][k]
        if bool(pk.contains_zero()):
            return Interval(-np.inf, np.inf)
        det = det * pk
        for i in range(k + 1, n):
            m = rows[i][k] / pk
            rows[i] = [rows[i][j] - m * rows[k][j] if j > k else rows[i][j] for j in range(n)]
    return det


def _norm_rows(l: Interval) -> Interval:
    r = dot(l, l).sqrt()
    return l / Interval(np.repeat(r.lo[:, None], 3, axis=1), np.repeat(r.hi[:, None], 3, axis=1))


@dataclass
class Bounds:
    """What follows from a pose enclosure over Q (intervals)."""

    det_j6: Interval            # det J6, enclosed (the twist Jacobian of the leg lengths)
    dominant: bool              # Y6 J6(X) strictly diagonally dominant: J6 nonsingular on the whole enclosure
    gimbal: Interval            # (6,) |cos u_i2|, the universal joints' chart factors
    wrist: Interval             # |cos r2| of leg 1's wrist
    abs_det_psi: Interval       # |det psi_q'| = |det J6| |cos r2| prod s_i^2 |cos u_i2|
    passive: dict[str, Interval]   # u_i_1, u_i_2 and the wrist's middle angle, rad


def bounds(geo: Geometry, pose: Interval, Q: Interval) -> Bounds:
    """det J6, the chart factors, |det psi_q'| and the passive angles over the pose enclosure `pose`."""
    l, Ra, _ = legs(geo, pose)
    n = _norm_rows(l)
    m = cross(Ra, n)
    J6 = Interval(np.concatenate([n.lo, m.lo], axis=1), np.concatenate([n.hi, m.hi], axis=1))
    Y6 = np.linalg.inv(J6.mid())
    M = matmul(Interval(Y6), J6)
    diag = Interval(np.diag(M.lo).copy(), np.diag(M.hi).copy())
    mags = mag(M)
    off = Interval(np.zeros(6))
    for j in range(6):                    # sum of the off-diagonal magnitudes, rounded upward
        col = np.where(np.arange(6) == j, 0.0, mags[:, j])
        off = off + Interval(col)
    margin = diag - Interval(off.hi)      # lower ends: m_ii - r_i
    dominant = bool(np.all(margin.lo > 0))
    if dominant:       # Ostrowski: det M >= prod(m_ii - r_i) > 0; elimination encloses it tighter
        ostrowski = Interval(1.0)
        for i in range(6):
            ostrowski = ostrowski * Interval(margin.lo[i])
        det_m = det_enclosure(M)
        det_m = Interval(np.maximum(det_m.lo, ostrowski.lo), det_m.hi)
        det_j6 = det_m / det_enclosure(Interval(Y6))
    else:
        det_j6 = Interval(-np.inf, np.inf)
    one = Interval(1.0)
    y = dot(n, Interval(geo.ax1))
    gimbal = (one - y.power(2)).sqrt()
    e3 = rotate(pose, geo.k3[None, :])
    y3 = dot(Interval(n.lo[0], n.hi[0]), Interval(e3.lo[0], e3.hi[0]))
    wrist = (one - y3.power(2)).sqrt()
    mag_det = Interval(np.where(det_j6.lo > 0, det_j6.lo, np.where(det_j6.hi < 0, -det_j6.hi, 0.0)),
                       np.maximum(np.abs(det_j6.lo), np.abs(det_j6.hi)))
    prod = mag_det * wrist
    for i in range(6):
        prod = prod * Interval(Q.lo[i], Q.hi[i]).power(2) * Interval(gimbal.lo[i], gimbal.hi[i])
    nx, na1, na2 = dot(n, Interval(geo.x0)), y, dot(n, Interval(geo.ax2))
    u1 = atan2(-na2, nx)
    u2 = atan2(na1, (nx.power(2) + na2.power(2)).sqrt())
    r2 = atan2(y3, (one - y3.power(2)).sqrt())
    passive: dict[str, Interval] = {}
    for i, leg in enumerate(geo.universal):
        passive[f"{leg}_1"] = Interval(u1.lo[i], u1.hi[i])
        passive[f"{leg}_2"] = Interval(u2.lo[i], u2.hi[i])
    passive[geo.wrist[1]] = r2
    return Bounds(det_j6, dominant, gimbal, wrist, prod, passive)

