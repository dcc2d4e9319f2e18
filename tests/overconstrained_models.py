"""overconstrained_models.py - hand-written MJCF of overconstrained loops for tests/test_overconstrained.py: a Bennett
linkage and a four-bar, each on a tilted turntable, their closed reference solved here by numpy (not by ccgen).

Bennett (Bennett 1903): four revolutes, each link i from joint i to joint i+1 the Denavit-Hartenberg transform
Rz(theta_i) Tx(a_i) Rx(alpha_i) with no offsets, and Bennett's conditions a1 = a3, a2 = a4, alpha1 = alpha3,
alpha2 = alpha4, a1/sin(alpha1) = a2/sin(alpha2): the loop moves with one degree of freedom though a 4R spatial
loop is generically rigid. Its ground link is a turntable body (hinge `turn` about a tilted axis), so that the
loop's frame moves; joint 4 is cut, closed by two connects at two points of its axis (6 rows, rank 2 on the
Bennett's three joints). The body frames are the DH frames at a closed configuration, so qpos0 = 0 closes.

The four-bar: a crank-rocker in its turntable's x-y plane (hinges about the turntable's z), the rocker's tip joined
to a ground point by one connect: 3 rows, rank 2 everywhere (the out-of-plane row vanishes in the turntable's axes,
not in the world's, which turn with `turn`).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

TURN_AXIS = (0.3, -0.2, 1.0)      # the turntable's hinge (world), tilted: no world axis is special
A, ALPHA, BETA = 0.2, np.pi / 3, np.pi / 4
B = A * np.sin(BETA) / np.sin(ALPHA)           # Bennett's condition a1/sin(alpha1) = a2/sin(alpha2)
LENGTHS, TWISTS = (A, B, A, B), (ALPHA, BETA, ALPHA, BETA)
THETA1 = 1.0                                   # rad: the reference's first Bennett angle
AXIS_OFFSET = 0.1                              # m: the second connect's distance along joint 4's axis


def rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _dh_loop(theta) -> np.ndarray:
    """The 4x4 product of the four links' transforms (the identity when the loop closes)."""
    M = np.eye(4)
    for t, a, al in zip(theta, LENGTHS, TWISTS):
        L = np.eye(4)
        L[:3, :3] = rz(t) @ rx(al)
        L[:3, 3] = rz(t) @ np.array([a, 0.0, 0.0])
        M = M @ L
    return M


def bennett_reference() -> np.ndarray:
    """theta_1..4 closing the loop with theta_1 = THETA1 (least squares from a fixed guess, to rounding)."""
    sol = least_squares(lambda x: (_dh_loop([THETA1, *x]) - np.eye(4))[:3].ravel(), [3.3, -1.0, -3.3],
                        xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.max(np.abs(sol.fun)) < 1e-14, sol.fun
    return np.array([THETA1, *sol.x])


def _quat(R: np.ndarray) -> str:
    import mujoco
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.ravel())
    return " ".join(repr(float(x)) for x in q)


def _vec(v) -> str:
    return " ".join(repr(float(x)) for x in v)


def _box(half: tuple[float, float, float], mass: float) -> str:
    x, y, z = half
    return (f'<inertial pos="{_vec((x, 0, 0))}" mass="{mass}" '
            f'diaginertia="{_vec((mass * (y * y + z * z) / 3, mass * (x * x + z * z) / 3, mass * (x * x + y * y) / 3))}"/>')


def _turntable() -> str:
    axis = np.array(TURN_AXIS) / np.linalg.norm(TURN_AXIS)
    return (f'<body name="table" pos="0 0 0.5">\n      <joint name="turn" axis="{_vec(axis)}"/>\n'
            '      <inertial pos="0.01 0.02 0" mass="2.0" diaginertia="0.02 0.03 0.04"/>')


def bennett_xml() -> str:
    th = bennett_reference()
    a1, a2, a3 = LENGTHS[:3]
    al1, al2, al3 = TWISTS[:3]
    axis4 = rx(al3) @ np.array([0.0, 0.0, 1.0])
    p4 = np.array([a3, 0.0, 0.0])
    return f"""<mujoco model="bennett">
  <option gravity="0 0 -9.81"/>
  <worldbody>
    {_turntable()}
      <body name="l2" quat="{_quat(rz(th[0]))}">
        <joint name="j1" axis="0 0 1"/>
        {_box((a1 / 2, 0.01, 0.01), 0.3)}
        <body name="l3" pos="{_vec((a1, 0, 0))}" quat="{_quat(rx(al1) @ rz(th[1]))}">
          <joint name="j2" axis="0 0 1"/>
          {_box((a2 / 2, 0.01, 0.01), 0.25)}
          <body name="l4" pos="{_vec((a2, 0, 0))}" quat="{_quat(rx(al2) @ rz(th[2]))}">
            <joint name="j3" axis="0 0 1"/>
            {_box((a3 / 2, 0.01, 0.01), 0.3)}
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="axis_a" body1="l4" body2="table" anchor="{_vec(p4)}"/>
    <connect name="axis_b" body1="l4" body2="table" anchor="{_vec(p4 + AXIS_OFFSET * axis4)}"/>
  </equality>
  <actuator>
    <motor joint="turn"/>
    <motor joint="j1"/>
  </actuator>
</mujoco>
"""


# the four-bar (m): ground pivots at the turntable's origin and at (GROUND, 0, 0); crank, coupler, rocker
GROUND, CRANK, COUPLER, ROCKER = 0.3, 0.1, 0.35, 0.25
CRANK0 = 1.2       # rad: the reference's crank angle


def fourbar_reference() -> np.ndarray:
    """(crank, coupler, rocker) relative angles closing the planar loop at crank = CRANK0 (elbow up)."""
    def tip(x):
        a, b, c = CRANK0, CRANK0 + x[0], CRANK0 + x[0] + x[1]
        p = CRANK * np.array([np.cos(a), np.sin(a)]) + COUPLER * np.array([np.cos(b), np.sin(b)])
        return p + ROCKER * np.array([np.cos(c), np.sin(c)]) - np.array([GROUND, 0.0])
    sol = least_squares(tip, [-1.0, -1.5], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    assert np.max(np.abs(sol.fun)) < 1e-14, sol.fun
    return np.array([CRANK0, *sol.x])


def fourbar_xml() -> str:
    th = fourbar_reference()
    return f"""<mujoco model="table_fourbar">
  <option gravity="0 0 -9.81"/>
  <worldbody>
    {_turntable()}
      <body name="crank_link" quat="{_quat(rz(th[0]))}">
        <joint name="crank" axis="0 0 1"/>
        {_box((CRANK / 2, 0.01, 0.01), 0.2)}
        <body name="coupler_link" pos="{_vec((CRANK, 0, 0))}" quat="{_quat(rz(th[1]))}">
          <joint name="coupler" axis="0 0 1"/>
          {_box((COUPLER / 2, 0.01, 0.01), 0.3)}
          <body name="rocker_link" pos="{_vec((COUPLER, 0, 0))}" quat="{_quat(rz(th[2]))}">
            <joint name="rocker" axis="0 0 1"/>
            {_box((ROCKER / 2, 0.01, 0.01), 0.25)}
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <connect name="close" body1="rocker_link" body2="table" anchor="{_vec((ROCKER, 0, 0))}"/>
  </equality>
  <actuator>
    <motor joint="turn"/>
    <motor joint="crank"/>
  </actuator>
</mujoco>
"""
