"""test_linear_delta.py - a linear Delta (tests/data/lineardelta.toml) through the spatial closed form (issue 21 §13).

Three vertical rails carry the carriages (the actuated slides s_i, m); from each a thin-rod forearm on a
universal joint reaches the translating platform. spatial_closed applies (three universal-joint legs, a
platform on three slides), and σ is the sphere intersection on the branch of the file's reference. The
closed form used to add the rotary Delta's "platform below z = 0": raising the carriages lifts this
platform above that plane on the same branch, and the C refused it as WRONG_BRANCH.

The independent route (numpy, from the geometry below, nothing from codegen): P solves |P − e_i| = L_f
with e_i = (R_b − r_p) u_i + s_i e_z, by Newton continued from the reference along the straight path
s(τ) = τ s, τ ∈ [0, 1], with the sign of the spheres' Jacobian det[P − e_i] (the branch) checked to stay
the reference's, clear of zero, at every step: so each such P is on the reference's branch. Its
velocities Ṗ = K ṡ solve (P − e_i)·(Ṗ − ṡ_i e_z) = 0, which give D and g exactly (below).
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from helpers import DATA

pytestmark = pytest.mark.slow      # a generation and compilation from scratch, ~20 s on the shared machine

R_B, R_P, L_F = 0.20, 0.05, 0.30          # m: rail radius, platform radius, forearm length
M_C, M_F, M_P, G0 = 0.50, 0.10, 0.30, 9.81
PHI = np.radians([0.0, 120.0, 240.0])
U = np.stack([np.cos(PHI), np.sin(PHI), 0 * PHI], axis=1)
EZ = np.array([0.0, 0.0, 1.0])
P_REF = np.array([0.0, 0.0, -np.sqrt(L_F**2 - (R_B - R_P) ** 2)])


class OffBranch(Exception):
    """The continuation met a singularity (the branch could change) or left the workspace."""


def centres(s) -> np.ndarray:
    return (R_B - R_P) * U + np.outer(s, EZ)


def platform(s, steps: int = 40) -> np.ndarray:
    """P at slides s on the reference's branch: Newton continued from the reference, the branch checked."""
    P = P_REF.copy()
    sign = np.sign(np.linalg.det(P_REF - centres(np.zeros(3))))
    for tau in np.linspace(0.0, 1.0, steps + 1)[1:]:
        e = centres(tau * np.asarray(s))
        for _ in range(30):
            F = np.sum((P - e) ** 2, axis=1) - L_F**2
            J = 2 * (P - e)
            if np.max(np.abs(F)) < 1e-15:
                break
            P = P - np.linalg.solve(J, F)
        else:
            raise OffBranch(f"no convergence at tau = {tau}")
        det = np.linalg.det(P - e)
        # the branch: det[P − e_i] keeps the reference's sign, and stays clear of 0 (1e-3 of L_f³) so that a
        # step of the continuation cannot jump across a singularity to the other root
        if not (np.sign(det) == sign and abs(det) > 1e-3 * L_F**3):
            raise OffBranch(f"det {det:.3g} at tau = {tau}")
    return P


def model(s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P, D, g) at s: T = ½ ṡᵀ D ṡ from the carriages (point masses, ṡ_i e_z), the platform (Ṗ) and each
    forearm, a thin rod from B_i to C_i = P + r_p u_i (T = m/6 (|Ḃ|² + Ḃ·Ċ + |Ċ|²), exact for a rod);
    g = ∂V/∂s with V = G0 (m_c Σ B_iz + m_f Σ (B_iz + C_iz)/2 + m_p P_z)."""
    P = platform(s)
    A = P - centres(s)
    K = np.linalg.solve(A, np.diag(A[:, 2]))        # Ṗ = K ṡ
    D = M_C * np.eye(3) + M_P * K.T @ K
    for i in range(3):
        E = np.outer(EZ, np.eye(3)[i])               # Ḃ_i = E ṡ
        D += M_F / 3 * (E.T @ E + 0.5 * (E.T @ K + K.T @ E) + K.T @ K)
    g = G0 * ((M_C + M_F / 2) * np.ones(3) + (3 * M_F / 2 + M_P) * K[2])
    return P, D, g


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    import codegen as cg
    work = tmp_path_factory.mktemp("lineardelta")
    shutil.copy(DATA / "lineardelta.toml", work / "lineardelta.toml")
    return cg.build(cg.load_mechanism(work / "lineardelta.toml"), workdir=work)


def test_sigma_is_the_reference_branch_above_z0_too(lib):
    """Slides uniform in [−0.2, 0.6]³ m: wherever the continuation reaches s on the reference's branch, the
    C's σ is OK and gives its platform; a quarter and more of those points have the platform above z = 0,
    which the old rule refused (status 12, WRONG_BRANCH)."""
    s = np.random.default_rng(13).uniform(-0.2, 0.6, (400, 3))
    out, st = lib.outputs(s)
    reached, above = 0, 0
    for i in range(len(s)):
        try:
            P = platform(s[i])
        except OffBranch:
            continue
        reached += 1
        above += P[2] > 0
        assert st[i] == 0, (s[i], P, lib.status_text(int(st[i])))
        # both solve the sphere equations to rounding; their condition here (|det| > 1e-3 L_f³) is ≲ 1e3
        assert np.max(np.abs(out[i, :3] - P)) <= 1e-12, (s[i], out[i, :3], P)
    print(f"\n  linear Delta: {reached} of {len(s)} on the reference's branch, {above} with P_z > 0; "
          f"statuses {dict(zip(*np.unique(st, return_counts=True)))}", end="")
    assert reached > 250 and above > reached / 4
    # no OK answer elsewhere is the other root: every OK pose closes the loops and has the reference's sign
    for i in np.flatnonzero(st == 0):
        A = out[i, :3] - centres(s[i])
        assert np.max(np.abs(np.linalg.norm(A, axis=1) - L_F)) <= 1e-12
        assert np.sign(np.linalg.det(A)) == np.sign(np.linalg.det(P_REF - centres(np.zeros(3))))


def test_model_above_z0_matches_the_independent_model(lib):
    """D and g where the platform is above z = 0 (and at the reference) against the numpy model: the
    numbers the C now returns there are the mechanism's."""
    s = np.array([[0.0, 0.0, 0.0], [0.4, 0.4, 0.4], [0.5, 0.35, 0.45], [0.3, 0.55, 0.5], [0.6, 0.45, 0.35]])
    ev = lib.eval(s, np.zeros_like(s))
    assert np.all(ev["status"] == 0), ev["status"]
    for i in range(len(s)):
        P, D, g = model(s[i])
        assert i == 0 or P[2] > 0
        # the same equations to rounding, through a 3 x 3 solve of condition ≲ 1e2 here
        assert np.max(np.abs(ev["D"][i] - D)) <= 1e-12 * np.max(np.abs(D)), (s[i], ev["D"][i], D)
        assert np.max(np.abs(ev["g"][i] - g)) <= 1e-12 * np.max(np.abs(g)), (s[i], ev["g"][i], g)
