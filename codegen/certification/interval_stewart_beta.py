"""interval_stewart_beta.py - beta >= ||dg/dq||_2 for Stewart over the pose enclosure, and the interval route's conditions.

The potential is a function of the pose x = (p, w) alone (interval_stewart.Geometry's V), and the leg
lengths s_i(x) = |l_i(x)| are its charts' inverse: with K = ds/dx, V(x) = V~(s(x)) gives
    grad V = K^T g,   hess V = K^T (dg/ds) K + sum_i g_i hess s_i,
so dg/ds = K^-T (hess V - sum_i g_i hess s_i) K^-1 with g = K^-T grad V. Every factor is enclosed over
the Krawczyk pose enclosure in outward-rounded intervals: the rotation's first and second derivatives
(R = Rz Ry Rx: d/dw Rot(e, w) u = e x Rot(e, w) u), then s_i, n_i = l_i / s_i and their derivatives by
the product rule. K^-1 lies in (I + E + [-d, d]) Y with Y ~ mid(K)^-1, E = I - Y K, e = ||E||_inf < 1 and
d = e^2 / (1 - e). The norm: dg/ds is symmetric (a Hessian), so ||.||_2 is its largest |eigenvalue|;
with Q the eigenvectors of the midpoint (floats), every symmetric B in the enclosure H has
|lambda(B)| <= gershgorin(Q^T H Q) / sigma_min(Q)^2 (Ostrowski's congruence theorem), and
sigma_min(Q)^2 >= 1 - ||Q^T Q - I||_F.
"""
from __future__ import annotations

import math
import time

import numpy as np

from codegen.certification.interval import Interval
from codegen.certification.interval_stewart import (Geometry, axis_of, bounds, comp, cross, dot, krawczyk, mag,
                                                    matmul, newton, pose_of, rot, trig)
from codegen.files.destinations import JsonObject

BUDGET = 64            # pieces of the pose enclosure bounded at most in beta's branch and bound
NEUMANN = 12           # fixed-point steps enclosing (Y K)^-1
SAMPLED_PER_AXIS = 3   # the box's grid for the sampled cross-checks (3^6 = 729 points)


def _rot_derivative(X: Interval, v: np.ndarray, order: tuple[int, int, int]) -> Interval:
    """d^(k1+k2+k3) (R v) / dw1^k1 dw2^k2 dw3^k3 over poses X, for rows v (platform frame)."""
    c, s = trig(X)
    u = Interval(v)
    for axis, k in enumerate(order):
        u = rot(axis, c[axis], s[axis], u)
        for _ in range(k):
            u = cross(axis_of(axis, u), u)
    return u


def _scale(v: Interval, x: Interval) -> Interval:
    """Rows (6, 3) times per-row scalars (6,)."""
    return v * Interval(np.repeat(x.lo[:, None], 3, axis=1), np.repeat(x.hi[:, None], 3, axis=1))


def _sum_rows(v: Interval) -> Interval:
    out = Interval(v.lo[0], v.hi[0])
    for i in range(1, v.lo.shape[0]):
        out = out + Interval(v.lo[i], v.hi[i])
    return out


