"""test_builtins.py - every built-in mechanism's compiled library against the independent generic numpy model.

One suite, parametrized over the planar built-ins of codegen.spec.mechanism.builtin_names() (the
spatial ones, delta and stewart, are in test_builtins_spatial.py against tests/numeric_spatial.py:
numeric_generic walks planar chains only). What differs between the
mechanisms is data, in CASES: how the samples are drawn, the independent σ (a construction of
this file's own, sharing no code with the C or codegen, polished by numeric_generic.sigma), the
free run, the PD run, and the tolerances, each with its reason. Where C's σ is a Newton solve
(an [assembly] reference), its q' is accurate only to ~|J_p⁻¹| × newton_tol, so the model is
compared both at C's own q' (the formulas alone, rounding-tight) and at the independent q'.
Errors are |a − b| / (1 + |b|) unless stated; angles are compared with the difference wrapped
to (−π, π]. Worst errors are printed (pytest -s).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pytest

import numeric_generic as ng
import numeric_rpdr as nr
from codegen.pipeline import library_for
from codegen.spec.mechanism import Mechanism, builtin_names, load
from helpers import angle_err, binding_of, frictionless_plant, report, rel, vec, wrap
from test_builtins_spatial import SPATIAL_CASES

MECHS = [m for m in builtin_names() if load(m).dimension == 2]
N_POINTS = 200
QDD_MAX = 20.0               # rad/s² (m/s² for a slider): q̈ ~ U(−QDD_MAX, QDD_MAX), brisk for these sizes
N_CONTINUATION = 40          # samples whose branch is re-derived by numeric continuation (reference rule)

Independent = Callable[[Mechanism, np.ndarray, np.ndarray, np.random.Generator], tuple[np.ndarray, np.ndarray | None]]


@dataclass(frozen=True)
class Case:
    """What one mechanism's checks need beyond its file: samples, independent σ, runs, tolerances."""

    draw: Callable[[Mechanism, np.random.Generator], np.ndarray]  # candidate q, (k, n)
    seed: int
    keep_det: float            # samples keep |det ψ_q'| > keep_det × singular_det_tol
    qd_max: float              # rad/s (or m/s): q̇ ~ U(−qd_max, qd_max)
    u_max: float               # N m (or N): u ~ U(−u_max, u_max)
    independent: Independent   # (mech, q, C's q', rng) -> (q' on the default branch, on the other or None)
    free: tuple[tuple[float, ...], tuple[float, ...], int]   # the free run: q0, q̇0, 1 ms periods
    pd: dict                   # the PD run: law, goal, kp, kv, torque limit, q0 (4 s at 1 kHz)
    tol: dict[str, float] = field(default_factory=dict)


# ---- the independent σ of each mechanism ---------------------------------------------------------

FB_B = np.array([0.4, 0.0])                 # fourbar.toml: the rocker's ground pivot, m
FB_CRANK, FB_COUPLER, FB_ROCKER = 0.1, 0.35, 0.3
SC_CRANK, SC_ROD = 0.1, 0.3                 # slidercrank.toml, m; the slider on the x axis through the pivot


def _fourbar(mech, q, _qp_c, _rng):
    """Circle intersection: the coupler-rocker joint on circles about the crank tip and B; both branches."""
    a = FB_CRANK * np.array([np.cos(q[0]), np.sin(q[0])])
    d = FB_B - a
    dist = np.hypot(*d)
    x = (dist**2 + FB_COUPLER**2 - FB_ROCKER**2) / (2 * dist)
    h = np.sqrt(FB_COUPLER**2 - x**2)
    mid, n = a + x * d / dist, np.array([-d[1], d[0]]) / dist
    up, down = sorted([mid + h * n, mid - h * n], key=lambda p: -p[1])   # the rocker tip above the x axis first
    guess = lambda p: np.array([q[0], np.arctan2(p[1] - a[1], p[0] - a[0]) - q[0],  # noqa: E731
                                np.arctan2(p[1] - FB_B[1], p[0] - FB_B[0])])
    return ng.sigma(mech, q, guess(up)), ng.sigma(mech, q, guess(down))


