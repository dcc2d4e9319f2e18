"""certify.py - `ccgen certify`: the paper's Theorem 2.1 checked over a region of joint space, proved where it can be.

The interval route (a planar mechanism with a closed-form σ) proves:
(a) no singularity and σ exists: interval bounds of the closure margin and of
    det ψ_q' on every box of a subdivision of the region;
(b) β ≥ ‖∂g/∂q‖₂ everywhere in the region, by interval arithmetic with
    branch-and-bound subdivision until the bound is within a few percent of the
    largest sampled value;
(c) every k_p,i > β;
(d) the largest Lyapunov level set inside the region, and simulated runs from
    random initial conditions in it.
A spatial mechanism whose σ is the three-leg closed form (the Delta) is proved
by interval_delta.py instead (certify_delta). The sampled route (other spatial
mechanisms, σ by Newton: sampled_bounds.py) checks (a) to (c) on a grid and
proves nothing: its status is "holds_on_samples" at best, and `certified` is false.
"""
from __future__ import annotations

import math
import sys
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError, shown
from codegen.files.destinations import JsonObject, json_text
from codegen.spec.mechanism import Mechanism
from codegen.spec.mechanism_common import has_passive

if TYPE_CHECKING:
    from codegen.certification.gain_bounds import Model
    from codegen.runtime.ctypes_binding import Library

PAPER_BOX_DEG = (-30.0, 30.0, 120.0, 180.0)     # the paper's singularity-free region D (RPDR)
# the Delta's default: a box around experiments/delta.toml's start (-9.3, 13.6, 29.9) and goal (38.7, 28.0, 10.0)
DELTA_BOX_DEG = (-15.0, 45.0, -15.0, 45.0, -15.0, 45.0)
DEFAULT_REGIONS = {"rpdr": PAPER_BOX_DEG, "delta": DELTA_BOX_DEG}
TIGHTNESS = 0.05       # stop refining once beta_upper <= (1 + this) * beta_sampled (the issue asks 10%)
SAMPLES_PER_AXIS = 241
DELTA_TIGHTNESS = 0.10  # the three-leg route: boxes split until beta_upper <= 1.10 beta_sampled (the issue asks 1.25)


def _samples(region: np.ndarray, per_axis: int) -> np.ndarray:
    axes = [np.linspace(region[i, 0], region[i, 1], per_axis) for i in range(region.shape[0])]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1)


def _boundary(region: np.ndarray, per_edge: int) -> np.ndarray:
    """Points on the boundary of a 2-D (or n-D: every face) box."""
    pts = []
    n = region.shape[0]
    for i in range(n):
        for side in (0, 1):
            axes = [np.linspace(region[j, 0], region[j, 1], per_edge) if j != i else np.array([region[i, side]])
                    for j in range(n)]
            pts.append(np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], axis=1))
    return np.concatenate(pts)


def lyapunov(lib: Library, exp: experiment_mod.Experiment, q: np.ndarray, g_goal: np.ndarray) -> np.ndarray:
    """U(q) = V(q) − V(q_d) − g(q_d)ᵀ(q − q_d) + ½ q̃ᵀ K_p q̃: the Lyapunov function at rest, J."""
    goal = np.array(exp.goal)
    V, st = lib.potential(q)
    V0, _ = lib.potential(goal)
    dq = q - goal
    out = V - V0[0] - dq @ g_goal + 0.5 * np.sum(np.array(exp.kp) * dq**2, axis=1)
    return np.where(st == 0, out, np.nan)


def claimed_level_set(lib, exp, region, trials, seed, progress, holds: bool, refused: str,
                      reasons: list[str]) -> dict:
    """(d) when the conditions hold (level_set), else no claim with `refused` as its reason; what limits the
    claim is appended to `reasons`."""
    if not holds:
        return {"c2": None, "reason": refused}
    level = level_set(lib, exp, region, trials, seed, progress)
    if level.get("reason"):
        reasons.append(f"(d) {level['reason']}")
    elif level.get("converged") != level.get("trials"):
        reasons.append(f"only {level['converged']} of {level['trials']} simulated runs converged")
    return level


