"""test_mjcf_projected.py - the issue-23 reference (tests/mjcf_projected.py) checked by routes that do not share its
formulas: the older anchor-based reference, finite differences of its own D and of MuJoCo's potential energy,
springs and dampers added up by hand from the model's arrays, and one mechanism read from two files."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
import pytest

from mjcf_projected import (CLOSE_TOL, SV_FLOOR, MujocoProjected, continuation_points, euler_zyx_chart,
                            fixed_base_model, within_range)
from mjcf_reference import MujocoReduced

DATA = Path(__file__).parent / "data"
MEN = DATA / "menagerie"
ID = np.array([1.0, 0.0, 0.0, 0.0])
LEG = ["left-hip-roll", "left-hip-yaw", "left-hip-pitch", "left-knee", "left-foot", "left-achilles-rod[2]",
       "left-shin", "left-heel-spring"]
CASSIE = LEG[:5] + [n.replace("left", "right") for n in LEG[:5]] + ["left-achilles-rod[2]",
         "right-achilles-rod[2]", "left-shin", "left-heel-spring", "right-shin", "right-heel-spring"]
LEG_CHART = {"left-achilles-rod": euler_zyx_chart(ID)}
BOTH_CHARTS = {"left-achilles-rod": euler_zyx_chart(ID), "right-achilles-rod": euler_zyx_chart(ID)}

# file, independent coordinates, keyframe, fix_base, charts. The grippers' joint equalities make joint1 (the
# right driver in the Robotiq files, the left in the xArm's) follow the other driver; either driver can be named.
CASES = {
    "v4": ("robotiq_2f85_v4/2f85.xml", ["left_driver_joint"], None, False, None),
    "v4_finger": ("robotiq_2f85_v4/left_finger.xml", ["left_driver_joint"], None, False, None),
    "xarm": ("ufactory_xarm7/hand.xml", ["right_driver_joint"], None, False, None),
    "xarm_finger": ("ufactory_xarm7/left_finger.xml", ["left_driver_joint"], None, False, None),
    "2f85": ("robotiq_2f85/2f85.xml", ["left_driver_joint", "left_spring_link_joint", "right_spring_link_joint"],
             None, False, None),
    "2f85_finger": ("robotiq_2f85/right_finger.xml", ["right_driver_joint", "right_spring_link_joint"],
                    None, False, None),
    "cassie_foot": ("agility_cassie/left_foot.xml", ["left-foot"], "home", False, None),
    "cassie_leg": ("agility_cassie/left_leg.xml", LEG, "home", False, LEG_CHART),
    "cassie": ("agility_cassie/cassie.xml", CASSIE, "home", True, BOTH_CHARTS),
}


def _ref(case: str) -> MujocoProjected:
    f, ind, key, fix, charts = CASES[case]
    return MujocoProjected(MEN / f, ind, keyframe=key, fix_base=fix, charts=charts)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


# ---------------------------------------------------------------- the older reference, on its own files
@pytest.mark.parametrize("xml, key", [("mjcf_fourbar.xml", "elbow_down"), ("mjcf_delta.xml", None)])
def test_agrees_with_mjcf_reference(xml: str, key: str | None) -> None:
    old = MujocoReduced(DATA / xml)
    act = [mujoco.mj_id2name(old.m, mujoco.mjtObj.mjOBJ_JOINT, int(old.m.dof_jntid[k])) for k in old.act]
    ref = MujocoProjected(DATA / xml, act, keyframe=key)
    rng = np.random.default_rng(1)
    for x in continuation_points(ref, n=6, seed=2):
        assert old.residual(x) < CLOSE_TOL
        old.d.qpos[:] = x
        mujoco.mj_forward(old.m, old.d)
        # efc_J's connect rows are mj_jac at the two anchors, the old reference's rows: equal bit for bit
        assert np.array_equal(ref.rows(x)[0], old._E())
        qd = rng.uniform(-2, 2, len(act))
        D, C, g = old.reduced(x, qd)
        P = ref.projected(x, qd)
        # the same double-precision sums in another order: measured <= 5e-15 of each quantity's largest entry
        for new, want in ((P.D, D), (P.Cqd, C), (P.g, g)):
            assert _rel(new, want) < 1e-13


# ---------------------------------------------------------------- the rows and their rates
@pytest.mark.parametrize("case", list(CASES))
def test_rates_are_the_rows_derivative(case: str) -> None:
    _check_rates(_ref(case))


def test_poly_rates_are_the_rows_derivative(poly: MujocoProjected) -> None:
    _check_rates(poly)


def _check_rates(ref: MujocoProjected) -> None:
    """Ė v (jacDot for connects, −P″ẋ² for joint equalities) is d/dt E(q + t v) v, by a 5-point difference."""
    rng = np.random.default_rng(3)
    qpos = ref.qpos(continuation_points(ref, n=1, seed=4)[0])
    v = rng.uniform(-1, 1, ref.m.nv)
    h = 1e-3   # rad per unit rate: 5-point truncation ~h⁴ = 1e-12, rounding ~1e-16/h = 1e-13

    def E_at(t: float) -> np.ndarray:
        q = qpos.copy()
        mujoco.mj_integratePos(ref.m, q, v, t)
        return ref.rows(q)[0]
    Edot = (E_at(-2 * h) - 8 * E_at(-h) + 8 * E_at(h) - E_at(2 * h)) / (12 * h)
    want = Edot @ v
    got = ref.rates(qpos, v)
    # scale: |E| |v|² ~ the largest term; the difference's error above is ~1e-12 of it
    assert np.max(np.abs(got - want)) < 1e-9 * max(np.max(np.abs(ref.rows(qpos)[0])), 1.0) * np.max(v * v)


def test_no_other_rows_and_joint_equality_row() -> None:
    """The v4 gripper's 7 rows are its two connects and its joint equality, whose row is [1, −P′] on the drivers."""
    ref = _ref("v4")
    x = continuation_points(ref, n=1, seed=5)[0]
    E, phi = ref.rows(x)
    assert E.shape == (7, 6) and ref.d.nefc == 7          # contacts, limits, dof friction disabled in the copy
    r, l = (int(ref.m.joint(n).dofadr[0]) for n in ("right_driver_joint", "left_driver_joint"))
    row = np.zeros(6)
    row[r], row[l] = 1.0, -1.0                            # polycoef "0 1 0 0 0": P′ = 1
    assert np.array_equal(E[6], row)
    m = ref.m
    # y − y0 = x − x0 (offsets from qpos0) holds at every closed point to the closure tolerance
    for x in continuation_points(ref, n=10, seed=6):
        assert abs((x[r] - m.qpos0[r]) - (x[l] - m.qpos0[l])) < CLOSE_TOL


