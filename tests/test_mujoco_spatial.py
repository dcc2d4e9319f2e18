"""MuJoCo peer of `delta` and `stewart` (bench/mujoco_spatial.py) against the numpy model: soft agreement, rigid limit, loop closure.

The expected values are the numpy model's (tests/numeric_spatial.py), an independent route. MuJoCo's
`connect` equalities are soft: its constraint force is regularised by ε = (1 − d)/d of the
constraint-space inertia (d the impedance, at most 0.9999), so one MuJoCo q̈ is only ~ε-accurate.
The regularised q̈ is smooth in ε, so extrapolating three impedances to ε = 0 removes that error
and leaves what would be a modelling mistake in the MJCF (a wrong inertia, frame, or sign).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import mujoco  # noqa: F401  (a core dependency: a missing MuJoCo is a broken install, not a skip)

import numeric_spatial as ns  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import mujoco_spatial as ms  # noqa: E402

NAMES = ["delta", "stewart"]
N_POINTS = 50   # issue 13 helper brief: MuJoCo against the numpy model at 50 points


def _points(m, n=N_POINTS, seed=13):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q, qd = m.random_q(rng), rng.normal(size=m.n)
        out.append((q, qd, rng.normal(size=m.n) * (1.0 if m.n == 3 else 50.0)))
    return out


@pytest.mark.parametrize("name", NAMES)
def test_assembled_state_closes_the_loops_in_mujoco(name):
    # qpos from the numpy σ, measured by MuJoCo's own kinematics: the sites coincide to 1e-12 m
    # (σ is closed to 1e-12 m; the universal angles are exact up to rounding). q̇' = ρ q̇ from
    # MuJoCo's site Jacobians gives the platform the numpy model's velocity J q̇ (rounding: 1e-12).
    m, mj = ns.Spatial(name), ms.MjSpatial(name)
    plat = slice(-3, None) if name == "delta" else slice(0, 3)   # Ṗ / ṗ in the numpy point vector
    for q, qd, u in _points(m, 20):
        sg = m.sigma(q)
        mj.set_state(sg, qd, u)
        assert mj.residual() <= 1e-12
        v_mj = mj.platform_velocity()       # the platform frame origin, by MuJoCo (mj_objectVelocity)
        assert np.allclose(v_mj, (m.jacobian(sg) @ qd)[plat], rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_stiff_mujoco_agrees_to_its_softness(name):
    # stiff variant (solimp d = 0.9999, ε ≈ 1e-4): q̈ within 1e-3 of max|q̈| at every point, 10 ε
    # (measured worst: the Delta 3.4e-4, Stewart 6.1e-4; median 1.3e-4, 1.6e-4, i.e. ≈ ε).
    m, mj = ns.Spatial(name), ms.MjSpatial(name)
    worst = 0.0
    for q, qd, u in _points(m):
        ref = m.forward(q, qd, u)
        worst = max(worst, np.max(np.abs(mj.forward(m.sigma(q), qd, u) - ref)) / np.max(np.abs(ref)))
    assert worst <= 1e-3, worst


@pytest.mark.parametrize("name", NAMES)
def test_mujoco_rigid_limit_is_the_numpy_model(name):
    # q̈(ε) at d = 0.9999, 0.9998, 0.9996, fitted by a quadratic in ε = (1 − d)/d and evaluated at
    # ε = 0 (remainder O(ε³) ≈ 1e-11 relative). solref "0.02 1" so the reference acceleration's
    # stiffness (1/timeconst²) acting on σ's 1e-14 m residual stays at 1e-11 relative, where the
    # stiff 0.0002 s would put it at ~1e-8. The rods' ε-moment about their own axis (1e-12 kg m²)
    # biases q̈ by ≤ 1e-9 relative. Bound 1e-8 (measured: the Delta 1.6e-10, Stewart 2.0e-11).
    m = ns.Spatial(name)
    ds = (0.9999, 0.9998, 0.9996)
    mjs = [ms.MjSpatial(name, solref="0.02 1", solimp=f"{d!r} {d!r} 0.001") for d in ds]
    eps = np.array([(1 - d) / d for d in ds])
    w = np.linalg.inv(np.vander(eps, 3, increasing=True))[0]   # the weights of the value at ε = 0
    worst = 0.0
    for q, qd, u in _points(m):
        sg, ref = m.sigma(q), m.forward(q, qd, u)
        rigid = sum(wk * mj.forward(sg, qd, u) for wk, mj in zip(w, mjs))
        worst = max(worst, np.max(np.abs(rigid - ref)) / np.max(np.abs(ref)))
    assert worst <= 1e-8, worst


def test_mujoco_default_softness_is_far_off():
    # MuJoCo's default equality softness (d ≈ 0.9, ε ≈ 0.1) is not a rigid loop: its q̈ is off by
    # more than 1e-2 relative somewhere, which is why the peer uses the stiff variant.
    m = ns.Spatial("delta")
    mj = ms.MjSpatial("delta", solref="0.02 1", solimp="0.9 0.95 0.001 0.5 2")
    worst = max(np.max(np.abs(mj.forward(m.sigma(q), qd, u) - m.forward(q, qd, u)))
                / np.max(np.abs(m.forward(q, qd, u))) for q, qd, u in _points(m, 10))
    assert worst > 1e-2