def level_set(lib: Library, exp: experiment_mod.Experiment, region: np.ndarray, trials: int, seed: int,
              progress=None) -> JsonObject:
    """c₂ = min of U over the region's boundary, then closed-loop runs from random states with W < c₂."""
    from codegen.runtime.simulate import configs
    m = sys.modules[type(lib).__module__]
    goal = np.array(exp.goal)
    (g_goal,), st = lib.batch("gravity", goal)
    if st[0]:
        return {"c2": None, "reason": f"g(q_d) cannot be evaluated: {m.status_text(st[0])}"}
    g_goal = g_goal[0]
    if not np.all((goal >= region[:, 0]) & (goal <= region[:, 1])):
        return {"c2": None, "reason": "the goal lies outside the region"}
    edge = _boundary(region, 2001 if m.N <= 2 else 101 if m.N == 3 else 5)
    U = lyapunov(lib, exp, edge, g_goal)
    c2 = float(np.nanmin(U)) if np.isfinite(U).any() else float("nan")
    if not c2 > 0:
        on_edge = bool(np.any(np.isclose(goal, region[:, 0]) | np.isclose(goal, region[:, 1])))
        return {"c2": max(c2, 0.0), "trials": 0, "converged": 0,
                "reason": "the goal lies on the region's boundary, so no level set of positive size fits "
                          "inside it" if on_edge else "U(q) is not positive on the region's boundary"}
    rng = np.random.default_rng(seed)
    c, p = configs(exp, lib)
    c.velocity = m.VELOCITY_MODES["exact"]
    c.law = m.LAWS["pd_simple_gravity"]
    c.encoder_counts = 0
    for i in range(m.N):
        c.torque_limit[i] = math.inf
        c.coulomb_feedforward[i] = 0.0
        p.viscous[i] = p.coulomb[i] = p.static_friction[i] = 0.0
    duration = max(3.0, 2 * exp.duration_s)
    n_samples = int(duration * exp.rate_hz) + 1
    results: list[JsonObject] = []
    attempts = 0
    from codegen.spec.mechanism import prismatic_joints
    linear = bool(prismatic_joints(exp.mech))      # a start in rad and m is given in SI ("q0"), not degrees
    while len(results) < trials and attempts < 1000 * max(trials, 1):
        attempts += 1
        q0 = region[:, 0] + rng.random(m.N) * (region[:, 1] - region[:, 0])
        u0 = lyapunov(lib, exp, q0[None, :], g_goal)[0]
        if not (u0 < c2):
            continue
        model = lib.model(q0, np.zeros(m.N))
        D = model["D"][0]
        direction = rng.normal(size=m.N)
        kinetic = rng.random() * (c2 - u0)
        qd0 = direction * math.sqrt(2 * kinetic / float(direction @ D @ direction))
        log, status, run_st = lib.simulate(c, p, q0, qd0, n_samples)
        err = float(np.max(np.abs(log[-1, 1:1 + m.N] - goal))) if len(log) else float("inf")
        inside = bool(np.all((log[:, 1:1 + m.N] >= region[:, 0] - 1e-9) & (log[:, 1:1 + m.N] <= region[:, 1] + 1e-9)))
        start = {"q0": q0.round(6).tolist()} if linear else {"q0_deg": np.degrees(q0).round(4).tolist()}
        results.append({**start, "qdot0": qd0.round(6).tolist(),
                        "W0": u0 + kinetic, "final_error_rad": err, "stayed_inside": inside,
                        "converged": run_st == 0 and err < 1e-3})
    if progress:
        progress(f"  level set c2 = {c2:.6g} J; {sum(r['converged'] for r in results)}/{trials} runs converged")
    return {"c2": c2, "trials": trials, "converged": sum(r["converged"] for r in results),
            "stayed_inside": sum(r["stayed_inside"] for r in results),
            "max_final_error_rad": max(r["final_error_rad"] for r in results) if results else None,
            "duration_s": duration, "runs": results,
            "method": f"c2 = min of U(q) over the region's boundary ({2001 if m.N <= 2 else 101 if m.N == 3 else 5} "
                      "points per edge); "
                      "runs: ideal loop (exact velocity, no friction), from W(q0, qdot0) < c2"}


