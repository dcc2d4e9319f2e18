"""kernels_planar.py - the registry: every named CasADi function (kernel) that a mechanism's C is built from.

`derivation(mech, options)` is the one derivation the C of (mech, options) is
generated from, and `kernels(der)` its registry, built once per derivation.
"""
from __future__ import annotations

import dataclasses
import threading
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import sympy as sp

from codegen.derive.derivation import Derivation, derive
from codegen.derive.kinematics_planar import output_exprs
from codegen.derive.reduce_planar import DET_PHI_P, Reduced
from codegen.derive.sigma_planar import Sigma
from codegen.emit.dyad_det import divided_model, matching_sign, root_product, root_values
from codegen.emit.kernels_spatial import register_spatial
from codegen.emit.linalg import row_major, spd_solve
from codegen.emit.to_casadi import Translator
from codegen.spec.mechanism import Mechanism, Options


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
    n_outputs: int = 0  # values of the `outputs` kernel (0: the mechanism has none)
    n_theta: int = 0    # the plant's run-time inertial parameters (dynamics.inertial_theta); 0: none
    # Whether a model kernel reads a dependent angle of q' itself rather than only its
    # (cos, sin): the closed-form σ kernel leaves those angles to the C (atan2 of cs),
    # which then fills them in before any model kernel runs.
    model_angles: bool = True

    def __getitem__(self, name: str) -> Kernel:
        return next(k for k in self.kernels if k.name == name)


@dataclass(frozen=True)
class ClosedSigma:
    """A closed-form σ as CasADi: its inputs q and cq, reach and margin, and q' (per entry) with the
    (cos, sin) of its angles; the dependent angles are atan2 of those in qp_full, zero in qp_out."""

    q: ca.SX
    cq: ca.SX
    reach: ca.SX
    margin: ca.SX
    units: list            # per q' entry: (cos, sin) for an angle, None for a prismatic coordinate
    qp_full: list
    qp_out: ca.SX
    extra: tuple = ()      # closed_sigma's `extra` expressions (in σ's definitions), translated


# What the planar closed form's reach and margin are (a spatial one says its own)
DYAD_CLOSURE = "the loops' reach A^2+B^2 and margin A^2+B^2-C^2 (they close iff reach > 0 and margin >= 0)"


def closed_sigma(sig: Sigma, coords: list[sp.Symbol], revolute: list[bool], params: dict,
                 extra: tuple = ()) -> ClosedSigma:
    """The closed-form σ `sig` of the free coordinates `coords` in CasADi, from q and (cos, sin) of its angles;
    `extra`: further expressions in σ's definitions to translate with it (ClosedSigma.extra)."""
    n, n_full = len(sig.q), len(coords)
    q = ca.SX.sym("q", n)
    cq = ca.SX.sym("cq", 2 * n)     # (cos, sin) of each independent angle, from the C (one sincos each)
    qsym = list(sig.q)
    t_sigma = Translator({s: q[i] for i, s in enumerate(qsym)}, params, sig.defs + sig.trig_defs,
                         {s: (cq[2 * i], cq[2 * i + 1]) for i, s in enumerate(qsym)
                          if revolute[coords.index(s)]})
    units = [(t_sigma(p[0]), t_sigma(p[1])) if p is not None else None for p in sig.trig]
    angles = [i for i in range(n_full) if revolute[i] and coords[i] not in qsym]
    qp_full = [ca.atan2(units[i][1], units[i][0]) if i in angles else t_sigma(sig.qp[i]) for i in range(n_full)]
    qp_out = ca.vertcat(*[ca.SX(0) if i in angles else qp_full[i] for i in range(n_full)])
    return ClosedSigma(q, cq, t_sigma.matrix(sig.reach), t_sigma.matrix(sig.margin), units, qp_full, qp_out,
                       tuple(t_sigma(e) for e in extra))


def sigma_spec(cl: ClosedSigma, cs: ca.SX, rc: ca.SX, det: ca.SX, side: ca.SX, closure: str = DYAD_CLOSURE):
    """The `sigma` kernel's spec: (q, cq) -> reach, margin, qp, cs, rc, det, side (the closed path's contract)."""
    return ("sigma", f"{closure}, "
            "q' = sigma(q) with the dependent angles left zero (atan2 of rc gives them), (cos, sin) of every "
            "coordinate angle (zero for a prismatic one), (cos, sin) of each dependent joint angle in rc, "
            "det psi_q' there, and the assembly rule's side (>= 0 where it holds)",
            [("q", cl.q), ("cq", cl.cq)], [("reach", cl.reach), ("margin", cl.margin), ("qp", cl.qp_out),
                                          ("cs", cs), ("rc", rc), ("det", det), ("side", side)])


