"""symbolic.py - the derivation of one mechanism for analyses: SymPy stages and CasADi kernels, built once."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from codegen.derive.dynamics import FreeDynamics, free_dynamics
from codegen.emit.kernels import Registry, register
from codegen.derive.kinematics import Kinematics, kinematics
from codegen.spec.mechanism import Mechanism
from codegen.derive.reduce import Reduced, reduce
from codegen.derive.sigma import Sigma, parameterization


@dataclass(frozen=True)
class Derivation:
    """Every stage of a mechanism's derivation (default assembly mode)."""

    mech: Mechanism
    kin: Kinematics
    free: FreeDynamics
    red: Reduced
    sig: Sigma
    registry: Registry


@lru_cache(maxsize=8)
def derive(mech: Mechanism, assembly: str = "default") -> Derivation:
    """The derivation of `mech`, cached per mechanism (it takes about a second)."""
    kin = kinematics(mech)
    free = free_dynamics(kin)
    red = reduce(free)
    sig = parameterization(red, assembly)
    return Derivation(mech, kin, free, red, sig, register(red, sig))
