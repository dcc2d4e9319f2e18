"""test_fourbar.py - the compiled fourbar library against the independent generic numpy model.

q = (crank_angle); q' = (crank_angle, coupler_angle, rocker_angle). The
independent sigma is a circle-intersection construction (no code from C or
codegen), polished by numeric_generic.sigma. Errors are |a - b| / (1 + |b|)
unless stated; angles are compared with the difference wrapped to (-pi, pi].
Worst errors are printed (pytest -s).
"""
import sys

import numpy as np
import pytest

import numeric_generic as ng
from codegen.spec import mechanism
from codegen.pipeline import library_for
from codegen.spec.mechanism import load as load_mechanism

MECH = mechanism.load("fourbar")
N_POINTS = 200
B = np.array([0.4, 0.0])            # rocker's ground pivot, m (fourbar.toml)
L_CRANK, L_COUPLER, L_ROCKER = 0.1, 0.35, 0.3


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


def _wrap(x):
    return np.pi - np.mod(np.pi - np.asarray(x, float), 2 * np.pi)


def _report(name, err, tol):
    print(f"\n  fourbar {name:<28} worst {err:.3e}  (tol {tol:.0e})", end="")
    assert err <= tol, f"{name}: {err:.3e} > {tol:.0e}"


@pytest.fixture(scope="module")
def fb():
    return library_for(load_mechanism("fourbar"))


@pytest.fixture(scope="module")
def binding(fb):
    return sys.modules[type(fb).__module__]


def _intersections(q):
    """Both positions (2, 2) m of the coupler-rocker joint: circles about the crank tip and B."""
    a = L_CRANK * np.array([np.cos(q), np.sin(q)])
    d = B - a
    dist = np.hypot(*d)
    x = (dist**2 + L_COUPLER**2 - L_ROCKER**2) / (2 * dist)
    h = np.sqrt(L_COUPLER**2 - x**2)
    mid, n = a + x * d / dist, np.array([-d[1], d[0]]) / dist
    return a, np.array([mid + h * n, mid - h * n])


def independent_sigma(q):
    """q' on the branch with the rocker tip above the x axis; also the other intersection's y (m)."""
    a, pts = _intersections(q)
    up = int(np.argmin(pts[:, 1] < 0))           # the intersection with y > 0 (index 0 or 1)
    p = pts[up]
    guess = np.array([q, np.arctan2(p[1] - a[1], p[0] - a[0]) - q, np.arctan2(p[1] - B[1], p[0] - B[0])])
    return ng.sigma(MECH, [q], guess), pts[1 - up][1]


@pytest.fixture(scope="module")
def samples(fb):
    """200 (q, qd, u) with sigma OK and |det| > 100 x the threshold; with C's and the numeric models."""
    rng = np.random.default_rng(11)
    q = rng.uniform(-np.pi, np.pi, (4 * N_POINTS, 1))
    _, st = fb.sigma(q)
    det, _ = fb.det(q)
    keep = (st == 0) & (np.abs(det) > 100 * MECH.singular_det_tol)
    print(f"\n  fourbar: {keep.sum()} of {len(q)} sampled q kept (crank-rocker: all assemble)", end="")
    q = q[keep][:N_POINTS]
    qd = rng.uniform(-5.0, 5.0, q.shape)
    u = rng.uniform(-2.0, 2.0, q.shape)
    ind = [independent_sigma(x[0]) for x in q]
    qp_n = np.array([s for s, _ in ind])
    other_y = np.array([y for _, y in ind])
    num = [ng.reduced(MECH, q[i], qd[i], qp_n[i]) for i in range(len(q))]
    fd = np.array([ng.forward_dynamics_lagrange(MECH, q[i], qd[i], u[i], qp_n[i]) for i in range(len(q))])
    return dict(q=q, qd=qd, u=u, qp_n=qp_n, other_y=other_y, num=num, fd=fd, c=fb.model(q, qd))


def test_enough_samples(samples):
    assert len(samples["q"]) == N_POINTS


