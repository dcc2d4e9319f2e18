"""derivation.py - the one derivation of a mechanism: kinematics, free dynamics, the reduced model and σ, cached.

Generation, the analyses and the rt-loop all use `derivation` (the one the C is
generated from) or `derive`; nothing else runs the symbolic stages. Where σ has a
closed form the free system is derived in link angles (each dependent revolute
joint's coordinate is its link's absolute angle; see kinematics.kinematics): the
reduced model is the same, the generated kernels are shorter. The generated C, its binding and the analyses' outputs speak joint
coordinates, so a Derivation maps between the two (`to_own`, `to_joint`).
"""
from __future__ import annotations

import threading
import weakref
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import sympy as sp

from codegen.derive.dynamics_planar import FreeDynamics, free_dynamics
from codegen.derive.kinematics_planar import Kinematics, kinematics, output_exprs
from codegen.derive.reduce_planar import Reduced, reduce
from codegen.derive.sigma_planar import Sigma, closed_form_possible, parameterization
from codegen.derive.dynamics_spatial import FreeDynamics3D, free_dynamics3d
from codegen.derive.kinematics_spatial import Kinematics3D, kinematics3d
from codegen.derive.sigma_spatial import spatial_parameterization
from codegen.derive.symbols import angle_sum
from codegen.spec.mechanism import Mechanism, Options, PlanarMechanism, SpatialMechanism, digest

CACHE_SIZE = 16     # derivations kept per process (one takes 0.2 s to several seconds; each holds its SymPy trees)


@dataclass(frozen=True, eq=False)
class Derivation:
    """Every symbolic stage of one mechanism under one set of options (SI units throughout).

    `kin.q` are the derivation's own coordinates q': the joint coordinates, except
    that with `link_angles` a dependent revolute joint's entry is its link's
    absolute angle. The independent coordinates q are joint coordinates either way,
    so everything expressed in q (σ's inputs, the reduced D, C, g) is the same.
    Compared by identity (it is cached; its SymPy matrices are not hashable).
    """

    mech: Mechanism
    options: Options
    kin: Kinematics | Kinematics3D          # the second for a spatial mechanism
    free: FreeDynamics | FreeDynamics3D
    red: Reduced | None        # None for a spatial mechanism: its ρ is a numeric solve in the kernels
    sig: Sigma
    # joint = joint_matrix @ own: the joint coordinates from the derivation's own (the identity
    # without link angles; unit lower triangular in chain order, integer entries, with them)
    joint_matrix: np.ndarray

    @property
    def spatial(self) -> tuple[Kinematics3D, FreeDynamics3D]:
        """(kin, free) of a spatial derivation; AssertionError for a planar one."""
        assert isinstance(self.kin, Kinematics3D) and isinstance(self.free, FreeDynamics3D), self.mech.name
        return self.kin, self.free

    @property
    def planar(self) -> tuple[Kinematics, FreeDynamics, Reduced]:
        """(kin, free, red) of a planar derivation; AssertionError for a spatial one."""
        assert (isinstance(self.kin, Kinematics) and isinstance(self.free, FreeDynamics)
                and self.red is not None), self.mech.name
        return self.kin, self.free, self.red

    @property
    def link_angles(self) -> bool:
        """Whether the dependent revolute coordinates of q' are link angles rather than joint angles."""
        return getattr(self.kin, "link_angles", False)     # a spatial derivation has joint coordinates

    def to_joint(self, qp: np.ndarray) -> np.ndarray:
        """Rows of q' in this derivation's own coordinates as joint coordinates (rad, m), shape kept.

        A dependent joint's angle is its link's angle less its parent link's: a sum of
        entries with coefficients ±1, exact but for the additions' rounding.
        """
        qp = np.asarray(qp, dtype=float)
        return qp if not self.link_angles else qp @ self.joint_matrix.T

    def to_own(self, qp: np.ndarray) -> np.ndarray:
        """Rows of joint coordinates q' (rad, m; what the generated C returns) in this derivation's own
        coordinates, shape kept: the inverse of `to_joint`.

        Each own coordinate is its joint coordinate plus a sum of its ancestors' own
        coordinates, so n' substitutions reach the exact fixed point (as kinematics.to_link,
        on arrays).
        """
        qp = np.asarray(qp, dtype=float)
        if not self.link_angles:
            return qp
        offset = np.eye(len(self.joint_matrix)) - self.joint_matrix      # own - joint = offset @ own
        x = qp
        for _ in range(len(self.joint_matrix)):
            x = qp + x @ offset.T
        return x


def derive_spatial(mech: SpatialMechanism, options: Options, report: Callable[[str], None],
                   runtime_inertia: bool = False) -> Derivation:
    """The derivation of a spatial mechanism: kinematics3d, dynamics3d's Jacobian forms, and σ by Newton.

    Its reduced model is not a SymPy expression: the kernels solve φ_p ρ_p = −φ_q for ρ and
    ρ̇ numerically (emit.kernels_spatial), since the adjugate of a 9 x 9 or 15 x 15 φ_p is out of reach.
    """
    kin = kinematics3d(mech)
    free = free_dynamics3d(kin, runtime_inertia)
    report("derive D', C', g' (Jacobian forms)")
    # σ does not depend on the inertia (and its numeric checks evaluate the defs, which then hold theta)
    sig = (derive(mech, options).sig if runtime_inertia else spatial_parameterization(free, options.assembly))
    report("sigma (closed form or Newton data)")
    return Derivation(mech, options, kin, free, None, sig, np.eye(len(kin.q)))


