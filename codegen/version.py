"""version.py - ccgen's version, a module of its own: what any module imports instead of the root package.

The root package (codegen/__init__.py) re-exports the API, so a module below the API that
imported `__version__` from it would close an import circle through the API; this module
imports nothing. `codegen.__version__` is this one.
"""
from __future__ import annotations

__version__ = "0.1.0"
