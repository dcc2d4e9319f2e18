"""dynamics.py - Lagrange for the free system: D' from the kinetic energy, C' (Christoffel), g' from the potential."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .kinematics import Kinematics, param
from .mechanism import PointRef


@dataclass(frozen=True)
class FreeDynamics:
    """D'(q') q̈' + C'(q', q̇') q̇' + g'(q') = τ' for the cut-open mechanism (SI units)."""

    kin: Kinematics
    T: sp.Expr          # kinetic energy, J
    V: sp.Expr          # potential energy, J (zero on the base line)
    D: sp.Matrix        # D' (n' x n'), kg m^2
    C: sp.Matrix        # C' (n' x n'), Christoffel form
    g: sp.Matrix        # g' = dV/dq' (n' x 1), N m


def _tidy(expr: sp.Expr) -> sp.Expr:
    """Collapse sin²+cos² in one small entry of D' (never applied to whole matrices)."""
    return sp.trigsimp(sp.expand(expr))


def free_dynamics(kin: Kinematics) -> FreeDynamics:
    """Form T and V from link geometry, then D' = ∂²T/∂q̇'², C' by Christoffel symbols, g' = ∂V/∂q'."""
    mech, q, qd = kin.mechanism, kin.q, kin.qdot
    n = len(q)
    T = sp.Integer(0)
    V = sp.Integer(0)
    p = kin.params
    gvec = sp.Matrix([param(p, "gx", mech.gravity[0]), param(p, "gy", mech.gravity[1])])
    for link in mech.links:
        pose = kin.poses[link.name]
        com = kin.point(PointRef(link.name, "com"))
        m, inertia = param(p, f"m_{link.name}", link.mass), param(p, f"I_{link.name}", link.inertia)
        v = com.jacobian(q) * qd
        omega = (sp.Matrix([pose.theta]).jacobian(q) * qd)[0]
        T += m / 2 * (v.T * v)[0] + inertia / 2 * omega**2
        V -= m * (gvec.T * com)[0]
    joint_rates = kin.joint.jacobian(q) * qd if kin.joint is not None else qd   # the joints' own rates
    for i, joint in enumerate(mech.joints):
        if joint.motor_inertia:
            T += param(p, f"Im_{joint.name}", joint.motor_inertia) / 2 * joint_rates[i] ** 2

    D = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            D[i, j] = D[j, i] = _tidy(sp.diff(T, qd[i], qd[j]))
    dD = [D.diff(q[k]) for k in range(n)]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sum((dD[i][k, j] + dD[j][k, i] - dD[k][i, j]) / 2 * qd[i] for i in range(n))
    g = sp.Matrix([sp.diff(V, q[i]) for i in range(n)])
    return FreeDynamics(kin, T, V, D, C, g)
