"""test_plant_runtime.py - the plant's run-time inertial parameters (issue 14 §1) against independent models.

The references never read ccgen's derivation nor its payload fold: the planar one is
tests/numeric_generic.py on a Mechanism whose links carry the new values (set here with
dataclasses.replace), the payload added as a point mass of its own (m_p J_p^T J_p in D',
-m_p g.p in V); the spatial ones are tests/numeric_spatial.py with its parameter tables
changed. Tolerance 1e-9 relative (as tests/test_generated_vs_numeric.py): both sides are
exact to rounding, with condition numbers of D up to ~1e4 and a saddle-point solve.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import numeric_generic as ng
import numeric_spatial as ns
from codegen import api
from codegen.runtime import simulate as runs
from codegen.spec import plant_params as pp
from codegen.spec.contract import STATUSES

PLANAR = ("rpdr", "fourbar", "slidercrank", "rrr3")
BAD_CONFIG = next(v for s, v, _ in STATUSES if s == "BAD_CONFIG")
TOL = 1e-9


def _lib(name):
    return api.build(api.load_mechanism(name)).library


def _valid_q(lib, mech, rng, count=8):
    """Random q where σ assembles away from singularity (rejection sampling over a box)."""
    out, tries = [], 0
    kinds = [mech.coordinate_kinds[mech.coordinates.index(c)] for c in mech.independent]
    while len(out) < count and tries < 4000:
        tries += 1
        if mech.name in ("delta", "stewart"):      # near home, as numeric_spatial samples its workspace
            q = ns.Spatial(mech.name).random_q(rng)
        else:
            q = np.array([rng.uniform(-math.pi, math.pi) if k == "revolute" else rng.uniform(-0.2, 0.2)
                          for k in kinds])
        qp, st = lib.sigma(q[None, :])
        det, _ = lib.det(q[None, :])
        if st[0] == 0 and abs(det[0]) > 20 * mech.singular_det_tol:
            out.append((q, qp[0]))
    assert len(out) == count, f"{mech.name}: only {len(out)} valid points in {tries} tries"
    return out


def _random_params(mech, rng):
    """A PlantParams far from nominal: masses and inertias x0.6..1.4, coms moved off the link axis,
    every joint with a motor inertia, a payload at a random point of a random link."""
    base = pp.nominal(mech)
    link = int(rng.integers(len(mech.links)))
    point = mech.links[link].point_names[int(rng.integers(len(mech.links[link].point_names)))]
    return dataclasses.replace(
        base, mass=tuple(m * rng.uniform(0.6, 1.4) for m in base.mass),
        com=tuple((c[0] + rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03)) for c in base.com),
        inertia=tuple((i[0] * rng.uniform(0.6, 1.4),) for i in base.inertia),
        motor_inertia=tuple(rng.uniform(1e-4, 4e-3) for _ in base.motor_inertia),
        payload_mass=rng.uniform(0.05, 0.5), payload_link=link,
        payload_point=tuple(float(x) for x in mech.links[link].point(point)))


def _reference_mech(mech, prm):
    """The Mechanism with prm's link and motor values set directly, and the payload's place as a point
    "payload" of its link (the payload's mass is kept apart: _payload_forward adds it)."""
    links = []
    for k, (i, m, c, inertia) in enumerate(zip(range(len(mech.links)), prm.mass, prm.com, prm.inertia)):
        link = dataclasses.replace(mech.links[i], mass=m, com=tuple(c), inertia=inertia[0])
        if k == prm.payload_link:
            link = dataclasses.replace(link, points=link.points + (("payload", tuple(prm.payload_point)),))
        links.append(link)
    joints = tuple(dataclasses.replace(j, motor_inertia=x) for j, x in zip(mech.joints, prm.motor_inertia))
    return dataclasses.replace(mech, links=tuple(links), joints=joints)


def _payload_forward(mech, prm, q, qd, u, qp):
    """q̈ of the constrained free system with the payload as a point mass of its own: the saddle-point
    system of numeric_generic.forward_dynamics_lagrange, with m_p J_pᵀJ_p in D' and −m_p g·p in V."""
    ref = _reference_mech(mech, prm)
    link, mp, gv = ref.links[prm.payload_link].name, prm.payload_mass, np.array(mech.gravity)

    def D(x):
        J = ng.point_jacobian(ref, x, link, "payload")
        return ng.free_mass_matrix(ref, x) + mp * J.T @ J

    def V(x):
        return ng.potential(ref, x) - mp * gv @ ng.point_position(ref, x, link, "payload")

    ia, _ = ng._split(ref)
    n_full, m = len(qp), 2 * len(ref.loops)
    qdp = ng.rho(ref, qp) @ qd
    h = ng.H_CS
    ddot = np.imag(D(qp + 1j * h * qdp)) / h
    grad = np.array([np.imag(qdp @ D(qp + 1j * h * e) @ qdp) / h for e in np.eye(n_full)])
    g = np.array([np.imag(V(qp + 1j * h * e)) / h for e in np.eye(n_full)])
    J = ng.phi_jacobian(ref, qp)
    K = np.block([[D(qp), J.T], [J, np.zeros((m, m))]])
    top = -(ddot @ qdp - 0.5 * grad) - g
    top[ia] += u
    sol = np.linalg.solve(K, np.concatenate([top, -ng.constraint_bias(ref, qp, qdp)]))
    return sol[:n_full][ia]


def _forward_theta(lib, prm, q, qd, u):
    theta, st = lib.plant_theta(runs.plant_struct(lib.binding, prm))
    assert st == 0
    qdd, status = lib.forward_dynamics_theta(theta, q[None, :], qd[None, :], u[None, :])
    assert status[0] == 0
    return qdd[0]


@pytest.mark.parametrize("name", PLANAR)
def test_planar_forward_dynamics_under_runtime_parameters_match_an_independent_model(name):
    mech, lib = api.load_mechanism(name), _lib(name)
    rng = np.random.default_rng(14)
    worst = 0.0
    for q, qp in _valid_q(lib, mech, rng):
        prm = _random_params(mech, rng)
        qd, u = rng.normal(size=len(q)), rng.normal(size=len(q))
        want = _payload_forward(mech, prm, q, qd, u, qp)
        got = _forward_theta(lib, prm, q, qd, u)
        worst = max(worst, float(np.max(np.abs(got - want)) / max(1.0, np.max(np.abs(want)))))
    print(f"{name}: worst relative error of qddot under run-time parameters {worst:.2e}")
    assert worst < TOL


def test_nominal_parameters_reproduce_the_folded_model():
    """theta at the file's values gives the nominal forward dynamics (to rounding: another kernel)."""
    for name in PLANAR + ("delta", "stewart"):
        mech, lib = api.load_mechanism(name), _lib(name)
        rng = np.random.default_rng(3)
        theta, st = lib.plant_theta(lib.plant_params_nominal())
        assert st == 0
        q = np.array([x for x, _ in _valid_q(lib, mech, rng, 4)])
        qd, u = rng.normal(size=q.shape) * 0.3, rng.normal(size=q.shape)
        a, sa = lib.forward_dynamics(q, qd, u)
        b, sb = lib.forward_dynamics_theta(theta, q, qd, u)
        assert (sa == 0).all() and (sb == 0).all()
        # rounding only: the two kernels order the same sums differently; 1e-10 covers Stewart's 15x15 solve
        assert np.max(np.abs(a - b)) <= 1e-10 * max(1.0, np.max(np.abs(a))), name


def _spatial_reference(name, table_changes):
    """numeric_spatial's model of `name` with its parameter table changed (M and G rebuilt from it)."""
    model = ns.Spatial(name)
    table = dict(ns.DELTA if name == "delta" else ns.STEWART)
    table.update(table_changes)
    model.M, model.G = ns._delta_mass(table) if name == "delta" else ns._stewart_mass(table)
    return model


@pytest.mark.parametrize("name, values, changes", [
    # masses and inertias x1.2 (a rod's inertia is its mass's: both scale), a 0.25 kg payload on the platform
    ("delta", {"scale.mass": 1.2, "scale.inertia": 1.2, "payload.mass": 0.25},
     {"m_a": 0.30 * 1.2, "m_f": 0.15 * 1.2, "m_p": 0.40 * 1.2 + 0.25}),
    ("stewart", {"payload.mass": 3.0}, {"platform_mass": 12.0 + 3.0}),
    ("stewart", {"link.platform.mass": 9.0}, {"platform_mass": 9.0}),
])
def test_spatial_forward_dynamics_under_runtime_parameters_match_numeric_spatial(name, values, changes):
    mech, lib = api.load_mechanism(name), _lib(name)
    ref = _spatial_reference(name, changes)
    prm = pp.resolve(mech, values)
    rng = np.random.default_rng(7)
    worst = 0.0
    for q, _ in _valid_q(lib, mech, rng, 6):
        qd, u = rng.normal(size=len(q)) * 0.3, rng.normal(size=len(q))
        want = ref.forward(q, qd, u)
        got = _forward_theta(lib, prm, q, qd, u)
        worst = max(worst, float(np.max(np.abs(got - want)) / max(1.0, np.max(np.abs(want)))))
    print(f"{name} {values}: worst relative error {worst:.2e}")
    assert worst < TOL


def test_a_plant_with_values_is_the_plant_of_the_perturbed_mechanism(tmp_path):
    """The plant under run-time values (C fold, theta) against the nominal plant of the mechanism whose
    file carries the same values (Python fold, constants folded at generation), open loop under the
    torques of the closed-loop paper run (the controller keeps its nominal model, so a closed loop
    would differ by design)."""
    exp = api.load_experiment("paper")
    values = {"payload.mass": 0.2, "scale.mass": 1.1, "link.link2.com": 0.15, "motor.q1.inertia": 0.004}
    lib = api.build(exp.mech, workdir=tmp_path).library
    run = runs.simulate(exp, lib, plant=values)
    nominal = runs.simulate(exp, lib)
    assert run.run_status == 0
    assert np.max(np.abs(run.q - nominal.q)) > 1e-3        # the values change the run
    pert = dataclasses.replace(pp.perturbed(exp.mech, values), name="rpdr_pert", source="rpdr_pert.toml")
    other = api.build(pert, workdir=tmp_path).library
    _, p_theta = runs.configs(exp, lib, values)
    _, p_fold = runs.configs(dataclasses.replace(exp, mech=pert), other)
    a, sa = lib.plant_run(p_theta, exp.q0, exp.qdot0, run.u)
    b, sb = other.plant_run(p_fold, exp.q0, exp.qdot0, run.u)
    assert sa == 0 and sb == 0
    np.testing.assert_array_equal(a[:, :2], run.q)           # the closed loop's plant is this plant
    # rounding through 2000 periods of RK4: the two kernels sum in other orders; 1e-11 rad
    assert np.max(np.abs(a - b)) < 1e-11


def _params(lib, **changes):
    p = lib.plant_params_nominal()
    for key, value in changes.items():
        if "[" in key:
            field, index = key.rstrip("]").split("[")
            getattr(p, field)[int(index)] = value
        else:
            setattr(p, key, value)
    return p


@pytest.mark.parametrize("name", ["rpdr", "delta"])
@pytest.mark.parametrize("change", [
    {"mass[0]": math.nan}, {"mass[1]": -0.1}, {"com[0]": math.inf}, {"inertia[0]": -1e-3},
    {"motor_inertia[0]": -1e-4}, {"payload_mass": -0.1}, {"payload_mass": math.nan}, {"payload_link": -1},
    {"payload_link": 99}, {"payload_point[0]": math.nan}, {"mass[0]": 1e300},
])
def test_bad_parameters_are_refused_with_theta_zero(name, change):
    lib = _lib(name)
    theta, st = lib.plant_theta(_params(lib, **change))
    assert st == BAD_CONFIG
    assert not theta.any()


def test_a_spatial_inertia_that_is_not_positive_semidefinite_is_refused():
    lib = _lib("delta")
    mech = api.load_mechanism("delta")
    arm = [k.name for k in mech.links].index(mech.links[0].name)
    p = lib.plant_params_nominal()
    xx, yy = p.inertia[6 * arm], p.inertia[6 * arm + 1]
    p.inertia[6 * arm + 3] = 2 * math.sqrt(max(xx * yy, 1e-12)) + 1e-3     # |xy| beyond sqrt(xx yy)
    _, st = lib.plant_theta(p)
    assert st != 0


def test_plant_init_refuses_bad_parameters_and_a_bad_flag():
    lib = _lib("rpdr")
    exp = api.load_experiment("paper")
    c, p = runs.configs(exp, lib, {"payload.mass": 0.1})
    assert p.inertial == 1
    p.params.mass[0] = -1.0
    with pytest.raises(RuntimeError):
        lib.simulation(c, p, exp.q0, exp.qdot0, 10)
    _, p = runs.configs(exp, lib)
    p.inertial = 2
    log, status, st = lib.simulate(c, p, exp.q0, exp.qdot0, 10)
    assert st != 0 and len(log) == 0


def test_theta_that_makes_d_singular_or_nonfinite_never_gives_a_number():
    lib = _lib("rpdr")
    q, qd, u = np.array([[1.4, 1.7]]), np.zeros((1, 2)), np.zeros((1, 2))
    qdd, st = lib.forward_dynamics_theta(np.zeros(lib.n_theta), q, qd, u)      # no mass anywhere: D = 0
    assert st[0] != 0 and not qdd.any()
    theta, _ = lib.plant_theta(lib.plant_params_nominal())
    theta[0] = math.nan
    qdd, st = lib.forward_dynamics_theta(theta, q, qd, u)
    assert st[0] != 0 and not qdd.any()