def fused_specs(cl: ClosedSigma, rc: ca.SX, det: ca.SX, side: ca.SX, qd: ca.SX, tau: ca.SX, model) -> list:
    """The specs of sigma_model, sigma_gravity and sigma_dynamics: σ's outputs but cs, then the model
    `model` = (D row-major, C qdot, g, qddot, pivots) already evaluated at σ(q)."""
    D, Cqd, g, qdd, pivots = model
    head = [("reach", cl.reach), ("margin", cl.margin), ("qp", cl.qp_out), ("rc", rc), ("det", det), ("side", side)]
    q, cq = cl.q, cl.cq
    return [
        ("sigma_model", "sigma's outputs but cs, then D (row-major), C(q, qdot) qdot and g",
         [("q", q), ("cq", cq), ("qdot", qd)], head + [("D", D), ("Cqdot", Cqd), ("g", g)]),
        ("sigma_gravity", "sigma's outputs but cs, then g(q)",
         [("q", q), ("cq", cq)], head + [("g", g)]),
        ("sigma_dynamics", "sigma's outputs but cs, then qddot solving D qddot = tau - C qdot - g, and the "
         "LDL^T pivots over D's diagonal",
         [("q", q), ("cq", cq), ("qdot", qd), ("tau", tau)], head + [("qddot", qdd), ("pivots", pivots)]),
    ]


def runtime_spec(specs: list, theta: ca.SX, want: str) -> list:
    """The spec `want` as `<want>_theta`, with the inertial parameters theta as its last input."""
    return [(name + "_theta", doc + ", the inertial parameters theta (run time) last of the inputs",
             ins + [("theta", theta)], outs) for name, doc, ins, outs in specs if name == want]


def build(prefix: str, specs: list) -> tuple[Kernel, ...]:
    """The CasADi functions of `specs` (name, doc, inputs, outputs), with common subexpressions shared."""
    opts = {"cse": True}
    kernels = []
    for name, doc, ins, outs in specs:
        fn = ca.Function(prefix + name, [x for _, x in ins], [y for _, y in outs],
                         [a for a, _ in ins], [b for b, _ in outs], opts)
        kernels.append(Kernel(name, doc, fn, tuple((a, x.numel()) for a, x in ins),
                              tuple((b, y.numel()) for b, y in outs)))
    return tuple(kernels)


