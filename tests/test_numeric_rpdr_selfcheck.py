"""Self-check of the independent numeric RPDR model (tests/numeric_rpdr.py) against the multibody reference."""

import numpy as np
import pytest

import numeric_rpdr as nr
from helpers import DATA, rel

REF = np.genfromtxt(DATA / "rpdr_points.csv", delimiter=",", names=True)   # the multibody reference
ROWS = list(range(REF.size))


def _row(i):
    r = REF[i]
    return np.array([r["q1"], r["q2"]]), np.array([r["qd1"], r["qd2"]]), r


@pytest.mark.parametrize("i", ROWS)
def test_sigma_d_g_cqd_match_reference(i):
    q, qd, r = _row(i)
    red = nr.reduced_model(q, qd)
    dq = nr.wrap_angle(red["qp"][2:] - np.array([r["q3"], r["q4"]]))
    # Both sides Newton-polish phi to ~1e-15 m; 1e-10 rad leaves room for conditioning near singularities.
    assert np.max(np.abs(dq)) < 1e-10
    assert abs(nr.phi(red["qp"])).max() < 1e-14  # the polish criterion sigma_newton enforces
    # D, g are products of a few O(1) smooth terms; the sheet promises ~1e-10 agreement.
    assert rel(red["D"], [[r["D11"], r["D12"]], [r["D21"], r["D22"]]]) < 1e-10
    assert rel(red["g"], [r["g1"], r["g2"]]) < 1e-10
    cref = [r["Cqd1"], r["Cqd2"]]
    # Constraint route is exact up to rounding (|Cqd| up to ~11 N m near a singularity): 1e-9.
    assert rel(red["Cqd"], cref) < 1e-9
    # FD route: 4th-order stencil, h = 1e-4; worst measured 1.2e-11 (near type 2), so 1e-8.
    assert rel(nr.reduced_mass_fd_coriolis(q, qd), cref) < 1e-8


def test_sheet_check_point():
    qp = nr.sigma_newton(np.radians([-26.0, 122.0]))
    # The sheet prints 4 decimals of a degree, so half a unit in the last place.
    assert np.degrees(qp[2]) == pytest.approx(78.2737, abs=5e-5)
    assert np.degrees(qp[3]) == pytest.approx(-144.8472, abs=5e-5)
    tip = nr.end_effector(qp)
    # Sheet says "about (0.438, 0.118)": y is truncated (0.11860 from its own angles), so 1e-3 m.
    assert tip == pytest.approx([0.438, 0.118], abs=1e-3)


def test_reduced_d_symmetric_positive_definite():
    grid = [np.radians([a, b]) for a in np.linspace(-30, 30, 7) for b in np.linspace(120, 180, 7)]
    for q in grid + [_row(i)[0] for i in ROWS]:
        d = nr.reduced_model(q, np.zeros(2))["D"]
        assert np.max(np.abs(d - d.T)) < 1e-15  # R^T D' R with D' symmetric: rounding only
        assert np.linalg.eigvalsh(d).min() > 1e-3  # smallest eigenvalue stays well above 0 (kg m^2)


def test_det_matches_sin_theta3_minus_theta4():
    for i in ROWS:
        red = nr.reduced_model(_row(i)[0], np.zeros(2))
        qp = red["qp"]
        s = np.sin(qp[0] + qp[2] - qp[1] - qp[3])
        assert s > 0  # the reference points are all in the default assembly mode
        assert red["det"] == pytest.approx(nr.PARAMS.a3 * nr.PARAMS.a4 * s, abs=1e-15)  # 4x4 det rounding


@pytest.mark.parametrize("q_deg", [(-26.0, 122.0), (0.0, 150.0), (30.0, 180.0), (20.0, 170.0)])
def test_mirror_mode(q_deg):
    q = np.radians(q_deg)
    qm, qd = nr.sigma_newton(q, mode="mirror"), nr.sigma_newton(q)
    assert np.sin(qm[0] + qm[2] - qm[1] - qm[3]) < 0
    assert np.max(np.abs(nr.phi(qm))) < 1e-14  # the polish criterion
    assert np.max(np.abs(qm[2:] - qd[2:])) > 1e-3  # a genuinely different assembly
    assert np.all(np.abs(qm[2:]) <= np.pi)


def test_unassemblable_raises():
    with pytest.raises(ValueError):
        nr.sigma_newton(np.radians([180.0, 0.0]))  # elbows 0.864 m apart > a3 + a4 = 0.610 m


def test_free_model_consistency():
    """Analytic g', C'qd' vs finite differences of V and of D' (Lagrange form)."""
    rng = np.random.default_rng(1)
    h = 1e-5  # central 2nd-order step: truncation ~h^2 ~1e-10, rounding ~eps/h ~1e-11
    for _ in range(5):
        qp, qdp = rng.uniform(-np.pi, np.pi, 4), rng.uniform(-3, 3, 4)
        dk = [(nr.free_mass_matrix(qp + h * e) - nr.free_mass_matrix(qp - h * e)) / (2 * h) for e in np.eye(4)]
        vk = [(nr.potential(qp + h * e) - nr.potential(qp - h * e)) / (2 * h) for e in np.eye(4)]
        lag = sum(dk[k] * qdp[k] for k in range(4)) @ qdp - 0.5 * np.array([qdp @ m @ qdp for m in dk])
        assert rel(nr.free_bias(qp, qdp), lag) < 1e-8  # FD error above, times |qd|^2 ~ 10
        assert rel(nr.free_gravity(qp), vk) < 1e-8  # same FD error bound, V ~ 1 J


def test_energy_rate_zero_when_unforced():
    """Along u = 0 dynamics dE/dt = 0; central difference in time of energy()."""
    q, qd = np.radians([0.0, 150.0]), np.array([1.0, -2.0])
    red = nr.reduced_model(q, qd)
    qdd = np.linalg.solve(red["D"], -red["Cqd"] - red["g"])
    t = 1e-5
    e = [nr.energy(q + s * qd * t + 0.5 * qdd * t**2, qd + s * qdd * t) for s in (1.0, -1.0)]
    # Missing q''' terms give O(t^2) ~1e-10 W, rounding eps*E/t ~1e-11 W; 1e-7 W is safe.
    assert abs((e[0] - e[1]) / (2 * t)) < 1e-7
