"""test_dyad_det.py - codegen/emit/dyad_det.py: det φ_p from σ's roots is taken only where it is det φ_p.

The identity |det φ_p| = Π √m_k / 2 is checked here on its own: against the product
form the derivation gives (an independent expression of the same determinant), and a
wrong candidate must be refused. The generated model's numbers against an independent
model are tests/test_bench_hand.py's and tests/test_generated_vs_numeric.py's.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import sympy as sp

from codegen.derive.derivation import derivation
from codegen.emit import dyad_det
from codegen.emit.kernel_registry import closed_sigma
from codegen.spec import mechanism


def _closed(name: str, scale: float = 1.0):
    mech = mechanism.load(name)
    der = derivation(mech)
    red, sig, kin = der.red, der.sig, der.red.free.kin
    roots = dyad_det.root_product(sig, len(mech.loops))
    revolute = [j.kind == "revolute" for j in mech.joints]
    coords = list(kin.q)
    cl = closed_sigma(sig, coords, revolute, kin.params, () if roots is None else (scale * roots,))
    return mech, red, sig, kin, roots, cl, [revolute[coords.index(s)] for s in sig.q]


def _det_product(red, kin, cl):
    """det φ_p as the derivation writes it (products of σ's unit vectors), in (q, cq)."""
    from codegen.emit.to_casadi import Translator
    t = Translator({s: cl.qp_full[i] for i, s in enumerate(kin.q)}, kin.params, red.defs,
                   {s: cl.units[i] for i, s in enumerate(kin.q) if cl.units[i] is not None})
    return t(red.det)


def test_only_revolute_dyads_have_a_root_product():
    for name, expect in (("rpdr", True), ("fourbar", True), ("slidercrank", False)):
        der = derivation(mechanism.load(name))
        assert (dyad_det.root_product(der.sig, len(mechanism.load(name).loops)) is not None) == expect, name


def test_the_rpdr_root_form_is_its_det_at_every_sample_with_one_sign():
    mech, red, sig, kin, roots, cl, rev = _closed("rpdr")
    signs = dyad_det.matching_sign(cl.q, cl.cq, rev, cl.reach, cl.margin, _det_product(red, kin, cl),
                                   cl.extra[0], len(mech.loops))
    assert signs is not None
    s, r = signs
    # independently, at points of the paper's box: det from the product form against s Π root / 2
    f = ca.Function("f", [cl.q, cl.cq], [_det_product(red, kin, cl), cl.extra[0]])
    rng = np.random.default_rng(3)
    for _ in range(50):
        q = np.radians([rng.uniform(-30, 30), rng.uniform(120, 180)])
        cq = np.array([np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1])])
        det, root = (float(v) for v in f(q, cq))
        # rounding: both a few operations on O(0.1) values; 1e-12 relative is far above it, far below a wrong sign
        assert abs(det - s * root / 2) <= 1e-12 * abs(det)
        assert root * r > 0
        assert det > 0              # the default mode of the RPDR: sin(theta3 - theta4) > 0 (rpdr_hand.h)


def test_a_candidate_that_is_not_the_det_is_refused():
    mech, red, sig, kin, roots, cl, rev = _closed("rpdr", scale=2.0)     # twice the roots: |det| is half of it
    assert dyad_det.matching_sign(cl.q, cl.cq, rev, cl.reach, cl.margin, _det_product(red, kin, cl),
                                  cl.extra[0], len(mech.loops)) is None


def test_root_values_floor_the_reciprocal_on_the_roots_own_side():
    x = ca.SX.sym("x")
    det, inv = dyad_det.root_values(x, (-1, -1), 1)
    f = ca.Function("f", [x], [det, inv])
    d, i = (float(v) for v in f(-0.5))
    assert d == 0.25 and i == 4.0                  # -(-0.5)/2 and its reciprocal: exact in binary
    d0, i0 = (float(v) for v in f(0.0))            # a zero root: finite, no division by zero
    assert d0 == 0.0 and np.isfinite(i0) and i0 > 0


def test_common_factor_keeps_the_value_and_takes_out_what_every_term_shares():
    a, b, x, y, d = sp.symbols("a b x y d")
    e = 3 * a * x / d - 3 * a * y / d
    out = dyad_det.common_factor(e)
    assert sp.expand(out - e) == 0
    assert out.count_ops() < e.count_ops()
    assert dyad_det.common_factor(a * x + b * y) == a * x + b * y      # nothing shared: unchanged
    assert dyad_det.common_factor(a * x) == a * x                       # not a sum: unchanged


def test_coordinate_order_does_not_flip_the_root_form(tmp_path):
    """The RPDR with its joints listed q1, q3, q2, q4 (as MuJoCo's body tree orders them on import): det ψ_q'
    then has the opposite sign of det φ_p, and the root form must still give det φ_p's. The generated model
    against the independent numeric one (tests/numeric_generic.py), at closed configurations."""
    import codegen as cg
    import numeric_generic as ng
    from helpers import ROOT, toml_of, write_toml
    data = toml_of(ROOT / "codegen" / "mechanisms" / "rpdr.toml")
    by = {j["name"]: j for j in data["joint"]}
    data["joint"] = [by[k] for k in ("q1", "q3", "q2", "q4")]
    data["name"] = "rpdr_order"
    mech = cg.load_mechanism(write_toml(data, tmp_path / "rpdr_order.toml"))
    model = cg.build(mech, workdir=tmp_path)
    rng = np.random.default_rng(5)
    q = np.radians([0.0, 120.0]) + rng.uniform(-0.3, 0.3, (12, 2))
    qd = rng.uniform(-1, 1, q.shape)
    out = model.eval(q, qd)
    checked = 0
    for k in np.flatnonzero(out["status"] == 0):
        ref = ng.reduced(mech, q[k], qd[k], out["qp"][k])
        # both exact to rounding; entries ~0.04 kg m^2 and ~1 N m: 1e-12 of the largest
        assert np.max(np.abs(out["D"][k] - ref["D"])) <= 1e-12 * np.max(np.abs(ref["D"]))
        assert np.max(np.abs(out["g"][k] - ref["g"])) <= 1e-12 * max(1.0, np.max(np.abs(ref["g"])))
        assert np.max(np.abs(out["Cqdot"][k] - ref["Cqd"])) <= 1e-12 * max(1.0, np.max(np.abs(ref["Cqd"])))
        checked += 1
    assert checked >= 6