def register(red: Reduced, sig: Sigma) -> Registry:
    """Build every kernel: σ (closed form) or the Newton residual and pose, the reduced model, C, g, V, det and q̈.

    A derivation with run-time inertia (red.free.theta) gives one kernel only, the plant's:
    `sigma_dynamics_theta` (closed form) or `dynamics_theta`, theta its last input.
    """
    kin = red.free.kin
    mech = kin.mechanism
    n, n_full = len(red.indep), len(kin.q)
    m = len(red.passive)
    prefix = f"{mech.name}_k_"
    params = kin.params

    revolute = [j.kind == "revolute" for j in mech.joints]
    qp = ca.SX.sym("qp", n_full)
    cs = ca.SX.sym("cs", 2 * n_full)
    qd = ca.SX.sym("qdot", n)
    tau = ca.SX.sym("tau", n)

    def trig_map(pairs: list) -> dict:
        return {s: pairs[i] for i, s in enumerate(kin.q) if revolute[i]}

    def cs_vector(pairs: list) -> ca.SX:
        return ca.vertcat(*[x for i in range(n_full) for x in (pairs[i] if revolute[i] else (ca.SX(0), ca.SX(0)))])

    # The model kernels take q' and (cos, sin) of its angles: a sine or cosine of a sum of
    # angles is then a few products, and no kernel calls sin or cos itself.
    inputs = {s: qp[i] for i, s in enumerate(kin.q)}
    inputs.update({s: qd[i] for i, s in enumerate(red.qdot)})
    theta = ca.SX.sym("theta", len(red.free.theta))
    inputs.update({s: theta[i] for i, s in enumerate(red.free.theta)})
    # det φ_p, the model's only divisor, is guarded: the fused kernels below evaluate the model
    # before the C has refused a singular q, and must not divide by zero there (see nonzero())
    det_p = next(sym for sym, _ in red.defs if sym.name == DET_PHI_P)
    t_model = Translator(inputs, params, red.defs, trig_map([(cs[2 * i], cs[2 * i + 1]) for i in range(n_full)]),
                         [det_p])

    D = ca.reshape(t_model.matrix(red.D), n, n).T  # SymPy flattens row-major
    Cqd = t_model.matrix(red.Cqd)
    g = t_model.matrix(red.g)
    det = t_model(red.det)
    qdd, pivots = spd_solve(D, tau - Cqd - g)

    specs = []
    if sig.kind == "closed":
        root_det = root_product(sig, len(mech.loops))     # ±2^n det φ_p, from σ's roots (dyad_det)
        cl = closed_sigma(sig, list(kin.q), revolute, params, () if root_det is None else (root_det,))
        units, qp_full = cl.units, cl.qp_full
        angles = [i for i in red.passive if revolute[i]]
        t_pose = Translator({s: qp_full[i] for i, s in enumerate(kin.q)}, params, red.defs, trig_map(units))
        # (cos, sin) of each dependent joint's own angle: the coordinate itself, or with link angles
        # its link's angle less its parent's, by the angle-sum rule
        joint = kin.joint if kin.joint is not None else kin.q
        rel = [(t_pose.unit(joint[i]) or (t_pose(sp.cos(joint[i])), t_pose(sp.sin(joint[i])))) if i in angles
               else (ca.SX(0), ca.SX(0)) for i in range(n_full)]
        # The assembly rule at q': >= 0 where it holds (a sign condition's coordinate, or det psi_q', times
        # the sign the rule asks for), so the C can refuse a q where the chosen branch breaks it
        side = (sig.rule[1] * t_pose(sig.rule[0]) if sig.rule is not None else sig.det_sign * t_pose(red.det))
        rc = ca.vertcat(*[x for pair in rel for x in pair])
        specs.append(sigma_spec(cl, cs_vector(units), rc, t_pose(red.det), side))
    else:
        units = [(ca.cos(qp[i]), ca.sin(qp[i])) for i in range(n_full)]
        t_pose = Translator({s: qp[i] for i, s in enumerate(kin.q)}, params, red.defs, trig_map(units))
        specs.append(("pose", "(cos, sin) of every angle of q' (zero for a prismatic coordinate) and det psi_q' at q'",
                      [("qp", qp)], [("cs", cs_vector(units)), ("det", t_pose(red.det))]))
    phi_p = red.phi_q.extract(list(range(m)), list(red.passive))
    if sig.kind == "closed":   # only reports the residual of sigma: from cs, like the model kernels
        t_phi, phi_in = t_model, [("qp", qp), ("cs", cs)]
    else:                      # Newton's iterate: from q' itself
        t_phi, phi_in = Translator(inputs, params, red.defs), [("qp", qp)]
    specs += [
        ("residual", "phi(q') and its Jacobian in the dependent coordinates (row-major)",
         phi_in, [("phi", t_phi.matrix(red.phi)), ("J", row_major(ca.reshape(t_phi.matrix(phi_p), m, m).T))]),
        ("model", "D (row-major), C(q, qdot) qdot, g and det psi_q' at q'",
         [("qp", qp), ("cs", cs), ("qdot", qd)], [("D", row_major(D)), ("Cqdot", Cqd), ("g", g), ("det", det)]),
        ("coriolis", "C(q, qdot) (row-major), with Ddot - 2C skew",
         [("qp", qp), ("cs", cs), ("qdot", qd)], [("C", row_major(ca.reshape(t_model.matrix(red.C), n, n).T))]),
        ("gravity", "g(q) and det psi_q' at q'",
         [("qp", qp), ("cs", cs)], [("g", g), ("det", det)]),
        ("potential", "V(q'), J, zero on the base line",
         [("qp", qp), ("cs", cs)], [("V", t_model(red.V))]),
        ("dynamics", "qddot solving D qddot = tau - C qdot - g, det psi_q', and the LDL^T pivots over D's diagonal",
         [("qp", qp), ("cs", cs), ("qdot", qd), ("tau", tau)], [("qddot", qdd), ("det", det), ("pivots", pivots)]),
    ]
    # the world poses of the file's `outputs` (none: no kernel, and no entry point in the C)
    poses = t_model.matrix(output_exprs(kin)) if mech.outputs else ca.SX(0, 1)
    if mech.outputs:
        specs.append(("outputs", "the world positions of the outputs' points and links (m) and each link's rotation "
                      "matrix (row-major), in the order of the output columns",
                      [("qp", qp), ("cs", cs)], [("out", poses)]))
    model_outputs = ca.vertcat(D.reshape((-1, 1)), Cqd, g, det, t_model.matrix(red.C), t_model(red.V),
                               t_model.matrix(red.phi), poses)
    model_angles = sig.kind != "closed" or any(
        ca.depends_on(model_outputs, qp[i]) for i in red.passive if revolute[i])
    if sig.kind == "closed":
        # σ and a model kernel in one: no (cos, sin) pairs through memory, one schedule for the compiler
        into = ca.vertcat(*qp_full) if model_angles else cl.qp_out
        fused, into_syms, into_vals = [row_major(D), Cqd, g, qdd, pivots], [qp, cs], [into, cs_vector(units)]
        signs = None if root_det is None else matching_sign(
            cl.q, cl.cq, [revolute[list(kin.q).index(s)] for s in sig.q], cl.reach, cl.margin, t_pose(det_p),
            cl.extra[0], len(mech.loops))   # det φ_p itself: det ψ_q' has the sign of q''s column order too
        if signs is not None:   # the same model, det φ_p and its reciprocal from σ's roots (dyad_det)
            fused, det_in, inv_in = divided_model(red, inputs, params, trig_map(
                [(cs[2 * i], cs[2 * i + 1]) for i in range(n_full)]), det_p, tau)
            into_syms, into_vals = into_syms + [det_in, inv_in], into_vals + list(
                root_values(cl.extra[0], signs, len(mech.loops)))
        Dq, Cq, gq, qddq, pivq = ca.substitute(fused, into_syms, into_vals)
        specs = [sp_ for sp_ in specs if sp_[0] not in ("model", "gravity", "dynamics")]   # replaced by these
        specs += fused_specs(cl, rc, t_pose(red.det), side, qd, tau, (Dq, Cq, gq, qddq, pivq))
    if red.free.theta:
        specs = runtime_spec(specs, theta, "sigma_dynamics" if sig.kind == "closed" else "dynamics")
    return Registry(mech.name, n, n_full, len(mech.loops), build(prefix, specs), poses.numel(),
                    model_angles=model_angles, n_theta=theta.numel())


