"""binding.py - loading a generated binding and its compiled library, each checked against the digest asked for."""
from __future__ import annotations

import hashlib
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike

from codegen.runtime.compile import shared_library
from codegen.runtime.ctypes_binding import Library
from codegen.spec.errors import BuildError, SpecError


def binding_module(name: str, generated: Path) -> ModuleType:
    """Import generated/<name>/<name>_binding.py, keyed by its content (a changed file is a new module)."""
    path = generated / name / f"{name}_binding.py"
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        raise SpecError(f"no generated code for mechanism {name!r} in {generated} (run `ccgen generate`)") from None
    key = f"_ccgen_binding_{name}_{hashlib.sha256(text).hexdigest()[:16]}"
    if key in sys.modules:
        return sys.modules[key]
    module = ModuleType(key)
    module.__file__ = str(path)
    sys.modules[key] = module
    try:
        exec(compile(text, str(path), "exec"), module.__dict__)
    except BaseException:
        del sys.modules[key]
        raise
    return module


def library(name: str, generated: Path, build: Path, expect: str | None = None) -> Library:
    """The compiled library of mechanism `name`, built first if missing or stale.

    `expect`, when given, is the build digest the caller asked for; the binding and
    the loaded library must both carry it, or this refuses.
    """
    module = binding_module(name, generated)
    if expect is not None and module.MECHANISM_DIGEST != expect:
        raise BuildError(f"{generated / name} holds another generation of {name!r} "
                         f"(digest {module.MECHANISM_DIGEST}, expected {expect})")
    try:
        return module.Library(shared_library(generated / name, build, name))
    except ImportError as exc:      # the library's digest is not the binding's
        raise BuildError(str(exc)) from None




def passive_force(lib: Library, q: ArrayLike, qdot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The joints' spring and damper force in q at rows of (q, q̇): (rows, N), N m (N for a prismatic
    coordinate), with MuJoCo's sign (D q̈ + C q̇ + g = u + passive), and status (the model's; zero rows where
    non-zero), by the C's passive batch. A mechanism with no spring or damper has no such entry point: its
    passive force is zero, so this returns zeros with status 0 (the model's statuses are model()'s)."""
    if "passive" in lib.binding.BATCHES:
        (out,), status = lib.batch("passive", q, qdot)
        return out, status
    rows = np.atleast_2d(np.asarray(q, dtype=float)).shape[0]
    return np.zeros((rows, lib.n), dtype=lib.real), np.zeros(rows, dtype=np.intc)
