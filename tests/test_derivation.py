"""test_derivation.py - the derived free system and reduction equal the model sheet's entries, symbolically."""
from __future__ import annotations

import math

import sympy as sp

from codegen.derive.symbols import symbol


def _sheet_symbols():
    s = {}
    for i in range(1, 5):
        s[f"m{i}"] = symbol("m", f"link{i}")
        s[f"a{i}"] = symbol("pt", f"link{i}", "tip", "x")    # the tip (a_i, 0) in the link frame
        s[f"lc{i}"] = symbol("pt", f"link{i}", "com", "x")   # the centre of mass (l_ci, 0)
        s[f"I{i}"] = symbol("I", f"link{i}")
    s["Im1"] = symbol("Im", "q1")
    s["Im2"] = symbol("Im", "q2")
    return s


def _sheet_free(kin):
    """D', C' and g' typed from the model sheet §3 (the only place equations are typed in)."""
    s = _sheet_symbols()
    q1, q2, q3, q4 = kin.q
    qd1, qd2, qd3, qd4 = kin.qdot
    m1, m2, m3, m4 = (s[f"m{i}"] for i in range(1, 5))
    a1, a2 = s["a1"], s["a2"]
    lc1, lc2, lc3, lc4 = (s[f"lc{i}"] for i in range(1, 5))
    I1, I2, I3, I4 = (s[f"I{i}"] for i in range(1, 5))
    d11 = m1 * lc1**2 + m3 * (a1**2 + lc3**2 + 2 * a1 * lc3 * sp.cos(q3)) + I1 + I3 + s["Im1"]
    d13 = m3 * (lc3**2 + a1 * lc3 * sp.cos(q3)) + I3
    d33 = m3 * lc3**2 + I3
    d22 = m2 * lc2**2 + m4 * (a2**2 + lc4**2 + 2 * a2 * lc4 * sp.cos(q4)) + I2 + I4 + s["Im2"]
    d24 = m4 * (lc4**2 + a2 * lc4 * sp.cos(q4)) + I4
    d44 = m4 * lc4**2 + I4
    D = sp.Matrix([[d11, 0, d13, 0], [0, d22, 0, d24], [d13, 0, d33, 0], [0, d24, 0, d44]])
    h1 = -m3 * a1 * lc3 * sp.sin(q3)
    h2 = -m4 * a2 * lc4 * sp.sin(q4)
    C = sp.Matrix([[h1 * qd3, 0, h1 * (qd1 + qd3), 0],
                   [0, h2 * qd4, 0, h2 * (qd2 + qd4)],
                   [-h1 * qd1, 0, 0, 0],
                   [0, -h2 * qd2, 0, 0]])
    g = sp.Symbol("g", positive=True)
    t3, t4 = q1 + q3, q2 + q4
    gp = sp.Matrix([g * ((m1 * lc1 + m3 * a1) * sp.cos(q1) + m3 * lc3 * sp.cos(t3)),
                    g * ((m2 * lc2 + m4 * a2) * sp.cos(q2) + m4 * lc4 * sp.cos(t4)),
                    g * m3 * lc3 * sp.cos(t3),
                    g * m4 * lc4 * sp.cos(t4)])
    return D, C, gp, g


def _gravity_down(kin, g):
    """The derivation keeps gravity as a vector (gx, gy); the sheet has it along −y."""
    return {symbol("g", "x"): 0, symbol("g", "y"): -g}


def _expand_defs(red):
    """Each intermediate symbol replaced by its full expression, in order."""
    full = {}
    for sym, e in red.defs:
        full[sym] = e.xreplace(full)
    return full


def _zero(expr) -> bool:
    return sp.simplify(sp.expand_trig(sp.expand(expr))) == 0


def test_free_mass_matrix_equals_sheet(derived):
    kin, free, _, _ = derived
    D, _, _, _ = _sheet_free(kin)
    for i in range(4):
        for j in range(4):
            assert _zero(free.D[i, j] - D[i, j]), f"D'[{i},{j}]: {free.D[i, j]} != {D[i, j]}"


def test_free_christoffel_equals_sheet(derived):
    kin, free, _, _ = derived
    _, C, _, _ = _sheet_free(kin)
    for i in range(4):
        for j in range(4):
            assert _zero(free.C[i, j] - C[i, j]), f"C'[{i},{j}]: {free.C[i, j]} != {C[i, j]}"


