"""helpers.py - what many test modules share: the checkout's paths, error measures, the binding's arrays."""
from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib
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
    return (ctype * binding.N)(*[float(x) for x in xs])


def core_bytes(handle: Any) -> bytes:
    """A controller state's bytes without its fault counters (which a refused sample is meant to bump)."""
    s = type(handle.state).from_buffer_copy(handle.state)
    s.misses, s.bad_total, s.late_total = 0, 0, 0
    return bytes(s)


def frictionless_plant(binding: ModuleType) -> Any:
    """PlantConfig: 1 kHz period, RK4 step 1e-4 s, no friction (the Stribeck and smoothing velocities must be > 0)."""
    zero = vec(binding, *[0.0] * binding.N)
    return binding.PlantConfig(period_s=1e-3, step_s=1e-4, viscous=zero, coulomb=zero, static_friction=zero,
                               stribeck_velocity=0.05, smoothing_velocity=0.01)


def toml_of(path: Path) -> dict:
    """The TOML file at path, parsed (tomllib: the tests' own reader, not ccgen's)."""
    return tomllib.loads(path.read_text(encoding="utf-8"))


def toml_text(data: dict) -> str:
    """TOML for the nested dicts, lists and scalars the tests build; every key and string is quoted.

    Tables become [a."b"] sections, lists of tables [[...]] entries, and a dict inside a list
    entry an inline table. JSON escapes are valid TOML basic-string escapes, so hostile names
    survive: tomllib.loads(toml_text(d)) == d.
    """
    key = json.dumps

    def value(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, float):
            return "inf" if v == math.inf else "-inf" if v == -math.inf else "nan" if v != v else repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"
        raise TypeError(v)

    def is_table_list(v: Any) -> bool:
        return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)

    lines: list[str] = []

    def table(path: list[str], d: dict) -> None:
        if path:
            lines.append("[" + ".".join(map(key, path)) + "]")
        lines.extend(f"{key(k)} = {value(v)}" for k, v in d.items() if not isinstance(v, dict) and not is_table_list(v))
        for k, v in d.items():
            if isinstance(v, dict):
                table([*path, k], v)
            elif is_table_list(v):
                for item in v:
                    lines.append("[[" + ".".join(map(key, [*path, k])) + "]]")
                    lines.extend(f"{key(kk)} = {value(vv)}" for kk, vv in item.items())

    table([], data)
    return "\n".join(lines) + "\n"


def write_toml(data: dict, path: Path) -> Path:
    """toml_text(data) written to path (UTF-8); returns path."""
    path.write_text(toml_text(data), encoding="utf-8")
    return path


_SCRIPT = Path(sys.executable).with_name("ccgen")      # the console script of the venv running the tests
CCGEN = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "codegen.cli"]


def ccgen(*args: Any, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    """Run the CLI with args in cwd; its exit code, stdout and stderr (text)."""
    return subprocess.run([*CCGEN, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=timeout)
