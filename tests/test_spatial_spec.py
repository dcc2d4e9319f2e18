"""test_spatial_spec.py - the built-ins delta.toml and stewart.toml (codegen/mechanisms/) state issue 13 §2's facts.

The files' data, as loaded by ccgen, is checked against tests/numeric_spatial.py's DELTA and
STEWART dicts and its independent kinematics: a forward kinematics written here from the
format's documented rule (child = parent T(position) M(q) orientation T(-child_position)),
evaluated at the files' reference configurations.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from codegen.spec import mechanism as mechanism_mod
from numeric_spatial import DELTA, HOME_S, STEWART, delta_elbows, delta_geometry, delta_sigma, stewart_geometry

DATA = Path(__file__).resolve().parent / "data"
# Rounding only: every number in the files is written with 16-17 significant digits, and a chain is a few
# products of 3x3 matrices of unit size, so 1e-12 m (about 5000 ulp of 1 m) leaves room to spare.
TOL = 1e-12


def _rot(axis, q: float) -> np.ndarray:
    """Rodrigues: the rotation by q about the unit axis."""
    k = np.asarray(axis, float)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(q) * K + (1 - np.cos(q)) * K @ K


def frames(mech, qp) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World (origin, R) of every link frame at q' (the format's rule, written independently here)."""
    q = dict(zip(mech.coordinates, qp))
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    pending = list(mech.joints)
    while pending:
        for j in list(pending):
            if j.parent != "base" and j.parent not in out:
                continue
            p0, R0 = (np.zeros(3), np.eye(3)) if j.parent == "base" else out[j.parent]
            pos = p0 + R0 @ np.array(j.position)
            if j.kind == "revolute":
                M = _rot(j.axes[0], q[j.name])
            elif j.kind == "universal":
                M = _rot(j.axes[0], q[j.name + "_1"]) @ _rot(j.axes[1], q[j.name + "_2"])
            else:
                M = np.eye(3)
                pos = pos + R0 @ (q[j.name] * np.array(j.axes[0]))
            R = R0 @ M @ np.array(j.orientation)
            out[j.link] = (pos - R @ np.array(j.child_position), R)
            pending.remove(j)
    return out


def world(fr, mech, link: str, point: str) -> np.ndarray:
    p, R = fr[link]
    return p + R @ np.array(mech.link(link).point(point))


def loop_residual(mech, fr) -> float:
    return max(float(np.linalg.norm(world(fr, mech, lp.a.link, lp.a.point) - world(fr, mech, lp.b.link, lp.b.point)))
               for lp in mech.loops)


@pytest.fixture(scope="module")
def delta():
    return mechanism_mod.load("delta")


@pytest.fixture(scope="module")
def stewart():
    return mechanism_mod.load("stewart")


def test_delta_data(delta) -> None:
    assert delta.dimension == 3 and delta.name == DELTA["name"]
    assert list(delta.independent) == DELTA["coordinates"] and len(delta.independent) == DELTA["dof"]
    assert list(delta.gravity) == DELTA["gravity"]
    assert [o.name for o in delta.outputs] == DELTA["outputs"]
    A, u, t = delta_geometry()
    for i in range(3):
        arm, fore = delta.link(f"arm{i + 1}"), delta.link(f"forearm{i + 1}")
        assert (arm.mass, arm.length, arm.rod) == (DELTA["m_a"], DELTA["L_a"], True)
        assert (fore.mass, fore.length, fore.rod) == (DELTA["m_f"], DELTA["L_f"], True)
        j = delta.joint_of(arm.name)
        assert j.actuated and j.motor_inertia == DELTA["J_m"] and j.kind == "revolute"
        np.testing.assert_allclose(j.position, A[i], atol=1e-16)
        np.testing.assert_allclose(j.axes[0], t[i], atol=1e-16)          # the motor axis t_i
        c = delta.link("platform").point(f"c{i + 1}")
        np.testing.assert_allclose(c, DELTA["r_p"] * u[i], atol=1e-16)    # C_i - P = r_p u_i
    plat = delta.link("platform")
    assert plat.mass == DELTA["m_p"] and np.all(np.array(plat.inertia) == 0) and plat.com == (0.0, 0.0, 0.0)
    massless = [lk.mass for lk in delta.links if lk.name.startswith("frame_")]
    assert massless == [0.0, 0.0]
    total = sum(lk.mass for lk in delta.links)
    assert total == pytest.approx(3 * DELTA["m_a"] + 3 * DELTA["m_f"] + DELTA["m_p"], rel=1e-15)


