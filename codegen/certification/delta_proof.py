"""delta_proof.py - branch and bound for the Delta's interval route: boxes split until proved, the reasons where not.

interval_delta.py encloses the quantities on a box; here the region is covered by boxes, bisected until
each proves σ and det ψ_q' and bounds ‖∂g/∂q‖₂ within the target of the largest sampled value (a box whose
bound is under it needs no further split), and the model is checked against the compiled library.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from codegen.certification.interval_delta import DeltaModel, det_signs, enclose, sample

MAX_BOXES = 300_000     # boxes evaluated in all, at most
MIN_WIDTH = 1e-5        # rad (m): a box this narrow that still straddles a condition names a singular point
BATCH = 4096
START_WIDTH = math.radians(7.5)     # the first cover's boxes, at most (rad; m for a prismatic coordinate)


@dataclass
class Proof:
    """What branch and bound proved over the region (numbers in SI; points in rad)."""

    beta_upper: float
    beta_sampled: float
    beta_at: list[float]
    min_abs_det: float
    min_abs_det_lower_bound: float
    sigma_exists: bool
    singularity_free: bool
    boxes: int
    seconds: float
    reasons: list[str]


def _split(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mid = 0.5 * (lo + hi)
    new_lo, new_hi = [], []
    for corner in range(8):
        bits = [(corner >> i) & 1 for i in range(3)]
        new_lo.append(np.stack([np.where(bits[i], mid[:, i], lo[:, i]) for i in range(3)], axis=1))
        new_hi.append(np.stack([np.where(bits[i], hi[:, i], mid[:, i]) for i in range(3)], axis=1))
    return np.concatenate(new_lo), np.concatenate(new_hi)


def prove(m: DeltaModel, region: np.ndarray, kp_min: float, tightness: float, per_axis: int = 21,
          progress=None, linear: tuple[bool, ...] = (False, False, False)) -> Proof:
    """Branch and bound over `region` ((3, 2), rad): every box proved (σ, det) with ‖∂g/∂q‖₂ within
    (1 + tightness) of the sampled maximum, or the reasons it stops (a point where σ fails, β > k_p).
    `linear`: which coordinates are prismatic (m), for the reasons' text."""
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):     # inf - inf where σ fails: flagged
        return _prove(m, region, kp_min, tightness, per_axis, progress, linear)