def beta_bound(geo: Geometry, X: Interval) -> tuple[float, JsonObject]:
    """An upper bound of ||dg/ds||_2 over every pose in X (the Krawczyk enclosure), and how it was reached."""
    zero, six = Interval(np.zeros((6, 3))), range(6)
    e3 = [Interval(np.tile(np.eye(3)[j], (6, 1))) for j in range(3)]
    order = [(1, 0, 0), (0, 1, 0), (0, 0, 1)]
    G = e3 + [_rot_derivative(X, geo.a, o) for o in order]          # dl/dx_j (6 legs, 3)
    H = [[zero] * 6 for _ in six]                                    # d2 l / dx_j dx_k: rotations only
    for j in range(3):
        for k in range(j, 3):
            o = tuple(int(m == j) + int(m == k) for m in range(3))
            H[3 + j][3 + k] = H[3 + k][3 + j] = _rot_derivative(X, geo.a, o)   # type: ignore[arg-type]
    p = Interval(np.tile(X.lo[:3], (6, 1)), np.tile(X.hi[:3], (6, 1)))
    l = p + _rot_derivative(X, geo.a, (0, 0, 0)) - Interval(geo.b)
    s = dot(l, l).sqrt()
    inv_s = s.reciprocal()
    n = _scale(l, inv_s)
    ds = [dot(l, G[j]) * inv_s for j in six]
    dn = [_scale(G[j] - _scale(n, ds[j]), inv_s) for j in six]
    d2s = [[(dot(G[j], G[k]) - ds[j] * ds[k] + dot(l, H[j][k])) * inv_s for k in six] for j in six]
    d2n = [[_scale(H[j][k] - _scale(dn[j], ds[k]) - _scale(dn[k], ds[j]) - _scale(n, d2s[j][k]), inv_s)
            for k in six] for j in six]
    grav = Interval(np.tile(-geo.gravity, (6, 1)))        # V = (-gravity) . (mass moments)
    kap, mpi = Interval(geo.kappa), Interval(geo.m_piston)
    cp = geo.c_p[None, :]
    grad, hess = [], [[Interval(0.0)] * 6 for _ in six]
    for j in six:
        plat = Interval(np.eye(3)[j][None, :] if j < 3 else np.zeros((1, 3))) + (
            _rot_derivative(X, cp, order[j - 3]) if j >= 3 else Interval(np.zeros((1, 3))))
        moment = _sum_rows(_scale(dn[j], kap) + _scale(G[j], mpi)) + Interval(geo.m_p) * Interval(plat.lo[0], plat.hi[0])
        grad.append(dot(Interval(-geo.gravity), moment))
        for k in six:
            pk = (_rot_derivative(X, cp, tuple(int(m == j - 3) + int(m == k - 3) for m in range(3)))  # type: ignore[arg-type]
                  if j >= 3 and k >= 3 else Interval(np.zeros((1, 3))))
            mom2 = _sum_rows(_scale(d2n[j][k], kap) + _scale(H[j][k], mpi)) + Interval(geo.m_p) * Interval(pk.lo[0], pk.hi[0])
            hess[j][k] = dot(Interval(-geo.gravity), mom2)
    del grav
    K = Interval(np.stack([d.lo for d in ds], axis=1), np.stack([d.hi for d in ds], axis=1))   # K[i, j] = ds_i/dx_j
    Y = np.linalg.inv(K.mid())
    E = Interval(np.eye(6)) - matmul(Interval(Y), K)
    e = float(np.max(np.sum(mag(E), axis=1)))
    if not e < 1:
        return math.inf, {"reason": f"ds/dx is not proved invertible on the enclosure (||I - Y K||_inf = {e:.3g})"}
    d = e / (1 - e) * (1 + 1e-12) + 1e-300       # ||M^-1 - I||_inf <= e / (1 - e), M = Y K = I - E
    eye = Interval(np.eye(6))
    Z = eye + Interval(np.full((6, 6), -d), np.full((6, 6), d))
    for _ in range(NEUMANN):                        # M^-1 = I + E M^-1: each step an enclosure, intersected
        Z2 = eye + matmul(E, Z)
        Z = Interval(np.maximum(Z.lo, Z2.lo), np.minimum(Z.hi, Z2.hi))
    Kinv = matmul(Z, Interval(Y))
    KinvT = Interval(Kinv.lo.T.copy(), Kinv.hi.T.copy())
    gv = Interval(np.array([float(x.lo) for x in grad]), np.array([float(x.hi) for x in grad]))
    g = Interval(np.zeros(6))
    for j in six:                                        # g = K^-T grad V
        g = g + Interval(KinvT.lo[:, j], KinvT.hi[:, j]) * Interval(gv.lo[j], gv.hi[j])
    A = [[hess[j][k] for k in six] for j in six]
    for j in six:
        for k in six:
            for i in six:
                A[j][k] = A[j][k] - Interval(g.lo[i], g.hi[i]) * Interval(d2s[j][k].lo[i], d2s[j][k].hi[i])
    Am = Interval(np.array([[float(A[j][k].lo) for k in six] for j in six]),
                  np.array([[float(A[j][k].hi) for k in six] for j in six]))
    Hs = matmul(matmul(KinvT, Am), Kinv)                 # dg/ds, enclosed
    mid = 0.5 * (Hs.mid() + Hs.mid().T)
    _, Qf = np.linalg.eigh(mid)
    Qi = Interval(Qf)
    QiT = Interval(Qf.T.copy())
    D = matmul(matmul(QiT, Hs), Qi)
    gersh = float(np.max(np.sum(mag(D), axis=1)))
    QQ = matmul(QiT, Qi) - Interval(np.eye(6))
    frob = float(np.sqrt(np.sum(mag(QQ) ** 2)) * (1 + 1e-12))
    if not frob < 1:
        return math.inf, {"reason": "the eigenvector basis is not proved well conditioned"}
    beta = gersh / (1 - frob) * (1 + 1e-12)
    return beta, {"dg_dq_mid_norm": float(np.max(np.abs(np.linalg.eigvalsh(mid)))), "ds_dx_contraction": e,
                  "g_enclosure": [[float(a), float(b)] for a, b in zip(g.lo, g.hi)]}