def _slidercrank(mech, q, _qp_c, _rng):
    """Closed form x = r cos q ± sqrt(l² − r² sin² q): the slider at x > 0 first, then the other root."""
    c, s = SC_CRANK * np.cos(q[0]), SC_CRANK * np.sin(q[0])
    root = np.sqrt(SC_ROD**2 - s**2)
    guess = lambda x: np.array([q[0], np.arctan2(-s, x - c) - q[0], x])  # noqa: E731
    return ng.sigma(mech, q, guess(c + root)), ng.sigma(mech, q, guess(c - root))


def _rpdr(mech, q, _qp_c, _rng):
    """numeric_rpdr's Newton σ in each assembly mode (its own geometry), polished by the generic model."""
    return (ng.sigma(mech, q, nr.sigma_newton(q, "default")), ng.sigma(mech, q, nr.sigma_newton(q, "mirror")))


def _near_c(mech, q, qp_c, rng):
    """From C's q' perturbed by ~1e-3 rad; the branch is checked separately, by continuation from the reference."""
    return ng.sigma(mech, q, qp_c + rng.uniform(-1e-3, 1e-3, qp_c.shape)), None


def _uniform_angle(mech, rng):
    return rng.uniform(-np.pi, np.pi, (4 * N_POINTS, len(mech.independent)))


def _rpdr_draw(mech, rng):
    """q1 ∈ [−180°, 180°], q2 ∈ [0°, 360°]: the whole circle of both cranks; σ's status keeps the reachable ones."""
    return np.column_stack([rng.uniform(-np.pi, np.pi, 10 * N_POINTS), rng.uniform(0.0, 2 * np.pi, 10 * N_POINTS)])


def _near_reference(mech, rng):
    return np.asarray(mech.assembly.reference)[:len(mech.independent)] + rng.uniform(-0.6, 0.6, (3 * N_POINTS, 3))


def _q_ref(m: str) -> tuple[float, ...]:
    return tuple(load(m).assembly.reference[:len(load(m).independent)])


# Tolerances shared by the closed-form mechanisms (lengths ≤ 0.4 m, |D| ≤ 0.01 kg m², |g| ≤ 0.6 N m).
CLOSED_FORM_TOL = {
    "jacobian": 1e-14,    # analytic velocity walk vs complex step of φ: both exact, rounding only (~1e-16 m)
    "close": 1e-12,       # closed-form σ: rounding ~1e-16 m; 1e-12 m is the brief's bound
    "qp_angle": 1e-12,    # the polished construction (|φ| < 1e-14 m) amplified by |J_p⁻¹| ≲ 4 /m
    "qp_length": 1e-13,   # m: the same for a slider's travel, without the angle's lever arm
    "det": 1e-13,         # det ψ_q' of two q' that agree to ~1e-15: rounding of a few products
    "D": 1e-15,           # ρᵀ D' ρ, |D| ≲ 0.01: rounding ~1e-18 plus q' error × dD/dq'; 100x margin
    "g": 1e-14,           # |g| ≲ 0.6 N m, sums of a few products: rounding (the complex-step g' is exact)
    "V": 1e-14,           # a sum of m g y terms, |V| < 1 J
    "Cqd": 1e-14,         # the complex-step Lagrange route is exact to rounding; |C q̇| ≲ 0.12 N m
    "C_qd": 1e-14,        # C and C q̇ are different expressions of one quantity: rounding only
    "qdd": 1e-12,         # saddle-point solve (condition ≲ 2e3) vs D⁻¹(u − C q̇ − g), |q̈| ≲ 1e3: cond × eps
    "energy": 1e-12,      # E of C and of the numeric model at the same q, q̇: rounding, relative to max T
}

