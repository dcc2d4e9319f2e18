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
        rows.append((np.array(uj.position, dtype=float), x0, a1, a2, pj.link, uj.name))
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
                    legs=tuple(mech.independent), universal=tuple(r[5] for r in rows), wrist=(f"{w1.name}", f"{w2.name}", f"{w3.name}"))


# ---------------------------------------------------------------- interval vectors (last axis: x, y, z)
def _c(v: Interval, k) -> Interval:
    return Interval(v.lo[..., k], v.hi[..., k])


def _stack(parts: list[Interval]) -> Interval:
    return Interval(np.stack([p.lo for p in parts], axis=-1), np.stack([p.hi for p in parts], axis=-1))


def _dot(u: Interval, v: Interval) -> Interval:
    return _c(u, 0) * _c(v, 0) + _c(u, 1) * _c(v, 1) + _c(u, 2) * _c(v, 2)


def _cross(u: Interval, v: Interval) -> Interval:
    return _stack([_c(u, 1) * _c(v, 2) - _c(u, 2) * _c(v, 1), _c(u, 2) * _c(v, 0) - _c(u, 0) * _c(v, 2),
                   _c(u, 0) * _c(v, 1) - _c(u, 1) * _c(v, 0)])


def _rot(axis: int, c: Interval, s: Interval, v: Interval) -> Interval:
    """Rot(e_axis, angle) v with c, s the angle's cosine and sine."""
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out = [_c(v, 0), _c(v, 1), _c(v, 2)]
    vi, vj = out[i], out[j]
    out[i], out[j] = c * vi - s * vj, s * vi + c * vj
    return _stack(out)


def _e(axis: int, like: Interval) -> Interval:
    e = np.zeros(like.lo.shape)
    e[..., axis] = 1.0
    return Interval(e)


def _matvec(A: Interval, v: Interval) -> Interval:
    """(n, m) interval matrix times (m,) interval vector."""
    out = Interval(A.lo[:, 0], A.hi[:, 0]) * Interval(v.lo[0], v.hi[0])
    for k in range(1, A.lo.shape[1]):
        out = out + Interval(A.lo[:, k], A.hi[:, k]) * Interval(v.lo[k], v.hi[k])
    return out


def _matmul(A: Interval, B: Interval) -> Interval:
    out = Interval(A.lo[:, :1], A.hi[:, :1]) * Interval(B.lo[:1, :], B.hi[:1, :])
    for k in range(1, A.lo.shape[1]):
        out = out + Interval(A.lo[:, k:k + 1], A.hi[:, k:k + 1]) * Interval(B.lo[k:k + 1, :], B.hi[k:k + 1, :])
    return out


def _mag(v: Interval) -> np.ndarray:
    return np.maximum(np.abs(v.lo), np.abs(v.hi))


# ---------------------------------------------------------------- the legs
def _trig(X: Interval) -> tuple[list[Interval], list[Interval]]:
    w = [Interval(X.lo[k], X.hi[k]) for k in range(3, 6)]
    return [x.cos() for x in w], [x.sin() for x in w]


def rotate(X: Interval, v: np.ndarray) -> Interval:
    """R(w) v over poses X, for rows v (k, 3) in the platform frame."""
    c, s = _trig(X)
    return _rot(2, c[2], s[2], _rot(1, c[1], s[1], _rot(0, c[0], s[0], Interval(v))))


def legs(geo: Geometry, X: Interval) -> tuple[Interval, Interval, list[Interval]]:
    """Over poses X (6,): l_i = p + R a_i - b_i (6, 3), R a_i (6, 3), and d(R a_i)/dw_k for k = 1..3."""
    p = Interval(X.lo[:3], X.hi[:3])
    c, s = _trig(X)
    a = Interval(geo.a)
    u1 = _rot(0, c[0], s[0], a)
    u2 = _rot(1, c[1], s[1], u1)
    Ra = _rot(2, c[2], s[2], u2)
    d1 = _rot(2, c[2], s[2], _rot(1, c[1], s[1], _cross(_e(0, a), u1)))
    d2 = _rot(2, c[2], s[2], _cross(_e(1, a), u2))
    d3 = _cross(_e(2, a), Ra)
    l = _stack([_c(Ra, k) + Interval(np.full(6, p.lo[k]), np.full(6, p.hi[k])) - Interval(geo.b[:, k])
                for k in range(3)])
    return l, Ra, [d1, d2, d3]


def residual(geo: Geometry, x: Interval, s: Interval) -> Interval:
    """f(x, s) (6,): |l_i|^2 - s_i^2."""
    l, _, _ = legs(geo, x)
    return _dot(l, l) - s.power(2)


