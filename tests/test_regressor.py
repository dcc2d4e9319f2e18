"""test_regressor.py - the generated regressor (u = Y π) and the base parameters, against independent routes.

- Y π_file = the library's own inverse dynamics at random states, every built-in (the same C, another kernel).
- The RPDR against a planar numpy model written here (virtual work on each link, with its com anywhere in
  the link frame), on numeric_rpdr's kinematics: Y π' = the numpy u for perturbed masses, coms and
  inertias, and Y = the numpy model's finite-difference regressor ∂u/∂π column by column.
- The Delta against numeric_spatial's model with its masses and motor inertia changed (rods stay rods).
- The base parameters: the RPDR's rank = the numerical rank of the finite-difference regressor; Y π =
  Y_base K π for random π; the RPDR's text has the classic geometric combinations (L1 m3, L1² m3).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import numeric_rpdr as nr
import numeric_spatial as ns
from codegen.derive.dynamics_planar import standard_parameters, with_standard_parameters
from codegen.derive.scale import length_scale
from codegen.identification.base_params import base_parameters, mechanism_base_parameters, regressor_samples
from codegen.pipeline import library_for
from codegen.spec.mechanism import builtin_names, load
from helpers import ccgen

SLOW = {"stewart"}     # its library takes ~20 s to compile


def _states(mech, rng, k):
    """q (about the reference for a Newton σ, over the circle otherwise), q̇, q̈."""
    n = len(mech.independent)
    ref = mech.assembly.reference
    if ref is not None:
        kinds = dict(zip(mech.coordinates, mech.coordinate_kinds))
        spread = np.array([0.8 if kinds[c] == "revolute" else 0.08 for c in mech.independent])
        at = [mech.coordinates.index(c) for c in mech.independent]
        q = np.asarray(ref)[at] + rng.uniform(-1.0, 1.0, (k, n)) * spread
    else:
        q = rng.uniform(-np.pi, np.pi, (k, n))
    return q, rng.uniform(-3.0, 3.0, (k, n)), rng.uniform(-20.0, 20.0, (k, n))


@pytest.mark.parametrize("name", [pytest.param(m, marks=pytest.mark.slow) if m in SLOW else m
                                  for m in builtin_names()])
def test_y_pi_is_the_inverse_dynamics(name):
    mech = load(name)
    lib = library_for(mech)
    q, qd, qdd = _states(mech, np.random.default_rng(5), 300)
    u, st = lib.inverse_dynamics(q, qd, qdd)
    Y, st_y = lib.regressor(q, qd, qdd)
    assert Y.shape == (300, len(mech.independent), len(lib.regressor_columns))
    assert np.array_equal(st, st_y)                     # the same σ and checks
    ok = st == 0
    assert ok.sum() > 50 and np.all(Y[~ok] == 0.0)      # a refused state: Y = 0 exactly
    pred = Y[ok] @ np.array(standard_parameters(mech))
    # two evaluation orders of the same sums: rounding, ~1e-15 of |u|; 1e-11 leaves room for Stewart's 21 q'
    assert np.max(np.abs(pred - u[ok])) <= 1e-11 * (1.0 + np.max(np.abs(u[ok])))


def test_bad_input_is_refused_with_y_zero():
    lib = library_for(load("rpdr"))
    q, qd, qdd = np.array([[0.3, 2.0]]), np.array([[0.1, np.nan]]), np.zeros((1, 2))
    Y, st = lib.regressor(q, qd, qdd)
    assert st[0] != 0 and np.all(Y == 0.0)
    Y, st = lib.regressor(q, np.zeros((1, 2)), np.array([[np.inf, 0.0]]))
    assert st[0] != 0 and np.all(Y == 0.0)


# ---- an independent planar model of the RPDR with any mass, com and inertia ----------------------

def _links(p):
    """Per link: (origin (base + segments along parent links), angle indices into q'); numeric_rpdr's layout."""
    P = nr.P
    return {1: ((0.0, 0.0), [], (0,)), 2: ((P.c, 0.0), [], (1,)),
            3: ((0.0, 0.0), [(P.a1, (0,))], (0, 2)), 4: ((P.c, 0.0), [(P.a2, (1,))], (1, 3))}


def _rot(th):
    return np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])


def _com_kinematics(link, c, qp, qdp):
    """The com's Jacobian (2 x 4) and bias acceleration J̇ q̇' of `link` with com c (link frame)."""
    base, segs, own = _links(None)[link]
    J, bias = np.zeros((2, 4)), np.zeros(2)
    parts = [(np.array([L, 0.0]), idx) for L, idx in segs] + [(np.asarray(c, float), own)]
    for v, idx in parts:
        th, w = sum(qp[i] for i in idx), sum(qdp[i] for i in idx)
        r = _rot(th) @ v
        perp = np.array([-r[1], r[0]])          # d(R v)/dθ
        for i in idx:
            J[:, i] += perp
        bias -= w * w * r                       # the centripetal part: d/dt(perp) ω = −ω² R v
    return J, bias


def numpy_u(q, qd, qdd, links, motors):
    """u = ρᵀ τ' of the RPDR, τ' = Σ J_cᵀ m (a_c + g ŷ) + J_ωᵀ I_c α + Im q̈' (virtual work on each link),
    links = {k: (m, (cx, cy), I_c)}, motors = (Im1, Im2)."""
    qp = nr.sigma_newton(q)
    r = nr.rho(qp)
    qdp = r @ qd
    jp = nr.phi_jacobian(qp)[:, 2:]
    qddp = r @ qdd + np.r_[0.0, 0.0, -np.linalg.solve(jp, nr.constraint_bias(qp, qdp))]
    tau = np.zeros(4)
    for k, (m, c, I) in links.items():
        J, bias = _com_kinematics(k, c, qp, qdp)
        a = J @ qddp + bias + np.array([0.0, nr.P.g])
        jw = np.zeros(4)
        jw[list(_links(None)[k][2])] = 1.0
        tau += m * J.T @ a + I * jw * (jw @ qddp)
    tau[:2] += np.asarray(motors) * qddp[:2]
    return r.T @ tau


NOMINAL = {1: (nr.P.m1, (nr.P.lc1, 0.0), nr.P.I1), 2: (nr.P.m2, (nr.P.lc2, 0.0), nr.P.I2),
           3: (nr.P.m3, (nr.P.lc3, 0.0), nr.P.I3), 4: (nr.P.m4, (nr.P.lc4, 0.0), nr.P.I4)}
# 5-25 % off the sheet, and coms off the link axis: a payload at a point of link 4, a heavier link 3
PERTURBED = {1: (0.2451 * 1.10, (0.16, 0.012), 2.779e-3 * 0.9), 2: (0.2352 * 0.85, (0.13, -0.02), 2.607e-3 * 1.2),
             3: (0.2611 * 1.25, (0.17, 0.01), 3.476e-3 * 1.15), 4: (0.2611 * 1.2, (0.20, 0.03), 3.476e-3 * 0.8)}


def _pi(links, motors):
    """π from (m, c, I_c): m, m c, I_c + m |c|² (the parallel-axis theorem), per link, then the motors."""
    out = []
    for k in (1, 2, 3, 4):
        m, c, I = links[k]
        out += [m, m * c[0], m * c[1], I + m * (c[0] ** 2 + c[1] ** 2)]
    return np.array(out + list(motors))


def _assembled(rng, k):
    lib = library_for(load("rpdr"))
    q, qd, qdd = _states(load("rpdr"), rng, 4 * k)
    _, st = lib.inverse_dynamics(q, qd, qdd)
    keep = np.flatnonzero(st == 0)[:k]
    return lib, q[keep], qd[keep], qdd[keep]


def test_the_numpy_model_is_the_library_at_the_sheet():
    """The oracle first: at the sheet's parameters the numpy u is the library's inverse dynamics."""
    lib, q, qd, qdd = _assembled(np.random.default_rng(2), 40)
    u, _ = lib.inverse_dynamics(q, qd, qdd)
    ref = np.array([numpy_u(q[i], qd[i], qdd[i], NOMINAL, (nr.P.Im, nr.P.Im)) for i in range(len(q))])
    # two routes through σ (Newton to 1e-14 vs the closed form) and ρ: ~1e-12 of |u| near singular states
    assert np.max(np.abs(ref - u)) <= 1e-9 * (1.0 + np.max(np.abs(u)))


def test_y_pi_perturbed_is_the_numpy_models_u():
    lib, q, qd, qdd = _assembled(np.random.default_rng(3), 40)
    motors = (nr.P.Im * 1.15, nr.P.Im * 0.9)
    Y, st = lib.regressor(q, qd, qdd)
    assert np.all(st == 0)
    ref = np.array([numpy_u(q[i], qd[i], qdd[i], PERTURBED, motors) for i in range(len(q))])
    pred = Y @ _pi(PERTURBED, motors)
    # as above: the oracle's σ and ρ against the library's, ~1e-12 relative
    assert np.max(np.abs(pred - ref)) <= 1e-9 * (1.0 + np.max(np.abs(ref)))
    # and a nominal π does not fit the perturbed plant (the check can fail)
    assert np.max(np.abs(Y @ _pi(NOMINAL, (nr.P.Im, nr.P.Im)) - ref)) > 1e-3 * np.max(np.abs(ref))


def _fd_regressor(q, qd, qdd, h=1e-4):
    """∂u/∂π of the numpy model by central differences about the perturbed π: exact but for rounding,
    since u is linear in π (the conversion π -> (m, c, I_c) is not, but u(π) is)."""
    pi0 = _pi(PERTURBED, (nr.P.Im, nr.P.Im))

    def u_of(pi):
        links = {k: (pi[4 * (k - 1)], (pi[4 * k - 3] / pi[4 * (k - 1)], pi[4 * k - 2] / pi[4 * (k - 1)]),
                     pi[4 * k - 1] - (pi[4 * k - 3] ** 2 + pi[4 * k - 2] ** 2) / pi[4 * (k - 1)])
                 for k in (1, 2, 3, 4)}
        return numpy_u(q, qd, qdd, links, pi[16:])

    cols = []
    for j in range(len(pi0)):
        e = np.zeros(len(pi0))
        e[j] = h
        cols.append((u_of(pi0 + e) - u_of(pi0 - e)) / (2 * h))
    return np.stack(cols, axis=1)


def test_y_is_the_numpy_models_finite_difference_regressor():
    lib, q, qd, qdd = _assembled(np.random.default_rng(4), 12)
    Y, _ = lib.regressor(q, qd, qdd)
    fd = np.stack([_fd_regressor(q[i], qd[i], qdd[i]) for i in range(len(q))])
    # linear in π: the difference is rounding of u (~1e-14 N m) over 2h = 2e-4, ~1e-10 of |Y|
    assert np.max(np.abs(fd - Y)) <= 1e-8 * (1.0 + np.max(np.abs(Y)))


def test_delta_y_pi_perturbed_is_the_numpy_models_u():
    """numeric_spatial's Delta with its arm, forearm and platform masses and the rotor inertia changed by
    5-25 %; the file's rods scaled with them (a uniform rod's inertia is proportional to its mass)."""
    mech = load("delta")
    lib = library_for(mech)
    k = {"arm": 1.2, "forearm": 0.85, "platform": 1.25}
    links = tuple(dataclasses.replace(lk, mass=lk.mass * f, inertia=tuple(tuple(x * f for x in row)
                                                                          for row in lk.inertia))
                  if (f := next((v for key, v in k.items() if lk.name.startswith(key)), 1.0)) != 1.0 else lk
                  for lk in mech.links)
    joints = tuple(dataclasses.replace(j, motor_inertia=j.motor_inertia * 1.1) for j in mech.joints)
    pi = np.array(standard_parameters(dataclasses.replace(mech, links=links, joints=joints)))
    model = ns.Spatial("delta")
    p = dict(ns.DELTA, m_a=0.30 * 1.2, m_f=0.15 * 0.85, m_p=0.40 * 1.25, J_m=1e-4 * 1.1)
    model.M, model.G = ns._delta_mass(p)
    rng = np.random.default_rng(6)
    q = rng.uniform(-0.5, 0.5, (30, 3))
    qd, qdd = rng.uniform(-3, 3, (30, 3)), rng.uniform(-20, 20, (30, 3))
    Y, st = lib.regressor(q, qd, qdd)
    assert np.all(st == 0)
    ref = []
    for i in range(30):
        m = model.model(q[i], qd[i])
        ref.append(m["D"] @ qdd[i] + m["Cqd"] + m["g"])
    ref = np.array(ref)
    # two routes (complex-step J̇ against the QR-solved ρ̇): ~1e-12 of |u|
    assert np.max(np.abs(Y @ pi - ref)) <= 1e-9 * (1.0 + np.max(np.abs(ref)))


# ---- base parameters -------------------------------------------------------------------------------

def test_rpdr_rank_is_the_finite_difference_regressors_rank():
    mech = load("rpdr")
    lib = library_for(mech)
    bp = mechanism_base_parameters(mech, lib)
    _, q, qd, qdd = _assembled(np.random.default_rng(7), 40)
    fd = np.concatenate([_fd_regressor(q[i], qd[i], qdd[i]) for i in range(len(q))])
    L = length_scale(mech)
    typical = np.array([1.0, L, L, L * L] * 4 + [L * L] * 2)      # m, m c, I: comparable torques
    s = np.linalg.svd(fd * typical, compute_uv=False)
    # the finite differences' rounding leaves ~1e-10 of the largest; the smallest excited one is ~1e-3
    independent = int(np.sum(s > 1e-7 * s[0]))
    assert bp.rank == independent == 11
    # link1.m, link2.m sit on the motor axes: no state moves them
    assert set(bp.unidentifiable) == {"link1.m", "link2.m"}


@pytest.mark.parametrize("name", ["rpdr", "fourbar", "rrr3", "delta"])
def test_base_parameters_reproduce_y_pi(name):
    mech = load(name)
    lib = library_for(mech)
    bp = mechanism_base_parameters(mech, lib)
    Y = regressor_samples(mech, lib, 200, seed=11).reshape(-1, len(bp.names))    # other states than the fit's
    rng = np.random.default_rng(8)
    L = length_scale(mech)
    for _ in range(5):
        pi = rng.standard_normal(len(bp.names)) * np.array(
            [1.0 if n.endswith(".m") else L if ".mc" in n else L * L for n in bp.names])
        full, base = Y @ pi, Y[:, list(bp.columns)] @ (bp.K @ pi)
        # the snapped coefficients are exact to ~1e-10; rounding of Y ~1e-15
        assert np.max(np.abs(full - base)) <= 1e-8 * np.max(np.abs(full))
    assert bp.K.shape == (bp.rank, len(bp.names))
    assert np.allclose(bp.K[:, list(bp.columns)], np.eye(bp.rank))


def test_rpdr_text_names_the_geometric_combinations():
    """Link 3's mass rides at link 1's tip: it adds L1 m3 to link 1's first moment and L1² m3 to its
    inertia about the motor axis, as the motor's inertia does: coefficients from the sheet's L1."""
    mech = load("rpdr")
    bp = mechanism_base_parameters(mech, library_for(mech))
    L1 = nr.P.a1
    lines = {t.split(" ")[0]: t for t in bp.text}
    assert f"+ {L1:.6g} link3.m" in lines["link1.mcx"]
    assert f"+ {L1 * L1:.6g} link3.m" in lines["link1.Izz"] and "+ motor.q1.Ia" in lines["link1.Izz"]
    assert f"+ {L1:.6g} link4.m" in lines["link2.mcx"]
    assert "e-1" not in " ".join(bp.text)            # no rounding residue printed as a coefficient
    text = bp.explain()
    assert text.startswith("11 base parameters of 18") and "link1.m, link2.m" in text


def test_base_parameters_refuses_bad_samples():
    from codegen.spec.errors import SpecError
    with pytest.raises(SpecError, match="width"):
        base_parameters(np.zeros((10, 2, 3)), ["a", "b"])
    with pytest.raises(SpecError, match="finite"):
        base_parameters(np.full((10, 2), np.nan), ["a.m", "b.m"])


def test_cli_identify_inertial(tmp_path):
    from pathlib import Path
    paper = Path(__file__).resolve().parent.parent / "experiments" / "paper.toml"
    r = ccgen("identify", paper, "--inertial", "--explain", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "11 base parameters of 18" in r.stdout and "link1.mcx + 0.2794 link3.m" in r.stdout
    r = ccgen("identify", paper, "--inertial", cwd=tmp_path)
    assert r.returncode == 2 and "--data" in r.stderr and "--output" in r.stderr
    r = ccgen("identify", paper, cwd=tmp_path)
    assert r.returncode == 2 and "--data" in r.stderr


def test_cli_eval_regressor(tmp_path):
    mech = load("rpdr")
    lib = library_for(mech)
    q, qd, qdd = np.array([[0.9, 2.2]]), np.array([[0.4, -1.0]]), np.array([[3.0, -2.0]])
    src = tmp_path / "in.csv"
    src.write_text("q1,q2,qd1,qd2,qdd1,qdd2\n" + ",".join(repr(float(x)) for x in (*q[0], *qd[0], *qdd[0])) + "\n")
    r = ccgen("eval", "rpdr", "--input", src, "--output", tmp_path / "out.csv", "--regressor", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    head, row = (tmp_path / "out.csv").read_text().splitlines()[:2]
    cols = dict(zip(head.split(","), row.split(",")))
    Y, st = lib.regressor(q, qd, qdd)
    assert st[0] == 0 and float(cols["Y2_link3.mcx"]) == pytest.approx(Y[0, 1, 9], rel=1e-15, abs=1e-15)
    assert sum(c.startswith("Y") for c in cols) == 2 * 18
    no_qdd = tmp_path / "noqdd.csv"
    no_qdd.write_text("q1,q2,qd1,qd2\n0.9,2.2,0,0\n")
    r = ccgen("eval", "rpdr", "--input", no_qdd, "--output", tmp_path / "o.csv", "--regressor", cwd=tmp_path)
    assert r.returncode == 2 and "qdd1" in r.stderr


@pytest.mark.parametrize("name", ["rpdr", "delta"])
def test_with_standard_parameters_inverts_the_change_of_variables(name):
    """π -> the file's (m, c, I_c) -> π is the identity (the parallel-axis theorem both ways), and the
    perturbed RPDR's π gives the perturbed links' own masses and coms back."""
    mech = load(name)
    pi = np.array(standard_parameters(mech))
    rng = np.random.default_rng(9)
    moved = pi * (1.0 + 0.2 * rng.uniform(-1, 1, pi.size))
    moved[pi == 0.0] = 0.0                                  # a massless link keeps no first moment
    back = np.array(standard_parameters(with_standard_parameters(mech, moved)))
    # two changes of variables in double: rounding of I_o − m c², ~1e-16 of the largest term
    assert np.max(np.abs(back - moved)) <= 1e-13 * np.max(np.abs(moved))
    if name == "rpdr":
        m = with_standard_parameters(mech, _pi(PERTURBED, (1e-3, 2e-3)))
        for k, link in enumerate(m.links, start=1):
            assert link.mass == pytest.approx(PERTURBED[k][0], rel=1e-15)
            assert link.com == pytest.approx(PERTURBED[k][1], rel=1e-13)
            assert link.inertia == pytest.approx(PERTURBED[k][2], rel=1e-12)
        assert [j.motor_inertia for j in m.joints[:2]] == [1e-3, 2e-3]