def test_numeric_jacobian_self_check(samples):
    # Analytic velocity-walk Jacobian vs complex step of phi: both exact, rounding only (~1e-16 m).
    err = max(np.abs(ng.phi_jacobian(MECH, x) - ng.phi_jacobian(MECH, x, "complex")).max() for x in samples["qp_n"])
    _report("phi_q analytic vs complex step", err, 1e-14)


def test_sigma_closes_and_matches(fb, samples):
    qp = samples["c"]["qp"]
    assert np.all(samples["c"]["status"] == 0)
    res = max(np.abs(ng.phi(MECH, x)).max() for x in qp)
    # Closed form on lengths <= 0.4 m: rounding ~1e-16 m; 1e-12 m is the brief's bound.
    _report("max|phi(C qp)| m", res, 1e-12)
    # Passive angles from the polished construction (|phi| < 1e-14 m) amplified by |J_p^-1| <~ 3.5 /m.
    _report("qp vs independent sigma rad", float(np.abs(_wrap(qp - samples["qp_n"])).max()), 1e-12)
    # The header promises dependent angles wrapped to (-pi, pi].
    assert np.all(np.abs(qp[:, 1:]) <= np.pi)


def test_assembly_mode(fb, samples):
    """The rocker tip is above the x axis; the rule is meaningful here: the other intersection is below."""
    y = np.array([ng.point_position(MECH, x, "rocker", "tip")[1] for x in samples["c"]["qp"]])
    other = samples["other_y"]
    print(f"\n  fourbar rocker tip y: chosen min {y.min():.4f} m, other branch max {other.max():.4f} m; "
          f"rule meaningful at {np.sum(other < 0)} of {len(y)}", end="")
    # Observed: for this crank-rocker the two intersections straddle y = 0 at every crank angle
    # (|y| >= 0.187 m), so the rule decides everywhere.
    assert np.all(y[other < 0] > 0)
    assert np.all(y > 0)
    det, _ = fb.det(samples["q"])
    nd = np.array([ng.psi_det(MECH, x) for x in samples["qp_n"]])
    # One branch for all q (no singularity crossed): one det sign; C's det equals det psi_q' (rounding).
    assert len(set(np.sign(det))) == 1
    _report("det vs numeric det psi", _rel(det, nd), 1e-13)


def test_mass_matrix(samples):
    D = samples["c"]["D"]
    assert np.all(D[:, 0, 0] > 0)    # 1x1: SPD means positive
    nD = np.array([r["D"] for r in samples["num"]])
    # rho^T D' rho, |D| <~ 0.01 kg m^2: rounding ~1e-18 plus qp error (<1e-15 rad) x dD/dq'; 100x margin.
    _report("D vs numeric (rel)", _rel(D, nD), 1e-15)


def test_gravity_and_potential(fb, samples):
    ng_g = np.array([r["g"] for r in samples["num"]])
    g, st = fb.gravity(samples["q"])
    assert np.all(st == 0)
    # |g| <~ 0.6 N m, sums of a few products: rounding ~1e-16 (the complex-step g' is exact).
    _report("g (model) vs numeric", _rel(samples["c"]["g"], ng_g), 1e-14)
    _report("g (gravity) vs numeric", _rel(g, ng_g), 1e-14)
    V, st = fb.potential(samples["q"])
    assert np.all(st == 0)
    _report("V vs numeric", _rel(V, [ng.potential(MECH, x) for x in samples["qp_n"]]), 1e-14)


def test_coriolis(fb, samples):
    nC = np.array([r["Cqd"] for r in samples["num"]])
    # Complex-step Lagrange route is exact to rounding; |Cqd| <~ 0.1 N m at |qd| <= 5 rad/s.
    _report("Cqd vs Lagrange route", _rel(samples["c"]["Cqdot"], nC), 1e-14)
    C, st = fb.coriolis(samples["q"], samples["qd"])
    assert np.all(st == 0)
    _report("C qd vs Cqdot", _rel(np.einsum("nij,nj->ni", C, samples["qd"]), samples["c"]["Cqdot"]), 1e-14)


