"""dynamics_planar.py - Lagrange for the free system: D' from the links' Jacobians, C' (Christoffel), g' from the potential."""
from __future__ import annotations

from dataclasses import dataclass

import dataclasses

import sympy as sp

from codegen.derive.kinematics_planar import Kinematics, dot_terms, jacobian_terms, param, trig_sum
from codegen.spec.mechanism import PointRef
from codegen.derive.symbols import internal_name


@dataclass(frozen=True)
class FreeDynamics:
    """D'(q') q̈' + C'(q', q̇') q̇' + g'(q') = τ' for the cut-open mechanism (SI units)."""

    kin: Kinematics
    T: sp.Expr          # kinetic energy ½ q̇'ᵀD'q̇', J
    V: sp.Expr          # potential energy, J (zero on the base line)
    D: sp.Matrix        # D' (n' x n'), kg m^2
    C: sp.Matrix        # C' (n' x n'), Christoffel form
    g: sp.Matrix        # g' = dV/dq' (n' x 1), N m
    # With run-time inertia (free_dynamics(kin, runtime_inertia=True)): the inertial parameters as
    # symbols never folded, in the order of the C's theta vector (inertial_theta); else empty
    theta: tuple[sp.Symbol, ...] = ()


# The centre of mass of a plant with run-time parameters: a point of symbols, under a name no file can give
RUNTIME_COM = "@com"


def inertial_theta(mech, runtime_com: bool = True) -> tuple[list[tuple[str, ...]], int]:
    """The names of theta's entries (internal_name parts) in order, and the entries per link.

    Per link: m, the com (x, y[, z]) in the link frame, the inertia about it ((zz) planar;
    xx, yy, zz, xy, xz, yz spatial); then per joint its motor inertia (Im).
    """
    spatial = getattr(mech, "dimension", 2) == 3
    axes = "xyz" if spatial else "xy"
    inertia = ("xx", "yy", "zz", "xy", "xz", "yz") if spatial else ("zz",)
    names: list[tuple[str, ...]] = []
    for link in mech.links:
        names += [("m", link.name)] + [("c", link.name, a) for a in axes] + [("I", link.name, e) for e in inertia]
    names += [("Im", j.name) for j in mech.joints]
    return names, 1 + len(axes) + len(inertia)


def theta_symbols(mech) -> tuple[sp.Symbol, ...]:
    """theta's symbols (see inertial_theta), real."""
    return tuple(sp.Symbol(internal_name(*parts), real=True) for parts in inertial_theta(mech)[0])


# The regressor's standard parameters π per link, as (name, index into that link's theta entries): at
# theta0 (m = 1, com 0, inertia 0) dπ/dθ is the identity, so Y = ∂u/∂θ there (see regressor_columns)
REGRESSOR_LINK = {2: (("m", 0), ("mcx", 1), ("mcy", 2), ("Izz", 3)),
                  3: (("m", 0), ("mcx", 1), ("mcy", 2), ("mcz", 3), ("Ixx", 4), ("Ixy", 7), ("Ixz", 8),
                      ("Iyy", 5), ("Iyz", 9), ("Izz", 6))}


def regressor_columns(mech) -> tuple[list[str], list[int]]:
    """The regressor's columns: their names and, per column, the entry of theta (inertial_theta) it is.

    π is per link its standard inertial parameters, linear in the dynamics: m, the first moment m c
    (m·c_x, m·c_y[, m·c_z], kg m) and the inertia about the link frame's origin (Izz, or xx, xy, xz, yy,
    yz, zz, kg m²): I_o = I_c + m (c·c 1 − c cᵀ); then the motor inertia (Ia) of every joint that is
    actuated (a coordinate of `independent`) or has a motor_inertia in the file. Every link has its
    columns, a massless one too (a payload may sit on it; its nominal π is then zero). Names read
    "<link>.m", "<link>.mcx", "<link>.Izz", "motor.<joint>.Ia".

    u = Y π is linear in π, and u(θ) = Y π(θ) with θ theta's (m, c, I_c): at θ0 = (1, 0, 0) per link
    dπ/dθ is the identity (d(m c)/dc = m 1, and I_o's terms in c are quadratic), so Y = ∂u/∂θ at θ0,
    exactly, column j being theta's entry index[j] (regressor_theta0).
    """
    names_theta, per = inertial_theta(mech)
    dim = getattr(mech, "dimension", 2)
    names: list[str] = []
    index: list[int] = []
    for i, link in enumerate(mech.links):
        for label, k in REGRESSOR_LINK[dim]:
            names.append(f"{link.name}.{label}")
            index.append(per * i + k)
    base = per * len(mech.links)
    for k, jt in enumerate(mech.joints):
        coords = getattr(jt, "coordinates", (jt.name,))
        if jt.motor_inertia or any(c in mech.independent for c in coords):
            names.append(f"motor.{jt.name}.Ia")
            index.append(base + k)
    assert len(names_theta) == base + len(mech.joints)
    return names, index


