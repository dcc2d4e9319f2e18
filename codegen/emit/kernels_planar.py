"""kernels_planar.py - a planar mechanism's kernels: one builder for the closed-form σ path, one for the Newton path.

`kernels(der)` is the registry of a derivation (planar or spatial: kernels_spatial),
built once per derivation; `with_plant_kernel` adds the plant's kernel under run-time
inertial parameters, for generation only. What a kernel is, and every kernel's name
and doc, is kernel_registry's.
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
from codegen.emit.kernel_registry import (DYAD_CLOSURE, KernelSpec, Registry, actuation_kernels, build, closed_sigma,
                                          fused_kernels, passive_force, regressor_kernel, sigma_kernel, spec,
                                          with_theta)
from codegen.emit.kernels_spatial import register_spatial
from codegen.emit.linalg import row_major, spd_solve
from codegen.emit.to_casadi import Translator
from codegen.spec.mechanism_common import has_passive


@dataclass(frozen=True, eq=False)
class PlanarModel:
    """The reduced model of a planar derivation in CasADi, what both builders start from.

    The model kernels take q' and (cos, sin) of its angles (`cs`): a sine or cosine of a sum
    of angles is then a few products, and no kernel calls sin or cos itself.
    """

    red: Reduced
    revolute: list[bool]
    qp: ca.SX
    cs: ca.SX
    qd: ca.SX
    tau: ca.SX
    theta: ca.SX
    inputs: dict        # SymPy symbol -> SX: q', q̇ and theta
    det_p: sp.Symbol    # det φ_p, the model's only divisor (guarded in t_model)
    t_model: Translator
    D: ca.SX
    Cqd: ca.SX
    g: ca.SX
    det: ca.SX
    qdd: ca.SX
    pivots: ca.SX
    poses: ca.SX        # the world poses of the file's `outputs` (none: an empty column)

    def trig_map(self, pairs: list) -> dict:
        """Each revolute coordinate of q' -> its (cos, sin) in `pairs`."""
        return {s: pairs[i] for i, s in enumerate(self.red.free.kin.q) if self.revolute[i]}

    def cs_pairs(self) -> list:
        """The (cos, sin) input pairs, per entry of q'."""
        return [(self.cs[2 * i], self.cs[2 * i + 1]) for i in range(len(self.revolute))]

    def cs_vector(self, pairs: list) -> ca.SX:
        """`pairs` as the cs vector: (cos, sin) per entry of q', zeros for a prismatic coordinate."""
        return ca.vertcat(*[x for i, r in enumerate(self.revolute)
                            for x in (pairs[i] if r else (ca.SX(0), ca.SX(0)))])

    def model_outputs(self) -> ca.SX:
        """Everything a model kernel computes from q' and cs (what reading a dependent angle is tested on)."""
        red, t = self.red, self.t_model
        return ca.vertcat(self.D.reshape((-1, 1)), self.Cqd, self.g, self.det, t.matrix(red.C), t(red.V),
                          t.matrix(red.phi), self.poses)


def planar_model(red: Reduced) -> PlanarModel:
    """The reduced model `red` in CasADi: D, C q̇, g, det ψ_q', q̈ and the pivots, the outputs' poses."""
    kin = red.free.kin
    n, n_full = len(red.indep), len(kin.q)
    revolute = [j.kind == "revolute" for j in kin.mechanism.joints]
    qp = ca.SX.sym("qp", n_full)
    cs = ca.SX.sym("cs", 2 * n_full)
    qd = ca.SX.sym("qdot", n)
    tau = ca.SX.sym("tau", n)
    inputs = {s: qp[i] for i, s in enumerate(kin.q)}
    inputs.update({s: qd[i] for i, s in enumerate(red.qdot)})
    theta = ca.SX.sym("theta", len(red.free.theta))
    inputs.update({s: theta[i] for i, s in enumerate(red.free.theta)})
    # det φ_p, the model's only divisor, is guarded: the fused kernels evaluate the model
    # before the C has refused a singular q, and must not divide by zero there (see nonzero())
    det_p = next(sym for sym, _ in red.defs if sym.name == DET_PHI_P)
    trig = {s: (cs[2 * i], cs[2 * i + 1]) for i, s in enumerate(kin.q) if revolute[i]}
    t_model = Translator(inputs, kin.params, red.defs, trig, [det_p])
    D = ca.reshape(t_model.matrix(red.D), n, n).T  # SymPy flattens row-major
    Cqd = t_model.matrix(red.Cqd)
    g = t_model.matrix(red.g)
    det = t_model(red.det)
    qdd, pivots = spd_solve(D, tau - Cqd - g)
    poses = t_model.matrix(output_exprs(kin)) if kin.mechanism.outputs else ca.SX(0, 1)
    return PlanarModel(red, revolute, qp, cs, qd, tau, theta, inputs, det_p, t_model, D, Cqd, g, det, qdd, pivots,
                       poses)