def jacobian(geo: Geometry, X: Interval) -> Interval:
    """df/dx over X (6, 6): columns p (2 l_i), then w_k (2 l_i . d(R a_i)/dw_k)."""
    l, _, d = legs(geo, X)
    two = Interval(2.0)
    cols = [two * _c(l, k) for k in range(3)] + [two * _dot(l, dk) for dk in d]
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
    base = xc - _matvec(Yi, fc)
    contraction = math.nan
    for step in range(1, ITERATIONS + 1):
        C = eye - _matmul(Yi, jacobian(geo, X))
        contraction = float(np.max(np.sum(np.maximum(np.abs(C.lo), np.abs(C.hi)), axis=1)))
        K = base + _matvec(C, X - xc)
        if np.all(K.lo > X.lo) and np.all(K.hi < X.hi):
            for _ in range(TIGHTEN):       # K(K) is an enclosure too: intersect
                C = eye - _matmul(Yi, jacobian(geo, K))
                K2 = base + _matvec(C, K - xc)
                K = Interval(np.maximum(K.lo, K2.lo), np.minimum(K.hi, K2.hi))
            return Enclosure(True, K, step, contraction, "")
        if not np.isfinite(contraction) or contraction >= 1.0:
            return Enclosure(False, None, step, contraction,
                             f"I - Y J(X) does not contract (||.||_inf = {contraction:.3g} >= 1) at step {step}")
        w = K.hi - K.lo
        X = Interval(K.lo - INFLATE * w - 1e-300, K.hi + INFLATE * w + 1e-300)
    return Enclosure(False, None, ITERATIONS, contraction,
                     f"K(X) did not fall inside X in {ITERATIONS} steps (||I - Y J(X)||_inf = {contraction:.3g})")


def _det(A: Interval) -> Interval:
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
    r = _dot(l, l).sqrt()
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
    m = _cross(Ra, n)
    J6 = Interval(np.concatenate([n.lo, m.lo], axis=1), np.concatenate([n.hi, m.hi], axis=1))
    Y6 = np.linalg.inv(J6.mid())
    M = _matmul(Interval(Y6), J6)
    diag = Interval(np.diag(M.lo).copy(), np.diag(M.hi).copy())
    mag = _mag(M)
    off = Interval(np.zeros(6))
    for j in range(6):                    # sum of the off-diagonal magnitudes, rounded upward
        col = np.where(np.arange(6) == j, 0.0, mag[:, j])
        off = off + Interval(col)
    margin = diag - Interval(off.hi)      # lower ends: m_ii - r_i
    dominant = bool(np.all(margin.lo > 0))
    if dominant:       # Ostrowski: det M >= prod(m_ii - r_i) > 0; elimination encloses it tighter
        ostrowski = Interval(1.0)
        for i in range(6):
            ostrowski = ostrowski * Interval(margin.lo[i])
        det_m = _det(M)
        det_m = Interval(np.maximum(det_m.lo, ostrowski.lo), det_m.hi)
        det_j6 = det_m / _det(Interval(Y6))
    else:
        det_j6 = Interval(-np.inf, np.inf)
    one = Interval(1.0)
    y = _dot(n, Interval(geo.ax1))
    gimbal = (one - y.power(2)).sqrt()
    e3 = rotate(pose, geo.k3[None, :])
    y3 = _dot(Interval(n.lo[0], n.hi[0]), Interval(e3.lo[0], e3.hi[0]))
    wrist = (one - y3.power(2)).sqrt()
    mag_det = Interval(np.where(det_j6.lo > 0, det_j6.lo, np.where(det_j6.hi < 0, -det_j6.hi, 0.0)),
                       np.maximum(np.abs(det_j6.lo), np.abs(det_j6.hi)))
    prod = mag_det * wrist
    for i in range(6):
        prod = prod * Interval(Q.lo[i], Q.hi[i]).power(2) * Interval(gimbal.lo[i], gimbal.hi[i])
    nx, na1, na2 = _dot(n, Interval(geo.x0)), y, _dot(n, Interval(geo.ax2))
    u1 = atan2(-na2, nx)
    u2 = atan2(na1, (nx.power(2) + na2.power(2)).sqrt())
    r2 = atan2(y3, (one - y3.power(2)).sqrt())
    passive: dict[str, Interval] = {}
    for i, leg in enumerate(geo.universal):
        passive[f"{leg}_1"] = Interval(u1.lo[i], u1.hi[i])
        passive[f"{leg}_2"] = Interval(u2.lo[i], u2.hi[i])
    passive[geo.wrist[1]] = r2
    return Bounds(det_j6, dominant, gimbal, wrist, prod, passive)


SAMPLED_PER_AXIS = 3   # the box's grid for the sampled cross-checks (3^6 = 729 points)


def _pair(v: Interval) -> list[float]:
    return [float(v.lo), float(v.hi)]