def regressor_theta0(mech) -> list[float]:
    """θ0: per link m = 1, com 0, inertia 0; motor inertias 0 (where regressor_columns differentiates)."""
    per = inertial_theta(mech)[1]
    return [1.0 if k == 0 else 0.0 for _ in mech.links for k in range(per)] + [0.0] * len(mech.joints)


def standard_parameters(mech) -> list[float]:
    """π of the file (regressor_columns' order), the exact change of variables from (m, c, I_c): m, m c,
    I_o = I_c + m (c·c 1 − c cᵀ), then the motor inertias. Y π is then the file's u = D q̈ + C q̇ + g."""
    dim = getattr(mech, "dimension", 2)
    out: list[float] = []
    for link in mech.links:
        m = float(link.mass)
        c = [float(x) for x in link.point("com")][:dim]
        cc = sum(x * x for x in c)
        if dim == 2:
            out += [m, m * c[0], m * c[1], float(link.inertia) + m * cc]
        else:
            Ic = [[float(x) for x in row] for row in link.inertia]
            Io = [[Ic[r][s] + m * ((cc if r == s else 0.0) - c[r] * c[s]) for s in range(3)] for r in range(3)]
            out += [m, m * c[0], m * c[1], m * c[2], Io[0][0], Io[0][1], Io[0][2], Io[1][1], Io[1][2], Io[2][2]]
    names, _ = regressor_columns(mech)
    motors = {f"motor.{j.name}.Ia": float(j.motor_inertia) for j in mech.joints}
    return out + [motors[nm] for nm in names[len(out):]]


def with_standard_parameters(mech, pi):
    """`mech` with its links' masses, coms and inertias and its motor inertias from π (standard_parameters'
    order), the inverse change of variables: c = (m c)/m, I_c = I_o − m (c·c 1 − c cᵀ). A link with m = 0
    keeps its com and needs m c = 0 (ValueError otherwise: a first moment without a mass has no com); a
    spatial link's `rod` flag is dropped (its inertia is then the given one). Nothing is checked for
    physical consistency (m ≥ 0, I_c positive semi-definite): the caller's."""
    import dataclasses as dc
    dim = getattr(mech, "dimension", 2)
    per = 4 if dim == 2 else 10
    names, _ = regressor_columns(mech)
    if len(pi) != len(names):
        raise ValueError(f"{mech.name}: pi has {len(pi)} entries, the regressor {len(names)}")
    links = []
    for i, link in enumerate(mech.links):
        v = [float(x) for x in pi[per * i:per * (i + 1)]]
        m, h = v[0], v[1:1 + dim]
        if m == 0.0 and any(h):
            raise ValueError(f"{link.name}: a first moment {h} without a mass")
        c = [x / m for x in h] if m else [float(x) for x in link.com][:dim]
        cc = sum(x * x for x in c)
        if dim == 2:
            links.append(dc.replace(link, mass=m, com=(c[0], c[1]), inertia=v[3] - m * cc))
            continue
        xx, xy, xz, yy, yz, zz = v[4:]
        Io = ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))
        Ic = tuple(tuple(Io[r][k] - m * ((cc if r == k else 0.0) - c[r] * c[k]) for k in range(3)) for r in range(3))
        links.append(dc.replace(link, mass=m, com=(c[0], c[1], c[2]), inertia=Ic, rod=False))
    motors = dict(zip(names[per * len(mech.links):], [float(x) for x in pi[per * len(mech.links):]]))
    joints = [dc.replace(j, motor_inertia=motors.get(f"motor.{j.name}.Ia", j.motor_inertia)) for j in mech.joints]
    return dc.replace(mech, links=tuple(links), joints=tuple(joints))


Parts = dict[sp.Expr, tuple[sp.Expr, sp.Expr]]    # {δ: (c, s)}: the value Σ c cos δ + s sin δ


def mass_matrix_parts(kin: Kinematics, masses: dict[str, sp.Expr],
                      inertias: dict[str, sp.Expr], com_point: str = "com") -> dict[tuple[int, int], Parts]:
    """D'_ij (i ≤ j) = Σ m J_v,iᵀJ_v,j + I J_ω,i J_ω,j over the links' centres of mass, kg m², as Parts.

    Each column of J_v is a sum of rotated vectors R(θ) v (kinematics.jacobian_terms), and
    each inner product of two columns is Σ c cos δ + s sin δ over angle differences δ
    (kinematics.dot_terms). An entry collects every link's terms by δ, so each cos δ and
    sin δ appears once, with one coefficient of parameters: as short as the simplified
    entry, with no simplification, and polynomial in the chain lengths. Motors not included.
    """
    mech, q = kin.mechanism, kin.q
    n = len(q)
    entries: dict[tuple[int, int], dict[sp.Expr, tuple[list[sp.Expr], list[sp.Expr]]]] = {}
    zero = sp.Integer(0)
    for link in mech.links:
        m, inertia = masses[link.name], inertias[link.name]
        com = kin.point_terms(PointRef(link.name, com_point))
        cols = [jacobian_terms(com, x) for x in q]
        omega = [kin.poses[link.name].theta.diff(x) for x in q]
        for i in range(n):
            for j in range(i, n):
                acc = entries.setdefault((i, j), {})
                if omega[i] * omega[j] != 0:
                    acc.setdefault(zero, ([], []))[0].append(inertia * omega[i] * omega[j])
                if not (cols[i] and cols[j]):
                    continue
                for delta, (c, s) in dot_terms(cols[i], cols[j]).items():
                    slot = acc.setdefault(delta, ([], []))
                    slot[0].extend(m * t for t in sp.Add.make_args(sp.expand(c)))
                    slot[1].extend(m * t for t in sp.Add.make_args(sp.expand(s)))
    return {ij: {d: (sp.Add(*c), sp.Add(*s)) for d, (c, s) in parts.items()} for ij, parts in entries.items()}