# ---------------------------------------------------------------- physics identities
def _closed(ref: MujocoProjected, x: np.ndarray, k: int, h: float) -> np.ndarray:
    qi = ref.q_indep(x)
    qi[k] += h
    y, res = ref.qpos_of(qi, guess=x)
    assert res < CLOSE_TOL
    return y


def _d5(f: Callable[[np.ndarray], np.ndarray], ref: MujocoProjected, x: np.ndarray, k: int, h: float) -> np.ndarray:
    """∂f/∂q_k along the closed manifold, 5 points."""
    v = [f(_closed(ref, x, k, s * h)) for s in (-2, -1, 1, 2)]
    out: np.ndarray = (v[0] - 8 * v[1] + 8 * v[2] - v[3]) / (12 * h)
    return out


def _potential(ref: MujocoProjected, x: np.ndarray) -> np.ndarray:
    """V = −Σ m_b gravity·xipos_b, from MuJoCo's body centres of mass."""
    ref.rows(ref.qpos(x))
    return np.array([-float(ref.m.body_mass @ (ref.d.xipos @ ref.m.opt.gravity))])


def _passive_by_hand(ref: MujocoProjected, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """−k(q − springref) − d q̇ per joint, from the model arrays (no ball spring and no tendon spring here)."""
    m, qpos = ref.m, ref.qpos(x)
    assert not np.any(m.tendon_stiffness) and not np.any(m.tendon_damping)
    Q: np.ndarray = -m.dof_damping * v
    for j in range(m.njnt):
        if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_BALL):
            assert m.jnt_stiffness[j] == 0
            continue
        a, k = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        Q[k] -= m.jnt_stiffness[j] * (qpos[a] - m.qpos_spring[a])
    return Q