def conditions(geo: Geometry, lib, region: np.ndarray, singular_tol: float, coordinates: tuple[str, ...],
               progress=None) -> JsonObject:
    """Theorem 2.1's (a) over the leg-length box `region` ((6, 2), m), proved; (b) sampled only.

    Returns sigma_exists, singularity_free, the |det psi_q'| bounds, beta_status "not_proved" with the
    sampled beta, the pose and passive enclosures, the Krawczyk test's numbers, and the reasons."""
    from codegen.certification import sampled_bounds
    t0 = time.perf_counter()
    reasons: list[str] = []
    Q = Interval(region[:, 0], region[:, 1])
    centre = region.mean(axis=1)
    out, st = lib.outputs(centre[None, :])
    cols = list(lib.output_columns)
    base: JsonObject = {"sigma_exists": False, "singularity_free": False, "min_abs_det_lower_bound": math.nan,
                        "beta_upper": math.nan, "beta_status": "not_proved",
                        "beta_reason": "the interval route for Stewart bounds sigma and det psi_q' only: an "
                                       "enclosure of dg/dq needs the pose's second derivatives over the box",
                        "boxes": 1}
    if st[0] != 0:
        reasons.append(f"sigma fails at the box's centre ({lib.status_text(int(st[0]))}): no pose to start from")
        return {**base, "reasons": reasons, "krawczyk": {"proved": False}}
    k = cols.index(f"{geo.platform}_x")
    pos, R = out[0, k:k + 3], out[0, k + 3:k + 12].reshape(3, 3)
    x_c = newton(geo, np.concatenate([pos, pose_of(R)]), centre)
    enc = krawczyk(geo, x_c, Q)
    b = bounds(geo, enc.pose, Q) if enc.pose is not None else None
    seconds = time.perf_counter() - t0
    if progress:
        progress(f"  Krawczyk over the box: {'proved' if enc.proved else 'not proved'} in {enc.steps} steps "
                 f"(||I - Y J(X)||_inf = {enc.contraction:.3g}), {1e3 * seconds:.0f} ms")
    kraw: JsonObject = {"proved": enc.proved, "steps": enc.steps, "contraction": enc.contraction,
                        "seconds": round(seconds, 4),
                        "centre_pose": x_c.tolist(), "pose_units": ["m", "m", "m", "rad", "rad", "rad"]}
    # the sampled cross-checks: ccgen's sigma, det psi_q' and dg/dq (differenced) on a grid of the box
    pts = sampled_bounds.grid(region, SAMPLED_PER_AXIS)
    qp, sst = lib.sigma(pts)
    det, dst = lib.det(pts)
    dg, ok = sampled_bounds.gravity_jacobian(lib, pts)
    ok &= sst == 0
    sym = 0.5 * (dg[ok] + np.swapaxes(dg[ok], 1, 2))
    norms = np.linalg.norm(sym, ord=2, axis=(1, 2)) if ok.any() else np.array([math.nan])
    sampled: JsonObject = {"per_axis": SAMPLED_PER_AXIS, "points": len(pts), "assembled": int(np.sum(sst == 0)),
                           "min_abs_det": float(np.min(np.abs(det[dst == 0]))) if (dst == 0).any() else math.nan,
                           "beta_sampled": float(np.max(norms)) if ok.all() else math.nan,
                           "fd_asymmetry": float(np.max(np.abs(dg[ok] - np.swapaxes(dg[ok], 1, 2)))) if ok.any()
                           else math.nan}
    if not enc.proved:
        reasons.append(f"the Krawczyk test does not prove a unique pose over the box: {enc.reason}")
        return {**base, "reasons": reasons, "krawczyk": kraw, "sampled": sampled}
    assert enc.pose is not None and b is not None
    names = list(coordinates)
    kraw["pose_enclosure"] = [[float(lo), float(hi)] for lo, hi in zip(enc.pose.lo, enc.pose.hi)]
    inside = True
    if (sst == 0).all():
        for name, iv in b.passive.items():
            col = qp[:, names.index(name)]
            col = iv.mid() + np.remainder(col - iv.mid() + np.pi, 2 * np.pi) - np.pi     # whole turns aside
            inside &= bool(np.all((col >= iv.lo) & (col <= iv.hi)))
    lower = float(b.abs_det_psi.lo)
    sigma_exists = bool(np.all(b.gimbal.lo > 0) and b.wrist.lo > 0 and b.dominant)
    if not b.dominant:
        reasons.append("J6 is not proved nonsingular on the pose enclosure (Y6 J6(X) is not diagonally dominant)")
    if not inside:
        sigma_exists = False
        reasons.append("ccgen's sigma leaves the proved enclosure at a sampled point (another branch)")
    if sampled["assembled"] != len(pts):
        sigma_exists = False
        reasons.append(f"ccgen's sigma fails at {len(pts) - sampled['assembled']} of {len(pts)} sampled points")
    singularity_free = sigma_exists and lower >= singular_tol
    if sigma_exists and not singularity_free:
        reasons.append(f"|det psi_q'| is not proved above the singularity threshold {singular_tol:g} "
                       f"(lower bound {lower:.3g})")
    reasons.append("beta is not proved: " + str(base["beta_reason"]))
    return {**base, "sigma_exists": sigma_exists, "singularity_free": singularity_free,
            "min_abs_det_lower_bound": lower, "min_abs_det_upper_bound": float(b.abs_det_psi.hi),
            "det_j6": _pair(b.det_j6), "gimbal_min": float(np.min(b.gimbal.lo)), "wrist_min": float(b.wrist.lo),
            "passive": {k_: _pair(v) for k_, v in b.passive.items()}, "passive_units": "rad",
            "reasons": reasons, "krawczyk": kraw, "sampled": sampled}
