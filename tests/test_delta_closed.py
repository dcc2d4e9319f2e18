"""test_delta_closed.py - the Delta's closed-form σ (derive/sigma_spatial_closed.py) in the compiled C, against independent routes.

Routes, none of them ccgen's: tests/numeric_spatial.py (three-sphere σ and the point-mass
reduced model), a numpy forward kinematics read from delta.toml with tomllib (the file's
frames composed by Rodrigues' formula, as the format defines them), and the loop equations
of that forward kinematics solved from the [assembly] reference by scipy's root finder with
continuation in q (the problem the generic Newton path solves).
"""
from __future__ import annotations

import tomllib

import numpy as np
import pytest
from scipy.optimize import root

import numeric_spatial as ns
from codegen.derive.derivation import derive
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError
from codegen.spec.mechanism import Options

N_POINTS = 200
TOML = tomllib.loads((mechanism_mod.BUILTIN_DIR / "delta.toml").read_text())
OK, NO_ASSEMBLY = 0, 2


def _rot(axis, angle) -> np.ndarray:
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def leg_fk(qp: np.ndarray, data: dict = TOML) -> tuple[np.ndarray, np.ndarray]:
    """(elbows B_i, forearm tips) from the file's joints: child = parent · T(position) · M(q) · orientation."""
    j, links = {jt["name"]: jt for jt in data["joint"]}, {lk["name"]: lk for lk in data["link"]}
    B, tips = [], []
    for i in (1, 2, 3):
        arm, uj = j[f"theta{i}"], j[f"b{i}"]
        th, b1, b2 = qp[3 * (i - 1):3 * i]
        R_arm = _rot(arm["axis"], th) @ np.array(arm["orientation"])
        Bi = np.array(arm["position"]) + R_arm @ np.array([links[f"arm{i}"]["length"], 0.0, 0.0])
        R_f = R_arm @ _rot(uj["axes"][0], b1) @ _rot(uj["axes"][1], b2) @ np.array(uj["orientation"])
        B.append(Bi)
        tips.append(Bi + R_f @ np.array([links[f"forearm{i}"]["length"], 0.0, 0.0]))
    return np.array(B), np.array(tips)


def platform_points(P: np.ndarray) -> np.ndarray:
    pts = TOML["link"][-1]["points"]
    return np.array([P + np.array(pts[f"c{i}"]) for i in (1, 2, 3)])


def loop_residual(passive: np.ndarray, theta: np.ndarray, data: dict = TOML) -> np.ndarray:
    qp = np.concatenate([[theta[0], *passive[0:2], theta[1], *passive[2:4], theta[2], *passive[4:6]], passive[6:]])
    _, tips = leg_fk(qp, data)
    return (tips - platform_points(passive[6:])).ravel()


def newton_sigma(theta: np.ndarray, steps: int = 10, data: dict = TOML) -> np.ndarray:
    """q' with the loops closed, continued from the [assembly] reference (q = 0) in `steps` stages."""
    ref = np.array(data["assembly"]["reference"])
    x = np.concatenate([ref[[1, 2, 4, 5, 7, 8]], ref[9:]])
    for k in range(1, steps + 1):
        sol = root(loop_residual, x, args=(theta * k / steps, data), method="hybr", options={"xtol": 1e-15})
        x = sol.x
    assert np.abs(loop_residual(x, theta, data)).max() < 1e-14    # closed to rounding, or the route failed here
    return np.concatenate([[theta[0], *x[0:2], theta[1], *x[2:4], theta[2], *x[4:6]], x[6:]])


@pytest.fixture(scope="module")
def lib():
    from codegen.pipeline import library_for
    return library_for(mechanism_mod.load("delta"))


@pytest.fixture(scope="module")
def points():
    rng = np.random.default_rng(1313)
    m = ns.Spatial("delta")
    q = np.array([m.random_q(rng) for _ in range(N_POINTS)])
    return q, rng.normal(size=q.shape)


def test_form_is_recognised_structurally():
    # the Delta qualifies by its structure (no name is looked at); Stewart's legs are not universal-only
    # chains on a translating platform, so it keeps the Newton path
    assert derive(mechanism_mod.load("delta")).sig.kind == "closed"
    assert derive(mechanism_mod.load("stewart")).sig.kind == "newton"


def test_file_fk_matches_numeric_elbows(points):
    # the test's own reading of the file agrees with the B_i = A_i + L_a (cos θ u − sin θ e_z)
    # (both exact formulas: rounding only)
    for th in points[0][:20]:
        qp = np.zeros(12)
        qp[[0, 3, 6]] = th
        assert np.allclose(leg_fk(qp)[0], ns.delta_elbows(th), atol=1e-15, rtol=0)


