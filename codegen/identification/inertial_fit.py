"""inertial_fit.py - inertial identification's numerical core: weighted base-parameter LS and the consistent fit.

Interface (what `ccgen identify --inertial` wires together):

* A `Regressor` (the "reg" part provides it): `names[k]` is parameter k's kind ("m", "mcx", "mcy"[, "mcz"],
  then the inertia about the link's origin: planar "Izz"; spatial "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz"; a
  motor inertia "Im"; a qualified "link1.m" is read as "m"), `links[k]` the link (or, for "Im", the joint) it
  belongs to, and `__call__(q, qd, qdd)` -> Y, shape (N, n, p), with u = Y π. A base map K (r x p), π_b = K π.
* logs.preprocess(t, q, u) -> logs.Prepared (t, q, qd, qdd, u filtered, differentiated, cut, decimated): the
  samples to evaluate Y at and the torques to fit.
* `base_fit(Y, u, K)` -> `BaseFit`: two-step weighted LS on π_b (OLS, then each joint's rows weighted by
  1/σ_j, σ_j² its OLS residual variance); standard errors s² (AᵀA)⁻¹ of the weighted problem; the condition
  number of the weighted base regressor with unit-norm columns (independent of the parameters' units);
  SpecError when it exceeds `cond_max` (COND_MAX by default) or K does not span Y's rows.
* `identify(regressor, K, prepared, nominal)` -> (BaseFit, Consistent): both steps on one or more
  preprocessed logs, stacked (the route `ccgen identify --inertial` takes).
* `consistent_fit(fit, K, names, links, nominal)` -> `Consistent`: standard parameters with every link
  physically consistent, minimising ||R (K π - π̂_b)||² (the weighted data misfit, up to a constant) +
  ||P_null (π - π_nom)/s||² / prior_std² (the nominal as a Gaussian prior on K's null space only, in the metric
  of the parameters' nominal scales s) over the consistency cones, each an affine matrix inequality in π
  (Wensing, Kim and Slotine 2017): a convex problem, solved by the log-det barrier method to a stated duality
  gap. Spatial link: J - ε 1 ⪰ 0, J = [[½ tr(I) 1 - I, h], [hᵀ, m]] (I about the origin, h = m c): J ≻ 0 is
  exactly "m > 0 and the inertia about the com satisfies the triangle inequality". Planar link: only
  I_zz = ∫(x²+y²) dm is in the model; a 2x2 second moment Σ ⪰ 0 with tr Σ = I_zz and [[Σ, h], [hᵀ, m]] ⪰ 0
  exists iff m > 0 and I_zz ≥ |h|²/m (Schur: Σ - h hᵀ/m ⪰ 0 with trace I_zz - |h|²/m), i.e. the inertia about
  the com ≥ 0: the matrix [[I_zz - ε, hᵀ], [h, m 1]] ⪰ 0 and m ≥ ε. A motor inertia is ≥ 0.
  `Consistent.links` gives each link's mass, com and inertia about the com: what report.identified_toml writes
  into the nominal file's text (values replaced, comments and all else kept, checked by reading it back).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from codegen.identification.logs import Prepared
from codegen.spec.errors import SpecError

COND_MAX = 1e4          # refuse a log whose column-scaled weighted base regressor is worse conditioned than this
K_SPAN_RTOL = 1e-8      # Y - Y K⁺ K relative to Y: above it, K is not the base map of this regressor
SPATIAL_KINDS = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")
PLANAR_KINDS = ("m", "mcx", "mcy", "Izz")
MOTOR_KIND = "Im"
EPS_REL = 1e-10         # ε of the consistency margin, relative to the link's nominal scale
GAP_TOL = 1e-8          # the consistent fit's duality gap, relative to its objective (>= 1: a chi-square; 1e-8 of
                        # it puts π within ~1e-4 standard errors of the optimum)
DECREMENT_TOL = 1e-8    # a centring step ends when the Newton decrement² of t f + φ is below this
T_FACTOR = 20.0         # the barrier's t grows by this per centring (B&V §11.3: 10 to 20 is typical)
LIFT_REL = 1e-6         # the barrier's start: the nominal lifted this far (relative) inside the cones


class Regressor(Protocol):
    """u = Y(q, qd, qdd) π: see the module docstring."""

    names: list[str]
    links: list[str]

    def __call__(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray: ...


# ----------------------------------------------------------------------------------------------- base LS

@dataclass(frozen=True)
class BaseFit:
    """The weighted LS estimate of the base parameters π_b = K π and what it rests on."""

    beta: np.ndarray            # (r,)
    std: np.ndarray             # (r,) one standard error
    cov: np.ndarray             # (r, r)
    condition: float            # of the weighted base regressor, unit-norm columns
    sigma: np.ndarray           # (n,) per-joint residual std of the OLS step (the weights are 1/sigma)
    residual_rms: np.ndarray    # (n,) per-joint rms of u - Y_b β at the solution
    relative_rms: float         # ||u - Y_b β|| / ||u||
    R: np.ndarray               # (r, r): ||W(Y_b β - u)||² = ||R (β - beta)||² + const
    samples: int


def base_regressor(Y: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Y_b with Y = Y_b K, (N, n, r); SpecError when K's rows do not span Y's."""
    Kp = np.linalg.pinv(K)
    Yb = Y @ Kp
    err = float(np.linalg.norm(Y - Yb @ K))
    if err > K_SPAN_RTOL * max(float(np.linalg.norm(Y)), 1e-300):
        raise SpecError(f"the base-parameter map K ({K.shape[0]} x {K.shape[1]}) does not span the regressor's "
                        f"rows: |Y - Y K⁺ K| / |Y| = {err / float(np.linalg.norm(Y)):.3g}; K is not this "
                        "mechanism's")
    return Yb


