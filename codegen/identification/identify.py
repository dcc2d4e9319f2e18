"""identify.py - friction identification: fit the plant's joint friction to step-response logs (the paper's §4.1).

The paper identified Coulomb, viscous and static friction by comparing measured
step responses with simulated ones; this does that with the generated plant.
The stages live beside this module: logs.py reads and checks the logs, fit.py
replays them through the compiled plant and fits the friction (its docstring
gives the model, the parametrisation and the standard errors), report.py writes
the TOML, the figure and the summary. `ccgen identify` (codegen/cli/analyses.py)
and the API's identify_friction call identify() here.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from codegen.identification.fit import Fit, fit
from codegen.identification.logs import Log, read_log
from codegen.identification.report import friction_toml, plot_fit, summary
from codegen.spec.errors import SpecError
from codegen.spec.experiment import Experiment

if TYPE_CHECKING:
    from codegen.runtime.ctypes_binding import Library

__all__ = ["Fit", "Log", "fit", "friction_toml", "identify", "notes", "plot_fit", "read_log", "read_logs",
           "summary"]


def read_logs(exp: Experiment, paths: Sequence[str | Path],
              warn: Callable[[str], None] | None = None) -> list[Log]:
    """Each step-response log (t, q1..qn, u1..un at the experiment's control period), read and checked;
    `warn`, if given, is told of what is odd but usable (unknown columns)."""
    n = len(exp.mech.independent)
    return [read_log(Path(p), n, exp.period_s, warn) for p in paths]


def identify(exp: Experiment, logs: Sequence[Log], guess: tuple[float, float, float] | None = None, *,
             fit_stribeck: bool = False, fit_start: bool = False, max_nfev: int | None = None,
             lib: Library | None = None, progress: Callable[[str], None] | None = None) -> Fit:
    """The friction fitted to `logs` through the experiment's compiled plant (`lib`, default: built by
    codegen.pipeline.library_for, `progress` told of each slow step); see fit.fit for the options. SpecError for
    a guess that is not finite and >= 0, or a max_nfev below 1, before anything is built."""
    if guess is not None and not all(math.isfinite(v) and v >= 0 for v in guess):
        b, fc, fs = guess
        raise SpecError(f"--guess {b!r} {fc!r} {fs!r}: expected finite values >= 0")
    if max_nfev is not None and max_nfev < 1:
        raise SpecError(f"--max-nfev {max_nfev}: expected a positive integer")
    if lib is None:
        from codegen.pipeline import library_for
        lib = library_for(exp.mech, progress=progress)
    return fit(exp, lib, list(logs), guess, fit_stribeck=fit_stribeck, fit_start=fit_start, max_nfev=max_nfev)


def notes(f: Fit, exp: Experiment, fit_start: bool = False) -> list[str]:
    """What `ccgen identify` says after the summary: warnings about the fit and a note on quantized logs."""
    out = []
    if f.rank_deficient:
        out.append("identify: warning: the logs do not determine every parameter (the Jacobian is rank "
                   "deficient); add steps on every joint, near break-away and at larger torques")
    if exp.encoder_counts and not fit_start:
        out.append(f"identify: note: the experiment's encoder has {exp.encoder_counts} counts per revolution; if "
                   f"the logs are quantized, each first q, taken as the start, may be up to half a count "
                   f"({math.pi / exp.encoder_counts:.2g} rad) off and bias the friction: --fit-start fits the "
                   f"starts")
    if f.at_bound:
        out.append(f"identify: warning: {', '.join(f.at_bound)} at the lower bound 0; their standard errors are "
                   "not meaningful")
    return out
