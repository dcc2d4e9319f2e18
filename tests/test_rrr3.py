"""test_rrr3.py - the compiled 3-RRR library against the independent generic numpy model.

q = (q1, q2, q3), the base joints; q' = (q1, q2, q3, distal1_angle, platform_angle,
distal2_angle, distal3_angle). C's sigma is a damped Newton solve (|phi| < 1e-12 m),
so its q' is accurate only to ~|J_p^-1| x 1e-12 m; comparisons are made both at
C's own q' (the model formulas alone, rounding-tight) and at the independent sigma
(model and sigma together). Errors are |a - b| / (1 + |b|) unless stated; angles
are compared with the difference wrapped to (-pi, pi]. Worst errors are printed (pytest -s).
"""
import sys

import numpy as np
import pytest

import numeric_generic as ng
from codegen.spec import mechanism
from codegen.pipeline import library_for
from codegen.spec.mechanism import load as load_mechanism

MECH = mechanism.load("rrr3")
N_POINTS = 200
N_CONTINUATION = 40                      # samples whose branch is re-derived by numeric continuation
REF = np.array(MECH.assembly.reference)  # the file's reference q'
Q_REF = REF[:3]
NEWTON_TOL = MECH.sigma.newton_tol       # 1e-12 m
DET_KEEP = 1e3 * MECH.singular_det_tol   # |det| > 1e-5 m^4: comfortably off the singularities
CLOSE_TOL = NEWTON_TOL + 1e-15           # C's stopping rule, plus rounding between C's phi and ours


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


def _wrap(x):
    return np.pi - np.mod(np.pi - np.asarray(x, float), 2 * np.pi)


def _report(name, err, tol):
    print(f"\n  rrr3 {name:<32} worst {err:.3e}  (tol {tol:.0e})", end="")
    assert err <= tol, f"{name}: {err:.3e} > {tol:.0e}"


@pytest.fixture(scope="module")
def r3():
    return library_for(load_mechanism("rrr3"))


@pytest.fixture(scope="module")
def binding(r3):
    return sys.modules[type(r3).__module__]


@pytest.fixture(scope="module")
def samples(r3):
    """200 (q, qd, u) near the reference with sigma OK and |det| > 1e-5; C's and the numeric models."""
    rng = np.random.default_rng(5)
    q = Q_REF + rng.uniform(-0.6, 0.6, (600, 3))
    _, st = r3.sigma(q)
    det, _ = r3.det(q)
    keep = (st == 0) & (np.abs(det) > DET_KEEP)
    print(f"\n  rrr3: {keep.sum()} of {len(q)} sampled q kept; statuses {np.bincount(st, minlength=8)}", end="")
    q = q[keep][:N_POINTS]
    qd, u = rng.uniform(-2.0, 2.0, q.shape), rng.uniform(-0.5, 0.5, q.shape)
    c = r3.model(q, qd)
    # Independent sigma from C's q' perturbed by ~1e-3 rad; its branch is checked separately.
    qp_n = np.array([ng.sigma(MECH, q[i], c["qp"][i] + rng.uniform(-1e-3, 1e-3, 7)) for i in range(len(q))])
    num = [ng.reduced(MECH, q[i], qd[i], qp_n[i]) for i in range(len(q))]
    at_c = [ng.reduced(MECH, q[i], qd[i], c["qp"][i]) for i in range(len(q))]
    fd = np.array([ng.forward_dynamics_lagrange(MECH, q[i], qd[i], u[i], qp_n[i]) for i in range(len(q))])
    return dict(q=q, qd=qd, u=u, qp_n=qp_n, num=num, at_c=at_c, fd=fd, c=c, det=det[keep][:N_POINTS])


def test_enough_samples(samples):
    assert len(samples["q"]) == N_POINTS


def test_numeric_jacobian_self_check(samples):
    # Analytic velocity-walk Jacobian vs complex step of phi: both exact, rounding only (~1e-16 m).
    err = max(np.abs(ng.phi_jacobian(MECH, x) - ng.phi_jacobian(MECH, x, "complex")).max() for x in samples["qp_n"])
    _report("phi_q analytic vs complex step", err, 1e-14)


