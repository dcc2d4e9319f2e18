"""test_one_derivation.py - one Derivation, derived once per (mechanism, options) and shared (issue 12, §3).

Generation, the certification, the singularity analysis and the benchmark all
use codegen.derive.derivation; where the derivation speaks link angles and the
compiled code joint coordinates, Derivation.to_own / to_joint map between them.
"""
from __future__ import annotations

import ast
import math
from collections import OrderedDict
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from codegen.derive import derivation as derivation_mod
from codegen.derive.derivation import derivation, derive
from codegen.spec import mechanism
from codegen.spec.mechanism import Options

ROOT = Path(__file__).resolve().parent.parent


def test_one_class_named_derivation():
    """Exactly one class Derivation in the package (there were two, with different fields)."""
    found = [f"{p.relative_to(ROOT)}:{node.lineno}" for p in sorted((ROOT / "codegen").rglob("*.py"))
             for node in ast.walk(ast.parse(p.read_text(encoding="utf-8")))
             if isinstance(node, ast.ClassDef) and node.name == "Derivation"]
    assert found == ["codegen/derive/derivation.py:" + found[0].rsplit(":", 1)[1]], found


def test_cached_per_digest_and_options():
    """The same description loaded twice is one derivation; other options are another."""
    a = derive(mechanism.load("fourbar"))
    assert derive(mechanism.load("fourbar")) is a
    mirror = derive(mechanism.load("fourbar"), Options(assembly="mirror"))
    assert mirror is not a and mirror.options.assembly == "mirror"
    assert mirror.sig.det_sign == -a.sig.det_sign        # the mirror is the other branch


def test_generation_and_analyses_derive_once(monkeypatch):
    """Generating the RPDR, certifying it and mapping its singularities run the symbolic stages once."""
    from codegen.certification import gain_bounds
    from codegen.certification import singularities
    from codegen.emit.generate import sources

    calls = []
    real = derivation_mod.free_dynamics
    monkeypatch.setattr(derivation_mod, "_CACHE", OrderedDict())          # forget earlier tests' derivations
    monkeypatch.setattr(derivation_mod, "free_dynamics",
                        lambda kin, runtime=False: calls.append(runtime) or real(kin, runtime))
    mech = mechanism.load("rpdr")
    files = sources(mech, Options())
    gain_bounds.Model(derivation(mech))
    singularities.problem(mech)
    # once for the model, once with the inertial parameters as symbols for the plant's run-time kernel
    assert calls == [False, True], f"{len(calls)} derivations: {calls}"
    assert derivation(mech).link_angles        # the one the C is generated from: link angles (closed-form σ)
    assert "rpdr_rt_loop.c.txt" in files       # the rt-loop's C is generated from it too, not derived again


def test_joint_map_is_link_angle_less_parent_angle():
    """RPDR: q3 is link3's angle from link1 (its parent), q4 link4's from link2 (the mechanism file's
    convention); in link angles those coordinates are absolute, so joint = own − parent's own."""
    der = derivation(mechanism.load("rpdr"))
    names = list(der.mech.coordinates)
    i1, i2, i3, i4 = (names.index(c) for c in ("q1", "q2", "q3", "q4"))
    rng = np.random.default_rng(3)
    own = rng.uniform(-3, 3, (50, 4))
    joint = der.to_joint(own)
    assert np.array_equal(joint[:, [i1, i2]], own[:, [i1, i2]])           # independent: unchanged
    assert np.array_equal(joint[:, i3], own[:, i3] - own[:, i1])          # one subtraction, exact
    assert np.array_equal(joint[:, i4], own[:, i4] - own[:, i2])
    back = der.to_own(joint)
    # a subtraction then an addition of doubles of magnitude <= 6: within a few ulps of 6 (1e-15)
    assert np.max(np.abs(back - own)) <= 4 * np.spacing(8.0)
    assert der.to_own(own[0]).shape == (4,)                               # one row keeps its shape


def test_joint_map_identity_without_link_angles():
    der = derive(mechanism.load("rpdr"), link_angles=False)
    x = np.array([[0.1, 2.0, -0.5, 0.7]])
    assert not der.link_angles
    assert np.array_equal(der.to_own(x), x) and np.array_equal(der.to_joint(x), x)


