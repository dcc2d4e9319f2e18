"""kernel_registry.py - what a kernel is: its spec, the kernels' names and docs (one table), the Registry.

A kernel is one named CasADi function the C of a mechanism is built from. Its builders
(kernels_planar: the closed-form and Newton paths; kernels_spatial: the spatial one) each
return their final list of KernelSpec, which `build` turns into CasADi functions. The docs
below end up in the generated C (a comment above each kernel's wrapper), so their text is
part of the output: change one and the generated files change with it.

The closed path's pieces that the planar and the spatial builders share (σ in CasADi,
the `sigma` kernel and σ fused with the model) are here too, so neither imports the other.
"""
from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import casadi as ca
import sympy as sp

from codegen.derive.dynamics_planar import regressor_columns, regressor_theta0
from codegen.derive.sigma_planar import Sigma
from codegen.emit.linalg import row_major
from codegen.emit.to_casadi import Translator
from codegen.spec.mechanism_common import Mechanism
from codegen.spec.mechanism_spatial import SpatialJoint

Port = tuple[str, ca.SX]        # a kernel's input or output: its name and its value (SX, a column)

# Every kernel's name and its doc, ASCII (it is a C comment). A field in braces is the path's:
# {closure} what the closed form's reach and margin are (DYAD_CLOSURE, SPHERE_CLOSURE), {datum}
# where V is zero, {and_det} the pose kernel's det output (the planar Newton path has one).
DOCS: dict[str, str] = {
    "sigma": "{closure}, q' = sigma(q) with the dependent angles left zero (atan2 of rc gives them), (cos, sin) "
             "of every coordinate angle (zero for a prismatic one), (cos, sin) of each dependent joint angle in "
             "rc, det psi_q' there, and the assembly rule's side (>= 0 where it holds)",
    "pose": "(cos, sin) of every angle of q' (zero for a prismatic coordinate){and_det}",
    "newton_step": "phi(q'), the Newton step dx solving phi_p dx = -phi, and det psi_q'",
    "residual": "phi(q') and its Jacobian in the dependent coordinates (row-major)",
    "dropped": "the loops' dropped rows (each loop's p_a - p_b in its frame's axes, m): zero on the motion",
    "model": "D (row-major), C(q, qdot) qdot, g and det psi_q' at q'",
    "coriolis": "C(q, qdot) (row-major), with Ddot - 2C skew",
    "gravity": "g(q) and det psi_q' at q'",
    "potential": "V(q'), J, zero {datum}",
    "dynamics": "qddot solving D qddot = tau - C qdot - g, det psi_q', and the LDL^T pivots over D's diagonal",
    "outputs": "the world positions of the outputs' points and links (m) and each link's rotation matrix "
               "(row-major), in the order of the output columns",
    "actuation": "B(q) = rho^T b (row-major, n x m): the generalized force on q of a unit force of each actuator, "
                 "and the actuators' lengths L = b^T q' (b: the moment arms on q')",
    "actuator_force": "each actuator's force f = gain c + bias0 + bias1 L + bias2 Ldot, c being ctrl clamped to "
                      "ctrlrange and f then clamped to forcerange where the file gives them (MuJoCo's fixed gain "
                      "and affine bias)",
    "passive_force": "the joints' spring and damper force in the independent coordinates, rho^T Q' with "
               "Q'_i = -x (k + s1 x + s2 x^2) - v (d + d1 |v| + d2 v^2), x = q'_i - springref_i, v = qdot'_i "
               "(q' joint coordinates; MuJoCo's joint spring and damper)",
    "sigma_model": "sigma's outputs but cs, then D (row-major), C(q, qdot) qdot and g",
    "sigma_gravity": "sigma's outputs but cs, then g(q)",
    "sigma_dynamics": "sigma's outputs but cs, then qddot solving D qddot = tau - C qdot - g, and the LDL^T "
                      "pivots over D's diagonal",
    "regressor": "Y(q, qdot, qddot) (row-major, n x p) with D qddot + C qdot + g = Y pi, pi the links' standard "
                 "inertial parameters and the motor inertias (dynamics.regressor_columns)",
}
# The plant's kernel under run-time inertial parameters: <name>_theta, its doc with this appended
THETA_SUFFIX, THETA_DOC = "_theta", ", the inertial parameters theta (run time) last of the inputs"
# What the closed form's reach and margin are: the planar dyads', the three spheres' (sigma_spatial_closed)
DYAD_CLOSURE = "the loops' reach A^2+B^2 and margin A^2+B^2-C^2 (they close iff reach > 0 and margin >= 0)"
SPHERE_CLOSURE = ("per loop the reach |d|^2 gamma_i^2 (the sphere centres span a plane and universal joint i reaches "
                  "its forearm) and the margin L_1^2 - |x_0|^2 (they close iff reach > 0 and margin >= 0)")


@dataclass(frozen=True)
class KernelSpec:
    """What one kernel computes: its short name, its doc (ASCII, for C), its inputs and outputs in order."""

    name: str
    doc: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]