def _pair(v: Interval) -> list[float]:
    return [float(v.lo), float(v.hi)]


def beta_refined(geo: Geometry, X: Interval, target: float, budget: int = BUDGET) -> tuple[float, int, JsonObject]:
    """beta_bound over X split into pieces (branch and bound: the piece of the largest bound is halved along
    its widest side, relative to X's) until the largest bound is below `target` or `budget` pieces have been
    bounded; returns (the largest bound over the pieces, pieces bounded, the first piece's details)."""
    import heapq
    first, info = beta_bound(geo, X)
    heap = [(-first, 0, X.lo.copy(), X.hi.copy())]
    width = np.maximum(X.hi - X.lo, 1e-300)
    count = 1
    while -heap[0][0] >= target and count + 2 <= budget and math.isfinite(heap[0][0]):
        _, _, lo, hi = heapq.heappop(heap)
        a = int(np.argmax((hi - lo) / width))
        cut = 0.5 * (lo[a] + hi[a])
        for lo2, hi2 in ((lo, np.where(np.arange(6) == a, cut, hi)), (np.where(np.arange(6) == a, cut, lo), hi)):
            b, _ = beta_bound(geo, Interval(lo2, hi2))
            count += 1
            heapq.heappush(heap, (-b, count, lo2, hi2))
    return max(-h[0] for h in heap), count, info


def conditions(geo: Geometry, lib, region: np.ndarray, singular_tol: float, coordinates: tuple[str, ...],
               target: float = math.inf, progress=None) -> JsonObject:
    """Theorem 2.1's (a) and (b) over the leg-length box `region` ((6, 2), m), by interval arithmetic.

    Returns sigma_exists, singularity_free, the |det psi_q'| bounds, beta_upper with beta_status ("proved",
    else "not_proved" and beta_reason), the pose and passive enclosures, the Krawczyk test's numbers, the
    sampled cross-checks (ccgen's sigma, det and differenced dg/dq on a 3-per-axis grid), and the reasons."""
    from codegen.certification import sampled_bounds
    t0 = time.perf_counter()
    reasons: list[str] = []
    Q = Interval(region[:, 0], region[:, 1])
    centre = region.mean(axis=1)
    out, st = lib.outputs(centre[None, :])
    cols = list(lib.output_columns)
    base: JsonObject = {"sigma_exists": False, "singularity_free": False, "min_abs_det_lower_bound": math.nan,
                        "beta_upper": math.nan, "beta_status": "not_proved",
                        "beta_reason": "no pose enclosure over the box, so no bound of dg/dq",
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
    tb = time.perf_counter()
    # refine only while it can help: no bound falls below a sampled value
    goal = target if sampled["beta_sampled"] < target else math.inf
    beta, pieces, binfo = (beta_refined(geo, enc.pose, goal) if singularity_free
                           else (math.nan, 0, {}))
    if not singularity_free:
        binfo["reason"] = "sigma or det psi_q' is not proved on the box"
    t1 = time.perf_counter()
    binfo["pieces"] = pieces
    binfo["seconds"] = round(t1 - tb, 4)
    if progress:
        progress(f"  beta_upper = {beta:.6g} over the pose enclosure in {pieces} pieces (sampled "
                 f"{sampled['beta_sampled']:.6g}), {1e3 * (t1 - tb):.0f} ms")
    beta_ok = math.isfinite(beta) and beta >= sampled["beta_sampled"]
    if math.isfinite(beta) and not beta_ok:      # a bound below a sampled value: something is wrong, claim nothing
        binfo["reason"] = f"the bound {beta:.6g} is below the sampled {sampled['beta_sampled']:.6g}: inconsistent"
    if not beta_ok:
        reasons.append(f"beta is not proved: {binfo.get('reason')}")
    base.update({"beta_upper": beta if beta_ok else math.nan, "beta_status": "proved" if beta_ok else "not_proved",
                 "beta_reason": binfo.get("reason", ""), "beta_detail": {k_: v for k_, v in binfo.items()
                                                                         if k_ != "reason"},
                 "seconds_proof": round(seconds + t1 - tb, 4)})
    return {**base, "sigma_exists": sigma_exists, "singularity_free": singularity_free,
            "min_abs_det_lower_bound": lower, "min_abs_det_upper_bound": float(b.abs_det_psi.hi),
            "det_j6": _pair(b.det_j6), "gimbal_min": float(np.min(b.gimbal.lo)), "wrist_min": float(b.wrist.lo),
            "passive": {k_: _pair(v) for k_, v in b.passive.items()}, "passive_units": "rad",
            "reasons": reasons, "krawczyk": kraw, "sampled": sampled}