def condition_number(A: np.ndarray) -> float:
    """2-norm condition number of A (rows x columns) after scaling each column to unit norm; inf if rank-lost."""
    A = A.reshape(-1, A.shape[-1])
    norms = np.linalg.norm(A, axis=0)
    if np.any(norms == 0):
        return math.inf
    s = np.linalg.svd(A / norms, compute_uv=False)
    return math.inf if s[-1] == 0 else float(s[0] / s[-1])


def base_fit(Y: np.ndarray, u: np.ndarray, K: np.ndarray, *, cond_max: float = COND_MAX,
             where: str = "log") -> BaseFit:
    """Two-step weighted LS of u (N, n) ≈ Y_b (N, n, r) π_b, Y_b = Y K⁺: see the module docstring.

    SpecError (naming `where`) for mismatched shapes, a non-finite sample, a K that does not span Y's rows, too
    few samples, or a condition number above `cond_max`."""
    N, n, _ = Y.shape
    if u.shape != (N, n):
        raise SpecError(f"{where}: torques of shape {u.shape} for a regressor of {N} samples x {n} joints")
    bad = np.flatnonzero(~(np.all(np.isfinite(Y), axis=(1, 2)) & np.all(np.isfinite(u), axis=1)))
    if bad.size:
        raise SpecError(f"{where}: {bad.size} sample(s) with a NaN or infinite regressor or torque, the first "
                        f"at index {bad[0]} (a failed assembly?); drop them before the fit")
    Yb = base_regressor(Y, K)
    r = Yb.shape[2]
    if N * n <= r:
        raise SpecError(f"{where}: {N * n} torque samples for {r} base parameters: too few")
    A, b = Yb.reshape(N * n, r), u.reshape(N * n)
    beta0 = np.linalg.lstsq(A, b, rcond=None)[0]
    res = (b - A @ beta0).reshape(N, n)
    dof_j = max(N - r / n, 1.0)
    sigma = np.sqrt(np.sum(res**2, axis=0) / dof_j)
    scale = np.sqrt(np.mean(u**2, axis=0))
    floor = 1e-12 * max(float(scale.max()), 1e-300)
    sigma = np.maximum(sigma, np.maximum(1e-9 * scale, floor))      # exact data: no weight beyond 1e9
    w = np.tile(1.0 / sigma, N)
    Aw, bw = A * w[:, None], b * w
    cond = condition_number(Aw)
    if not cond <= cond_max:
        raise SpecError(f"{where}: the weighted base regressor's condition number is {cond:.3g} (columns scaled "
                        f"to unit norm), above the bound {cond_max:g}: the log does not excite the {r} base "
                        "parameters; run an excitation trajectory (`ccgen excite`)")
    Q, R = np.linalg.qr(Aw)
    beta = np.linalg.solve(R, Q.T @ bw)
    rw = bw - Aw @ beta
    s2 = float(rw @ rw) / (N * n - r)
    Rinv = np.linalg.inv(R)
    cov = s2 * Rinv @ Rinv.T
    e = (b - A @ beta).reshape(N, n)
    return BaseFit(beta, np.sqrt(np.diag(cov)), cov, cond, sigma, np.sqrt(np.mean(e**2, axis=0)),
                   float(np.linalg.norm(e) / max(float(np.linalg.norm(u)), 1e-300)), R, N)