def _planar(mech: Mechanism) -> PlanarMechanism:
    assert isinstance(mech, PlanarMechanism), f"{mech.name}: neither a planar nor a spatial mechanism"
    return mech


def joint_matrix(kin: Kinematics) -> np.ndarray:
    """M with joint = M own (see Derivation.joint_matrix): the constant Jacobian of kin.joint in kin.q."""
    joint = kin.joint if kin.joint is not None else kin.q
    jac = joint.jacobian(kin.q)
    if jac.free_symbols or any(not x.is_integer for x in jac):
        raise AssertionError("the joint coordinates are an integer linear map of the link angles")
    return np.array(jac.tolist(), dtype=float)


_CACHE: OrderedDict[tuple, Derivation] = OrderedDict()
_CACHE_LOCK = threading.Lock()      # guards _CACHE only; two threads may derive one mechanism at once


def derive(mech: Mechanism, options: Options = Options(), link_angles: bool | None = None,
           stage: Callable[[str], None] | None = None, runtime_inertia: bool = False) -> Derivation:
    """The derivation of `mech` under `options`, cached per (mechanism digest, options).

    `link_angles` None: link angles exactly where σ has a closed form (sigma.closed_form_possible).
    The mechanism's source name is in the key too, only so that messages name the
    file that was asked about. `stage(label)` is told as each stage ends; a cached
    derivation reports none. SpecError for a mechanism the stages refuse (not cached).
    `runtime_inertia`: the inertial parameters are symbols of free.theta (the plant's
    run-time parameters; dynamics.free_dynamics), a derivation of its own.
    """
    if link_angles is None:
        link_angles = False if isinstance(mech, SpatialMechanism) else closed_form_possible(_planar(mech))
    key = (digest(mech), mech.source, options, bool(link_angles), runtime_inertia)
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return hit
    report = stage or (lambda label: None)
    if isinstance(mech, SpatialMechanism):
        der = derive_spatial(mech, options, report, runtime_inertia)
    else:
        kin = kinematics(_planar(mech), link_angles)
        free = free_dynamics(kin, runtime_inertia)  # SymPy: D', C', g'
        report("derive D', C', g'")
        red = reduce(free)                          # φ, ψ_q', ρ, ρ̇; reduced D, C, g
        sig = parameterization(red, options.assembly)       # σ(q): closed form or Newton
        report("reduce and sigma")
        der = Derivation(mech, options, kin, free, red, sig, joint_matrix(kin))
    with _CACHE_LOCK:
        der = _CACHE.setdefault(key, der)
        _CACHE.move_to_end(key)
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    return der



def derivation(mech: Mechanism, options: Options = Options(),
               stage: Callable[[str], None] | None = None) -> Derivation:
    """The derivation the C of (mech, options) is generated from, and every analysis and the rt-loop use.

    derive()'s own choice (link angles where σ has a closed form), unless a model
    kernel would then read a dependent angle itself (reads_dependent_angle): the C
    fills q' with joint angles, so such a mechanism is derived in joint coordinates.
    Both derivations are cached, so a second call costs nothing.
    """
    der = derive(mech, options, stage=stage)
    if der.link_angles and reads_dependent_angle(der):
        der = derive(mech, options, link_angles=False, stage=stage)
    return der


_READS: weakref.WeakKeyDictionary[Derivation, bool] = weakref.WeakKeyDictionary()
_READS_LOCK = threading.Lock()


def reads_dependent_angle(der: Derivation) -> bool:
    """Whether the planar model of `der` (D, C q̇, g, det ψ_q', C, V, φ and the outputs' poses, in its
    definitions) reads a dependent revolute coordinate itself rather than only through the sine and
    cosine of an angle sum (symbols.angle_sum): what the model kernels read from q' beside its (cos, sin)
    (emit's Registry.model_angles, which is this question asked of the CasADi graph). Kept per derivation.
    """
    with _READS_LOCK:
        hit = _READS.get(der)
    if hit is not None:
        return hit
    kin, _, red = der.planar
    revolute = [j.kind == "revolute" for j in kin.mechanism.joints]
    angles = {s for i, s in enumerate(kin.q) if revolute[i]}
    dependent = {kin.q[i] for i in red.passive if revolute[i]}
    defs = dict(red.defs)
    memo: dict[sp.Basic, bool] = {}

    def reads(e: sp.Basic) -> bool:
        out = memo.get(e)
        if out is None:
            if isinstance(e, sp.Symbol):
                out = e in dependent or (e in defs and reads(defs[e]))
            elif isinstance(e, (sp.sin, sp.cos)) and angle_sum(e.args[0], angles, kin.params) is not None:
                out = False
            else:
                out = any(reads(a) for a in e.args)
            memo[e] = out
        return out

    exprs = [*red.D, *red.Cqd, *red.g, red.det, *red.C, red.V, *red.phi,
             *(output_exprs(kin) if kin.mechanism.outputs else [])]
    out = any(reads(e) for e in exprs)
    with _READS_LOCK:
        return _READS.setdefault(der, out)