def _residual(pm: PlanarModel, t_phi: Translator, phi_in: list) -> KernelSpec:
    """The residual kernel: φ(q') and its Jacobian in the dependent coordinates, translated by `t_phi`."""
    red = pm.red
    m = len(red.passive)
    phi_p = red.phi_q.extract(list(range(m)), list(red.passive))
    return spec("residual", phi_in, [("phi", t_phi.matrix(red.phi)),
                                     ("J", row_major(ca.reshape(t_phi.matrix(phi_p), m, m).T))])


def _coriolis_potential_outputs(pm: PlanarModel) -> tuple[KernelSpec, KernelSpec, list[KernelSpec]]:
    """The coriolis and potential kernels, and the optional ones: outputs, the actuators' (actuation,
    actuator_force) and the springs' (passive_force), each only if the mechanism has what it computes."""
    red, t, n = pm.red, pm.t_model, len(pm.red.indep)
    kin = red.free.kin
    mech = kin.mechanism
    state = [("qp", pm.qp), ("cs", pm.cs)]
    coriolis = spec("coriolis", state + [("qdot", pm.qd)], [("C", row_major(ca.reshape(t.matrix(red.C), n, n).T))])
    potential = spec("potential", state, [("V", t(red.V))], datum="on the base line")
    optional = [spec("outputs", state, [("out", pm.poses)])] if mech.outputs else []
    if mech.actuators or has_passive(mech):
        # ρ in joint coordinates, which the C's q' holds: ρ is in the derivation's own (link angles, where it uses
        # them), and joint = M own with M constant and integer
        joint = kin.joint if kin.joint is not None else kin.q
        M = ca.DM([[float(x) for x in row] for row in joint.jacobian(kin.q).tolist()])
        rho = ca.mtimes(M, ca.reshape(t.matrix(list(red.rho)), n, len(pm.revolute)).T)   # SymPy flattens row-major
        optional += actuation_kernels(mech, rho, pm.qp, state)       # [] without [[actuator]] tables
        if has_passive(mech):
            optional.append(spec("passive_force", state + [("qdot", pm.qd)],
                                 [("passive", passive_force(mech, pm.qp, rho, pm.qd))]))
    return coriolis, potential, optional


def closed_form_kernels(pm: PlanarModel, sig: Sigma) -> tuple[list[KernelSpec], bool]:
    """The closed-form path's kernels: sigma, residual, coriolis, potential (outputs), then σ fused with the
    model (sigma_model, sigma_gravity, sigma_dynamics); with run-time inertia sigma_dynamics_theta only.
    And whether a model kernel reads a dependent angle (Registry.model_angles)."""
    red = pm.red
    kin = red.free.kin
    mech = kin.mechanism
    n_full, n_loops = len(kin.q), len(mech.loops)
    revolute = pm.revolute
    root_det = root_product(sig, n_loops)     # ±2^n det φ_p, from σ's roots (dyad_det)
    cl = closed_sigma(sig, list(kin.q), revolute, kin.params, () if root_det is None else (root_det,))
    units, qp_full = cl.units, cl.qp_full
    angles = [i for i in red.passive if revolute[i]]
    t_pose = Translator({s: qp_full[i] for i, s in enumerate(kin.q)}, kin.params, red.defs, pm.trig_map(units))
    # (cos, sin) of each dependent joint's own angle: the coordinate itself, or with link angles
    # its link's angle less its parent's, by the angle-sum rule
    joint = kin.joint if kin.joint is not None else kin.q
    rel = [(t_pose.unit(joint[i]) or (t_pose(sp.cos(joint[i])), t_pose(sp.sin(joint[i])))) if i in angles
           else (ca.SX(0), ca.SX(0)) for i in range(n_full)]
    # The assembly rule at q': >= 0 where it holds (a sign condition's coordinate, or det psi_q', times
    # the sign the rule asks for), so the C can refuse a q where the chosen branch breaks it
    side = (sig.rule[1] * t_pose(sig.rule[0]) if sig.rule is not None else sig.det_sign * t_pose(red.det))
    rc = ca.vertcat(*[x for pair in rel for x in pair])
    model_angles = any(ca.depends_on(pm.model_outputs(), pm.qp[i]) for i in red.passive if revolute[i])
    # σ and a model kernel in one: no (cos, sin) pairs through memory, one schedule for the compiler
    into = ca.vertcat(*qp_full) if model_angles else cl.qp_out
    fused = [row_major(pm.D), pm.Cqd, pm.g, pm.qdd, pm.pivots]
    into_syms, into_vals = [pm.qp, pm.cs], [into, pm.cs_vector(units)]
    signs = None if root_det is None else matching_sign(
        cl.q, cl.cq, [revolute[list(kin.q).index(s)] for s in sig.q], cl.reach, cl.margin, t_pose(pm.det_p),
        cl.extra[0], n_loops)   # det φ_p itself: det ψ_q' has the sign of q''s column order too
    if signs is not None:   # the same model, det φ_p and its reciprocal from σ's roots (dyad_det)
        fused, det_in, inv_in = divided_model(red, pm.inputs, kin.params, pm.trig_map(pm.cs_pairs()), pm.det_p,
                                              pm.tau)
        into_syms, into_vals = into_syms + [det_in, inv_in], into_vals + list(root_values(cl.extra[0], signs,
                                                                                           n_loops))
    model = ca.substitute(fused, into_syms, into_vals)
    det = t_pose(red.det)
    if red.free.theta:
        return fused_kernels(cl, rc, det, side, pm.qd, pm.tau, model, pm.theta), model_angles
    # the residual of sigma, for reports only: from cs, like the model kernels
    residual = _residual(pm, pm.t_model, [("qp", pm.qp), ("cs", pm.cs)])
    coriolis, potential, outputs = _coriolis_potential_outputs(pm)
    return ([sigma_kernel(cl, pm.cs_vector(units), rc, det, side, DYAD_CLOSURE), residual, coriolis, potential,
             *outputs, *fused_kernels(cl, rc, det, side, pm.qd, pm.tau, model)], model_angles)


