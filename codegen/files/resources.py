"""resources.py - the package's own data, found through importlib: templates, built-ins, experiments, generated code.

In a wheel these sit inside the installed package; in a source checkout (an
editable install) setuptools maps them to the top-level folders templates/,
experiments/ and generated/. Nothing here looks at the repository root.
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from codegen.spec.errors import SpecError


def folder(package: str) -> Path:
    """The directory of the data package `codegen.<package>` (templates, generated, experiments, mechanisms)."""
    root = resources.files(f"codegen.{package}")
    if not isinstance(root, Path):       # a zipped install: ccgen needs its data as files (compilers read them)
        raise SpecError(f"ccgen's data package codegen.{package} is not a folder ({root!r}); install ccgen unzipped")
    return root


def templates() -> Path:
    """The Jinja templates of the generated files."""
    return folder("templates")


def generated() -> Path:
    """The committed generated code of the built-in mechanisms (read only)."""
    return folder("generated")


def experiments() -> Path:
    """The shipped experiment files (the paper's runs)."""
    return folder("experiments")


def mechanisms() -> Path:
    """The built-in mechanism files."""
    return folder("mechanisms")
