"""test_coriolis.py - the generated Coriolis matrix C(q, q̇) (`<m>_coriolis`, lib.coriolis) on every built-in,
planar and spatial, for issue 26's PD+ law, which needs C itself, not only C q̇.

At seeded random assembled states (σ's status OK and |det ψ_q'| at least 10x the mechanism's threshold):
- C(q, q̇) q̇ equals the model's C q̇ (the `model` kernel's own term) to rounding;
- Ḋ − 2C is skew-symmetric, Ḋ = Σ_k ∂D/∂q_k q̇_k by the 5-point central stencil of the library's D along
  q + s q̇, and the check has power (Ḋ − C fails it by orders of magnitude);
- C q̇ equals Lagrange's Ḋ q̇ − ½ ∂(q̇ᵀ D q̇)/∂q, both terms by central differences of the library's D: this
  pins C q̇ to D alone, through an identity that holds for every C with Ḋ − 2C skew;
- on the RPDR and the Delta, Ḋ comes from the independent numpy models (tests/numeric_rpdr.py,
  tests/numeric_spatial.py) instead, differenced the same way: skewness against a D that shares no code
  with ccgen.
The generated C is ρᵀC'ρ + ρᵀD'ρ̇ (derive/reduce_planar.py, emit/kernels_spatial.py) with C' the free
system's Christoffel form: Ḋ − 2C = ρᵀ(Ḋ' − 2C')ρ + (ρ̇ᵀD'ρ − ρᵀD'ρ̇), skew as each term is. It is not in
general the Christoffel form of the reduced D (C is not unique), which no test here assumes.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

import numeric_rpdr as nr
import numeric_spatial as ns
from codegen.spec.mechanism import builtin_names, load
from helpers import report
from spatial_common import lib_of
from spatial_common import points as spatial_points

NAMES = list(builtin_names())
N = 100             # states per mechanism
SEED = 2626
# s along q + s q̇ (|q̇| ~ 1: steps of ~0.1 mrad). The rrr3's samples come near its singularities (its
# threshold is 1e-8), where D⁽⁵⁾ is large: at 1e-4 truncation reaches 2e-5 there, so a 1e-5 step (rounding
# then ~2e-9). Elsewhere 1e-5 would be rounding-bound (4e-9 on the fourbar), 1e-4 is 10x better.
STEP = {"rrr3": 1e-5}
DEFAULT_STEP = 1e-4


@lru_cache(maxsize=None)
def states(name: str) -> tuple[np.ndarray, np.ndarray]:
    """N assembled (q, q̇): the spatial built-ins' shared seeded points, else q near the assembly reference
    (±0.6 rad) or uniform on the circle, kept where σ succeeds with |det| ≥ 10 × the threshold, q̇ ~ N(0, 1)."""
    mech = load(name)
    if mech.dimension == 3:
        p = spatial_points(name, N)
        return p["q"], p["qd"]
    rng = np.random.default_rng(SEED)
    n = len(mech.independent)
    ref = mech.assembly.reference if mech.assembly is not None else None
    if ref is not None:
        at = dict(zip(mech.coordinates, ref))
        cand = np.array([at[c] for c in mech.independent]) + rng.uniform(-0.6, 0.6, (20 * N, n))
    else:
        cand = rng.uniform(-np.pi, np.pi, (20 * N, n))
    lib = lib_of(name)
    det, st = lib.det(cand)
    keep = cand[(st == 0) & (np.abs(det) >= 10 * mech.singular_det_tol)][:N]
    assert keep.shape[0] == N, f"{name}: only {keep.shape[0]} assembled samples"
    # q̇ along the stencil must keep the samples assembled: the FD tests step at most 2h |q̇| ~ 1e-3
    return keep, rng.normal(size=keep.shape)


def ddot_fd(D_of, q, qd, h):
    """Ḋ along q + s q̇ by the 5-point central stencil (error h⁴ |D⁽⁵⁾| / 30)."""
    D = {k: D_of(q + k * h * qd) for k in (-2, -1, 1, 2)}
    return (D[-2] - 8.0 * D[-1] + 8.0 * D[1] - D[2]) / (12.0 * h)


def lib_D(name, qd):
    lib = lib_of(name)

    def D_of(q):
        m = lib.model(q, qd)
        assert np.all(m["status"] == 0)
        return m["D"]
    return D_of


@pytest.fixture(scope="module", params=NAMES)
def name(request):
    return request.param


def test_C_times_qdot_is_the_models_C_qdot(name):
    lib, (q, qd) = lib_of(name), states(name)
    C, st = lib.coriolis(q, qd)
    m = lib.model(q, qd)
    assert np.all(st == 0) and np.all(m["status"] == 0)
    assert C.shape == (N, len(load(name).independent), len(load(name).independent))
    got = np.einsum("kij,kj->ki", C, qd)
    scale = 1.0 + np.abs(m["Cqdot"]).max(axis=1)
    err = float((np.abs(got - m["Cqdot"]).max(axis=1) / scale).max())
    # Two expressions of one quantity (the kernels' C, and C q̇ formed without C), each a few hundred
    # rounded products at most: rounding only (measured ≤ 4e-16 on the planar ones, 5e-15 on Stewart).
    report(name, "C(q, q̇) q̇ vs model's C q̇", err, 1e-12)


def test_Ddot_minus_2C_is_skew_by_differences_of_the_librarys_D(name):
    lib, (q, qd) = lib_of(name), states(name)
    h = STEP.get(name, DEFAULT_STEP)
    Ddot = ddot_fd(lib_D(name, qd), q, qd, h)
    C, st = lib.coriolis(q, qd)
    assert np.all(st == 0)
    S = Ddot - 2.0 * C
    scale = np.abs(Ddot).max(axis=(1, 2))
    err = float(np.max(np.abs(S + S.transpose(0, 2, 1)).max(axis=(1, 2)) / scale))
    W = Ddot - C
    wrong = float(np.median(np.abs(W + W.transpose(0, 2, 1)).max(axis=(1, 2)) / scale))
    print(f"\n  {name}: |S + Sᵀ| / max|Ḋ| {err:.2e}; with Ḋ − C instead, median {wrong:.2e}", end="")
    # FD: truncation h⁴|D⁽⁵⁾|/30 plus D's rounding (planar ~1e-16; spatial σ's Newton error ~1e-13
    # relative) times 18/12 / h, relative to max|Ḋ|. Measured: 1.3e-10 to 1.9e-9 planar (the rrr3 worst,
    # near its singularities), 6e-11 (Delta) and 3.2e-10 (Stewart). 1e-8 is 5x over the worst.
    report(name, "|S + S^T| / max|Ddot|", err, 1e-8)
    assert wrong >= 1e-3        # power: a C off by a factor 2 fails by 5 orders of magnitude more
    assert np.median(scale) > 1e-6     # Ḋ is not trivially zero at these states


def test_C_qdot_is_lagranges_from_the_librarys_D(name):
    """C q̇ = Ḋ q̇ − ½ ∂(q̇ᵀ D q̇)/∂q (the Euler-Lagrange velocity terms), with Ḋ and the gradient both
    by central differences of the library's D."""
    lib, (q, qd) = lib_of(name), states(name)
    n = q.shape[1]
    h = STEP.get(name, DEFAULT_STEP)
    D_of = lib_D(name, qd)
    Ddot = ddot_fd(D_of, q, qd, h)
    grad = np.empty_like(q)
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1.0
        Dk = ddot_fd(D_of, q, np.tile(e, (q.shape[0], 1)), h)        # ∂D/∂q_k
        grad[:, k] = np.einsum("ri,rij,rj->r", qd, Dk, qd)
    want = np.einsum("rij,rj->ri", Ddot, qd) - 0.5 * grad
    C, st = lib.coriolis(q, qd)
    got = np.einsum("rij,rj->ri", C, qd)
    scale = np.abs(want).max(axis=1) + np.abs(Ddot).max(axis=(1, 2)) * np.abs(qd).max(axis=1)
    err = float((np.abs(got - want).max(axis=1) / scale).max())
    # The stencil's error as in the skew test (measured ≤ 8e-10 of |Ḋ||q̇|, the rrr3's); 1e-8 again.
    report(name, "C q̇ vs Ḋ q̇ − ½ ∇(q̇ᵀDq̇)", err, 1e-8)