def _prove(m: DeltaModel, region: np.ndarray, kp_min: float, tightness: float, per_axis: int, progress,
           linear: tuple[bool, ...]) -> Proof:
    t0 = time.perf_counter()
    reasons: list[str] = []
    axes = [np.linspace(region[i, 0], region[i, 1], per_axis) for i in range(3)]
    pts = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)
    s = sample(m, pts)
    ok = s.exists
    norms = np.where(ok, s.beta, np.nan)
    beta_s = float(np.nanmax(norms)) if ok.any() else math.nan
    at = pts[int(np.nanargmax(norms))] if ok.any() else pts[0]
    min_det = float(np.min(s.det_lo[ok])) if ok.any() else 0.0
    if progress:
        progress(f"  sampled {len(pts)} points: max |dg/dq| = {beta_s:.6g}, min |det| = {min_det:.6g}")
    fail = None if ok.all() else pts[int(np.argmin(ok))]
    width = np.max(region[:, 1] - region[:, 0])
    n0 = max(1, int(math.ceil(width / START_WIDTH)))
    grid = [np.linspace(region[i, 0], region[i, 1], n0 + 1) for i in range(3)]
    idx = np.stack([x.ravel() for x in np.meshgrid(*[np.arange(n0)] * 3, indexing="ij")], axis=1)
    lo = np.stack([grid[i][idx[:, i]] for i in range(3)], axis=1)
    hi = np.stack([grid[i][idx[:, i] + 1] for i in range(3)], axis=1)
    done_beta, done_det = [], []
    evaluated, unresolved = 0, 0
    open_box: tuple[np.ndarray, list[str]] = (pts[0], [])
    while len(lo) and fail is None:
        keep_lo, keep_hi = [], []
        for k in range(0, len(lo), BATCH):
            bl, bh = lo[k:k + BATCH], hi[k:k + BATCH]
            enc = enclose(m, bl, bh)
            evaluated += len(bl)
            c = 0.5 * (bl + bh)
            cs = sample(m, c)
            if not cs.exists.all():
                fail = c[int(np.argmin(cs.exists))]
                break
            j = int(np.argmax(cs.beta))
            if cs.beta[j] > beta_s:
                beta_s, at = float(cs.beta[j]), c[j]
            min_det = min(min_det, float(np.min(cs.det_lo)))
            target = (1 + tightness) * beta_s
            settled = enc.exists & ((enc.beta <= target) | (beta_s >= kp_min))   # β > k_p: σ and det only
            tiny = np.max(bh - bl, axis=1) < MIN_WIDTH
            stop = settled | tiny | (evaluated + 8 * int((~settled).sum()) > MAX_BOXES)
            loose = stop & ~settled
            if loose.any() and not unresolved:
                first = int(np.argmax(loose))
                open_box = (c[first], [k for k, v in enc.conditions.items() if not v[first]])
            unresolved += int(loose.sum())
            done_beta.append(np.where(enc.exists, enc.beta, np.inf)[stop])
            done_det.append(enc.det_lo[stop])
            keep_lo.append(bl[~stop])
            keep_hi.append(bh[~stop])
        if fail is not None:
            break
        lo, hi = np.concatenate(keep_lo), np.concatenate(keep_hi)
        if progress:
            bound = max((float(np.max(x)) for x in done_beta if len(x)), default=0.0)
            progress(f"  {evaluated:7d} boxes evaluated, {len(lo):6d} to split, bound so far {bound:.6g}")
        if len(lo):
            lo, hi = _split(lo, hi)
    # σ is proved where every box of the cover proved it (a box whose bound stayed above the target counts)
    proved = fail is None and not len(lo) and all(np.all(np.isfinite(x)) for x in done_beta)
    beta_upper = max((float(np.max(x)) for x in done_beta if len(x)), default=math.inf) if proved else math.inf
    det_lower = min((float(np.min(x)) for x in done_det if len(x)), default=0.0) if proved else 0.0
    def text(x: np.ndarray) -> str:
        return "(" + ", ".join(f"{v:.6g} m" if lin else f"{math.degrees(v):.4f} deg" for v, lin in zip(x, linear)) + ")"
    deg = text(fail if fail is not None else at)
    if fail is not None:
        why = sample(m, fail[None, :])
        failed = "; ".join(k for k, v in why.conditions.items() if not v[0])
        reasons.append(f"sigma fails at q = {deg}, where these do not hold: {failed} (the discriminant is {why.disc.mid()[0]:.3g}): "
                       "the region holds a type-2 point (the fold) or a point that does not assemble")
    if fail is None and beta_s >= kp_min:
        reasons.append(f"|dg/dq|_2 = {beta_s:.6g} at q = {deg} reaches k_p,min = {kp_min:g}: beta > k_p")
    if fail is None and unresolved:
        unproved = "; ".join(open_box[1]) or "the bound of |dg/dq|_2 within the target"
        reasons.append(f"{unresolved} boxes did not resolve (a budget of {MAX_BOXES} boxes or a width of {MIN_WIDTH:g}), "
                       f"the first at q = {text(open_box[0])} with {unproved} not proved: the region touches a "
                       "singular configuration (type 2) or the bound does not converge there")
    return Proof(beta_upper, beta_s, [float(x) for x in at], min_det, det_lower, proved, proved and det_lower > 0,
                 evaluated, time.perf_counter() - t0, reasons)


