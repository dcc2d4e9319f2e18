"""test_float_newton.py - a float build's Newton σ converges: its tolerance respects float's resolution."""
from __future__ import annotations

import numpy as np

import codegen as cg

# rrr3's assembly reference (codegen/mechanisms/rrr3.toml), the actuated angles, rad
REF = np.array([-0.6751315329370318, 1.419263569456164, -2.7695266353302275])


def test_float_newton_converges_where_double_does(tmp_path):
    """Before: the float build kept the file's 1e-12 m tolerance, below float's resolution (about 1e-7 m
    at this size), and every σ came back NOT_CONVERGED (7)."""
    mech = cg.load_mechanism("rrr3")
    double = cg.build(mech, workdir=tmp_path)
    single = cg.build(mech, real="float", workdir=tmp_path)
    q = REF + np.random.default_rng(1).uniform(-0.1, 0.1, (400, 3))
    qd, sd = double.sigma(q)
    qf, sf = single.sigma(q.astype(np.float32))
    assert (sd == 0).sum() > 350                     # the box is mostly inside the workspace
    assert np.array_equal(sd == 0, sf == 0)          # the same points converge
    ok = sd == 0
    # float's 6e-8 relative precision, amplified by ψ's conditioning near the workspace edge (up to ~1e3)
    assert np.abs(qd[ok] - qf[ok]).max() < 1e-3
    text = next((tmp_path / "build" / "variants").glob("*/rrr3/rrr3_model.c")).read_text()
    assert "#define RRR3__TOL 1e-12f" not in text