CASES = {
    "fourbar": Case(
        draw=_uniform_angle, seed=11, keep_det=100, qd_max=5.0, u_max=2.0, independent=_fourbar,
        free=((0.3,), (4.0,), 2000),
        # Exact gravity compensation: q_d is the only equilibrium; 4 s is ~15 time constants.
        pd=dict(law="pd_full_gravity", goal=(1.2,), kp=(2.0,), kv=(0.3,), limit=5.0, q0=(-0.5,)),
        tol=CLOSED_FORM_TOL),
    "slidercrank": Case(
        draw=_uniform_angle, seed=11, keep_det=100, qd_max=5.0, u_max=2.0, independent=_slidercrank,
        free=((0.3,), (4.0,), 2000),
        # Gravity at the goal: q_d is the only equilibrium as kp = 2 > max|dg/dq| ≈ 0.4 N m/rad.
        pd=dict(law="pd_simple_gravity", goal=(1.2,), kp=(2.0,), kv=(0.3,), limit=5.0, q0=(-0.5,)),
        tol=CLOSED_FORM_TOL),
    "rpdr": Case(
        # 200 × 1e-4 m²: |sin(θ3 − θ4)| > 0.21, the margin of test_generated_vs_numeric's points.
        draw=_rpdr_draw, seed=3, keep_det=200, qd_max=5.0, u_max=5.0, independent=_rpdr,
        # Released at rest from the paper's start it leaves the workspace at t ≈ 0.58 s (model sheet §7).
        free=((-0.4537856055185257, 2.129301687433082), (0.0, 0.0), 400),
        # The paper's goal (30°, 180°) from its start (−26°, 122°), gravity compensated exactly.
        pd=dict(law="pd_full_gravity", goal=(0.5235987755982988, np.pi), kp=(10.0, 10.0), kv=(1.0, 1.0), limit=20.0,
                q0=(-0.4537856055185257, 2.129301687433082)),
        tol={**CLOSED_FORM_TOL,
             "close": 1e-12,   # closed form, lengths ≤ 0.28 m: rounding ~1e-16 m
             "det": 1e-12,     # a3 a4 sin(θ3 − θ4) ~ 0.02-0.09 m² at two σ that agree to 1e-12 rad
             "D": 1e-12,       # ρ ~ 1/|sin| ≤ 5 amplifies the rounding of D' (|D| ≤ 0.4 kg m²)
             "g": 1e-11,       # ρᵀ g' with |g'| ~ 5 N m and ρ ≤ 5: rounding amplified ~25
             "V": 1e-13,       # a sum of m g y terms, |V| ~ 1 J
             "Cqd": 1e-10,     # ρ̇ ~ |q̇|/|sin|³, |C q̇| up to ~70 N m: rounding amplified ~1e3 on both sides
             "C_qd": 1e-12,    # C q̇ and C formed apart, each with ρ̇'s amplification
             "qdd": 1e-10,     # cond(D) ≲ 25, |q̈| up to ~500 rad/s²: the 1e-12 agreement of D, C q̇, g grows
             }),
    "rrr3": Case(
        draw=_near_reference, seed=5, keep_det=1e3, qd_max=2.0, u_max=0.5, independent=_near_c,
        # No gravity, so a small velocity; it drifts 0.17 rad and stays well off the singularities
        # (faster starts, e.g. (0.2, 0.2, 0.2) rad/s, run into |det| -> 0 within 1 s).
        free=(_q_ref("rrr3"), (0.1, -0.08, 0.06), 2000),
        # D eigenvalues 0.023-0.049 kg m² at the goal, kp = 4, kv = 0.6: damping ratios ≥ 0.68, decay ≥ 6 /s.
        pd=dict(law="pd_full_gravity", goal=tuple(np.add(_q_ref("rrr3"), (0.15, -0.1, 0.1))), kp=(4.0,) * 3,
                kv=(0.6,) * 3, limit=5.0, q0=_q_ref("rrr3")),
        tol={**CLOSED_FORM_TOL,
             "close": 1e-12 + 1e-15,  # C's Newton stops at max|φ| < newton_tol; plus rounding between the φ's
             "qp_angle": 2e-10,       # C's residual (< 1e-12 m) × |J_p⁻¹| (≲ 200 /m measured)
             "det": 1e-12,            # the q' error 2e-10 rad × |d det/dq'| ≲ 1e-3 m⁴/rad
             "D_at_c": 1e-13,         # same q': rounding amplified by |ρ| ≲ 200
             "D": 1e-8,               # plus the q' error 2e-10 rad × D's relative sensitivity ≲ 50 /rad
             "g": 0.0, "V": 0.0,      # a horizontal plane: g and V vanish identically on both sides
             "Cqd_at_c": 1e-12,       # same q': the exact Lagrange route, rounding amplified by |ρ|² ≲ 4e4
             "Cqd": 1e-7,             # plus the q' error 2e-10 rad × C q̇'s relative sensitivity ≲ 1e2 /rad
             "C_qd": 1e-12,           # C and C q̇ apart, each amplified by |ρ|²
             "qdd": 1e-8,             # at the independent q' vs C's: as for C q̇
             "energy": 1e-8,          # C's D at a q' accurate to 2e-10 rad: as for D
             }),
}