# ---- Ḋ from the independent numpy models ---------------------------------------------------

def test_skew_against_the_numpy_rpdr():
    q, qd = states("rpdr")
    h = 1e-5

    def D_of(qs):
        return np.array([nr.reduced_model(x, np.zeros(2))["D"] for x in qs])
    Ddot = ddot_fd(D_of, q, qd, h)
    C, st = lib_of("rpdr").coriolis(q, qd)
    assert np.all(st == 0)
    S = Ddot - 2.0 * C
    scale = np.abs(Ddot).max(axis=(1, 2))
    err = float(np.max(np.abs(S + S.transpose(0, 2, 1)).max(axis=(1, 2)) / scale))
    # numpy's Newton σ to 1e-14 and its D in float64, h = 1e-5: the FD budget as above (measured 1.2e-9)
    report("rpdr", "numpy Ḋ − 2 C_lib skew", err, 1e-8)


def test_skew_against_the_numpy_delta():
    q, qd = states("delta")
    q, qd = q[:40], qd[:40]      # the numpy Delta takes a few ms a point; 4 D per state
    h = 1e-4
    model = ns.Spatial("delta")

    def D_of(qs):
        return np.array([model.model(x, np.zeros(3))["D"] for x in qs])
    Ddot = ddot_fd(D_of, q, qd, h)
    C, st = lib_of("delta").coriolis(q, qd)
    assert np.all(st == 0)
    S = Ddot - 2.0 * C
    scale = np.abs(Ddot).max(axis=(1, 2))
    err = float(np.max(np.abs(S + S.transpose(0, 2, 1)).max(axis=(1, 2)) / scale))
    # numpy's σ to 1e-14 over h = 1e-4 (rounding ~1e-10 of |Ḋ|) plus truncation ~1e-11 (measured 2e-11)
    report("delta", "numpy Ḋ − 2 C_lib skew", err, 1e-8)