def test_sigma_all_entries_against_three_spheres_and_newton(lib, points):
    q = points[0]
    qp, st = lib.sigma(q)
    assert (st == OK).all()
    worst_p = worst_tip = worst_newton = 0.0
    for i in range(N_POINTS):
        s = ns.delta_sigma(q[i])
        worst_p = max(worst_p, np.abs(qp[i, 9:] - s["P"]).max())
        B, tips = leg_fk(qp[i])
        worst_tip = max(worst_tip, np.abs(tips - s["C"]).max(), np.abs(B - s["B"]).max())
        worst_newton = max(worst_newton, np.abs(qp[i] - newton_sigma(q[i])).max())
    print(f"\n  P vs three spheres {worst_p:.2e} m, tips vs C_i {worst_tip:.2e} m, q' vs Newton {worst_newton:.2e}")
    # Both routes are closed forms or converged solves of well-conditioned equations inside the workspace
    # (θ within ±0.5 rad); 1e-12 leaves three orders above double rounding at these sizes (< 1 m, < π).
    assert worst_p < 1e-12 and worst_tip < 1e-12 and worst_newton < 1e-12


def test_model_against_numeric(lib, points):
    q, qd = points
    out = lib.model(q, qd)
    C, st_c = lib.coriolis(q, qd)
    g, st_g = lib.gravity(q)
    assert (out["status"] == OK).all() and (st_c == OK).all() and (st_g == OK).all()
    worst = {"D": 0.0, "Cqd": 0.0, "g": 0.0, "C": 0.0}
    for i in range(N_POINTS):
        ref = ns.Spatial("delta").model(q[i], qd[i])
        for key, got in (("D", out["D"][i].reshape(3, 3)), ("Cqd", out["Cqdot"][i]), ("g", out["g"][i]),
                         ("C", C[i].reshape(3, 3))):
            worst[key] = max(worst[key], np.abs(got - ref[key]).max() / (1 + np.abs(ref[key]).max()))
        assert np.allclose(g[i], out["g"][i], atol=1e-15 * (1 + np.abs(g[i]).max()), rtol=0)
    print("\n  worst relative", {k: f"{v:.1e}" for k, v in worst.items()})
    assert max(worst.values()) < 1e-9      # issue 13 §4: 1e-9 relative


def test_loop_residual_reported(lib, points):
    q = points[0]
    qp, res, st = lib.sigma_from(q, np.zeros((len(q), 12)))
    assert (st == OK).all()
    assert res.max() <= 1e-12                 # issue 13 §4: the loop residual ≤ 1e-12 m


def test_outside_workspace_is_no_assembly(lib):
    # θ where the three spheres have no common point (numeric_spatial says so independently), and a spread
    # of random ones: every point the numeric model finds without assembly is NO_ASSEMBLY with zero outputs
    rng = np.random.default_rng(5)
    q = np.vstack([[0.86, -1.45, -2.88], rng.uniform(-np.pi, np.pi, (1000, 3))])
    none = []
    for row in q:
        try:
            ns.delta_sigma(row)
        except ns.NoAssembly as e:
            if "no assembly" in str(e):
                none.append(row)
    none = np.array(none)
    assert len(none) > 40                          # the sample does reach outside the workspace
    qp, st = lib.sigma(none)
    out = lib.model(none, np.ones_like(none))
    assert (st == NO_ASSEMBLY).all() and (out["status"] == NO_ASSEMBLY).all()
    assert not qp.any() and not out["D"].any() and not out["g"].any()


def test_mirror_takes_the_other_root(points):
    # the other sphere root is the elbow-side mirror image: P reflected in the plane of the centres
    # e_i = B_i − r_p u_i (computed here from numeric_spatial's elbows, not ccgen's)
    from codegen.pipeline import library_for
    mirror = library_for(mechanism_mod.load("delta"), options=Options(assembly="mirror"))
    q = points[0][:50]
    qp, st = mirror.sigma(q)
    assert (st == OK).all()
    _, u, _ = ns.delta_geometry()
    for i in range(len(q)):
        s = ns.delta_sigma(q[i])
        e = s["B"] - ns.DELTA["r_p"] * u
        n = np.cross(e[1] - e[0], e[2] - e[0])
        n /= np.linalg.norm(n)
        other = s["P"] - 2 * ((s["P"] - e[0]) @ n) * n
        assert np.abs(qp[i, 9:] - other).max() < 1e-12       # as above: rounding of well-conditioned formulas
        assert qp[i, 11] > 0                                  # the platform above the base
        assert np.abs(leg_fk(qp[i])[1] - platform_points(qp[i, 9:])).max() < 1e-12   # and its loops close