def spec(name: str, inputs: Iterable[Port], outputs: Iterable[Port], **fields: str) -> KernelSpec:
    """The kernel `name` with its doc from DOCS, `fields` filling that doc's braces."""
    return KernelSpec(name, DOCS[name].format(**fields), tuple(inputs), tuple(outputs))


def with_theta(kernel: KernelSpec, theta: ca.SX) -> KernelSpec:
    """`kernel` as the plant's `<name>_theta`, with the inertial parameters theta as its last input."""
    return KernelSpec(kernel.name + THETA_SUFFIX, kernel.doc + THETA_DOC, kernel.inputs + (("theta", theta),),
                      kernel.outputs)


def passive_force(mech: Mechanism, qp: ca.SX, rho: ca.SX, qd: ca.SX) -> ca.SX:
    """The joints' springs and dampers in the independent coordinates: rho^T Q' with, per coordinate of q'
    (joint coordinates), x = q'_i - springref, v = qdot'_i (qdot' = rho qdot) and
    Q'_i = -x (stiffness + s1 x + s2 x^2) - v (damping + d1 |v| + d2 v^2) (mechanism_common.Spring: MuJoCo's
    joint spring and damper), so that D qddot + C qdot + g = passive + u, MuJoCo's sign (its qfrc_passive). A
    spherical joint's damping d acts on its angular velocity omega = A qdot'_s (A: its rotated axes; |omega|^2 =
    v^T A^T A v whatever the frame): Q'_s = -d A^T A v, MuJoCo's ball damping in the chart."""
    qdp = ca.mtimes(rho, qd)
    springs = {s.coordinate: s for s in mech.springs}
    terms = []
    for i, c in enumerate(mech.coordinates):
        s = springs.get(c)
        term = ca.SX(0)
        if s is not None and (s.stiffness or any(s.stiffnesspoly)):
            x = qp[i] - s.springref
            s1, s2 = s.stiffnesspoly
            term -= x * (s.stiffness + s1 * x + s2 * x * x) if (s1 or s2) else s.stiffness * x
        if s is not None and (s.damping or any(s.dampingpoly)):
            v = qdp[i]
            d1, d2 = s.dampingpoly
            term -= v * (s.damping + d1 * ca.fabs(v) + d2 * v * v) if (d1 or d2) else s.damping * v
        terms.append(term)
    for j in mech.joints:
        s = springs.get(f"{j.name}_1") if isinstance(j, SpatialJoint) and j.kind == "spherical" else None
        if isinstance(j, SpatialJoint) and s is not None and s.damping:
            # A^T A = [[1, 0, h s2], [0, 1, 0], [h s2, 0, 1]], s2 = sin q2, h = a1 . (a2 x a3) = +-1 (z, y, x: -1)
            a1, a2, a3 = j.axes
            h = (a1[0] * (a2[1] * a3[2] - a2[2] * a3[1]) - a1[1] * (a2[0] * a3[2] - a2[2] * a3[0])
                 + a1[2] * (a2[0] * a3[1] - a2[1] * a3[0]))
            i1, i2, i3 = (mech.coordinates.index(f"{j.name}_{k}") for k in (1, 2, 3))
            hs2 = round(h) * ca.sin(qp[i2])
            terms[i1] -= s.damping * hs2 * qdp[i3]
            terms[i3] -= s.damping * hs2 * qdp[i1]
    return ca.mtimes(rho.T, ca.vertcat(*terms))


def regressor_kernel(mech, state: list[Port], qd: ca.SX, D: ca.SX, Cqd: ca.SX, g: ca.SX,
                     theta: ca.SX) -> KernelSpec:
    """The `regressor` kernel: Y = d(D qddot + C qdot + g)/d theta at theta0, the columns regressor_columns
    names (the reduced model under run-time inertia, D (n x n), C qdot and g in theta; `state` q' and its
    (cos, sin)). Exact: u is linear in pi and dpi/dtheta is the identity at theta0 (regressor_columns)."""
    qdd = ca.SX.sym("qddot", qd.numel())
    u = ca.mtimes(D, qdd) + Cqd + g
    _, index = regressor_columns(mech)
    Y = ca.substitute(ca.jacobian(u, theta)[:, index], theta, ca.DM(regressor_theta0(mech)))
    return spec("regressor", state + [("qdot", qd), ("qddot", qdd)], [("Y", row_major(ca.densify(Y)))])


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
    n_actuators: int = 0  # the file's [[actuator]] tables (the `actuation` kernel's columns); 0: none
    # Whether a model kernel reads a dependent angle of q' itself rather than only its
    # (cos, sin): the closed-form σ kernel leaves those angles to the C (atan2 of cs),
    # which then fills them in before any model kernel runs.
    model_angles: bool = True

    def __getitem__(self, name: str) -> Kernel:
        return next(k for k in self.kernels if k.name == name)

    @property
    def n_dropped(self) -> int:
        """The loops' dropped rows (the `dropped` kernel's outputs), checked after σ's solve; 0 for most mechanisms."""
        return sum(k.outputs[0][1] for k in self.kernels if k.name == "dropped")