# ----------------------------------------------------------------------------------------------- consistency

@dataclass(frozen=True)
class LinkParams:
    """One link's identified parameters in the mechanism file's form (inertia about the com, link axes)."""

    name: str
    mass: float
    com: tuple[float, ...]
    inertia: float | tuple[tuple[float, float, float], ...]     # planar: I_zz; spatial: 3x3


@dataclass(frozen=True)
class Consistent:
    """The physically consistent standard parameters and their fit."""

    pi: np.ndarray                          # (p,) in the regressor's order
    links: tuple[LinkParams, ...]
    motor_inertia: dict[str, float]         # joint -> kg m² (or kg)
    base_misfit: float                      # |R (K π - β̂)|: 0 when the unconstrained estimate was consistent
    unconstrained_consistent: bool
    iterations: int                         # the barrier method's Newton steps (0: the unconstrained one)
    gap: float                              # its bound on the objective's distance from the optimum
    converged: bool                         # False: stopped at max_iterations before the gap tolerance


def _kind(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def _groups(names: Sequence[str], links: Sequence[str]) -> list[tuple[str, str, dict[str, int]]]:
    """[(link or joint, "planar"/"spatial"/"motor", {kind: index})] in first-appearance order."""
    out: dict[str, dict[str, int]] = {}
    motors: dict[str, dict[str, int]] = {}
    for k, (nm, ln) in enumerate(zip(names, links)):
        kd = _kind(nm)
        if kd == MOTOR_KIND:
            motors.setdefault(ln, {})[kd] = k
        elif kd in SPATIAL_KINDS:
            out.setdefault(ln, {})[kd] = k
        else:
            raise SpecError(f"regressor parameter {nm!r} of {ln!r}: unknown kind {kd!r}")
    groups = []
    for ln, idx in out.items():
        form = "spatial" if set(idx) == set(SPATIAL_KINDS) else "planar" if set(idx) == set(PLANAR_KINDS) else ""
        if not form:
            raise SpecError(f"regressor parameters of link {ln!r}: {sorted(idx)}; expected {list(PLANAR_KINDS)} "
                            f"or {list(SPATIAL_KINDS)}")
        groups.append((ln, form, idx))
    groups += [(ln, "motor", idx) for ln, idx in motors.items()]
    return groups


def _pseudo(pi: np.ndarray, idx: dict[str, int]) -> np.ndarray:
    """Spatial: the 4x4 pseudo-inertia of a link's standard parameters."""
    Ixx, Ixy, Ixz, Iyy, Iyz, Izz = (pi[idx[k]] for k in SPATIAL_KINDS[4:])
    I_ = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    J = np.empty((4, 4), dtype=pi.dtype)
    J[:3, :3] = 0.5 * np.trace(I_) * np.eye(3) - I_
    J[:3, 3] = J[3, :3] = [pi[idx["mcx"]], pi[idx["mcy"]], pi[idx["mcz"]]]
    J[3, 3] = pi[idx["m"]]
    return J


def _scales(groups: list[tuple[str, str, dict[str, int]]], nominal: np.ndarray, p: int) -> tuple[np.ndarray,
                                                                                                  dict[str, float]]:
    """Per parameter, its nominal scale (mass, mass x length, mass x length², a motor's own inertia), and ε."""
    s = np.ones(p)
    eps: dict[str, float] = {}
    masses = [nominal[idx["m"]] for _, f, idx in groups if f != "motor" and nominal[idx["m"]] > 0]
    m_ref = float(np.median(masses)) if masses else 1.0
    ells = []
    for _, form, idx in groups:
        if form != "motor" and nominal[idx["m"]] > 0:
            tr = nominal[idx["Izz"]] if form == "planar" else 0.5 * sum(nominal[idx[k]] for k in ("Ixx", "Iyy", "Izz"))
            if tr > 0:
                ells.append(math.sqrt(tr / nominal[idx["m"]]))
    ell_ref = float(np.median(ells)) if ells else 1.0
    for ln, form, idx in groups:
        if form == "motor":
            v = float(nominal[idx[MOTOR_KIND]])
            s[idx[MOTOR_KIND]] = v if v > 0 else m_ref * ell_ref**2
            eps[ln] = 0.0
            continue
        m = float(nominal[idx["m"]]) if nominal[idx["m"]] > 0 else m_ref
        tr = nominal[idx["Izz"]] if form == "planar" else 0.5 * sum(nominal[idx[k]] for k in ("Ixx", "Iyy", "Izz"))
        ell = math.sqrt(tr / m) if tr > 0 and nominal[idx["m"]] > 0 else ell_ref
        for kd, k in idx.items():
            s[k] = m if kd == "m" else m * ell if kd.startswith("mc") else m * ell**2
        eps[ln] = EPS_REL * m * min(ell**2, 1.0)
    return s, eps


def consistent_fit(fit: BaseFit, K: np.ndarray, names: Sequence[str], links: Sequence[str],
                   nominal: np.ndarray, *, prior_std: float = 0.25, start: str = "auto",
                   gap_tol: float = GAP_TOL, max_iterations: int = 1000) -> Consistent:
    """The consistent standard parameters closest to the data, the nominal deciding K's null space.

    The problem is convex: a quadratic in π (the module docstring's misfit plus prior) over the links' affine
    consistency cones (`_blocks`). start "auto": the unconstrained minimiser π* = K_s⁺ β̂ + (1 - K_s⁺ K_s) π_nom
    (scaled) when it is strictly consistent (then it is the answer); else, or with start "nominal", the
    log-det barrier method from the nominal lifted into the cones' interior (`_interior`), to a duality gap of
    gap_tol relative to the objective (at least 1, in the whitened data's units: a chi-square)."""
    nominal = np.asarray(nominal, dtype=float)
    p = K.shape[1]
    groups = _groups(names, links)
    s, eps = _scales(groups, nominal, p)
    blocks = _blocks(groups, p, eps, s)
    Ks = K * s
    Ksp = np.linalg.pinv(Ks)
    Pnull = np.eye(p) - Ksp @ Ks
    z_nom = nominal / s
    z_star = Ksp @ fit.beta + Pnull @ z_nom
    star_ok = _barrier_terms(z_star, blocks) is not None
    A = np.vstack([fit.R @ Ks, Pnull / prior_std])               # the objective ||A z - b||², z = π/s
    b = np.concatenate([fit.R @ fit.beta, Pnull @ z_nom / prior_std])
    if start == "auto" and star_ok:
        z, gap, steps, converged = z_star, 0.0, 0, True
    else:
        z, gap, steps = _barrier_solve(A, b, blocks, _interior(nominal, groups, eps) / s, gap_tol, max_iterations)
        r = A @ z - b
        converged = gap <= gap_tol * max(float(r @ r), 1.0)
    pi = s * z
    return Consistent(pi, tuple(_link_params(pi, groups)),
                      {ln: float(pi[idx[MOTOR_KIND]]) for ln, f, idx in groups if f == "motor"},
                      float(np.linalg.norm(fit.R @ (K @ pi - fit.beta))), star_ok, steps, gap, converged)


def _blocks(groups: list[tuple[str, str, dict[str, int]]], p: int, eps: dict[str, float],
            s: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per link or motor, (indices k, G0, E) with G(z) = G0 + Σ_k z[k] E[k] ≻ 0 its consistency in the scaled
    parameters z = π/s (affine, see the module docstring): spatial J(π) - εI; planar the block diagonal of
    [[I_zz - ε, hᵀ], [h, m 1]] (Schur: I_zz - ε ≥ |h|²/m) and m - ε; a motor's inertia."""
    out = []
    for ln, form, idx in groups:
        e = eps[ln]
        if form == "motor":
            k = np.array([idx[MOTOR_KIND]])
            out.append((k, np.zeros((1, 1)), s[k].reshape(1, 1, 1)))
            continue
        kinds = SPATIAL_KINDS if form == "spatial" else PLANAR_KINDS
        k = np.array([idx[kd] for kd in kinds])

        def G(v: np.ndarray) -> np.ndarray:
            pi = np.zeros(p)
            pi[k] = v
            if form == "spatial":
                return _pseudo(pi, idx)
            m, hx, hy, Izz = (pi[idx[kd]] for kd in PLANAR_KINDS)
            return np.array([[Izz, hx, hy, 0.0], [hx, m, 0.0, 0.0], [hy, 0.0, m, 0.0], [0.0, 0.0, 0.0, m]])
        G0 = -e * np.eye(4)
        E = np.stack([G(np.eye(len(k))[j]) * s[k[j]] for j in range(len(k))])
        out.append((k, G0, E))
    return out


def _barrier_terms(z: np.ndarray, blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
                   ) -> tuple[float, np.ndarray, np.ndarray] | None:
    """φ = -Σ log det G_i(z) as (φ, B, c) with ∇φ = -Bᵀc and ∇²φ = BᵀB: row block i of B holds
    vec(L_i⁻¹ E_k L_i⁻ᵀ) (G_i = L_i L_iᵀ), c the vec of the identity; None when some G_i is not positive
    definite. The Newton step is then a least squares in B (no squared condition number)."""
    phi = 0.0
    rows, ones = [], []
    for k, G0, E in blocks:
        G = G0 + np.tensordot(z[k], E, axes=1)
        try:
            L = np.linalg.cholesky(G)
        except np.linalg.LinAlgError:
            return None
        phi -= 2.0 * float(np.sum(np.log(np.diag(L))))
        Li = np.linalg.inv(L)
        W = np.einsum("ab,kbc,dc->kad", Li, E, Li)            # L⁻¹ E_k L⁻ᵀ
        d = G.shape[0]
        Bi = np.zeros((d * d, z.size))
        Bi[:, k] = W.reshape(len(k), d * d).T
        rows.append(Bi)
        ones.append(np.eye(d).ravel())
    return phi, np.vstack(rows), np.concatenate(ones)


def _barrier_solve(A: np.ndarray, b: np.ndarray, blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                   z0: np.ndarray, gap_tol: float, max_iterations: int) -> tuple[np.ndarray, float, int]:
    """min ||A z - b||² subject to every G_i(z) ≻ 0, by the log-det barrier method (Boyd & Vandenberghe §11.3)
    from the strictly feasible z0: (z, duality gap bound ν/t, Newton steps). Convex (G affine, the objective a
    quadratic), so the central path's point at t is within ν/t of the optimum. Each Newton step of t f + φ is
    the least squares [√(2t) A; B] dz ≈ [-√(2t) (A z - b); c] (see _barrier_terms)."""
    nu = sum(G0.shape[0] for _, G0, _ in blocks)
    z = z0.copy()

    def f(x: np.ndarray) -> float:
        r = A @ x - b
        return float(r @ r)

    t = nu / max(f(z), 1e-300)
    steps = 0
    while steps < max_iterations:
        while steps < max_iterations:              # centring: Newton on t f + φ, backtracking inside the domain
            bt = _barrier_terms(z, blocks)
            assert bt is not None                   # every accepted step keeps z strictly feasible
            phi, B, c = bt
            r = A @ z - b
            grad = 2.0 * t * (A.T @ r) - B.T @ c
            M = np.vstack([math.sqrt(2.0 * t) * A, B])
            norms = np.linalg.norm(M, axis=0)
            dz = np.linalg.lstsq(M / norms, np.concatenate([-math.sqrt(2.0 * t) * r, c]), rcond=None)[0] / norms
            dec = -float(grad @ dz)                  # the Newton decrement squared: affine invariant
            steps += 1
            if dec <= DECREMENT_TOL:                  # centred; below it rounding hides the descent
                break
            step = 1.0
            if dec >= 0.0625 or _barrier_terms(z + dz, blocks) is None:    # λ < 1/4: the full step (B&V 9.6)
                val = t * f(z) + phi
                while True:
                    trial = _barrier_terms(z + step * dz, blocks)
                    if trial is not None and t * f(z + step * dz) + trial[0] <= val - 0.25 * step * dec:
                        break
                    step *= 0.5
                    if step < 1e-20:                 # no descent left at this t: rounding; stop centring
                        step = 0.0
                        break
            if step == 0.0:
                break
            z = z + step * dz
        if nu / t <= gap_tol * max(f(z), 1.0):
            return z, nu / t, steps
        t *= T_FACTOR
    return z, nu / t, steps


def _interior(nominal: np.ndarray, groups: list[tuple[str, str, dict[str, int]]], eps: dict[str, float]
              ) -> np.ndarray:
    """The nominal π lifted strictly inside every cone (the barrier's start): each eigenvalue of a link's J at
    least ε + LIFT_REL of its largest (a rod's J is singular), a planar link's inertia about the com and its
    mass likewise, a motor's inertia at least LIFT_REL of the links' typical scale."""
    pi = nominal.copy()
    for ln, form, idx in groups:
        e = eps[ln]
        if form == "motor":
            pi[idx[MOTOR_KIND]] = max(pi[idx[MOTOR_KIND]], LIFT_REL * max(abs(pi[idx[MOTOR_KIND]]), 1e-12))
        elif form == "planar":
            m = max(pi[idx["m"]], 2 * e)
            h2 = pi[idx["mcx"]] ** 2 + pi[idx["mcy"]] ** 2
            pi[idx["m"]] = m
            pi[idx["Izz"]] = max(pi[idx["Izz"]], h2 / m) + e + LIFT_REL * max(pi[idx["Izz"]], e)
        else:
            w, V = np.linalg.eigh(_pseudo(pi, idx))
            J = (V * np.maximum(w, e + LIFT_REL * max(float(w[-1]), e))) @ V.T
            S = J[:3, :3]
            I_ = np.trace(S) * np.eye(3) - S
            vals = (J[3, 3], J[0, 3], J[1, 3], J[2, 3], I_[0, 0], I_[0, 1], I_[0, 2], I_[1, 1], I_[1, 2], I_[2, 2])
            for kd, v in zip(SPATIAL_KINDS, vals):
                pi[idx[kd]] = v
    return pi


def _link_params(pi: np.ndarray, groups: list[tuple[str, str, dict[str, int]]]) -> list[LinkParams]:
    out = []
    for ln, form, idx in groups:
        if form == "motor":
            continue
        m = float(pi[idx["m"]])
        if form == "planar":
            c = np.array([pi[idx["mcx"]], pi[idx["mcy"]]]) / m
            out.append(LinkParams(ln, m, (float(c[0]), float(c[1])), float(pi[idx["Izz"]] - m * c @ c)))
        else:
            c = np.array([pi[idx[k]] for k in ("mcx", "mcy", "mcz")]) / m
            J = _pseudo(pi, idx)
            I_o = np.trace(J[:3, :3]) * np.eye(3) - J[:3, :3]
            I_c = I_o - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
            out.append(LinkParams(ln, m, tuple(float(x) for x in c),
                                  tuple(tuple(float(x) for x in row) for row in I_c)))     # type: ignore[misc]
    return out


def standard_from_links(names: Sequence[str], links: Sequence[str], params: Sequence[LinkParams],
                        motor_inertia: dict[str, float]) -> np.ndarray:
    """π (regressor order) from per-link mass, com, inertia about the com (the file's form): the nominal."""
    by = {lp.name: lp for lp in params}
    pi = np.zeros(len(names))
    for ln, form, idx in _groups(names, links):
        if form == "motor":
            pi[idx[MOTOR_KIND]] = motor_inertia[ln]
            continue
        lp = by[ln]
        m, c = lp.mass, np.array(lp.com, dtype=float)
        pi[idx["m"]] = m
        if form == "planar":
            pi[idx["mcx"]], pi[idx["mcy"]] = m * c[:2]
            pi[idx["Izz"]] = float(lp.inertia) + m * float(c[:2] @ c[:2])       # type: ignore[arg-type]
        else:
            I_o = np.array(lp.inertia, dtype=float) + m * (float(c @ c) * np.eye(3) - np.outer(c, c))
            for kd, v in zip(("mcx", "mcy", "mcz"), m * c):
                pi[idx[kd]] = v
            for kd, (a, b) in zip(SPATIAL_KINDS[4:], ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
                pi[idx[kd]] = I_o[a, b]
    return pi


def is_consistent(pi: np.ndarray, names: Sequence[str], links: Sequence[str], tol: float = 0.0) -> bool:
    """Every link's m > 0 and pseudo-inertia ⪰ -tol (spatial) / I_zz - |h|²/m ≥ -tol (planar); motors ≥ -tol."""
    for _, form, idx in _groups(names, links):
        if form == "motor":
            ok = pi[idx[MOTOR_KIND]] >= -tol
        elif form == "planar":
            m = pi[idx["m"]]
            ok = m > 0 and pi[idx["Izz"]] - (pi[idx["mcx"]] ** 2 + pi[idx["mcy"]] ** 2) / m >= -tol
        else:
            ok = pi[idx["m"]] > 0 and float(np.linalg.eigvalsh(_pseudo(pi, idx))[0]) >= -tol
        if not ok:
            return False
    return True


def identify(regressor: Regressor, K: np.ndarray, prepared: Sequence[Prepared], nominal: np.ndarray, *,
             cond_max: float = COND_MAX, prior_std: float = 0.25, where: str = "logs") -> tuple[BaseFit, Consistent]:
    """base_fit on the stacked preprocessed logs, then consistent_fit with the nominal π as prior."""
    if not prepared:
        raise SpecError(f"{where}: no log to identify from")
    Y = np.concatenate([regressor(p.q, p.qd, p.qdd) for p in prepared], axis=0)
    u = np.concatenate([p.u for p in prepared], axis=0)
    fit = base_fit(Y, u, K, cond_max=cond_max, where=where)
    return fit, consistent_fit(fit, K, regressor.names, regressor.links, nominal, prior_std=prior_std)
