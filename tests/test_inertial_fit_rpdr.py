"""Inertial identification on a closed chain: the RPDR's regressor from the independent numpy model (issue 25).

tests/numeric_generic.py computes the reduced u = D q̈ + C q̇ + g of any mechanism from its dataclasses; it is
linear in each link's (m, m c_x, m c_y, I_zz about the joint) and the motor inertias, so column k of the
regressor is u(π_0 + e_k) - u(π_0) (π_0 the nominal, the file's form recovered from π by the parallel-axis
theorem). The loop makes more combinations unidentifiable than a serial chain has: K comes from a pivoted QR.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg

import numeric_generic as ng
import numeric_rpdr as nr
from codegen.identification.inertial_fit import LinkParams, base_fit, consistent_fit, is_consistent, standard_from_links
from codegen.spec.mechanism import load

MECH = load("rpdr")
NAMES = ["m", "mcx", "mcy", "Izz"] * 4 + ["Im", "Im"]
LINKS = [ln.name for ln in MECH.links for _ in range(4)] + ["q1", "q2"]


def file_form(mech):
    return ([LinkParams(ln.name, ln.mass, ln.com, ln.inertia) for ln in mech.links],
            {j.name: j.motor_inertia for j in mech.joints if j.actuated})


def with_pi(pi: np.ndarray):
    """The RPDR with standard parameters pi (any values: numeric_generic only does arithmetic on them)."""
    links = []
    for i, ln in enumerate(MECH.links):
        m, hx, hy, izz = pi[4 * i:4 * i + 4]
        c = (hx / m, hy / m)
        links.append(dataclasses.replace(ln, mass=m, com=c, inertia=izz - m * (c[0] ** 2 + c[1] ** 2)))
    joints = [dataclasses.replace(j, motor_inertia=float(pi[16 + k])) if j.actuated else j
              for k, j in enumerate(MECH.joints)]
    return dataclasses.replace(MECH, links=tuple(links), joints=tuple(joints))


PI_NOM = standard_from_links(NAMES, LINKS, *file_form(MECH))
# links 15-25% off, alternating, and com offsets off the link's axis (the nominal has c_y = 0)
FACTORS = np.array([1.2, 0.85, 1.0, 1.25] * 4 + [0.8, 1.15])
PI_TRUE = PI_NOM * FACTORS
PI_TRUE[[2, 6, 10, 14]] = [0.002, -0.003, 0.004, 0.001]      # m c_y, kg m
MECHS = [with_pi(PI_NOM)] + [with_pi(PI_NOM + e) for e in np.eye(18)]


def u_of(mech, q, qd, qdd, qp):
    r = ng.reduced(mech, q, qd, qp)
    return r["D"] @ qdd + r["Cqd"] + r["g"]


def regressor(q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    Y = np.empty((q.shape[0], 2, 18))
    for i in range(q.shape[0]):
        qp = nr.sigma_newton(q[i])
        u = [u_of(m, q[i], qd[i], qdd[i], qp) for m in MECHS]
        Y[i] = np.stack([uk - u[0] for uk in u[1:]], axis=1)
    return Y


def states(n: int, seed: int):
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(1.4, 2.0, n), rng.uniform(1.0, 1.6, n)])    # around the RPDR's home pose
    return q, rng.uniform(-2, 2, (n, 2)), rng.uniform(-10, 10, (n, 2))


@pytest.mark.slow
def test_rpdr_exact_data_recovers_the_base_parameters_and_a_consistent_set():
    q, qd, qdd = states(60, seed=0)
    Y = regressor(q, qd, qdd)
    # the regressor is the model: Y π_true equals numeric_generic's u with π_true, to rounding
    mt = with_pi(PI_TRUE)
    u = np.array([u_of(mt, q[i], qd[i], qdd[i], nr.sigma_newton(q[i])) for i in range(q.shape[0])])
    assert np.allclose(Y @ PI_TRUE, u, rtol=0, atol=1e-11 * np.abs(u).max())
    _, R, P = scipy.linalg.qr(Y.reshape(-1, 18), mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int(np.sum(d > 1e-9 * d[0]))            # measured: dependent diagonals <= 1e-15 d[0], kept >= 0.04 d[0]
    K = np.zeros((r, 18))
    K[:, P[:r]] = np.eye(r)
    K[:, P[r:]] = np.linalg.solve(R[:r, :r], R[:r, r:])
    assert r == 11             # 18 standard parameters, 7 combinations lost (measured on this independent model)
    fit = base_fit(Y, u, K)
    truth = K @ PI_TRUE
    # rounding, amplified by the condition number (reported; below 1e3 here)
    assert np.max(np.abs(fit.beta - truth)) < 1e-9 * np.max(np.abs(truth))
    cons = consistent_fit(fit, K, NAMES, LINKS, PI_NOM)
    assert is_consistent(cons.pi, NAMES, LINKS)
    assert np.allclose(K @ cons.pi, truth, rtol=0, atol=1e-9 * np.max(np.abs(truth)))
    # held-out states: the consistent set predicts the true plant's torques to rounding
    q2, qd2, qdd2 = states(20, seed=1)
    Y2 = regressor(q2, qd2, qdd2)
    assert np.allclose(Y2 @ cons.pi, Y2 @ PI_TRUE, rtol=0, atol=1e-9 * np.abs(Y2 @ PI_TRUE).max())