def parts_diff(parts: Parts, x: sp.Symbol) -> sp.Expr:
    """∂/∂x of Σ c cos δ + s sin δ, term by term."""
    out = []
    for d, (c, s) in parts.items():
        dd = d.diff(x)
        if dd != 0:
            out += [-dd * c * sp.sin(d), dd * s * sp.cos(d)]
        if x in c.free_symbols:
            out.append(c.diff(x) * sp.cos(d))
        if x in s.free_symbols:
            out.append(s.diff(x) * sp.sin(d))
    return sp.Add(*out)


def christoffel(dD: list[sp.Matrix], qd: sp.Matrix) -> sp.Matrix:
    """C'_kj = Σ_i ½(∂D'_kj/∂q_i + ∂D'_ki/∂q_j − ∂D'_ij/∂q_k) q̇_i, with Ḋ' − 2C' skew; dD[k] = ∂D'/∂q_k."""
    n = len(qd)
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sp.Add(*[(dD[i][k, j] + dD[j][k, i] - dD[k][i, j]) / 2 * qd[i] for i in range(n)])
    return C


def free_dynamics(kin: Kinematics, runtime_inertia: bool = False) -> FreeDynamics:
    """D' from the links' Jacobians (mass_matrix_parts), C' by Christoffel symbols, g' = ∂V/∂q'.

    `runtime_inertia`: every link's mass, com and inertia and every motor inertia is a
    symbol of FreeDynamics.theta (none folded, none in kin.params), for a plant whose
    inertial parameters are set at run time; the geometry is the file's either way.
    """
    mech, q, qd = kin.mechanism, kin.q, kin.qdot
    p = kin.params
    gvec = sp.Matrix([param(p, internal_name("g", "x"), mech.gravity[0]),
                      param(p, internal_name("g", "y"), mech.gravity[1])])
    theta = theta_symbols(mech) if runtime_inertia else ()
    com_point = "com"
    if runtime_inertia:
        per = inertial_theta(mech)[1]
        masses = {link.name: theta[per * i] for i, link in enumerate(mech.links)}
        inertias = {link.name: theta[per * i + 3] for i, link in enumerate(mech.links)}
        local = dict(kin.locals)
        for i, link in enumerate(mech.links):
            local[(link.name, RUNTIME_COM)] = sp.Matrix(theta[per * i + 1:per * i + 3])
        kin = dataclasses.replace(kin, locals=local)
        com_point = RUNTIME_COM
    else:
        masses = {link.name: param(p, internal_name("m", link.name), link.mass) for link in mech.links}
        inertias = {link.name: param(p, internal_name("I", link.name), link.inertia) for link in mech.links}
    parts = mass_matrix_parts(kin, masses, inertias, com_point)
    n = len(q)
    D = sp.zeros(n, n)
    dD = [sp.zeros(n, n) for _ in range(n)]
    for (i, j), entry in parts.items():
        D[i, j] = D[j, i] = trig_sum(entry)
        for k in range(n):
            dD[k][i, j] = dD[k][j, i] = parts_diff(entry, q[k])
    V = sp.Integer(0)
    for link in mech.links:
        V -= masses[link.name] * (gvec.T * kin.point(PointRef(link.name, com_point)))[0]
    joint = kin.joint if kin.joint is not None else q     # the joints' own coordinates in q'
    for i, jt in enumerate(mech.joints):
        if jt.motor_inertia or runtime_inertia:
            rate = sp.Matrix([joint[i]]).jacobian(q)       # the joint's own rate, per q̇' (constant)
            assert not rate.free_symbols, "a joint coordinate is linear in q'"
            im = theta[len(theta) - len(mech.joints) + i] if runtime_inertia else param(
                p, internal_name("Im", jt.name), jt.motor_inertia)
            D += im * rate.T * rate
    C = christoffel(dD, qd)
    g = sp.Matrix([sp.diff(V, q[i]) for i in range(len(q))])
    T = (qd.T * D * qd)[0] / 2
    return FreeDynamics(kin, T, V, D, C, g, theta)