def test_free_gravity_equals_sheet(derived):
    kin, free, _, _ = derived
    _, _, gp, g = _sheet_free(kin)
    down = _gravity_down(kin, g)
    for i in range(4):
        assert _zero(free.g[i].subs(down) - gp[i]), f"g'[{i}]"


def test_free_skew_symmetry_is_structural(derived):
    """Ḋ' − 2C' is skew for the Christoffel form: a symbolic identity, not a numeric one."""
    kin, free, _, _ = derived
    Ddot = sum((free.D.diff(kin.q[k]) * kin.qdot[k] for k in range(4)), sp.zeros(4, 4))
    N = Ddot - 2 * free.C
    for i in range(4):
        for j in range(4):
            assert _zero(N[i, j] + N[j, i])


def test_psi_and_determinant(derived):
    """ψ_q' is φ's Jacobian over the selection rows, and det ψ_q' = a3 a4 sin(θ3 − θ4)."""
    kin, _, red, _ = derived
    s = _sheet_symbols()
    assert red.psi_q[2, :] == sp.Matrix([[1, 0, 0, 0]])
    assert red.psi_q[3, :] == sp.Matrix([[0, 1, 0, 0]])
    q1, q2, q3, q4 = kin.q
    sheet = s["a3"] * s["a4"] * sp.sin(q1 + q3 - q2 - q4)
    defs = _expand_defs(red)
    assert _zero(sp.expand(red.psi_q.det()) - sheet)
    assert _zero(defs[red.det] - sheet)


def test_rho_solves_the_constraint(derived):
    """φ_q' ρ = 0 and the top block of ρ is the identity (q are the first entries of q')."""
    kin, _, red, _ = derived
    rho = red.rho.xreplace(_expand_defs(red))
    assert rho[:2, :] == sp.eye(2)
    # Check φ_q' ρ = 0 numerically at a generic point (symbolically it is a ratio of long sums).
    point = {**kin.params, kin.q[0]: 0.1, kin.q[1]: 2.5, kin.q[2]: 1.3, kin.q[3]: -1.7}
    residual = (red.phi_q * rho).subs(point).evalf()
    assert max(abs(float(x)) for x in residual) < 1e-12  # rounding of 15-digit evaluation


def _sigma_at(derived, q_deg, assembly):
    from codegen.derive.sigma_planar import parameterization
    kin, _, red, _ = derived
    sig = parameterization(red, assembly)
    sub = {k: sp.Float(v) for k, v in kin.params.items()}
    sub.update({sig.q[0]: sp.Float(math.radians(q_deg[0])), sig.q[1]: sp.Float(math.radians(q_deg[1]))})
    for sym, e in sig.defs:
        sub[sym] = sp.N(e.xreplace(sub), 30)
    return [float(sp.N(e.xreplace(sub), 30)) for e in sig.qp]


def test_sigma_check_point_and_modes(derived):
    """The sheet's check: q = (−26°, 122°) gives q3 ≈ 78.2737°, q4 ≈ −144.8472° in the default mode."""
    qp = _sigma_at(derived, (-26.0, 122.0), "default")
    assert abs(math.degrees(qp[2]) - 78.2737) < 5e-5      # the sheet quotes 4 decimals
    assert abs(math.degrees(qp[3]) + 144.8472) < 5e-5
    assert math.sin(qp[0] + qp[2] - qp[1] - qp[3]) > 0
    mirror = _sigma_at(derived, (-26.0, 122.0), "mirror")
    assert math.sin(mirror[0] + mirror[2] - mirror[1] - mirror[3]) < 0
    for x in (qp[2], qp[3], mirror[2], mirror[3]):
        assert -math.pi < x <= math.pi


def test_point_terms_are_the_points():
    """Each link point kept as Σ R(θ) v (what D' is formed from) is the point itself, exactly (expanded)."""
    from codegen.spec import mechanism
    from codegen.derive.kinematics_planar import kinematics, terms_value
    from codegen.spec.mechanism import PointRef
    for name in ("rpdr", "slidercrank", "rrr3"):
        mech = mechanism.load(name)
        for link_angles in (False, True):
            kin = kinematics(mech, link_angles)
            for link in mech.links:
                for point in link.point_names:
                    ref = PointRef(link.name, point)
                    diff = terms_value(kin.point_terms(ref)) - kin.point(ref)
                    assert all(sp.expand(x) == 0 for x in diff), f"{name}: {ref}"