def test_link_angle_sigma_maps_to_the_compiled_joint_coordinates(lib):
    """σ of the derivation (link angles), evaluated from its SymPy definitions, equals the compiled σ
    (joint coordinates) once mapped with to_joint: the same configuration, modulo 2π."""
    der = derivation(mechanism.load("rpdr"))
    sig, kin = der.sig, der.kin
    q = np.radians([[10.0, 150.0], [-25.0, 125.0], [0.0, 170.0]])
    qp_c, st = lib.sigma(q)
    assert np.all(st == 0)
    for row, want in zip(q, qp_c):
        env = {**kin.params, **dict(zip(sig.q, row))}
        for s, e in sig.defs:
            env[s] = e.xreplace(env)
        own = np.array([float(sp.N(e.xreplace(env))) for e in sig.qp])
        got = der.to_joint(own)
        diff = np.angle(np.exp(1j * (got - want)))         # modulo 2π
        # two double evaluations of one closed form (SymPy's and the C's, in different orders): agree to
        # ~1e-14 rad; 1e-9 is far below any mapping error, which would be a whole link angle (>= 0.1 rad)
        assert np.max(np.abs(diff)) <= 1e-9, (row, got, want)


def test_certify_gradient_matches_a_joint_coordinate_derivation(lib):
    """certify's ∂g/∂q at the compiled σ's q' (joint coordinates), through the link-angle derivation and
    to_own, equals ∂g/∂q of the same mechanism derived in joint coordinates: the mapping is what the
    analysis needs, not a second derivation in its use."""
    from codegen.certification.gain_bounds import Model
    from codegen.derive.symbols import lambdify

    mech = mechanism.load("rpdr")
    q = np.radians([[10.0, 150.0], [-25.0, 125.0], [20.0, 175.0]])
    qp, st = lib.sigma(q)
    assert np.all(st == 0)
    got = Model(derivation(mech)).dg_at(qp)
    joint = derive(mech, link_angles=False)         # for the comparison only
    red, kin = joint.red, joint.kin
    full = {}
    for s, e in red.defs:
        full[s] = e.xreplace(full)
    dg = (red.g.xreplace(full).jacobian(kin.q) * red.rho.xreplace(full)).xreplace(kin.params)
    fn = lambdify(list(kin.q), dg.tolist(), "math")
    want = np.array([np.array(fn(*row), dtype=float) for row in qp])
    scale = np.max(np.abs(want))
    # the same Hessian from two symbolic forms in double: ~1e-15 relative; 1e-9 leaves room for the
    # cancellations in ρ, while a wrong coordinate map changes it by O(1)
    assert np.max(np.abs(got - want)) <= 1e-9 * scale, (got, want)
    assert scale > 0.1 and math.isfinite(scale)


@pytest.mark.parametrize("name", ["rpdr", "fourbar", "slidercrank"])
def test_the_link_angle_check_agrees_with_the_kernels(name):
    """derivation()'s question, whether a model kernel would read a dependent angle itself, asked of the
    SymPy model (derive/), gives the CasADi kernels' answer (Registry.model_angles, emit/): no for the
    built-ins, yes for both once the potential holds a dependent link angle bare or in a sine beyond the
    angle-sum rule's multiples, and no again for a multiple the rule expands."""
    import dataclasses

    from codegen.emit.kernels_planar import register

    der = derive(mechanism.load(name))
    assert der.link_angles and der.sig.kind == "closed"
    assert not derivation_mod.reads_dependent_angle(der)
    assert not register(der.red, der.sig).model_angles
    revolute = [j.kind == "revolute" for j in der.mech.joints]
    dep = next(der.kin.q[i] for i in der.red.passive if revolute[i])
    for extra, reads in ((dep, True), (sp.sin(5 * dep), True), (sp.cos(2 * dep - 1), False)):
        red = dataclasses.replace(der.red, V=der.red.V + extra)
        other = dataclasses.replace(der, red=red)
        assert derivation_mod.reads_dependent_angle(other) is reads, extra
        assert register(red, der.sig).model_angles is reads, extra


def test_a_model_reading_a_link_angle_is_derived_in_joint_coordinates(monkeypatch):
    """Where the link-angle model would read a dependent angle, the one derivation is the joint-coordinate one."""
    mech = mechanism.load("fourbar")
    assert derivation(mech).link_angles
    monkeypatch.setattr(derivation_mod, "reads_dependent_angle", lambda der: True)
    der = derivation(mech)
    assert not der.link_angles and der is derive(mech, link_angles=False)