_REGISTRIES: weakref.WeakKeyDictionary[Derivation, Registry] = weakref.WeakKeyDictionary()
_REGISTRIES_LOCK = threading.Lock()


def kernels(der: Derivation, stage: Callable[[str], None] | None = None) -> Registry:
    """The registry of `der` (register(der.red, der.sig)), built once per derivation and kept while it is.

    `stage("translate to CasADi")` is told when it is built, not when it is reused.
    """
    with _REGISTRIES_LOCK:
        hit = _REGISTRIES.get(der)
    if hit is not None:
        return hit
    registry = register_spatial(der) if der.red is None else register(der.red, der.sig)
    if stage:
        stage("translate to CasADi")
    with _REGISTRIES_LOCK:
        return _REGISTRIES.setdefault(der, registry)


def with_plant_kernel(der: Derivation, registry: Registry,
                      stage: Callable[[str], None] | None = None) -> Registry:
    """`registry` (kernels(der)) and the plant's kernel under run-time inertial parameters: what the C is
    generated from. That kernel comes from a derivation of its own (derive(..., runtime_inertia=True)), so the
    analyses, which need the nominal model only, never pay for it."""
    runtime = derive(der.mech, der.options, link_angles=der.link_angles, runtime_inertia=True)
    extra = register_spatial(runtime) if runtime.red is None else register(runtime.red, runtime.sig)
    if stage:
        stage("the plant's run-time kernel")
    return dataclasses.replace(registry, kernels=registry.kernels + extra.kernels, n_theta=extra.n_theta)


def derivation(mech: Mechanism, options: Options = Options(),
               stage: Callable[[str], None] | None = None) -> Derivation:
    """The derivation the C of (mech, options) is generated from, and every analysis and the rt-loop use.

    derive()'s own choice (link angles where σ has a closed form), unless a model
    kernel would then read a dependent angle itself (Registry.model_angles): the C
    fills q' with joint angles, so such a mechanism is derived in joint coordinates.
    Both derivations and the registry are cached, so a second call costs nothing.
    """
    der = derive(mech, options, stage=stage)
    if der.link_angles and kernels(der, stage).model_angles:
        der = derive(mech, options, link_angles=False, stage=stage)
    return der
