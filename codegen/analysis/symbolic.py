"""symbolic.py - the derivation of one mechanism for analyses: SymPy stages and CasADi kernels, built once."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from ..dynamics import FreeDynamics, free_dynamics
from ..functions import Registry, register
from ..kinematics import Kinematics, kinematics
from ..mechanism import Mechanism
from ..reduce import Reduced, reduce
from ..sigma import Sigma, parameterization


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