def newton_kernels(pm: PlanarModel) -> list[KernelSpec]:
    """The Newton path's kernels: pose, residual, model, coriolis, gravity, potential, dynamics (outputs);
    with run-time inertia dynamics_theta only."""
    red = pm.red
    state, qd = [("qp", pm.qp), ("cs", pm.cs)], [("qdot", pm.qd)]
    dynamics = spec("dynamics", state + qd + [("tau", pm.tau)],
                    [("qddot", pm.qdd), ("det", pm.det), ("pivots", pm.pivots)])
    if red.free.theta:
        return [with_theta(dynamics, pm.theta)]
    kin = red.free.kin
    units = [(ca.cos(pm.qp[i]), ca.sin(pm.qp[i])) for i in range(len(kin.q))]
    t_pose = Translator({s: pm.qp[i] for i, s in enumerate(kin.q)}, kin.params, red.defs, pm.trig_map(units))
    pose = spec("pose", [("qp", pm.qp)], [("cs", pm.cs_vector(units)), ("det", t_pose(red.det))],
                and_det=" and det psi_q' at q'")
    # Newton's iterate: from q' itself
    residual = _residual(pm, Translator(pm.inputs, kin.params, red.defs), [("qp", pm.qp)])
    coriolis, potential, outputs = _coriolis_potential_outputs(pm)
    return [pose, residual,
            spec("model", state + qd, [("D", row_major(pm.D)), ("Cqdot", pm.Cqd), ("g", pm.g), ("det", pm.det)]),
            coriolis,
            spec("gravity", state, [("g", pm.g), ("det", pm.det)]),
            potential, dynamics, *outputs]


def register(red: Reduced, sig: Sigma) -> Registry:
    """Every kernel of a planar derivation, by its path's builder (closed_form_kernels, newton_kernels).

    A derivation with run-time inertia (red.free.theta) gives the plant's kernel,
    `sigma_dynamics_theta` (closed form) or `dynamics_theta`, theta its last input, and the
    `regressor` (kernel_registry.regressor_kernel), differentiated in theta.
    """
    pm = planar_model(red)
    if sig.kind == "closed":
        specs, model_angles = closed_form_kernels(pm, sig)
    else:
        specs, model_angles = newton_kernels(pm), True
    mech = red.free.kin.mechanism
    if red.free.theta:
        specs.append(regressor_kernel(mech, [("qp", pm.qp), ("cs", pm.cs)], pm.qd, pm.D, pm.Cqd, pm.g, pm.theta))
    return Registry(mech.name, len(red.indep), len(red.free.kin.q), len(mech.loops), build(f"{mech.name}_k_", specs),
                    pm.poses.numel(), model_angles=model_angles, n_theta=pm.theta.numel(),
                    n_actuators=len(mech.actuators))


def registry_of(der: Derivation) -> Registry:
    """The kernels of `der`, by the planar or the spatial builder (not cached: see kernels)."""
    return register_spatial(der) if der.red is None else register(der.red, der.sig)


_REGISTRIES: weakref.WeakKeyDictionary[Derivation, Registry] = weakref.WeakKeyDictionary()
_REGISTRIES_LOCK = threading.Lock()


def kernels(der: Derivation, stage: Callable[[str], None] | None = None) -> Registry:
    """The registry of `der` (registry_of(der)), built once per derivation and kept while it is.

    `stage("translate to CasADi")` is told when it is built, not when it is reused.
    """
    with _REGISTRIES_LOCK:
        hit = _REGISTRIES.get(der)
    if hit is not None:
        return hit
    registry = registry_of(der)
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
    extra = registry_of(runtime)
    regressor = next(k.function for k in extra.kernels if k.name == "regressor")
    qp_in, Y = regressor.sx_in(0), regressor.sx_out(0)
    coords, kinds = der.mech.coordinates, der.mech.coordinate_kinds
    angles = [coords.index(c) for c in der.mech.passive if kinds[coords.index(c)] == "revolute"]
    if not registry.model_angles and any(ca.depends_on(Y, qp_in[i]) for i in angles):
        raise AssertionError(f"{der.mech.name}: the regressor reads a dependent angle the C leaves zero")
    if stage:
        stage("the plant's run-time kernel")
    return dataclasses.replace(registry, kernels=registry.kernels + extra.kernels, n_theta=extra.n_theta)