def test_reference_configuration(r3):
    # The file's reference closes the loops to rounding (16-digit data, lengths 0.3 m).
    _report("max|phi(reference)| m", float(np.abs(ng.phi(MECH, REF)).max()), 1e-15)
    qp, st = r3.sigma(Q_REF)
    assert st[0] == 0
    # Newton from the reference itself; at most NEWTON_TOL x |J_p^-1| (<~ 200 /m) = 2e-10 rad away.
    _report("sigma(q_ref) vs reference q' rad", float(np.abs(_wrap(qp[0] - REF)).max()), 2e-10)


def test_sigma_closes_and_matches(samples):
    qp = samples["c"]["qp"]
    assert np.all(samples["c"]["status"] == 0)
    # C's Newton stops when max|phi| < newton_tol.
    _report("max|phi(C qp)| m", max(np.abs(ng.phi(MECH, x)).max() for x in qp), CLOSE_TOL)
    # C's residual (< 1e-12 m) times |J_p^-1| (<~ 200 /m measured): <~ 2e-10 rad.
    _report("qp vs independent sigma rad", float(np.abs(_wrap(qp - samples["qp_n"])).max()), 2e-10)
    assert np.all(np.abs(qp[:, 3:]) <= np.pi)   # dependent angles wrapped to (-pi, pi] (header)


def test_warm_start(r3, samples):
    q, qp = samples["q"], samples["c"]["qp"]
    guess = qp + np.random.default_rng(8).uniform(-1e-3, 1e-3, qp.shape)
    warm, res, st = r3.sigma_from(q, guess)
    assert np.all(st == 0)
    # The reported residual is max|phi| at the returned q' (rounding of the same sums).
    _report("sigma_from residual vs max|phi| m",
            float(np.max(np.abs(res - [np.abs(ng.phi(MECH, x)).max() for x in warm]))), 1e-15)
    # Two Newton solutions, each within 2e-10 rad of the exact one.
    _report("sigma_from vs cold sigma rad", float(np.abs(_wrap(warm - qp)).max()), 4e-10)
    # A guess on the other assembly mode (det psi_q' > 0) must be refused, not followed.
    rng, other = np.random.default_rng(9), None
    while other is None:
        try:
            x = ng.sigma(MECH, Q_REF, np.r_[Q_REF, rng.uniform(-np.pi, np.pi, 4)])
        except ValueError:
            continue
        other = x if ng.psi_det(MECH, x) > 0 else None
    _, _, st = r3.sigma_from(Q_REF, other)
    assert st[0] == 7, f"sigma_from followed a guess on the other assembly mode: status {st[0]}"


def test_assembly_branch(samples):
    ref_sign = np.sign(ng.psi_det(MECH, REF))
    nd = np.array([ng.psi_det(MECH, x) for x in samples["qp_n"]])
    print(f"\n  rrr3 det at reference {ng.psi_det(MECH, REF):.4e}; |det| at samples "
          f"{np.abs(nd).min():.2e} .. {np.abs(nd).max():.2e} m^4", end="")
    assert np.all(np.sign(nd) == ref_sign) and np.all(np.sign(samples["det"]) == ref_sign)
    # det psi_q' of the same q' up to the q' error (2e-10 rad) x |d det/dq'| (<~ 1e-3 m^4/rad).
    _report("det vs numeric det psi (abs)", float(np.abs(samples["det"] - nd).max()), 1e-12)
    # The det sign does not pin the branch alone: follow the straight line from q_ref in 20 steps.
    worst = 0.0
    for i in range(N_CONTINUATION):
        x = REF.copy()
        for s in np.linspace(0.0, 1.0, 21)[1:]:
            x = ng.sigma(MECH, Q_REF + s * (samples["q"][i] - Q_REF), x)
        worst = max(worst, float(np.abs(_wrap(x - samples["qp_n"][i])).max()))
    _report("continuation branch vs sigma rad", worst, 1e-12)   # both polished to 1e-14 m