# 5-point differences with h = 1e-3 rad: truncation ~h⁴ = 1e-12 of the quantity, rounding ~1e-16/h = 1e-13 of
# it (D is exact to rounding at the closed neighbours). Measured worst over the files: C q̇ 9e-12 of |D| q̇²,
# g 1.6e-10 of |g| (Cassie's foot); 1e-8 leaves a margin and still fails on any dropped or mis-signed term.
H, FD_RTOL = 1e-3, 1e-8


def _check_identities(ref: MujocoProjected, npts: int = 20) -> None:
    rng = np.random.default_rng(7)
    pts = continuation_points(ref, n=npts, seed=8)
    n = len(ref.ind)
    for x in pts:
        # the continuation's points are closed, within range and regular
        assert np.max(np.abs(ref.rows(ref.qpos(x))[1])) < CLOSE_TOL
        assert within_range(ref, x) and ref.sigma_ratio(x) >= SV_FLOOR
        qd = rng.uniform(-1, 1, n)
        P = ref.projected(x, qd)
        E = ref.rows(P.qpos)[0]
        # E N = 0 to rounding (measured <= 7e-15 of |E| |N|)
        assert np.max(np.abs(E @ P.N)) < 1e-12 * np.max(np.abs(E)) * max(1.0, np.max(np.abs(P.N)))
        assert _rel(P.D, P.D.T) < 1e-14 and np.linalg.eigvalsh(P.D)[0] > 0      # NᵀMN: symmetric to rounding
        # passive: MuJoCo's qfrc_passive against the hand sum, projected by the same N (measured <= 5e-19 rel.)
        Q = _passive_by_hand(ref, x, P.N @ qd)
        assert np.max(np.abs(P.passive - P.N.T @ Q)) < 1e-13 * max(1e-3, np.max(np.abs(Q))) * np.max(np.abs(P.N))
    for x in pts[::7]:      # the difference routes at 3 points (each costs 4n closures and projections)
        qd = rng.uniform(-1, 1, n)
        P = ref.projected(x, qd)
        dD = [_d5(lambda y: ref.projected(y, np.zeros(n)).D, ref, x, k, H) for k in range(n)]
        # Christoffel: C q̇ = Ḋ q̇ − ½ ∂/∂q (q̇ᵀ D q̇)
        C = sum(dD[k] * qd[k] for k in range(n)) @ qd - 0.5 * np.array([qd @ dD[k] @ qd for k in range(n)])
        assert np.max(np.abs(P.Cqd - C)) < FD_RTOL * np.max(np.abs(P.D)) * np.max(qd * qd)
        g = np.array([_d5(lambda y: _potential(ref, y), ref, x, k, H)[0] for k in range(n)])
        assert np.max(np.abs(P.g - g)) < FD_RTOL * float(np.max(np.abs(g)))


@pytest.mark.parametrize("case", list(CASES))
def test_physics_identities(case: str) -> None:
    _check_identities(_ref(case))


