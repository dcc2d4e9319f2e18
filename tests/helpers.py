"""helpers.py - what many test modules share: the checkout's paths, error measures, the binding's arrays."""
from __future__ import annotations

import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent      # the checkout (the tests run from it, never beside it)
DATA = ROOT / "tests" / "data"                     # inputs and reference facts (tests/data/README.md)


def rel(a: Any, b: Any) -> float:
    """Worst |a − b| / (1 + |b|) over all entries: absolute near zero, relative for large values."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / (1.0 + np.abs(b))))


def wrap(x: Any) -> np.ndarray:
    """Angles (rad) wrapped to (−π, π]."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2 * np.pi)


def angle_err(a: Any, b: Any) -> float:
    """Worst |a − b| (rad) with the difference wrapped to (−π, π]."""
    return float(np.max(np.abs(wrap(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)))))


def cols(table: np.ndarray, *names: str) -> np.ndarray:
    """The named columns of a structured array (np.genfromtxt(..., names=True)), side by side."""
    return np.column_stack([table[n] for n in names])


def report(label: str, name: str, err: float, tol: float) -> None:
    """Print the worst error of one comparison (pytest -s shows it), then assert it is within tol."""
    print(f"\n  {label} {name:<34} worst {err:.3e}  (tol {tol:.0e})", end="")
    assert err <= tol, f"{label} {name}: {err:.3e} > {tol:.0e}"


def binding_of(lib: Any) -> ModuleType:
    """The generated binding module of a loaded library (its configs, sizes and status names)."""
    return sys.modules[type(lib).__module__]


def vec(binding: ModuleType, *xs: float) -> Any:
    """A ctypes array of the binding's real type holding xs (one value per independent coordinate)."""
    ctype = np.ctypeslib.as_ctypes_type(np.dtype(binding.REAL))
    return (ctype * binding.N)(*xs)


def frictionless_plant(binding: ModuleType) -> Any:
    """PlantConfig: 1 kHz period, RK4 step 1e-4 s, no friction (the Stribeck and smoothing velocities must be > 0)."""
    zero = vec(binding, *[0.0] * binding.N)
    return binding.PlantConfig(period_s=1e-3, step_s=1e-4, viscous=zero, coulomb=zero, static_friction=zero,
                               stribeck_velocity=0.05, smoothing_velocity=0.01)