def test_mass_matrix(samples):
    D = samples["c"]["D"]
    # D12 and D21 are separate sums of entries <~ 2 kg m^2: rounding only.
    _report("|D - D^T| kg m^2", float(np.abs(D - D.transpose(0, 2, 1)).max()), 1e-14)
    np.linalg.cholesky(D)                   # raises unless every D is positive definite
    # D = rho^T D' rho with rho's top block I, so lambda_min(D) >= lambda_min(D'); 1e-12 for rounding.
    lo = np.array([np.linalg.eigvalsh(r["Dfree"])[0] for r in samples["num"]])
    assert np.all(np.linalg.eigvalsh(D)[:, 0] >= lo * (1 - 1e-12))
    # Same q': rounding amplified by |rho| <~ 200.
    _report("D vs numeric at C's qp", _rel(D, [r["D"] for r in samples["at_c"]]), 1e-13)
    # Independent q': plus the q' error 2e-10 rad x relative sensitivity of D (<~ 50 /rad).
    _report("D vs numeric at independent qp", _rel(D, [r["D"] for r in samples["num"]]), 1e-8)


def test_gravity_and_potential(r3, samples):
    # Horizontal plane: g and V vanish identically, in C and in the numeric model.
    g, st = r3.gravity(samples["q"])
    V, st_v = r3.potential(samples["q"])
    assert np.all(st == 0) and np.all(st_v == 0)
    _report("g vs numeric", _rel(samples["c"]["g"], [r["g"] for r in samples["num"]]), 0.0)
    _report("g (gravity) vs numeric", _rel(g, [r["g"] for r in samples["num"]]), 0.0)
    _report("V vs numeric", _rel(V, [ng.potential(MECH, x) for x in samples["qp_n"]]), 0.0)


def test_coriolis(r3, samples):
    cq = samples["c"]["Cqdot"]
    print(f"\n  rrr3 max |Cqd| {np.abs(cq).max():.3g} N m at |qd| <= 2 rad/s", end="")
    # Same q': the complex-step Lagrange route is exact to rounding, amplified by |rho|^2 <~ 4e4.
    _report("Cqd vs Lagrange at C's qp", _rel(cq, [r["Cqd"] for r in samples["at_c"]]), 1e-12)
    # Independent q': plus the q' error 2e-10 rad x relative sensitivity of Cqd (<~ 1e2 /rad).
    _report("Cqd vs Lagrange at independent qp", _rel(cq, [r["Cqd"] for r in samples["num"]]), 1e-7)
    C, st = r3.coriolis(samples["q"], samples["qd"])
    assert np.all(st == 0)
    _report("C qd vs Cqdot", _rel(np.einsum("nij,nj->ni", C, samples["qd"]), cq), 1e-12)


def test_forward_dynamics(r3, samples):
    qdd, st = r3.forward_dynamics(samples["q"], samples["qd"], samples["u"])
    assert np.all(st == 0)
    # Saddle-point solve at the independent q' vs D^-1(u - Cqd - g) at C's q': as for Cqd.
    scale = 1.0 + np.abs(samples["fd"]).max(axis=1)
    _report("qdd vs saddle point (rel row max)", float((np.abs(qdd - samples["fd"]).max(axis=1) / scale).max()),
            1e-8)


def _frictionless(binding):
    z = (binding._D * binding.N)(0.0, 0.0, 0.0)
    return binding.PlantConfig(period_s=1e-3, step_s=1e-4, viscous=z, coulomb=z, static_friction=z,
                               stribeck_velocity=0.05, smoothing_velocity=0.01)