# A joint equality with a full polynomial and offsets (qpos0 = ref ≠ 0, a constant term), and one on a slide: the
# Menagerie couplings are all "0 1 0 0 0", whose rate term −P″ẋ² is zero.
POLY = """<mujoco model="poly">
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="a">
      <joint name="ja" axis="0 1 0" ref="0.2" stiffness="0.3" springref="0.1" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.01" mass="0.2"/>
      <body name="a2" pos="0.3 0 0">
        <joint name="jc" axis="0 1 0" damping="0.02"/>
        <geom type="capsule" fromto="0 0 0 0.2 0 0.05" size="0.01" mass="0.1"/>
      </body>
    </body>
    <body name="b" pos="0.5 0 0">
      <joint name="jb" axis="0 1 0" ref="-0.1"/>
      <geom type="capsule" fromto="0 0 0 0.25 0 0.1" size="0.01" mass="0.15"/>
      <body name="b2" pos="0.25 0 0.1">
        <joint name="jd" type="slide" axis="1 0 0" stiffness="20"/>
        <geom type="box" size="0.02 0.02 0.02" mass="0.05"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="jb" joint2="ja" polycoef="0.05 0.8 0.6 -0.4 0.3"/>
    <joint joint1="jd" joint2="jc" polycoef="0 0.1 0.2 0 0"/>
  </equality>
  <actuator><motor joint="ja" gear="2"/></actuator>
</mujoco>
"""


@pytest.fixture(scope="module")
def poly(tmp_path_factory: pytest.TempPathFactory) -> MujocoProjected:
    path = tmp_path_factory.mktemp("poly") / "poly.xml"
    path.write_text(POLY)
    return MujocoProjected(path, ["ja", "jc"])


def test_polynomial_joint_equality(poly: MujocoProjected) -> None:
    m = poly.m
    c = np.array([0.05, 0.8, 0.6, -0.4, 0.3])
    for x in continuation_points(poly, n=10, seed=15):
        t = x[0] - m.qpos0[0]                      # ja's offset from its qpos0 (= its ref, 0.2)
        assert abs((x[2] - m.qpos0[2]) - c @ t ** np.arange(5)) < CLOSE_TOL
        # N's dependent row is P′(t), MuJoCo's own row: d(jb)/d(ja)
        assert abs(poly.N(x)[2, 0] - c[1:] @ (np.arange(1, 5) * t ** np.arange(4))) < 1e-14
    x = continuation_points(poly, n=1, seed=16)[0]
    v = np.array([0.7, -1.3, 0.0, 0.0])
    tc = x[1] - m.qpos0[1]
    want = np.array([-(2 * 0.6 - 6 * 0.4 * (x[0] - m.qpos0[0]) + 12 * 0.3 * (x[0] - m.qpos0[0]) ** 2) * 0.49,
                     -(2 * 0.2 + 0 * tc) * 1.69])
    assert np.max(np.abs(poly.rates(poly.qpos(x), v) - want)) < 1e-15    # −P″(t) ẋ², two rows, by hand
    _check_identities(poly)