def certify(exp: experiment_mod.Experiment, region_deg: tuple[float, ...], trials: int = 20,
            seed: int = 1, progress=None) -> JsonObject:
    """The certification report (the JSON object of `ccgen certify --json`)."""
    from codegen.certification.gain_bounds import Model     # SymPy and CasADi: only when certifying
    from codegen.derive.derivation import derivation
    from codegen.pipeline import library_for
    t0 = time.perf_counter()
    mech = exp.mech
    n = len(mech.independent)
    if has_passive(mech):       # its V has the springs' energy and its equilibrium moves: not the theorem's
        raise SpecError(f"{mech.source}: joint springs or dampers: Theorem 2.1 is for PD with gravity "
                        "compensation on a mechanism without them, so ccgen certify does not apply; certify "
                        "a copy of the file without stiffness and damping")
    if len(region_deg) != 2 * n:
        raise SpecError(f"--region: expected {2 * n} numbers (min,max per coordinate), got {len(region_deg)}")
    region = region_si(mech, region_deg)
    if not np.all(region[:, 1] > region[:, 0]):
        raise SpecError(f"--region: every max must exceed its min, got {list(region_deg)}")
    d = derivation(mech)
    lib = library_for(mech)
    from codegen.certification import interval_stewart      # Stewart: a verified Newton on a small box
    if d.red is None and (geo := interval_stewart.geometry(mech)) is not None:
        return certify_stewart_interval(exp, lib, geo, region, region_deg, trials, seed, progress, t0)
    if d.red is None and d.sig.kind == "closed":    # the Delta's class: interval_delta.py, else sampled
        delta = certify_delta(exp, d, lib, region, region_deg, trials, seed, progress, t0)
        if delta is not None:
            return delta
    if d.red is None or d.sig.kind != "closed":
        why = "spatial mechanism, no symbolic reduced model" if d.red is None else "sigma by Newton"
        return certify_sampled(exp, lib, region, region_deg, why, trials, seed, progress, t0)
    iv = interval_conditions(Model(d), lib, mech, region, progress)
    reasons: list[str] = list(iv["reasons"])
    beta_upper, sigma_exists, singularity_free = iv["beta_upper"], iv["sigma_exists"], iv["singularity_free"]
    kp_min = float(min(exp.kp))
    gains_ok = math.isfinite(beta_upper) and kp_min > beta_upper
    if not gains_ok:
        reasons.append(f"k_p,min = {kp_min:g} N m/rad does not exceed beta = {beta_upper:.6g} N m/rad")
    certified = sigma_exists and singularity_free and gains_ok
    level = claimed_level_set(lib, exp, region, trials, seed, progress, certified,
                              "not certified, so no level set is claimed", reasons)
    return {
        "experiment": exp.source,
        "mechanism": mech.name,
        "route": "interval",
        "status": "certified" if certified else "not_certified",
        **region_fields(mech, region_deg),
        "singularity_free": singularity_free,
        "sigma_exists": sigma_exists,
        "min_abs_det": iv["min_abs_det"],
        "min_abs_det_lower_bound": iv["min_abs_det_lower_bound"],
        "beta_upper": beta_upper,
        "beta_sampled": iv["beta_sampled"],
        "kp_min": kp_min,
        "certified": certified,
        "level_set": level,
        "reasons": reasons,
        "boxes": iv["boxes"],
        "seconds": round(time.perf_counter() - t0, 2),
        "method": "interval arithmetic (outward-rounded) on sigma, det psi_q' and dg/dq = dg/dq' rho, "
                  f"branch-and-bound until beta_upper <= (1 + {TIGHTNESS}) beta_sampled; "
                  f"beta_sampled over a {SAMPLES_PER_AXIS}-per-axis grid",
    }


