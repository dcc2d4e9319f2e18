"""ident_refit.py - a reference least squares on issue 25's test logs, with the independent models' regressor.

Not ccgen's identification: a yardstick for it, showing what the logs allow. The regressor comes from the
numpy models (tests/ident_models.py) by linearity: u is linear in the standard parameters pi (per link
mass, first moment m c and inertia about the link origin I_o = I + m (|c|^2 1 - c c^T); the motor
inertias), so column i is (u(pi0 + s e_i) - u(pi0)) / s at the same kinematics (exact to rounding).
`reference_fit(plant, log)` filters the log (ident_plants.differentiate), subsamples it, and solves
pi = pi0 + pinv(Y) (u - Y pi0): the least squares change from the nominal pi0, so the directions the
data do not see keep the nominal values (rank by a relative singular value cutoff). `fitted_file` writes
the result as a mechanism file (the built-in's, with the fitted numbers), which `validation_error` scores.

Standard parameter order: RPDR per link 1..4 (m, mcx, mcy, Io), then the two motor inertias (18);
Delta per arm 1..3, then per forearm 1..3, (m, mcx, mcy, mcz, Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the
origin, then the platform mass, then the three motor inertias (64); `parameter_names(which)`.
For the `fit` part's interface, `functools.partial(regressor, which)` is a callable Y(q, qd, qdd) -> (N, n, p).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

import ident_models as im
import ident_plants as ip
import numeric_rpdr as nr

Array = np.ndarray
_IDX6 = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _spatial_std(m, c, inertia) -> list[float]:
    c, i = np.asarray(c, dtype=float), np.asarray(inertia, dtype=float)
    io = i + m * (c @ c * np.eye(3) - np.outer(c, c))
    return [m, *(m * c), *(io[a, b] for a, b in _IDX6)]


def _spatial_body(x) -> tuple[float, tuple, tuple]:
    m, mc = x[0], np.asarray(x[1:4])
    io = np.zeros((3, 3))
    for v, (a, b) in zip(x[4:], _IDX6):
        io[a, b] = io[b, a] = v
    c = mc / m
    ic = io - m * (c @ c * np.eye(3) - np.outer(c, c))
    return float(m), tuple(float(v) for v in c), tuple(tuple(float(v) for v in row) for row in ic)


def standard(which: str, p) -> Array:
    """pi of inertial parameters p (a payload folded into its body)."""
    if which == "rpdr":
        out = []
        for k in range(4):
            m, c, i = p.mass[k], p.com[k], p.inertia[k]
            if k == p.payload[1] and p.payload[0]:
                m, c, i = ip.fold_point_mass(m, c, i, p.payload[0], p.payload[2])
            out += [m, m * c[0], m * c[1], i + m * (c[0] ** 2 + c[1] ** 2)]
        return np.array(out + list(p.motor))
    out = []
    for i in range(3):
        out += _spatial_std(p.arm_mass[i], p.arm_com[i], p.arm_inertia[i])
    for i in range(3):
        out += _spatial_std(p.fore_mass[i], p.fore_com[i], p.fore_inertia[i])
    return np.array(out + [p.platform_mass + p.payload] + list(p.motor))


def inertial(which: str, pi: Array):
    """The inertial parameters of pi (no payload: it is in its body's numbers)."""
    if which == "rpdr":
        mass, com, inertia = [], [], []
        for k in range(4):
            m, mx, my, io = pi[4 * k:4 * k + 4]
            c = (mx / m, my / m)
            mass.append(float(m))
            com.append((float(c[0]), float(c[1])))
            inertia.append(float(io - m * (c[0] ** 2 + c[1] ** 2)))
        return im.RpdrInertia(tuple(mass), tuple(com), tuple(inertia), (float(pi[16]), float(pi[17])))
    bodies = [_spatial_body(pi[10 * k:10 * k + 10]) for k in range(6)]
    return im.DeltaInertia(tuple(b[0] for b in bodies[:3]), tuple(b[1] for b in bodies[:3]),
                           tuple(b[2] for b in bodies[:3]), tuple(b[0] for b in bodies[3:]),
                           tuple(b[1] for b in bodies[3:]), tuple(b[2] for b in bodies[3:]),
                           float(pi[60]), tuple(float(v) for v in pi[61:64]))


def parameter_names(which: str) -> list[str]:
    """Names of pi's entries, in `standard`'s order (the `fit` part's regressor interface takes them)."""
    if which == "rpdr":
        return [f"link{k}.{x}" for k in range(1, 5) for x in ("m", "mcx", "mcy", "Io")] + ["q1.motor", "q2.motor"]
    body = ("m", "mcx", "mcy", "mcz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
    links = [f"arm{i}" for i in range(1, 4)] + [f"forearm{i}" for i in range(1, 4)]
    return [f"{l}.{x}" for l in links for x in body] + ["platform.m"] + [f"theta{i}.motor" for i in range(1, 4)]


def regressor(which: str, q: Array, qd: Array, qdd: Array) -> Array:
    """Y (N, n, p) with u = Y pi, from the independent model by columns of differences about the nominal."""
    pi0 = standard(which, im.RPDR_NOMINAL if which == "rpdr" else im.DELTA_NOMINAL)
    steps = np.where(np.abs(pi0) > 0, 0.1 * np.abs(pi0), 1e-3)
    variants = [pi0] + [pi0 + s * e for s, e in zip(steps, np.eye(pi0.size))]
    if which == "rpdr":
        models = [im.RpdrModel(inertial(which, v)) for v in variants]
        out = []
        for a, b, c in zip(q, qd, qdd):
            qp = nr.sigma_newton(a)
            r = nr.rho(qp)
            qdp = r @ b
            jp = nr.phi_jacobian(qp)[:, 2:]
            bb = np.r_[0.0, 0.0, -np.linalg.solve(jp, nr.constraint_bias(qp, qdp))]
            qddp = r @ c + bb
            us = []
            for mdl in models:
                dm, bias, grav = mdl.free(qp, qdp)
                us.append(r.T @ (dm @ qddp + bias + grav))
            out.append(np.stack([(u - us[0]) / s for u, s in zip(us[1:], steps)], axis=1))
        return np.array(out)
    dmods = [im.DeltaModel(inertial(which, v)) for v in variants]
    base = dmods[0]
    out = []
    for a, b, c in zip(q, qd, qdd):
        sg = base.sigma(a)
        J, Jd = base.jacobian(sg), base.jacobian_dot(sg, b)
        xdd = J @ c + Jd @ b
        us = [J.T @ (mdl.M @ xdd + mdl.G) for mdl in dmods]
        out.append(np.stack([(u - us[0]) / s for u, s in zip(us[1:], steps)], axis=1))
    return np.array(out)


def reference_fit(plant: ip.Plant, log: ip.RunLog, cutoff_hz: float = 20.0, every: int = 10,
                  edge_s: float = 1.0, rcond: float = 1e-6) -> tuple[Array, int]:
    """(pi, rank): the least squares change from the nominal on the filtered log (every `every`-th sample,
    edges cut), each joint's rows weighted by 1 / its RMS torque."""
    q, qd, qdd, u = ip.differentiate(log, cutoff_hz=cutoff_hz)
    k = np.arange(int(edge_s * ip.RATE_HZ), q.shape[0] - int(edge_s * ip.RATE_HZ), every)
    Y = regressor(plant.which, q[k], qd[k], qdd[k])
    w = 1.0 / np.sqrt(np.mean(u[k] ** 2, axis=0))
    A = (Y * w[None, :, None]).reshape(-1, Y.shape[2])
    pi0 = standard(plant.which, im.RPDR_NOMINAL if plant.which == "rpdr" else im.DELTA_NOMINAL)
    rhs = ((u[k] - Y @ pi0) * w).ravel()
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    rank = int(np.sum(s > rcond * s[0]))
    dpi = Vt[:rank].T @ ((U[:, :rank].T @ rhs) / s[:rank])
    return pi0 + dpi, rank


def fitted_file(plant: ip.Plant, pi: Array, path: Path) -> Path:
    """The built-in's file with the fitted standard parameters pi."""
    return ip.plant_file(plant.which, inertial(plant.which, pi), Path(path))


def validation_error_pi(plant: ip.Plant, pi: Array, u_true: Array | None = None, every: int = 1) -> float:
    """validation_error of the standard parameters pi without a file (u = Y pi on the validation samples,
    every `every`-th): the metric for a pi that is not physical (the plain least squares' may not be)."""
    _, q, qd, qdd = ip.validation_samples(plant)
    u_true = ip.true_torque(plant) if u_true is None else u_true
    Y = regressor(plant.which, q[::every], qd[::every], qdd[::every])
    return ip.relative_rms(Y @ pi, u_true[::every])