def test_delta_home_and_arms(delta) -> None:
    """At the reference (q = 0) the platform is at the issue's P, the loops close; the arms follow B_i(θ)."""
    ref = delta.assembly.reference
    fr = frames(delta, ref)
    P = fr["platform"][0]
    np.testing.assert_allclose(P, DELTA["home_platform"], atol=1e-6)       # the issue states P to 1e-6 m
    np.testing.assert_allclose(P, delta_sigma([0.0, 0.0, 0.0])["P"], atol=TOL)
    assert P[2] < 0                                                         # below the base
    assert loop_residual(delta, fr) < TOL
    for i in range(3):                                                      # forearm i runs from B_i to C_i
        np.testing.assert_allclose(world(fr, delta, f"forearm{i + 1}", "joint"), delta_elbows([0, 0, 0])[i], atol=TOL)
    rng = np.random.default_rng(13)
    for _ in range(20):
        th = rng.uniform(-0.5, 0.5, 3)
        s = delta_sigma(th)
        qp = dict(zip(delta.coordinates, ref))
        qp.update(theta1=th[0], theta2=th[1], theta3=th[2], x=s["P"][0], y=s["P"][1], z=s["P"][2])
        fr = frames(delta, [qp[c] for c in delta.coordinates])
        for i in range(3):
            np.testing.assert_allclose(world(fr, delta, f"arm{i + 1}", "tip"), s["B"][i], atol=TOL)
            np.testing.assert_allclose(world(fr, delta, "platform", f"c{i + 1}"), s["C"][i], atol=TOL)


def test_stewart_data_and_home(stewart) -> None:
    assert stewart.dimension == 3 and stewart.name == STEWART["name"]
    assert list(stewart.independent) == STEWART["coordinates"] and len(stewart.independent) == STEWART["dof"]
    assert list(stewart.gravity) == STEWART["gravity"]
    assert [o.name for o in stewart.outputs] == STEWART["outputs"]
    plat = stewart.link("platform")
    assert plat.mass == STEWART["platform_mass"] and list(plat.com) == STEWART["platform_com"]
    np.testing.assert_array_equal(plat.inertia, np.diag(STEWART["platform_inertia"]))
    b, a = stewart_geometry()
    fr = frames(stewart, stewart.assembly.reference)
    assert loop_residual(stewart, fr) < TOL
    np.testing.assert_allclose(fr["platform"][0], STEWART["home_position"], atol=TOL)
    np.testing.assert_allclose(fr["platform"][1], np.eye(3), atol=TOL)
    for i in range(6):
        cyl, pis = stewart.link(f"cylinder{i + 1}"), stewart.link(f"piston{i + 1}")
        assert (cyl.mass, cyl.length, cyl.rod) == (STEWART["cylinder_mass"], STEWART["cylinder_length"], True)
        assert (pis.mass, pis.length, pis.rod) == (STEWART["piston_mass"], STEWART["piston_length"], True)
        np.testing.assert_allclose(stewart.joint_of(cyl.name).position, b[i], atol=1e-16)
        np.testing.assert_allclose(plat.point(f"a{i + 1}"), a[i], atol=1e-16)
        assert stewart.joint_of(cyl.name).kind == "universal" and stewart.joint_of(pis.name).kind == "prismatic"
        Wi = world(fr, stewart, "platform", f"a{i + 1}")
        n = (Wi - b[i]) / np.linalg.norm(Wi - b[i])
        np.testing.assert_allclose(world(fr, stewart, cyl.name, "joint"), b[i], atol=TOL)
        np.testing.assert_allclose(world(fr, stewart, cyl.name, "tip"), b[i] + 0.5 * n, atol=TOL)
        np.testing.assert_allclose(world(fr, stewart, pis.name, "joint"), Wi - 0.5 * n, atol=TOL)
        np.testing.assert_allclose(world(fr, stewart, pis.name, "tip"), Wi, atol=TOL)
    s_ref = [stewart.assembly.reference[stewart.coordinates.index(f"s{i + 1}")] for i in range(6)]
    np.testing.assert_allclose(s_ref, HOME_S, atol=TOL)


# Digests of the built-ins and the planar test files, recorded before the spatial format existed
# (commit 0583e88): the spatial extension must not change how a planar file loads.
PLANAR_DIGESTS = {
    "fourbar": "b025dd00a2be4e3e", "rpdr": "41813d9b6531a1c7", "rrr3": "af306ea4590df228",
    "slidercrank": "a23b8b9b70169e52", "biglide.toml": "dbc562b81c5eab0f", "mylink.toml": "4c5a514ce73be683",
    "mylinkout.toml": "4f825f379603179b", "rrr3out.toml": "fdb4d48da2597883",
}


@pytest.mark.parametrize("name", sorted(PLANAR_DIGESTS))
def test_planar_digests_unchanged(name: str) -> None:
    mech = mechanism_mod.load(str(DATA / name) if name.endswith(".toml") else name)
    assert mech.dimension == 2
    assert mechanism_mod.digest(mech) == PLANAR_DIGESTS[name]