def test_every_builtin_has_a_case():
    """A new built-in mechanism must bring its independent σ and runs here (or, spatial, to test_builtins_spatial)."""
    assert sorted(CASES) == MECHS and sorted([*CASES, *SPATIAL_CASES]) == builtin_names()


def _newton(m: str) -> bool:
    return load(m).assembly.reference is not None


# ---- fixtures ---------------------------------------------------------------------------------

@pytest.fixture(scope="module", params=MECHS)
def name(request) -> str:
    return request.param


@pytest.fixture(scope="module")
def mech(name):
    return load(name)


@pytest.fixture(scope="module")
def case(name) -> Case:
    return CASES[name]


@pytest.fixture(scope="module")
def lib(mech):
    return library_for(mech)


@pytest.fixture(scope="module")
def samples(name, mech, case, lib):
    """N_POINTS (q, q̇, u) with σ OK and |det| comfortably off the singularities; C's and the numeric models."""
    rng = np.random.default_rng(case.seed)
    q = case.draw(mech, rng)
    _, st = lib.sigma(q)
    det, _ = lib.det(q)
    keep = (st == 0) & (np.abs(det) > case.keep_det * mech.singular_det_tol)
    print(f"\n  {name}: {keep.sum()} of {len(q)} sampled q kept", end="")
    q, det = np.ascontiguousarray(q[keep][:N_POINTS]), det[keep][:N_POINTS]
    qd = rng.uniform(-case.qd_max, case.qd_max, q.shape)
    u = rng.uniform(-case.u_max, case.u_max, q.shape)
    c = lib.model(q, qd)
    ind = [case.independent(mech, q[i], c["qp"][i], rng) for i in range(len(q))]
    qp_n = np.array([a for a, _ in ind])
    other = None if ind[0][1] is None else np.array([b for _, b in ind])
    num = [ng.reduced(mech, q[i], qd[i], qp_n[i]) for i in range(len(q))]
    at_c = [ng.reduced(mech, q[i], qd[i], c["qp"][i]) for i in range(len(q))] if "D_at_c" in case.tol else None
    fd = np.array([ng.forward_dynamics_lagrange(mech, q[i], qd[i], u[i], qp_n[i]) for i in range(len(q))])
    # q̈ for inverse dynamics from a generator of its own, so the draws above are the same as without it
    qdd = np.random.default_rng(case.seed + 1).uniform(-QDD_MAX, QDD_MAX, q.shape)
    return dict(q=q, qd=qd, u=u, det=det, c=c, qp_n=qp_n, other=other, num=num, at_c=at_c, fd=fd, qdd=qdd)


