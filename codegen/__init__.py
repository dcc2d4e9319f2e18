"""codegen - ccgen, symbolic code generation for closed-chain mechanisms (reduced model, controllers, plant), in C.

The Python API (codegen/api.py), imported lazily so that `import codegen` stays cheap:

    import codegen as cg
    model = cg.build(cg.load_mechanism("rpdr"))
    run = cg.simulate(cg.load_experiment("paper"))
    report = cg.certify(cg.load_experiment("paper"))      # and singularities, run_sweep, export_mjcf,
                                                          # identify_friction, identify_inertial,
                                                          # excite: the analyses
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from codegen.version import __version__
__all__ = ["Experiment", "Mechanism", "Model", "Options", "Run", "SpecError", "BuildError", "build",
           "certify", "excite", "export_mjcf", "identify_friction", "identify_inertial", "load_experiment",
           "load_mechanism", "run_sweep", "simulate", "singularities"]

if TYPE_CHECKING:     # what __getattr__ gives, for the type checker (at run time: on first use)
    from codegen.api import (Experiment, Mechanism, Model, Options, Run, build, certify, excite, export_mjcf,
                             identify_friction, identify_inertial, load_experiment, load_mechanism, run_sweep,
                             simulate, singularities)
    from codegen.spec.errors import BuildError, SpecError


def __getattr__(name: str) -> object:
    """The API's names, imported on first use (numpy and the spec modules; never SymPy or CasADi)."""
    if name in ("SpecError", "BuildError"):
        from codegen.spec import errors
        return getattr(errors, name)
    if name in __all__:
        from codegen import api
        return getattr(api, name)
    raise AttributeError(f"module 'codegen' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