METHOD = ("interval arithmetic (outward-rounded) on the closed-form sigma (three-sphere intersection, mean-value "
          "narrowed), det psi_q' = det A det[C_i - B_i] prod gamma_i |a1 x a2|^2 and dg/dq by implicit "
          "differentiation of the loops in a mean-value form, branch-and-bound until beta_upper <= (1 + {tight}) "
          "beta_sampled; beta_sampled over a 21-per-axis grid and every box's centre")
LIBRARY_RTOL = 1e-9     # the model here and the compiled C agree to rounding (measured 1e-15 on g, 1e-16 on det)


@np.errstate(invalid="ignore", over="ignore", divide="ignore")     # inf - inf where σ fails: flagged
def check_library(m: DeltaModel, lib, region: np.ndarray) -> list[str]:
    """The model's g and det ψ_q' against the compiled library's at 27 points of the region (3 per axis): a
    reason per disagreement (none expected; this guards the factorization and the potential's split)."""
    axes = [np.linspace(region[i, 0], region[i, 1], 3) for i in range(3)]
    q = np.ascontiguousarray(np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1))
    s = sample(m, q)
    g_lib, st = lib.gravity(q)
    det_lib, dst = lib.det(q)
    ok = s.exists & (st == 0) & (dst == 0)
    out = []
    if (s.exists & ~ok).any():
        out.append(f"the compiled sigma fails at theta = {np.degrees(q[int(np.argmax(s.exists & ~ok))]).round(4).tolist()} "
                   "deg where the closed form assembles")
    if ok.any():
        g = np.stack([x.mid() for x in s.g], axis=1)
        dg = float(np.max(np.abs(g - g_lib)[ok]))
        if not dg <= LIBRARY_RTOL * max(1.0, float(np.max(np.abs(g_lib[ok])))):
            out.append(f"the interval model's g differs from the compiled g by {dg:.3g} N m: not of the covered class")
        dd = float(np.max(np.abs(det_signs(m, q) - det_lib)[ok]))
        if not dd <= LIBRARY_RTOL * float(np.max(np.abs(det_lib[ok]))):
            out.append(f"the factored det differs from the compiled det psi_q' by {dd:.3g}")
    return out


def conditions(m: DeltaModel, lib, mech, region: np.ndarray, kp_min: float, tightness: float,
               progress=None) -> dict:
    """Theorem 2.1's (a) to (c) for certify's report: prove(), the model's check against the compiled C, the
    singularity threshold and k_p; the report's fields and its "reasons"."""
    from codegen.spec.mechanism import prismatic_joints
    linear = tuple(i + 1 in prismatic_joints(mech) for i in range(region.shape[0]))
    p = prove(m, region, kp_min, tightness, progress=progress, linear=linear)
    mismatch = check_library(m, lib, region)
    reasons = p.reasons + mismatch
    sigma_exists = p.sigma_exists and not mismatch
    tol = mech.singular_det_tol
    singularity_free = sigma_exists and p.singularity_free and p.min_abs_det_lower_bound >= tol
    if sigma_exists and not singularity_free:
        reasons.append(f"|det psi_q'| is not proven above the singularity threshold {tol:g} "
                       f"(lower bound {p.min_abs_det_lower_bound:.3g})")
    beta_upper = p.beta_upper if sigma_exists else math.inf
    if sigma_exists and not kp_min > beta_upper and p.beta_sampled < kp_min:    # else prove() names the point
        reasons.append(f"k_p,min = {kp_min:g} does not exceed beta = {beta_upper:.6g}")
    return {"singularity_free": singularity_free, "sigma_exists": sigma_exists, "min_abs_det": p.min_abs_det,
            "min_abs_det_lower_bound": p.min_abs_det_lower_bound if sigma_exists else math.nan,
            "beta_upper": beta_upper, "beta_sampled": p.beta_sampled,
            "beta_sampled_at_deg": [round(math.degrees(x), 4) for x in p.beta_at], "boxes": p.boxes,
            "seconds_per_box": p.seconds / p.boxes if p.boxes else math.nan, "reasons": reasons}