def certify_delta(exp: experiment_mod.Experiment, d, lib: Library, region: np.ndarray, region_deg: tuple[float, ...],
                  trials: int, seed: int, progress, t0: float) -> JsonObject | None:
    """The interval route of a translating platform on three legs (interval_delta.py, delta_proof.py: σ, det ψ_q'
    and ‖∂g/∂q‖₂ proved over the box); None where that class does not cover the mechanism (then: sampled)."""
    from codegen.certification import delta_proof, interval_delta
    m = interval_delta.model(d)
    if isinstance(m, str):
        if progress:
            progress(f"  the three-leg interval route does not apply: {m}")
        return None
    kp_min = float(min(exp.kp))
    c = delta_proof.conditions(m, lib, exp.mech, region, kp_min, DELTA_TIGHTNESS, progress)
    reasons: list[str] = list(c.pop("reasons"))
    certified = bool(c["sigma_exists"] and c["singularity_free"] and kp_min > c["beta_upper"])
    level = claimed_level_set(lib, exp, region, trials, seed, progress, certified,
                              "not certified, so no level set is claimed", reasons)
    return {"experiment": exp.source, "mechanism": exp.mech.name, "route": "interval",
            "status": "certified" if certified else "not_certified", **region_fields(exp.mech, region_deg), **c,
            "kp_min": kp_min, "certified": certified, "level_set": level, "reasons": reasons,
            "seconds": round(time.perf_counter() - t0, 2), "method": delta_proof.METHOD.format(tight=DELTA_TIGHTNESS)}


def certify_stewart_interval(exp: experiment_mod.Experiment, lib: Library, geo, region: np.ndarray,
                             region_deg: tuple[float, ...], trials: int, seed: int, progress, t0: float) -> JsonObject:
    """Stewart's interval route (interval_stewart*.py): sigma's existence and uniqueness, |det psi_q'| and
    beta >= |dg/dq|_2 proved over a small box of leg lengths (a parametric Krawczyk test on the pose)."""
    from codegen.certification import interval_stewart_beta
    mech = exp.mech
    if not np.all(np.isfinite(region)):
        raise SpecError(f"--region: every number must be finite, got {list(region_deg)}")
    kp_min = float(min(exp.kp))
    c = interval_stewart_beta.conditions(geo, lib, region, mech.singular_det_tol, mech.coordinates, kp_min, progress)
    reasons: list[str] = list(c.pop("reasons"))
    gains_ok = c["beta_status"] == "proved" and kp_min > c["beta_upper"]
    if c["beta_status"] == "proved" and not gains_ok:
        reasons.append(f"k_p,min = {kp_min:g} N/m does not exceed beta_upper = {c['beta_upper']:.6g} N/m")
    certified = bool(c["sigma_exists"] and c["singularity_free"] and gains_ok)
    level = claimed_level_set(lib, exp, region, trials, seed, progress, certified,
                              "not certified, so no level set is claimed", reasons)
    return {"experiment": exp.source, "mechanism": mech.name, "route": "interval",
            "status": "certified" if certified else "not_certified", **region_fields(mech, region_deg),
            "min_abs_det": c.get("sampled", {}).get("min_abs_det", math.nan),
            "beta_sampled": c.get("sampled", {}).get("beta_sampled", math.nan), **c,
            "kp_min": kp_min, "certified": certified, "level_set": level, "reasons": reasons,
            "seconds": round(time.perf_counter() - t0, 2),
            "method": "parametric Krawczyk test (outward-rounded intervals) on the platform pose over the box of "
                      "leg lengths; |det psi_q'| = |det J6| |cos r2| prod s_i^2 |cos u_i2| and dg/dq = K^-T (hess V - "
                      "sum g_i hess s_i) K^-1 (K = ds/dx) over the pose enclosure; a 3-per-axis grid cross-checks"}


