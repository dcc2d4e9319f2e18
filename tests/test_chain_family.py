"""test_chain_family.py - serial chains closed by a dyad (tests/chain_family.py) against the independent numpy model.

Issue 11, item 12: these took minutes to derive from n = 5 links on (the time went
into simplifying every entry of D'); bench/gen_scaling.py measures the times, and
here the model derived the new way is checked for correctness at n = 4 and 5, through
the CasADi kernels the C is generated from and, at n = 5, through the compiled C.
The reference is tests/numeric_generic.py: σ by Newton from the kernel's q' (so it
must already be closed), ρ by a linear solve, C q̇ by complex-step Lagrange.
Errors are |a − b| / (1 + |b|).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import numeric_generic as ng
from helpers import ROOT, angle_err, rel
from chain_family import CHAIN_REACH, D1, D2, PIVOT_X, chain_lengths, write_chain
from codegen.spec import mechanism
from codegen.derive.derivation import derivation
from codegen.emit.kernels_planar import kernels

N_POINTS = 25
# Both routes are exact to rounding; D is inverted through a 2x2 φ_p whose condition number is
# below ~1e3 where |det ψ_q'| > MIN_DET, so 1e-9 is far above rounding and far below any real error.
TOL = 1e-9
MIN_DET = 1e-3          # m², away from the dyad's stretched and folded configurations (det = 0)


def test_the_family_assembles_everywhere():
    """The family's premise: the chain tip's distance to the pivot stays inside the dyad's reach."""
    for n in range(1, 13):
        assert math.isclose(sum(chain_lengths(n)), CHAIN_REACH)
    assert abs(D1 - D2) < PIVOT_X - CHAIN_REACH and PIVOT_X + CHAIN_REACH < D1 + D2


def _points(mech, n: int, seed: int):
    rng = np.random.default_rng(seed)
    return rng.uniform(-math.pi, math.pi, (4 * N_POINTS, n)), rng.uniform(-2.0, 2.0, (4 * N_POINTS, n))


def _check(mech, n: int, q, qd, qp, D, Cqd, g, det) -> int:
    """Compare one point with the numeric model; return 1 if it was compared, 0 if too near a singularity."""
    closed = ng.sigma(mech, q, qp)
    assert angle_err(closed - qp, 0.0) < 1e-9, "σ's q' is not a closed configuration"
    ref_det = ng.psi_det(mech, closed)
    if abs(ref_det) < MIN_DET:
        return 0
    assert ref_det > 0 and det > 0, "the file's default assembly mode is det ψ_q' > 0"
    assert rel(det, ref_det) < TOL
    ref = ng.reduced(mech, q, qd, closed)
    for name, got, want in (("D", D, ref["D"]), ("Cqd", Cqd, ref["Cqd"]), ("g", g, ref["g"])):
        err = rel(got, want)
        assert err < TOL, f"n = {n}: {name} worst {err:.3g}"
    return 1


@pytest.mark.parametrize("n", [4, 5])
def test_casadi_kernels_match_the_numeric_model(tmp_path: Path, n: int):
    mech = mechanism.load(str(write_chain(n, tmp_path)))
    kernel = kernels(derivation(mech))["sigma_model"].function
    compared = 0
    for q, qd in zip(*_points(mech, n, seed=n)):
        cq = [f(x) for x in q for f in (math.cos, math.sin)]
        reach, margin, qp, rc, det, _side, D, Cqd, g = (np.array(x, dtype=float).ravel() for x in kernel(q, cq, qd))
        assert np.all(reach > 0) and np.all(margin >= 0), "the family closes everywhere"
        qp[n:] = [math.atan2(rc[2 * i + 1], rc[2 * i]) for i in (n, n + 1)]   # the dyad's joint angles
        compared += _check(mech, n, q, qd, qp, D.reshape(n, n), Cqd, g, float(det[0]))
        if compared == N_POINTS:
            break
    assert compared == N_POINTS


def test_compiled_c_matches_the_numeric_model(tmp_path: Path):
    from codegen.pipeline import library_for
    n = 5
    mech = mechanism.load(str(write_chain(n, tmp_path)))
    lib = library_for(mech, tmp_path / "generated", tmp_path / "build")
    q, qd = _points(mech, n, seed=50)
    out = lib.model(q, qd)
    det, st_det = lib.det(q)
    assert np.all(out["status"] == 0) or np.all(np.abs(det[out["status"] != 0]) < 10 * mech.singular_det_tol)
    compared = 0
    for k in np.flatnonzero(out["status"] == 0):
        compared += _check(mech, n, q[k], qd[k], out["qp"][k], out["D"][k], out["Cqdot"][k], out["g"][k],
                           float(det[k]))
        if compared == N_POINTS:
            break
    assert compared == N_POINTS


@pytest.mark.slow   # the generation-scaling benchmark in a subprocess
def test_the_scaling_benchmark_runs(tmp_path: Path):
    """bench/gen_scaling.py (run by `make bench`) keeps working: every stage time is read for each n."""
    import json
    import subprocess
    import sys

    out = tmp_path / "gen_scaling.json"
    res = subprocess.run([sys.executable, str(ROOT / "bench" / "gen_scaling.py"), "--n", "2", "3", "--json", str(out)],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rows = json.loads(out.read_text())["rows"]
    assert [r["n"] for r in rows] == [2, 3]
    for r in rows:
        assert r["derive_s"] > 0 and r["generate_s"] >= r["derive_s"] and r["casadi_inc_bytes"] > 0
        assert set(r["stages_s"]) >= {"derive D', C', g'", "reduce and sigma", "translate to CasADi"}
    assert "| 3 |" in res.stdout