def _stack(rows, key):
    return np.array([r[key] for r in rows])


# ---- the model at sampled points ----------------------------------------------------------------

def test_enough_samples(samples):
    assert len(samples["q"]) == N_POINTS


def test_numeric_jacobian_self_check(name, mech, case, samples):
    err = max(np.abs(ng.phi_jacobian(mech, x) - ng.phi_jacobian(mech, x, "complex")).max() for x in samples["qp_n"])
    report(name, "φ_q analytic vs complex step", err, case.tol["jacobian"])


def test_sigma_closes_and_matches(name, mech, case, samples):
    qp, q = samples["c"]["qp"], samples["q"]
    assert np.all(samples["c"]["status"] == 0)
    report(name, "max|φ(C q')| m", max(np.abs(ng.phi(mech, x)).max() for x in qp), case.tol["close"])
    ind = [mech.coordinates.index(c) for c in mech.independent]
    assert np.array_equal(qp[:, ind], q), "σ must pass the independent coordinates through untouched"
    angle = np.array([j.kind == "revolute" for j in mech.joints])
    d = qp - samples["qp_n"]
    report(name, "q' angles vs independent rad", float(np.abs(wrap(d[:, angle])).max()), case.tol["qp_angle"])
    if not angle.all():
        report(name, "q' lengths vs independent m", float(np.abs(d[:, ~angle]).max()), case.tol["qp_length"])
    passive_angle = [i for i, c in enumerate(mech.coordinates) if c in mech.passive and angle[i]]
    assert np.all(np.abs(qp[:, passive_angle]) <= np.pi), "the header promises dependent angles in (−π, π]"


def _rule(mech):
    """The file's assembly rule as a predicate on q', evaluated with the numeric model."""
    a = mech.assembly
    if a.condition is not None:
        point, axis, sign = a.condition
        k = "xy".index(axis)
        return lambda qp: np.sign(ng.point_position(mech, qp, point.link, point.point)[k]) == sign
    sign = a.det_sign if a.reference is None else np.sign(ng.psi_det(mech, np.asarray(a.reference)))
    return lambda qp: np.sign(ng.psi_det(mech, qp)) == sign


def test_assembly_rule_holds_and_decides(name, mech, case, lib, samples):
    """C's branch satisfies the file's rule; the other branch (where the construction gives it) does not."""
    holds = _rule(mech)
    assert all(holds(x) for x in samples["c"]["qp"]), "C's q' is not on the branch the file's rule names"
    if samples["other"] is not None:
        # The rule is meaningful here: the other branch violates it at every sample.
        assert not any(holds(x) for x in samples["other"])
    nd = np.array([ng.psi_det(mech, x) for x in samples["qp_n"]])
    # One branch for all samples (no singularity crossed): one det sign, C's det equals det ψ_q'.
    assert len(set(np.sign(samples["det"]))) == 1 and np.all(np.sign(nd) == np.sign(samples["det"]))
    report(name, "det vs numeric det ψ_q'", rel(samples["det"], nd), case.tol["det"])


