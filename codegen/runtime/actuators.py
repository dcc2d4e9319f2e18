"""actuators.py - the binding's methods for a mechanism with [[actuator]] tables: B(q), tau = B f and the force law.

`ctypes_binding.Library` inherits them; a mechanism without actuators has no such entry points, and the
methods then refuse with ValueError (as `Library.outputs` does for a file without `outputs`).
"""
from __future__ import annotations

from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike


class ActuatorMethods:
    """actuation, actuator_tau and actuator_force: the C batches of docs/c-api.md#actuators."""

    binding: ModuleType
    name: str
    n: int

    def batch(self, fn: str, *inputs: ArrayLike) -> tuple[list[np.ndarray], np.ndarray]:
        raise NotImplementedError       # Library's

    @property
    def actuators(self) -> tuple[str, ...]:
        """The actuators' names in order (empty: the mechanism has none)."""
        return tuple(getattr(self.binding, "ACTUATORS", ()))

    def _need_actuators(self) -> int:
        if not self.actuators:
            raise ValueError(f"{self.name}: the mechanism has no actuators (give its file [[actuator]] tables)")
        return len(self.actuators)

    def actuation(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """B(q) as (rows, N, N_ACTUATORS), the actuators' lengths L (rows, N_ACTUATORS), and status (σ's)."""
        m = self._need_actuators()
        (B, L), st = self.batch("actuation", q)
        return B.reshape(-1, self.n, m), L, st

    def actuator_tau(self, q: ArrayLike, f: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """tau = B(q) f, the generalized force on q of actuator forces f, per row, and status."""
        self._need_actuators()
        (tau,), st = self.batch("actuator_tau", q, f)
        return tau, st

    def actuator_force(self, ctrl: ArrayLike, L: ArrayLike, Ldot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The force law f(ctrl, L, Ldot) with the file's clamps, per row (Ldot = Bᵀ q̇), and status."""
        self._need_actuators()
        (f,), st = self.batch("actuator_force", ctrl, L, Ldot)
        return f, st