def interval_conditions(model: Model, lib: Library, mech: Mechanism, region: np.ndarray, progress=None) -> JsonObject:
    """Theorem 2.1's (a) and (b) on the interval route, for the g of `model` (a gain_bounds.Model).

    `model` is the mechanism's own, or a perturbed plant's (issue 14's `--certify`): lengths are
    the same, so σ and det ψ_q' at the sampled points come from the mechanism's compiled `lib`.
    Returns beta_upper (proven), beta_sampled, the det bounds, sigma_exists, singularity_free,
    the boxes evaluated, and the reasons (a) or (b) fails.
    """
    from codegen.certification.gain_bounds import bound
    n = model.n
    reasons: list[str] = []
    # Sampled values: the lower bound that the interval bound must approach.
    pts = _samples(region, SAMPLES_PER_AXIS if n <= 2 else 31)
    qp, st = lib.sigma(pts)
    det, det_st = lib.det(pts)
    ok = st == 0
    beta_sampled = float(np.max(np.linalg.norm(model.dg_at(qp[ok]), ord=2, axis=(1, 2)))) if ok.any() else math.nan
    sampled_min_det = float(np.min(np.abs(det[det_st == 0]))) if (det_st == 0).any() else 0.0
    if progress:
        progress(f"  sampled {len(pts)} points: max |dg/dq| = {beta_sampled:.6g}, min |det| = {sampled_min_det:.6g}")

    b = bound(model, region, (1 + TIGHTNESS) * beta_sampled if math.isfinite(beta_sampled) else math.inf,
              progress)
    beta_upper = float(np.max(b.beta_ub))
    sign = model.d.sig.det_sign
    sigma_exists = bool(np.all(b.closes)) and bool(ok.all())
    det_clear = np.where(sign > 0, b.det_lo, -b.det_hi)
    min_det_lower = float(np.min(det_clear))
    singularity_free = sigma_exists and min_det_lower >= mech.singular_det_tol
    if not sigma_exists:
        reasons.append("sigma is not proven to exist on the whole region (the loop may not close)"
                       + ("; sampled points fail to assemble" if not ok.all() else ""))
    if not singularity_free:
        reasons.append(f"|det psi_q'| is not proven above the singularity threshold {mech.singular_det_tol:g} "
                       f"(lower bound {min_det_lower:.3g}, sampled minimum {sampled_min_det:.3g})")
    if not math.isfinite(beta_upper):
        reasons.append("no finite bound of |dg/dq| over the region")
    elif beta_upper > 1.10 * beta_sampled:
        reasons.append(f"the bound {beta_upper:.6g} is not within 10% of the sampled maximum {beta_sampled:.6g}")
    return {"beta_upper": beta_upper, "beta_sampled": beta_sampled, "min_abs_det": sampled_min_det,
            "min_abs_det_lower_bound": min_det_lower, "sigma_exists": sigma_exists,
            "singularity_free": singularity_free, "boxes": b.evaluated, "reasons": reasons}