def test_energy_and_closure_along_free_run(r3, binding):
    # No gravity, so a small initial velocity; this one drifts 0.17 rad and stays well off the
    # singularities (faster starts, e.g. (0.2, 0.2, 0.2) rad/s, run into |det| -> 0 within 1 s).
    plant = r3.plant(_frictionless(binding), Q_REF, [0.1, -0.08, 0.06])
    qs, qds, plant_qp = [plant.q], [plant.qdot], [np.array(plant.state.qp[:])]
    for _ in range(2000):       # 2 s of 1 ms periods, u = 0 held, RK4 at 1e-4 s
        assert plant.step([0.0, 0.0, 0.0]) == 0
        qs.append(plant.q), qds.append(plant.qdot), plant_qp.append(np.array(plant.state.qp[:]))
    q, qd = np.array(qs), np.array(qds)
    m = r3.model(q, qd)
    det, _ = r3.det(q)
    assert np.all(m["status"] == 0)
    print(f"\n  rrr3 free run: |q - q_ref| <= {np.abs(q - Q_REF).max():.3f} rad, min |det| {np.abs(det).min():.2e}",
          end="")
    assert np.abs(det).min() > DET_KEEP
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, m["D"], qd)     # V = 0: E = T
    # RK4 at 1e-4 s: ~1e-15 relative; the Newton tolerance inside each stage perturbs D by ~1e-11.
    _report("energy drift (rel)", float(np.abs(T - T[0]).max() / T[0]), 1e-8)
    E_n = [ng.energy(MECH, q[k], qd[k], ng.sigma(MECH, q[k], m["qp"][k])) for k in range(0, len(q), 100)]
    # C's D at a q' accurate to 2e-10 rad: 1e-8 as for D.
    _report("energy C vs numeric (rel)", float(np.max(np.abs(T[::100] - E_n) / np.abs(E_n))), 1e-8)
    qp, st = r3.sigma(q)
    assert np.all(st == 0)
    _report("closure along run: sigma(q) m", max(np.abs(ng.phi(MECH, x)).max() for x in qp), CLOSE_TOL)
    _report("closure along run: plant qp m", max(np.abs(ng.phi(MECH, x)).max() for x in plant_qp), CLOSE_TOL)
    # The cold start (continuation from the reference) and the plant's warm start find one branch;
    # two Newton solutions, each within 2e-10 rad of the exact one.
    _report("cold sigma vs plant qp rad", float(np.abs(_wrap(qp - np.array(plant_qp))).max()), 4e-10)


def test_pd_full_gravity_converges(r3, binding):
    arr = lambda *x: (binding._D * binding.N)(*x)  # noqa: E731
    goal = Q_REF + np.array([0.15, -0.1, 0.1])
    c = binding.ControllerConfig(law=binding.LAWS["pd_full_gravity"], velocity=binding.VELOCITY_MODES["exact"],
                                 rate_hz=1000.0, filter_cutoff_hz=100.0, encoder_counts=0, goal=arr(*goal),
                                 kp=arr(4.0, 4.0, 4.0), kv=arr(0.6, 0.6, 0.6),
                                 coulomb_feedforward=arr(0.0, 0.0, 0.0), torque_limit=arr(5.0, 5.0, 5.0))
    log, st, run_st = r3.simulate(c, _frictionless(binding), Q_REF, [0.0, 0.0, 0.0], 4000)
    assert run_st == 0 and np.all(st == 0) and len(log) == 4000
    det, _ = r3.det(np.ascontiguousarray(log[:, 1:4]))
    err, vel = np.abs(log[-1, 1:4] - goal).max(), np.abs(log[-1, 4:7]).max()
    print(f"\n  rrr3 PD full gravity: final |q - goal| {err:.3e} rad, |qd| {vel:.3e} rad/s, "
          f"min |det| on the way {np.abs(det).min():.2e}", end="")
    assert np.abs(det).min() > DET_KEEP
    # D eigenvalues 0.023-0.049 kg m^2 at the goal, kp = 4, kv = 0.6: damping ratios >= 0.68, decay
    # rates >= 6 /s, so after 4 s the 0.15 rad step is down by far more than 1e-6 (measured ~1e-12).
    assert err < 1e-6 and vel < 1e-5