def test_forward_dynamics(fb, samples):
    qdd, st = fb.forward_dynamics(samples["q"], samples["qd"], samples["u"])
    assert np.all(st == 0)
    # Saddle-point solve (condition <~ 7e2) vs D^-1(u - Cqd - g), |qdd| <~ 800 rad/s^2: cond x eps.
    scale = 1.0 + np.abs(samples["fd"]).max()
    _report("qdd vs saddle point (rel max)", float(np.abs(qdd - samples["fd"]).max() / scale), 1e-12)


def _frictionless(binding):
    z = (binding._D * binding.N)(0.0)
    return binding.PlantConfig(period_s=1e-3, step_s=1e-4, viscous=z, coulomb=z, static_friction=z,
                               stribeck_velocity=0.05, smoothing_velocity=0.01)


def test_energy_and_closure_along_free_run(fb, binding):
    plant = fb.plant(_frictionless(binding), [0.3], [4.0])
    qs, qds, plant_qp = [plant.q], [plant.qdot], [np.array(plant.state.qp[:])]
    for _ in range(2000):       # 2 s of 1 ms periods, u = 0 held, RK4 at 1e-4 s
        assert plant.step([0.0]) == 0
        qs.append(plant.q), qds.append(plant.qdot), plant_qp.append(np.array(plant.state.qp[:]))
    q, qd = np.array(qs), np.array(qds)
    m = fb.model(q, qd)
    V, st = fb.potential(q)
    assert np.all(m["status"] == 0) and np.all(st == 0)
    T = 0.5 * np.einsum("ni,nij,nj->n", qd, m["D"], qd)
    E = T + V
    # V's zero is arbitrary, so the scale is the kinetic energy exchanged (max T).
    drift = float(np.abs(E - E[0]).max() / T.max())
    print(f"\n  fourbar free run: q from {q.min():.2f} to {q.max():.2f} rad, max T {T.max():.4f} J", end="")
    # RK4 at h = 1e-4 s: local error ~h^5 |d^5 q/dt^5|, globally ~1e-12 relative here; 1e-8 is the spec.
    _report("energy drift (rel to max T)", drift, 1e-8)
    E_n = [ng.energy(MECH, q[k], qd[k], ng.sigma(MECH, q[k], m["qp"][k])) for k in range(0, len(q), 100)]
    _report("energy C vs numeric (rel)", _rel(E[::100], E_n), 1e-12)
    qp, st = fb.sigma(q)
    assert np.all(st == 0)
    _report("closure along run: sigma(q) m", max(np.abs(ng.phi(MECH, x)).max() for x in qp), 1e-12)
    _report("closure along run: plant qp m", max(np.abs(ng.phi(MECH, x)).max() for x in plant_qp), 1e-12)


def test_pd_full_gravity_converges(fb, binding):
    arr = lambda x: (binding._D * binding.N)(x)  # noqa: E731
    goal = 1.2
    c = binding.ControllerConfig(law=binding.LAWS["pd_full_gravity"], velocity=binding.VELOCITY_MODES["exact"],
                                 rate_hz=1000.0, filter_cutoff_hz=100.0, encoder_counts=0, goal=arr(goal),
                                 kp=arr(2.0), kv=arr(0.3), coulomb_feedforward=arr(0.0), torque_limit=arr(5.0))
    log, st, run_st = fb.simulate(c, _frictionless(binding), [-0.5], [0.0], 4000)
    assert run_st == 0 and np.all(st == 0) and len(log) == 4000
    err, vel = abs(log[-1, 1] - goal), abs(log[-1, 2])
    print(f"\n  fourbar PD full gravity: final |q - goal| {err:.3e} rad, |qd| {vel:.3e} rad/s", end="")
    # Exact gravity compensation: q_d is the only equilibrium; after 4 s (~15 time constants) the
    # error has decayed by far more than 1e-6 of the 1.7 rad step.
    assert err < 1e-6 and vel < 1e-5
