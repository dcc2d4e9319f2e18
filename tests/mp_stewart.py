"""mp_stewart.py - an independent mpmath model (40 digits) of the Stewart platform's geometry, for the tests.

Written from stewart.toml's header, not from codegen: base joints B_i on radius
0.50 m at z = 0, at [-15, 15, 105, 135, 225, 255] deg; platform joints a_i on
radius 0.30 m in the platform frame, at [-45, 45, 75, 165, 195, 285] deg; leg i
runs from B_i to W_i = p + R a_i, its length is |W_i - B_i|. Home: p = (0, 0,
0.9) m, R = I. The 6 x 6 matrix of the platform's type-2 condition has rows
(n_i^T, (R a_i x n_i)^T), n_i = (W_i - B_i)/|W_i - B_i|; a pose is written as
(x, y, z) m and (roll, pitch, yaw) deg with R = Rz(yaw) Ry(pitch) Rx(roll).
"""
from __future__ import annotations

import mpmath as mp

mp.mp.dps = 40

BASE_R, BASE_DEG = mp.mpf("0.5"), (-15, 15, 105, 135, 225, 255)
PLAT_R, PLAT_DEG = mp.mpf("0.3"), (-45, 45, 75, 165, 195, 285)
HOME = (mp.mpf(0), mp.mpf(0), mp.mpf("0.9"))


def _ring(r: mp.mpf, degs: tuple[int, ...]) -> list[mp.matrix]:
    return [mp.matrix([r * mp.cos(mp.radians(d)), r * mp.sin(mp.radians(d)), 0]) for d in degs]


B = _ring(BASE_R, BASE_DEG)
A = _ring(PLAT_R, PLAT_DEG)


def rotation(roll_deg: object, pitch_deg: object, yaw_deg: object) -> mp.matrix:
    """Rz(yaw) Ry(pitch) Rx(roll), the angles in degrees (strings or floats, taken exactly)."""
    r, p, y = (mp.radians(mp.mpf(v)) for v in (roll_deg, pitch_deg, yaw_deg))
    Rx = mp.matrix([[1, 0, 0], [0, mp.cos(r), -mp.sin(r)], [0, mp.sin(r), mp.cos(r)]])
    Ry = mp.matrix([[mp.cos(p), 0, mp.sin(p)], [0, 1, 0], [-mp.sin(p), 0, mp.cos(p)]])
    Rz = mp.matrix([[mp.cos(y), -mp.sin(y), 0], [mp.sin(y), mp.cos(y), 0], [0, 0, 1]])
    return Rz * Ry * Rx


def _cross(u: mp.matrix, v: mp.matrix) -> mp.matrix:
    return mp.matrix([u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]])


def legs(position: object, rpy_deg: object) -> tuple[list[mp.matrix], list[mp.matrix]]:
    """The leg vectors W_i - B_i and R a_i at a pose."""
    p = mp.matrix([mp.mpf(v) for v in position])     # type: ignore[attr-defined]
    R = rotation(*rpy_deg)                            # type: ignore[misc]
    Ra = [R * a for a in A]
    return [p + ra - b for ra, b in zip(Ra, B)], Ra


def leg_lengths(position: object, rpy_deg: object) -> list[mp.mpf]:
    """The six leg lengths at a pose, m."""
    return [mp.norm(v) for v in legs(position, rpy_deg)[0]]


def jacobian(position: object, rpy_deg: object) -> mp.matrix:
    """The 6 x 6 matrix of rows (n_i^T, (R a_i x n_i)^T)."""
    L, Ra = legs(position, rpy_deg)
    J = mp.matrix(6, 6)
    for i, (v, ra) in enumerate(zip(L, Ra)):
        n = v / mp.norm(v)
        m = _cross(ra, n)
        for k in range(3):
            J[i, k], J[i, 3 + k] = n[k], m[k]
    return J


def sigma_ratio(position: object, rpy_deg: object) -> mp.mpf:
    """sigma_min / sigma_max of the matrix at a pose."""
    s = mp.svd_r(jacobian(position, rpy_deg), compute_uv=False)
    return min(s) / max(s)


def det(position: object, rpy_deg: object) -> mp.mpf:
    return mp.det(jacobian(position, rpy_deg))


def yaw_singularity(z: object, lo: object = 1, hi: object = 179, sign: int = 1, tol: object = "1e-30") -> mp.mpf:
    """The yaw (deg) in [lo, hi] (times sign) where det vanishes turning the platform about the vertical axis
    through its centre at height z, by bisection to tol deg; the bracket must hold one sign change."""
    def f(y: mp.mpf) -> mp.mpf:
        return det((0, 0, z), (0, 0, sign * y))
    a, b = mp.mpf(lo), mp.mpf(hi)
    fa, fb = f(a), f(b)
    assert fa * fb < 0, "no sign change of det in the bracket"
    while b - a > mp.mpf(tol):
        m = (a + b) / 2
        fm = f(m)
        if fa * fm <= 0:
            b = m
        else:
            a, fa = m, fm
    return sign * (a + b) / 2
