"""functions.py - the registry: every named CasADi function (kernel) that a mechanism's C is built from."""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from .reduce import Reduced
from .sigma import Sigma
from .to_casadi import Translator


@dataclass(frozen=True)
class Kernel:
    """One CasADi function; `name` is its short name (the C symbol is <mechanism>_k_<name>); `doc` is ASCII, for C."""

    name: str
    doc: str
    function: ca.Function
    inputs: tuple[tuple[str, int], ...]
    outputs: tuple[tuple[str, int], ...]


@dataclass(frozen=True)
class Registry:
    """All kernels of one mechanism, and the sizes the C wrappers are written for."""

    mechanism: str
    n: int              # independent coordinates
    n_full: int         # free-system coordinates
    n_loops: int
    kernels: tuple[Kernel, ...]

    def __getitem__(self, name: str) -> Kernel:
        return next(k for k in self.kernels if k.name == name)


def _row_major(m: ca.SX) -> ca.SX:
    return ca.reshape(m.T, m.numel(), 1)


def register(red: Reduced, sig: Sigma) -> Registry:
    """Build every kernel: σ (closed form or Newton residual), the reduced model, C, g, V, det and q̈."""
    kin = red.free.kin
    mech = kin.mechanism
    n, n_full = len(red.indep), len(kin.q)
    m = len(red.passive)
    prefix = f"{mech.name}_k_"
    params = kin.params

    qp = ca.SX.sym("qp", n_full)
    qd = ca.SX.sym("qdot", n)
    inputs = {s: qp[i] for i, s in enumerate(kin.q)}
    inputs.update({s: qd[i] for i, s in enumerate(red.qdot)})
    t_model = Translator(inputs, params, red.defs)

    D = ca.reshape(t_model.matrix(red.D), n, n).T  # SymPy flattens row-major
    Cqd = t_model.matrix(red.Cqd)
    g = t_model.matrix(red.g)
    det = t_model(red.det)
    tau = ca.SX.sym("tau", n)
    qdd = ca.solve(D, tau - Cqd - g)

    specs = []
    if sig.kind == "closed":
        q = ca.SX.sym("q", n)
        t_sigma = Translator({s: q[i] for i, s in enumerate(sig.q)}, params, sig.defs)
        det_of = ca.Function("det", [qp], [det])
        sigma_qp = t_sigma.matrix(sig.qp)
        specs += [
            ("closure", "A^2+B^2 and A^2+B^2-C^2 of every loop: it closes iff the first is > 0 and the second >= 0",
             [("q", q)], [("reach", t_sigma.matrix(sig.reach)), ("margin", t_sigma.matrix(sig.margin))]),
            ("sigma", "q' = sigma(q), dependent angles wrapped to (-pi, pi], and det psi_q' there",
             [("q", q)], [("qp", sigma_qp), ("det", det_of(sigma_qp))]),
        ]
    else:
        specs.append(("det", "det psi_q' at q'", [("qp", qp)], [("det", det)]))
    phi_p = red.phi_q.extract(list(range(m)), list(red.passive))
    specs += [
        ("residual", "phi(q') and its Jacobian in the dependent coordinates (row-major)",
         [("qp", qp)], [("phi", t_model.matrix(red.phi)), ("J", _row_major(ca.reshape(t_model.matrix(phi_p), m, m).T))]),
        ("model", "D (row-major), C(q, qdot) qdot, g and det psi_q' at q'",
         [("qp", qp), ("qdot", qd)], [("D", _row_major(D)), ("Cqdot", Cqd), ("g", g), ("det", det)]),
        ("coriolis", "C(q, qdot) (row-major), with Ddot - 2C skew",
         [("qp", qp), ("qdot", qd)], [("C", _row_major(ca.reshape(t_model.matrix(red.C), n, n).T))]),
        ("gravity", "g(q) and det psi_q' at q'",
         [("qp", qp)], [("g", g), ("det", det)]),
        ("potential", "V(q'), J, zero on the base line",
         [("qp", qp)], [("V", t_model(red.V))]),
        ("dynamics", "qddot solving D qddot = tau - C qdot - g, and det psi_q'",
         [("qp", qp), ("qdot", qd), ("tau", tau)], [("qddot", qdd), ("det", det)]),
    ]
    opts = {"cse": True}
    kernels = []
    for name, doc, ins, outs in specs:
        fn = ca.Function(prefix + name, [x for _, x in ins], [y for _, y in outs],
                         [a for a, _ in ins], [b for b, _ in outs], opts)
        kernels.append(Kernel(name, doc, fn, tuple((a, x.numel()) for a, x in ins),
                              tuple((b, y.numel()) for b, y in outs)))
    return Registry(mech.name, n, n_full, len(mech.loops), tuple(kernels))