@pytest.mark.parametrize("m", [m for m in MECHS if _newton(m)])
def test_newton_branch_is_the_references_by_continuation(m):
    """The det sign does not pin a Newton σ's branch alone: follow the straight line from q_ref in 20 steps."""
    mech, lib = load(m), library_for(load(m))
    ref = np.asarray(mech.assembly.reference)
    q_ref = ref[:len(mech.independent)]
    # The file's reference closes the loops to rounding (16-digit data, lengths ≤ 0.3 m).
    report(m, "max|φ(reference)| m", float(np.abs(ng.phi(mech, ref)).max()), 1e-15)
    qp, st = lib.sigma(q_ref)
    assert st[0] == 0
    # Newton from the reference itself: at most newton_tol × |J_p⁻¹| (≲ 200 /m) = 2e-10 rad away.
    report(m, "σ(q_ref) vs reference q' rad", angle_err(qp[0], ref), 2e-10)
    rng = np.random.default_rng(CASES[m].seed)
    q = CASES[m].draw(mech, rng)[:4 * N_CONTINUATION]
    qp, st = lib.sigma(q)
    q, qp = q[st == 0][:N_CONTINUATION], qp[st == 0][:N_CONTINUATION]
    worst = 0.0
    for i in range(len(q)):
        x = ref.copy()
        for s in np.linspace(0.0, 1.0, 21)[1:]:
            x = ng.sigma(mech, q_ref + s * (q[i] - q_ref), x)
        worst = max(worst, angle_err(x, qp[i]))
    assert len(q) == N_CONTINUATION
    # C's Newton q' within 2e-10 rad of the exact one; the continuation polished to 1e-14 m.
    report(m, "continuation branch vs C's σ rad", worst, 2e-10)


@pytest.mark.parametrize("m", [m for m in MECHS if _newton(m)])
def test_warm_start_follows_the_branch_and_refuses_another(m):
    mech, lib = load(m), library_for(load(m))
    rng = np.random.default_rng(8)
    q = CASES[m].draw(mech, rng)[:N_POINTS]
    qp, st = lib.sigma(q)
    q, qp = q[st == 0], qp[st == 0]
    warm, res, st = lib.sigma_from(q, qp + rng.uniform(-1e-3, 1e-3, qp.shape))
    assert np.all(st == 0)
    # The reported residual is max|φ| at the returned q' (rounding of the same sums).
    report(m, "sigma_from residual vs max|φ| m",
           float(np.max(np.abs(res - [np.abs(ng.phi(mech, x)).max() for x in warm]))), 1e-15)
    # Two Newton solutions, each within 2e-10 rad of the exact one.
    report(m, "sigma_from vs cold σ rad", angle_err(warm, qp), 4e-10)
    # A guess on another assembly mode (the other det sign) must be refused, not followed.
    ref = np.asarray(mech.assembly.reference)
    n, ref_sign, other = len(mech.independent), np.sign(ng.psi_det(mech, ref)), None
    while other is None:
        try:
            x = ng.sigma(mech, ref[:n], np.r_[ref[:n], rng.uniform(-np.pi, np.pi, len(ref) - n)])
        except ValueError:
            continue
        other = x if np.sign(ng.psi_det(mech, x)) != ref_sign else None
    _, _, st = lib.sigma_from(ref[:n], other)
    assert binding_of(lib).STATUS[st[0]][0] == "NOT_CONVERGED", \
        f"sigma_from followed a guess on another assembly mode: status {st[0]}"


def test_mass_matrix(name, case, samples):
    D = samples["c"]["D"]
    # D12 and D21 are separate sums of entries ≲ 2 kg m²: rounding only.
    report(name, "|D − Dᵀ| kg m²", float(np.abs(D - D.transpose(0, 2, 1)).max()), 1e-14)
    np.linalg.cholesky(D)                   # raises unless every D is positive definite
    # |ρ x| ≥ |x| (ρ holds the identity rows of q), so λ_min(D) ≥ λ_min(D'); 1e-12 for rounding.
    lo = np.array([np.linalg.eigvalsh(r["Dfree"])[0] for r in samples["num"]])
    assert np.all(np.linalg.eigvalsh(D)[:, 0] >= lo * (1 - 1e-12))
    if samples["at_c"] is not None:
        report(name, "D vs numeric at C's q'", rel(D, _stack(samples["at_c"], "D")), case.tol["D_at_c"])
    report(name, "D vs numeric", rel(D, _stack(samples["num"], "D")), case.tol["D"])