def test_reference_chooses_the_branch(tmp_path):
    # a file whose [assembly] reference is the mirrored assembly (platform above the base, each forearm
    # turned up by its universal joint) gets the other root by default, and mirror gives the original back
    from codegen.derive.sigma_spatial_closed import closed_qp
    from helpers import toml_of, write_toml
    up = derive(mechanism_mod.load("delta"), Options(assembly="mirror"))
    data = toml_of(mechanism_mod.BUILTIN_DIR / "delta.toml")
    data["assembly"]["reference"] = closed_qp(up.free, up.sig, [0.0, 0.0, 0.0])
    mech = mechanism_mod.load(str(write_toml(data, tmp_path / "delta_up.toml")))
    d = derive(mech)
    assert d.sig.kind == "closed" and d.sig.det_sign == up.sig.det_sign
    # by hand: |(r_p − R_b − L_a) u + z e_z| = L_f at q = 0, now with z > 0
    assert closed_qp(d.free, d.sig, [0.0, 0.0, 0.0])[11] == pytest.approx(np.sqrt(0.55 ** 2 - 0.40 ** 2), abs=1e-15)
    back = derive(mech, Options(assembly="mirror"))
    assert closed_qp(back.free, back.sig, [0.0, 0.0, 0.0])[11] == pytest.approx(-np.sqrt(0.55 ** 2 - 0.40 ** 2),
                                                                                 abs=1e-15)


def test_newton_mechanism_refuses_mirror():
    with pytest.raises(SpecError, match="mirror mode needs a closed-form sigma"):
        derive(mechanism_mod.load("stewart"), Options(assembly="mirror"))


def test_certification_refuses_a_spatial_closed_form():
    # interval certification reads the planar reduced model; for the Delta it must refuse, not crash
    from codegen.certification.gain_bounds import Model
    with pytest.raises(SpecError, match="interval certification of a spatial mechanism .dimension 3. is not implemented"):
        Model(derive(mechanism_mod.load("delta")))


def _phi_p(passive: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """∂φ/∂(passive coordinates) of the test's own loop equations, by the complex step (exact to rounding)."""
    h = 1e-30
    cols = []
    for k in range(9):
        x = passive.astype(complex)
        x[k] += 1j * h
        cols.append(np.imag(loop_residual(x, theta)) / h)
    return np.array(cols).T


def test_det_is_the_loop_jacobians(lib, points):
    # det ψ_q' = sign · det φ_p, with ψ_q' = [φ_q'; (0 I)] in q' order: the sign is that of the permutation
    # putting q' in (passive, independent) order; φ_p here from the test's FK, not from ccgen's blocks
    q = points[0][:50]
    det, st = lib.det(q)
    qp, _ = lib.sigma(q)
    assert (st == OK).all()
    order = [1, 2, 4, 5, 7, 8, 9, 10, 11, 0, 3, 6]
    sign = round(np.linalg.det(np.eye(12)[order]))
    for i in range(len(q)):
        passive = qp[i, [1, 2, 4, 5, 7, 8, 9, 10, 11]]
        want = sign * np.linalg.det(_phi_p(passive, q[i]))
        # both are determinants of the same well-scaled 9 x 9 matrix (entries below 1 m): rounding only
        assert det[i] == pytest.approx(want, rel=1e-10, abs=1e-15)


def test_accepted_sigma_closes_the_loops(lib):
    # over the whole circle the statuses are the documented ones: the closed form's assembly rule (the
    # platform and the sphere centres' normal on the reference's vertical side; spatial_closed._side_rule)
    # refuses a pose on the other assembly as WRONG_BRANCH (test_spatial_hostile checks which), and every
    # accepted q' closes the loops
    rng = np.random.default_rng(11)
    q = rng.uniform(-np.pi, np.pi, (600, 3))
    qp, st = lib.sigma(q)
    assert set(np.unique(st)) <= {OK, NO_ASSEMBLY, 3, 12}      # 3: NEAR_SINGULAR, 12: WRONG_BRANCH
    ok = st == OK
    assert ok.sum() > 200
    for i in np.flatnonzero(ok):
        _, tips = leg_fk(qp[i])
        # far from home the geometry is worse conditioned, but the FK of the returned q' is exact to rounding
        assert np.abs(tips - platform_points(qp[i, 9:])).max() < 1e-12


def test_general_universal_axes(tmp_path):
    # subproblem 2 in general: each universal's second axis tilted towards its first (a1·a2 ≠ 0) and out of
    # the plane normal to the forearm (a2·v ≠ 0); the reference (q = 0, every angle 0) still closes, since
    # the rest pose does not depend on the axes. σ, evaluated as generated, against the scipy Newton.
    import copy
    from codegen.derive.sigma_spatial_closed import closed_qp
    from helpers import write_toml
    data = copy.deepcopy(TOML)
    for jt in data["joint"]:
        if jt.get("kind") == "universal":
            a1, a2 = np.array(jt["axes"][0]), np.array(jt["axes"][1])
            tilted = a2 + 0.35 * a1 + 0.2 * np.array(jt["orientation"])[:, 0]
            jt["axes"][1] = [float(x) for x in tilted / np.linalg.norm(tilted)]
    d = derive(mechanism_mod.load(str(write_toml(data, tmp_path / "delta_tilted.toml"))))
    assert d.sig.kind == "closed"
    rng = np.random.default_rng(17)
    for th in rng.uniform(-0.4, 0.4, (25, 3)):
        got = np.array(closed_qp(d.free, d.sig, list(th)))
        # 1e-11: both solve well-conditioned equations to rounding; the tilted joints' angles grow to ~1 rad
        assert np.abs(got - newton_sigma(th, data=data)).max() < 1e-11