def region_fields(mech: Mechanism, region_deg: tuple[float, ...]) -> JsonObject:
    """The region as the report states it, in the numbers `--region` took (degrees; m for a prismatic coordinate).

    All-revolute: "region_deg" (min, max per coordinate). With a prismatic coordinate the numbers mix
    degrees and metres, so no key may say degrees: "region" holds them and "region_units" the unit of
    each coordinate's pair ("deg" or "m", in q order).
    """
    from codegen.spec.mechanism import prismatic_joints
    lin = prismatic_joints(mech)
    numbers = [float(x) for x in region_deg]
    if not lin:
        return {"region_deg": numbers}
    return {"region": numbers, "region_units": ["m" if i + 1 in lin else "deg" for i in range(len(numbers) // 2)]}


def region_text(report: JsonObject) -> str:
    """The report's region for a person: "[-30.0, 30.0, 120.0, 180.0] deg", or each pair with its unit."""
    if "region_deg" in report:
        return f"{report['region_deg']} deg"
    r, units = report["region"], report["region_units"]
    return ", ".join(f"q{i + 1} in [{r[2 * i]:g}, {r[2 * i + 1]:g}] {u}" for i, u in enumerate(units))


def region_si(mech: Mechanism, region_deg: tuple[float, ...]) -> np.ndarray:
    """The region as (n, 2) in SI units: degrees to rad, a prismatic coordinate's numbers kept as m."""
    from codegen.spec.mechanism import prismatic_joints
    lin = prismatic_joints(mech)
    r = np.array(region_deg, dtype=float).reshape(-1, 2)
    return np.array([r[i] if i + 1 in lin else np.radians(r[i]) for i in range(r.shape[0])])


def certify_sampled(exp: experiment_mod.Experiment, lib: Library, region: np.ndarray, region_deg: tuple[float, ...],
                    why: str, trials: int, seed: int, progress, t0: float) -> JsonObject:
    """The sampled route's report: (a) to (c) on a grid (sampled_bounds), (d) as on the interval route.

    Nothing is proved, so `certified` is false and the status is "holds_on_samples" when every check
    passes on the grid with its margin, else "not_certified"."""
    from codegen.certification import sampled_bounds
    mech = exp.mech
    if progress:
        progress(f"  sampled route ({why}): the interval route does not apply; this proves nothing")
    s = sampled_bounds.sample(lib, region, progress)
    tol = mech.singular_det_tol
    reasons = [f"sampled route ({why}): Theorem 2.1's conditions are checked on a grid of {s.points} points "
               f"({s.per_axis} per axis), not proved between them"]
    sigma_ok = s.assembled == s.points
    det_ok = sigma_ok and len(s.det_signs) == 1 and s.det_estimate > tol
    kp_min = float(min(exp.kp))
    # the differenced ∂g/∂q is trusted only where it is symmetric to FD_TRUST of its size (a Hessian is)
    fd_ok = math.isfinite(s.beta_sampled) and s.fd_asymmetry <= sampled_bounds.FD_TRUST * s.beta_sampled
    gains_ok = fd_ok and math.isfinite(s.beta_estimate) and kp_min > s.beta_estimate
    if not sigma_ok:
        reasons.append(f"sigma fails at {s.points - s.assembled} of the {s.points} grid points")
    if sigma_ok and not fd_ok:
        reasons.append(f"the differenced dg/dq is not trustworthy: its asymmetry {s.fd_asymmetry:.3g} exceeds "
                       f"{sampled_bounds.FD_TRUST:g} of beta_sampled {s.beta_sampled:.6g}")
    if sigma_ok and not det_ok:
        reasons.append(f"|det psi_q'| is not clear of the threshold {tol:g} with a neighbour step's margin on the "
                       f"grid (min {s.min_abs_det:.3g}, step {s.det_step:.3g}, signs {list(s.det_signs)})")
    if fd_ok and not gains_ok:
        reasons.append(f"k_p,min = {kp_min:g} does not exceed beta_estimate = {s.beta_estimate:.6g} "
                       "(the sampled maximum plus one neighbour step)")
    holds = sigma_ok and det_ok and gains_ok
    level = claimed_level_set(lib, exp, region, trials, seed, progress, holds,
                              "the conditions fail on the samples, so no level set is claimed", reasons)
    return {
        "experiment": exp.source,
        "mechanism": mech.name,
        "route": "sampled",
        "status": "holds_on_samples" if holds else "not_certified",
        **region_fields(mech, region_deg),
        "singularity_free": False,      # not proved (the grid's evidence is in "sampled")
        "sigma_exists": False,
        "min_abs_det": s.min_abs_det,
        "min_abs_det_lower_bound": math.nan,
        "beta_upper": math.nan,
        "beta_sampled": s.beta_sampled,
        "beta_estimate": s.beta_estimate,
        "kp_min": kp_min,
        "certified": False,
        "sampled": {"per_axis": s.per_axis, "points": s.points, "spacing": list(s.spacing),
                    "assembled": s.assembled, "beta_step": s.beta_step, "beta_at": list(s.beta_at),
                    "fd_step": sampled_bounds.FD_STEP, "fd_asymmetry": s.fd_asymmetry,
                    "det_step": s.det_step, "det_estimate": s.det_estimate, "det_signs": list(s.det_signs),
                    "sigma_at_all_samples": sigma_ok, "det_clear_at_all_samples": det_ok,
                    "fd_trusted": fd_ok,
                    "kp_exceeds_beta_estimate": gains_ok},
        "level_set": level,
        "reasons": reasons,
        "boxes": 0,
        "seconds": round(time.perf_counter() - t0, 2),
        "method": f"sampled, not a proof: a {s.per_axis}-per-axis grid of the region; sigma, det psi_q' and g from "
                  f"the compiled C, dg/dq by central differences of g (h = {sampled_bounds.FD_STEP:g}, symmetric "
                  "part); beta_estimate = max |dg/dq|_2 + its largest change between neighbouring grid points",
    }


def default_region(mech_name: str) -> tuple[float, ...]:
    """The region certified when none is given (degrees, m for a prismatic coordinate): the paper's box D for
    the RPDR, a box around the experiment's start and goal for the Delta; SpecError for another mechanism."""
    if mech_name not in DEFAULT_REGIONS:
        raise SpecError(f"--region is required for mechanisms other than {', '.join(DEFAULT_REGIONS)} "
                        "(the RPDR's default is the paper's box D)")
    return DEFAULT_REGIONS[mech_name]


def json_reasons(report: JsonObject) -> dict[str, str]:
    """Why a number of the report is not finite: the "<key>_reason" fields beside its null in the JSON."""
    singular = "the region contains or touches a singular configuration or a point where the loop does not close"
    if report.get("route") == "sampled":
        return {"beta_upper": "the sampled route proves no bound (see beta_estimate)",
                "min_abs_det_lower_bound": "the sampled route proves no bound (see min_abs_det)",
                "beta_sampled": "|dg/dq| could not be evaluated at every grid point",
                "beta_estimate": "|dg/dq| could not be evaluated at every grid point",
                "min_abs_det": "no grid point assembles",
                "beta_step": "|dg/dq| could not be evaluated at every grid point",
                "det_step": "det psi_q' could not be evaluated at every grid point",
                "det_estimate": "det psi_q' could not be evaluated at every grid point",
                "max_final_error_rad": "a simulated run did not end at a finite position"}
    return {
        "beta_upper": f"beta is not proved: {report['beta_reason']}" if report.get("beta_status") == "not_proved" else
                      f"no finite bound of |dg/dq| over the region: {singular}" if not report["singularity_free"]
                      else "no finite bound of |dg/dq| over the region",
        "beta_sampled": "no sampled point of the region assembles" if not report["sigma_exists"]
                        else "|dg/dq| is not finite at a sampled point",
        "min_abs_det_lower_bound": f"no finite lower bound of |det psi_q'|: {singular}",
        "seconds_per_box": "no box was evaluated (the samples refused the region first)",
        "max_final_error_rad": "a simulated run did not end at a finite position",
    }


def json_report(report: JsonObject) -> str:
    """The report as `ccgen certify --json` prints it: one JSON object, a "<key>_reason" beside each null."""
    return json_text(report, json_reasons(report))


def text_report(report: JsonObject, exp: experiment_mod.Experiment) -> str:
    """The report as `ccgen certify` prints it without --json: a table of the conditions and the reasons."""
    if report["route"] == "sampled":
        return _sampled_text(report, exp)
    lines = [f"certification of {shown(exp.source)} over q in {region_text(report)} ({exp.mech.name})"]
    units = set(report.get("region_units", ["deg"]))          # the gains' unit: N m/rad, or N/m for slides
    u = "N/m" if units == {"m"} else "N m/rad" if units == {"deg"} else "N m/rad; N/m if prismatic"
    rows = [("(a) sigma exists on the region", report["sigma_exists"]),
            ("(a) no singularity (|det psi_q'| bound)", report["singularity_free"]),
            ("    min |det psi_q'| sampled / lower bound",
             f"{report['min_abs_det']:.6g} / {report['min_abs_det_lower_bound']:.6g}"),
            (f"(b) beta_upper ({u})", f"{report['beta_upper']:.6g}"),
            (f"    beta_sampled ({u})", f"{report['beta_sampled']:.6g}"),
            (f"(c) k_p,min ({u})", f"{report['kp_min']:g}"),
            ("(d) level set c2 (J)", report["level_set"].get("c2")),
            ("    runs converged", f"{report['level_set'].get('converged')}/{report['level_set'].get('trials')}"),
            ("certified", report["certified"])]
    if "seconds_per_box" in report:       # the three-leg route (interval_delta.py)
        rows.insert(-1, ("boxes (seconds per box)", f"{report['boxes']} ({report['seconds_per_box']:.3g} s)"
                         if report["boxes"] else "0 (the samples refused the region first)"))
    lines += [f"  {label:<44s} {value}" for label, value in rows]
    lines += [f"  reason: {r}" for r in report["reasons"]]
    return "\n".join(lines)


def _sampled_text(report: JsonObject, exp: experiment_mod.Experiment) -> str:
    s, level = report["sampled"], report["level_set"]
    lines = [f"Theorem 2.1 for {shown(exp.source)} over q in {region_text(report)} ({exp.mech.name})",
             "  route: SAMPLED - a grid of the region, not a proof (the interval route does not apply)"]
    from codegen.spec.mechanism import prismatic_joints
    lin = prismatic_joints(exp.mech)
    step = ", ".join(f"{x:.3g} m" if i + 1 in lin else f"{math.degrees(x):.3g} deg" for i, x in enumerate(s["spacing"]))
    rows = [("grid", f"{s['per_axis']} per axis, {s['points']} points, step ({step})"),
            ("(a) sigma at the grid points", f"{s['assembled']}/{s['points']} assemble"),
            ("(a) |det psi_q'| min / less one neighbour step",
             f"{report['min_abs_det']:.6g} / {s['det_estimate']:.6g} (threshold {exp.mech.singular_det_tol:g}, "
             f"signs {s['det_signs']})"),
            ("(b) beta_sampled (N m/rad; N/m if prismatic)", f"{report['beta_sampled']:.6g}"),
            ("    beta_estimate = sampled + neighbour step", f"{report['beta_estimate']:.6g}"),
            ("    finite-difference asymmetry of dg/dq", f"{s['fd_asymmetry']:.3g}"),
            ("(c) k_p,min (N m/rad)", f"{report['kp_min']:g}"),
            ("(d) level set c2 (J)", level.get("c2")),
            ("    runs converged", f"{level.get('converged')}/{level.get('trials')}"),
            ("status", {"holds_on_samples": "holds on the samples: NOT proved",
                        "not_certified": "not certified"}[report["status"]]),
            ("certified", report["certified"])]
    lines += [f"  {label:<48s} {value}" for label, value in rows]
    lines += [f"  reason: {r}" for r in report["reasons"]]
    return "\n".join(lines)