def test_gravity_and_potential(name, mech, case, lib, samples):
    ng_g = _stack(samples["num"], "g")
    g, st = lib.gravity(samples["q"])
    V, st_v = lib.potential(samples["q"])
    assert np.all(st == 0) and np.all(st_v == 0)
    report(name, "g (model) vs numeric", rel(samples["c"]["g"], ng_g), case.tol["g"])
    report(name, "g (gravity) vs numeric", rel(g, ng_g), case.tol["g"])
    report(name, "V vs numeric", rel(V, [ng.potential(mech, x) for x in samples["qp_n"]]), case.tol["V"])


def test_coriolis(name, case, lib, samples):
    cq = samples["c"]["Cqdot"]
    if samples["at_c"] is not None:
        report(name, "C q̇ vs Lagrange at C's q'", rel(cq, _stack(samples["at_c"], "Cqd")), case.tol["Cqd_at_c"])
    report(name, "C q̇ vs Lagrange route", rel(cq, _stack(samples["num"], "Cqd")), case.tol["Cqd"])
    C, st = lib.coriolis(samples["q"], samples["qd"])
    assert np.all(st == 0)
    report(name, "C(q, q̇) q̇ vs C q̇", rel(np.einsum("nij,nj->ni", C, samples["qd"]), cq), case.tol["C_qd"])


def test_forward_dynamics(name, case, lib, samples):
    qdd, st = lib.forward_dynamics(samples["q"], samples["qd"], samples["u"])
    assert np.all(st == 0)
    scale = 1.0 + np.abs(samples["fd"]).max(axis=1)
    report(name, "q̈ vs saddle point (rel row max)",
           float((np.abs(qdd - samples["fd"]).max(axis=1) / scale).max()), case.tol["qdd"])


def test_inverse_dynamics(name, case, lib, samples):
    """u = D q̈ + C q̇ + g against the independent model's D, C q̇, g (at its own q'), and the round trip."""
    q, qd, qdd = samples["q"], samples["qd"], samples["qdd"]
    u, st = lib.inverse_dynamics(q, qd, qdd)
    assert np.all(st == 0)
    D, Cqd, g = (_stack(samples["num"], k) for k in ("D", "Cqd", "g"))
    ref = np.einsum("nij,nj->ni", D, qdd) + Cqd + g
    # Each part agrees within its own tolerance t (|a − b| ≤ t (1 + |b|)); u's bound is their propagation,
    # entry by entry: Σ_j t_D (1 + |D_ij|) |q̈_j| + t_Cqd (1 + |C q̇_i|) + t_g (1 + |g_i|), plus rounding.
    t = case.tol
    bound = t["D"] * np.einsum("nij,nj->ni", 1.0 + np.abs(D), np.abs(qdd)) + t["Cqd"] * (1.0 + np.abs(Cqd)) \
        + t["g"] * (1.0 + np.abs(g)) + 1e-15 * (1.0 + np.abs(ref))
    print(f"\n  {name} u vs numeric: worst |a − b| / (1 + |b|) {rel(u, ref):.3e}", end="")
    report(name, "u vs numeric (worst error / bound)", float(np.max(np.abs(u - ref) / bound)), 1.0)
    # The round trip through the C's forward dynamics: rounding of D's factorization and solve, cond(D)·ε
    # relative to |q̈| + |D⁻¹ u|, with a 100× margin for the few operations of each.
    back, st = lib.forward_dynamics(q, qd, u)
    assert np.all(st == 0)
    Dc = samples["c"]["D"]
    scale = np.abs(qdd).max(axis=1) + np.abs(np.linalg.solve(Dc, u[..., None])[..., 0]).max(axis=1)
    tol_rows = 100 * np.finfo(float).eps * np.linalg.cond(Dc) * scale
    worst = float(np.max(np.abs(back - qdd).max(axis=1) / tol_rows))
    report(name, "forward(inverse(q̈)) − q̈ / rounding bound", worst, 1.0)


# ---- runs -------------------------------------------------------------------------------------