# ---------------------------------------------------------------- actuators
@pytest.mark.parametrize("case", ["v4", "xarm", "2f85", "2f85_finger", "cassie_foot", "cassie_leg"])
def test_actuation_map_and_force_law(case: str) -> None:
    """B = Nᵀ bᵀ, b built by hand from the transmissions (joint gear, or gear × the fixed tendon's coefficients);
    the force law gain·ctrl + b0 + b1 L + b2 L̇, clamped, from the actuator arrays."""
    ref = _ref(case)
    m = ref.m
    b = np.zeros((m.nu, m.nv))
    for a in range(m.nu):
        gear, tr = m.actuator_gear[a, 0], int(m.actuator_trnid[a, 0])
        if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT):
            b[a, m.jnt_dofadr[tr]] = gear
        else:
            assert int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_TENDON)
            for w in range(m.tendon_adr[tr], m.tendon_adr[tr] + m.tendon_num[tr]):
                b[a, m.jnt_dofadr[m.wrap_objid[w]]] += gear * m.wrap_prm[w]
    rng = np.random.default_rng(9)
    for x in continuation_points(ref, n=3, seed=10):
        qd = rng.uniform(-1, 1, len(ref.ind))
        P = ref.projected(x, qd)
        assert np.max(np.abs(P.B - P.N.T @ b.T)) < 1e-14 * max(1.0, np.max(np.abs(b)))   # products of exact gears
        ctrl = rng.uniform(m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
        L, Ld = b @ (ref.qpos(x) if not ref.charts else x), b @ (P.N @ qd)
        f = m.actuator_gainprm[:, 0] * ctrl + m.actuator_biasprm[:, 0] + m.actuator_biasprm[:, 1] * L \
            + m.actuator_biasprm[:, 2] * Ld
        f = np.where(m.actuator_forcelimited, np.clip(f, m.actuator_forcerange[:, 0], m.actuator_forcerange[:, 1]), f)
        assert np.max(np.abs(ref.actuator_force(x, qd, ctrl) - f)) < 1e-12 * max(1.0, np.max(np.abs(f)))


# ---------------------------------------------------------------- one mechanism read from two files
def test_2f85_finger_cut_is_the_whole_grippers_block() -> None:
    """With the base fixed the fingers are coupled only through the driver equality: the whole 2F-85's
    right-spring row and column are the right-finger cut's, the left spring does not see the right one."""
    whole, cut = _ref("2f85"), _ref("2f85_finger")
    rng = np.random.default_rng(11)
    for x in continuation_points(whole, n=5, seed=12):
        y = cut.x_ref.copy()
        for k in range(cut.m.njnt):
            name = cut.m.joint(k).name
            y[cut.m.jnt_qposadr[k]] = x[whole.m.joint(name).qposadr[0]]
        qd = rng.uniform(-1, 1, 3)
        W, C = whole.projected(x, qd), cut.projected(y, qd[[0, 2]])
        # the same bodies, the same sums in another order: rounding of the terms summed (D: ~D; g: the largest
        # unprojected gravity torque, which the small g cancels; C q̇ ~ D q̇²; passive ~ k |q − springref|)
        cut.rows(cut.qpos(y))
        gscale = np.max(np.abs(cut.d.qfrc_bias))
        assert abs(W.D[2, 2] - C.D[1, 1]) < 1e-14 * C.D[1, 1] and abs(W.D[1, 2]) < 1e-14 * C.D[1, 1]
        assert abs(W.g[2] - C.g[1]) < 1e-14 * gscale
        assert abs(W.Cqd[2] - C.Cqd[1]) < 1e-14 * np.max(np.abs(C.D))
        assert abs(W.passive[2] - C.passive[1]) < 1e-14 * max(np.max(np.abs(C.passive)), 1e-3)


def test_cassie_leg_cut_is_the_fixed_base_cassies_block() -> None:
    """The fixed-base Cassie's left-leg block equals left_leg.xml's (its pelvis 1.1 m high against home's 1.006 m:
    a uniform-gravity potential's constant, which changes no derivative)."""
    whole, leg = _ref("cassie"), _ref("cassie_leg")
    idx = [CASSIE.index(n) for n in LEG]
    others = [k for k in range(len(CASSIE)) if k not in idx]
    rng = np.random.default_rng(13)
    for y in continuation_points(leg, n=4, seed=14):
        x = whole.x_ref.copy()
        for k, name in enumerate(leg.names):
            x[whole.names.index(name)] = y[k]
        x, res = whole.close(x)
        assert res < CLOSE_TOL
        qd = np.zeros(len(CASSIE))
        qd[idx] = rng.uniform(-1, 1, len(LEG))
        W, L = whole.projected(x, qd), leg.projected(y, qd[idx])
        # both sides sum the same products (ordering differs): 1e-12 of each block's largest entry
        assert _rel(W.D[np.ix_(idx, idx)], L.D) < 1e-12 and np.max(np.abs(W.D[np.ix_(idx, others)])) < 1e-15
        for a, b in ((W.g[idx], L.g), (W.Cqd[idx], L.Cqd), (W.passive[idx], L.passive)):
            assert _rel(a, b) < 1e-12
        assert _rel(W.B[np.ix_(idx, range(5))], L.B) < 1e-12


# ---------------------------------------------------------------- fix_base, charts and refusals
def test_fix_base_cassie() -> None:
    m = fixed_base_model(MEN / "agility_cassie/cassie.xml", "home")
    m0 = mujoco.MjModel.from_xml_path(str(MEN / "agility_cassie/cassie.xml"))
    assert (m.nq, m.nv, m.njnt, m.neq, m.nu) == (m0.nq - 7, m0.nv - 6, m0.njnt - 1, 4, 10) == (28, 26, 22, 4, 10)
    assert np.array_equal(m.key_qpos[0], m0.key_qpos[0][7:])
    d, d0 = mujoco.MjData(m), mujoco.MjData(m0)
    d.qpos[:], d0.qpos[:] = m.key_qpos[0], m0.key_qpos[0]
    mujoco.mj_kinematics(m, d)
    mujoco.mj_kinematics(m0, d0)
    # the pelvis welded where the free joint held it: every body pose the same, exactly
    assert np.array_equal(d.xpos, d0.xpos) and np.array_equal(d.xquat, d0.xquat)
    plain = MujocoProjected(MEN / "agility_cassie/cassie.xml", CASSIE[:10], keyframe="home", fix_base=True)
    x, res = plain.close(plain.qpos_ref)           # closes without a chart (the balls move by mj_integratePos)
    assert res < CLOSE_TOL and np.max(np.abs(x - plain.qpos_ref)) < 0.05   # home is open by 1.5 mm
    with pytest.raises(NotImplementedError, match="left-achilles-rod.*chart"):
        plain.projected(x, np.zeros(10))
    with pytest.raises(NotImplementedError, match="fix_base"):
        MujocoProjected(MEN / "agility_cassie/cassie.xml", CASSIE[:10])
    whole = _ref("cassie")
    assert whole.nx == 26 and len(whole.ind) == 16 and whole.sigma_ratio(whole.close(whole.x_ref)[0]) > SV_FLOOR


def test_chart_rate_map() -> None:
    """euler_zyx_chart's W is the local angular velocity of its quaternion: ω = 2 (q* q̇) by differences."""
    f = euler_zyx_chart(np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2]))
    c, cd, h = np.array([0.3, -0.5, 1.1]), np.array([0.7, -0.2, 0.4]), 1e-4
    w = np.zeros(3)
    mujoco.mju_subQuat(w, f(c + h * cd)[0], f(c - h * cd)[0])
    # central difference of a rotation: error ~h² |ω|³ = 1e-8
    assert np.max(np.abs(w / (2 * h) - f(c)[1] @ cd)) < 1e-7
    ref = _ref("cassie_leg")
    want = ref.qpos_ref.copy()
    want[3:7] /= np.linalg.norm(want[3:7])      # the key's quaternion, published to 6 digits, is not unit
    assert np.max(np.abs(ref.qpos(ref.x_ref) - want)) < 1e-15   # the chart's Newton inverse, to rounding


