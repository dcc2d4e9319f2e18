"""conftest.py - shared fixtures: the symbolic derivation, the CasADi registry, the compiled RPDR library, sample points."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numeric_rpdr  # noqa: E402  (the independent numpy model)
from helpers import ROOT, binding_of  # noqa: E402,F401  (ROOT: for modules that import it from here)


@pytest.fixture(scope="session")
def mech():
    from codegen.spec import mechanism
    return mechanism.load("rpdr")


@pytest.fixture(scope="session")
def derived(mech):
    """(kinematics, free dynamics, reduced model, sigma) of the RPDR, derived once."""
    from codegen.derive.dynamics_planar import free_dynamics
    from codegen.derive.kinematics_planar import kinematics
    from codegen.derive.reduce_planar import reduce
    from codegen.derive.sigma_planar import parameterization
    kin = kinematics(mech)
    free = free_dynamics(kin)
    red = reduce(free)
    return kin, free, red, parameterization(red)


@pytest.fixture(scope="session")
def registry(mech):
    """The CasADi kernels exactly as the C is generated from them (link angles for the RPDR)."""
    from codegen.derive.derivation import derivation
    from codegen.emit.kernels_planar import kernels
    return kernels(derivation(mech))


@pytest.fixture(scope="session")
def lib():
    """The compiled generated RPDR library through its ctypes binding (built on demand into build/)."""
    from codegen.pipeline import library_for
    from codegen.spec.mechanism import load as load_mechanism
    return library_for(load_mechanism("rpdr"))


@pytest.fixture(scope="session")
def binding(lib):
    """The generated binding module of the RPDR library: its configs, sizes and status names."""
    return binding_of(lib)


@pytest.fixture(scope="session")
def m(binding):
    """The same binding module, by the short name the safety and property tests use (m.ControllerConfig)."""
    return binding


def workspace_points(n: int, seed: int, min_abs_sin: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """n random (q, q̇) in the RPDR's reachable region, |sin(θ3 − θ4)| ≥ min_abs_sin, |q̇| ≤ 5 rad/s.

    q1 ∈ [−180°, 180°], q2 ∈ [0°, 360°] uniformly, kept when the loop closes with
    that margin from the singularities (checked with the independent model).
    """
    rng = np.random.default_rng(seed)
    q, qd = [], []
    while len(q) < n:
        cand = np.array([rng.uniform(-math.pi, math.pi), rng.uniform(0.0, 2 * math.pi)])
        try:
            qp = numeric_rpdr.sigma_newton(cand)
        except ValueError:
            continue
        if abs(math.sin(qp[0] + qp[2] - qp[1] - qp[3])) >= min_abs_sin:
            q.append(cand)
            qd.append(rng.uniform(-5.0, 5.0, size=2))
    return np.array(q), np.array(qd)


def box_points(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n random (q, q̇) in the paper's box D: −30° ≤ q1 ≤ 30°, 120° ≤ q2 ≤ 180°; |q̇| ≤ 5 rad/s."""
    rng = np.random.default_rng(seed)
    q = np.column_stack([rng.uniform(-math.radians(30), math.radians(30), n),
                         rng.uniform(math.radians(120), math.radians(180), n)])
    return q, rng.uniform(-5.0, 5.0, size=(n, 2))


@pytest.fixture(scope="session")
def points():
    """1200 workspace points and 300 box-D points, stacked: (q, q̇)."""
    qa, qda = workspace_points(1200, seed=1)
    qb, qdb = box_points(300, seed=2)
    return np.vstack([qa, qb]), np.vstack([qda, qdb])
