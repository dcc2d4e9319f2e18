"""regressor.py - the binding's regressor methods: Y(q, q̇, q̈) with u = Y π, and the names of π's entries.

`ctypes_binding.Library` inherits them. π is per link its standard inertial parameters (m, the first
moment m c, the inertia about the link frame's origin), then the motor inertias of the actuated joints,
in the order of REGRESSOR_COLUMNS (derive.dynamics_planar.regressor_columns; docs/c-api.md#the-regressor).
"""
from __future__ import annotations

from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike


class RegressorMethods:
    """regressor and regressor_columns: the C batch `<m>_regressor_batch`."""

    binding: ModuleType
    n: int

    def batch(self, fn: str, *inputs: ArrayLike) -> tuple[list[np.ndarray], np.ndarray]:
        raise NotImplementedError       # Library's

    @property
    def regressor_columns(self) -> tuple[str, ...]:
        """The names of the regressor's columns, π's entries ("link2.m", "link2.mcx", "motor.q1.Ia")."""
        return tuple(getattr(self.binding, "REGRESSOR_COLUMNS", ()))

    def regressor(self, q: ArrayLike, qdot: ArrayLike, qddot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Y at rows of (q, q̇, q̈): (Y (rows, N, p), status), u = Y π the inverse dynamics (N m, N) for π in
        the order of regressor_columns; a row whose status is not OK has Y = 0 (σ failed, or a bad input)."""
        (Y,), st = self.batch("regressor", q, qdot, qddot)
        return Y.reshape(-1, self.n, len(self.regressor_columns)), st