def test_energy_and_closure_along_free_run(name, mech, case, lib):
    binding = binding_of(lib)
    q0, qd0, periods = case.free
    plant = lib.plant(frictionless_plant(binding), list(q0), list(qd0))
    qs, qds, plant_qp = [plant.q], [plant.qdot], [np.array(plant.state.qp[:])]
    zero = [0.0] * len(q0)
    for _ in range(periods):       # 1 ms periods, u = 0 held, RK4 at 1e-4 s
        assert plant.step(zero) == 0
        qs.append(plant.q), qds.append(plant.qdot), plant_qp.append(np.array(plant.state.qp[:]))
    q, qd = np.array(qs), np.array(qds)
    m = lib.model(q, qd)
    V, st = lib.potential(q)
    det, _ = lib.det(q)
    assert np.all(m["status"] == 0) and np.all(st == 0)
    print(f"\n  {name} free run: |q − q0| ≤ {np.abs(q - q0).max():.3f}, min |det| {np.abs(det).min():.2e}", end="")
    assert np.abs(det).min() > case.keep_det * mech.singular_det_tol / 10    # it stayed off the singularities
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, m["D"], qd)
    E = T + V
    # V's zero is arbitrary, so the scale is the kinetic energy of the run (max T).
    # RK4 at h = 1e-4 s: local error ~h⁵ |q⁽⁵⁾|, globally ~1e-12 relative here; 1e-8 is the spec.
    report(name, "energy drift (rel to max T)", float(np.abs(E - E[0]).max() / T.max()), 1e-8)
    every = max(1, periods // 20)
    E_n = [ng.energy(mech, q[k], qd[k], ng.sigma(mech, q[k], m["qp"][k])) for k in range(0, len(q), every)]
    report(name, "energy C vs numeric (rel to max T)", float(np.abs(E[::every] - E_n).max() / T.max()),
           case.tol["energy"])
    qp, st = lib.sigma(q)
    assert np.all(st == 0)
    report(name, "closure along run: σ(q) m", max(np.abs(ng.phi(mech, x)).max() for x in qp), case.tol["close"])
    report(name, "closure along run: plant q' m", max(np.abs(ng.phi(mech, x)).max() for x in plant_qp),
           case.tol["close"])
    # The cold σ and the plant's (warm-started where σ is a Newton solve) find one branch.
    report(name, "cold σ vs plant q' rad", angle_err(qp, np.array(plant_qp)), 2 * case.tol["qp_angle"])


def test_pd_converges(name, mech, case, lib):
    binding = binding_of(lib)
    pd = case.pd
    n = len(pd["goal"])
    c = binding.ControllerConfig(law=binding.LAWS[pd["law"]], velocity=binding.VELOCITY_MODES["exact"],
                                 rate_hz=1000.0, filter_cutoff_hz=100.0, encoder_counts=0,
                                 goal=vec(binding, *pd["goal"]), kp=vec(binding, *pd["kp"]),
                                 kv=vec(binding, *pd["kv"]), coulomb_feedforward=vec(binding, *[0.0] * n),
                                 torque_limit=vec(binding, *[pd["limit"]] * n))
    log, st, run_st = lib.simulate(c, frictionless_plant(binding), list(pd["q0"]), [0.0] * n, 4000)
    assert run_st == 0 and np.all(st == 0) and len(log) == 4000
    det, _ = lib.det(np.ascontiguousarray(log[:, 1:1 + n]))
    err, vel = np.abs(log[-1, 1:1 + n] - pd["goal"]).max(), np.abs(log[-1, 1 + n:1 + 2 * n]).max()
    print(f"\n  {name} PD ({pd['law']}): final |q − goal| {err:.3e}, |q̇| {vel:.3e}, "
          f"min |det| on the way {np.abs(det).min():.2e}", end="")
    assert np.abs(det).min() > mech.singular_det_tol
    # q_d is the only equilibrium and 4 s are many time constants: the error has decayed by far more
    # than 1e-6 of the step.
    assert err < 1e-6 and vel < 1e-5