def build(prefix: str, specs: Iterable[KernelSpec]) -> tuple[Kernel, ...]:
    """The CasADi functions of `specs`, named prefix + name, with common subexpressions shared."""
    kernels = []
    for s in specs:
        fn = ca.Function(prefix + s.name, [x for _, x in s.inputs], [y for _, y in s.outputs],
                         [a for a, _ in s.inputs], [b for b, _ in s.outputs], {"cse": True})
        if fn.has_free():
            raise AssertionError(f"kernel {s.name}: free variables {fn.get_free()}")
        kernels.append(Kernel(s.name, s.doc, fn, tuple((a, x.numel()) for a, x in s.inputs),
                              tuple((b, y.numel()) for b, y in s.outputs)))
    return tuple(kernels)


def moment_arms(mech) -> ca.DM:
    """b (n' x m): the moment arm of each actuator of `mech` on each coordinate of q' (Actuator.moment)."""
    cols = [list(a.moment(mech.coordinates)) for a in mech.actuators]
    return ca.DM(cols).T if cols else ca.DM(len(mech.coordinates), 0)


def actuation_kernels(mech, rho: ca.SX, qp: ca.SX, state: list[Port]) -> list[KernelSpec]:
    """The `actuation` kernel of a mechanism with [[actuator]] tables (none without): B = rho^T b and
    L = b^T q', from `state` (q' and its (cos, sin); rho is n' x n in those)."""
    if not mech.actuators:
        return []
    b, m = moment_arms(mech), len(mech.actuators)
    ctrl, L, Ld = ca.SX.sym("ctrl", m), ca.SX.sym("L", m), ca.SX.sym("Ldot", m)
    forces = []
    for i, a in enumerate(mech.actuators):
        c = ctrl[i] if a.ctrlrange is None else ca.fmin(ca.fmax(ctrl[i], a.ctrlrange[0]), a.ctrlrange[1])
        f = a.gain * c + (a.bias[0] + a.bias[1] * L[i] + a.bias[2] * Ld[i])     # MuJoCo's order of the sums
        forces.append(f if a.forcerange is None else ca.fmin(ca.fmax(f, a.forcerange[0]), a.forcerange[1]))
    return [spec("actuation", state, [("B", row_major(ca.mtimes(rho.T, b))), ("L", ca.mtimes(b.T, qp))]),
            spec("actuator_force", [("ctrl", ctrl), ("L", L), ("Ldot", Ld)], [("f", ca.vertcat(*forces))])]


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

    def angle(unit: tuple[ca.SX, ca.SX] | None) -> ca.SX:
        assert unit is not None          # every angle of `angles` has its (cos, sin) pair
        return ca.atan2(unit[1], unit[0])

    assert sig.qp is not None                # a closed-form σ has its q'
    qp_full = [angle(units[i]) if i in angles else t_sigma(sig.qp[i]) for i in range(n_full)]
    qp_out = ca.vertcat(*[ca.SX(0) if i in angles else qp_full[i] for i in range(n_full)])
    return ClosedSigma(q, cq, t_sigma.matrix(sig.reach), t_sigma.matrix(sig.margin), units, qp_full, qp_out,
                       tuple(t_sigma(e) for e in extra))


def sigma_kernel(cl: ClosedSigma, cs: ca.SX, rc: ca.SX, det: ca.SX, side: ca.SX, closure: str) -> KernelSpec:
    """The `sigma` kernel: (q, cq) -> reach, margin, qp, cs, rc, det, side (the closed path's contract)."""
    return spec("sigma", [("q", cl.q), ("cq", cl.cq)],
                [("reach", cl.reach), ("margin", cl.margin), ("qp", cl.qp_out), ("cs", cs), ("rc", rc),
                 ("det", det), ("side", side)], closure=closure)


def fused_kernels(cl: ClosedSigma, rc: ca.SX, det: ca.SX, side: ca.SX, qd: ca.SX, tau: ca.SX, model,
                  theta: ca.SX | None = None) -> list[KernelSpec]:
    """sigma_model, sigma_gravity and sigma_dynamics: σ's outputs but cs, then the model `model` =
    (D row-major, C qdot, g, qddot, pivots) already evaluated at σ(q). With `theta` (run-time inertia)
    the plant's kernel only, sigma_dynamics_theta."""
    D, Cqd, g, qdd, pivots = model
    head = [("reach", cl.reach), ("margin", cl.margin), ("qp", cl.qp_out), ("rc", rc), ("det", det), ("side", side)]
    q, cq = cl.q, cl.cq
    dynamics = spec("sigma_dynamics", [("q", q), ("cq", cq), ("qdot", qd), ("tau", tau)],
                    head + [("qddot", qdd), ("pivots", pivots)])
    if theta is not None:
        return [with_theta(dynamics, theta)]
    return [spec("sigma_model", [("q", q), ("cq", cq), ("qdot", qd)], head + [("D", D), ("Cqdot", Cqd), ("g", g)]),
            spec("sigma_gravity", [("q", q), ("cq", cq)], head + [("g", g)]),
            dynamics]