def test_refusals() -> None:
    f = DATA / "mjcf_fourbar.xml"
    with pytest.raises(ValueError, match="no joint 'nope'"):
        MujocoProjected(f, ["nope"])
    with pytest.raises(ValueError, match="not independent"):
        MujocoProjected(f, ["crank_angle", "coupler_angle", "rocker_angle"], keyframe="elbow_down").N(
            np.array([0.0, -1.896, -3.791]))
    with pytest.raises(ValueError, match="free direction"):
        MujocoProjected(MEN / CASES["2f85"][0], ["left_driver_joint"]).N(np.zeros(8))
    with pytest.raises(NotImplementedError, match="ball joint 'left-achilles-rod'"):
        plain = MujocoProjected(MEN / "agility_cassie/left_leg.xml", LEG[:5], keyframe="home")
        plain.N(plain.qpos_ref)


def test_singular_reference_is_refused() -> None:
    """Cassie's foot at qpos0: crank and plantar rod collinear (the data README: passive singular value 0)."""
    ref = MujocoProjected(MEN / "agility_cassie/left_foot.xml", ["left-foot"])
    assert ref.sigma_ratio(ref.qpos_ref) < 1e-12
    with pytest.raises(ValueError, match="singular"):
        continuation_points(ref, n=1)
    with pytest.raises(ValueError, match="free direction.*left-"):
        ref.N(ref.qpos_ref)
    with pytest.raises(ValueError, match="named twice"):
        MujocoProjected(MEN / "agility_cassie/left_foot.xml", ["left-foot", "left-foot"])
