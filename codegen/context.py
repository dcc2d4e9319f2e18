"""context.py - the template context: names, sizes and pre-formatted literals for one mechanism; no I/O."""
from __future__ import annotations

from typing import Any

from . import __version__
from .functions import Registry
from .errors import SpecError
from .mechanism import Mechanism, Options, build_digest
from .sigma import Sigma

# (suffix, value, meaning): the status codes every generated entry point returns.
STATUSES = (
    ("OK", 0, "success"),
    ("NONFINITE_INPUT", 1, "an input is NaN, infinite or beyond +-INPUT_LIMIT; outputs are zero"),
    ("NO_ASSEMBLY", 2, "the loop cannot be closed at q (outside the workspace); outputs are zero"),
    ("NEAR_SINGULAR", 3, "|det psi_q'| is below the singularity threshold; outputs are zero"),
    ("NONFINITE_RESULT", 4, "a result overflowed to a non-finite value; outputs are zero"),
    ("BAD_CONFIG", 5, "a configuration value is invalid; see the header's comments"),
    ("NULL_POINTER", 6, "a required pointer argument is NULL"),
    ("NOT_CONVERGED", 7, "the Newton solve of sigma did not converge, or left the assembly branch; outputs are zero"),
    ("LATE_SAMPLE", 8, "the sample interval missed the period by more than the jitter bound; u is the law's"),
    ("SAFE_OUTSIDE_REGION", 9, "safe mode: q is outside the safe region; u is the safe action"),
    ("SAFE_NEAR_SINGULAR", 10, "safe mode: |det psi_q'| is below the safety threshold; u is the safe action"),
    ("SAFE_WATCHDOG", 11, "safe mode: too many consecutive bad or late samples; u is the safe action"),
    ("WRONG_BRANCH", 12, "the generated assembly branch breaks the mechanism's assembly rule at q; outputs are zero"),
    ("SINGULAR_INERTIA", 13, "D is numerically singular (an LDL^T pivot below PIVOT_MIN of its diagonal); qddot is zero"),
)
# The smallest LDL^T pivot of D, relative to its diagonal entry, that forward dynamics accepts: about
# 1/cond(D); below it qddot has lost more than ~1e-4 of its relative accuracy in double (eps 2.2e-16) and
# is meaningless in float (eps 1.2e-7), where the floor is set correspondingly higher.
PIVOT_MIN = {"double": 1e-12, "float": 1e-4}
SAFE_ACTIONS = (("ZERO_TORQUE", 0, "zero_torque"), ("DAMPING", 1, "damping"))
INPUT_LIMIT = 1e6    # rad, m, s or N m: a larger input is refused as invalid
DT_MIN = 1e-9        # s: shorter sample intervals are refused (keeps a differenced velocity finite)
DEFAULT_REGION_HYSTERESIS_DEG = 1.0
DEFAULT_WATCHDOG_LIMIT = 10          # consecutive bad or late samples before the safe mode
LAWS = (("PD_SIMPLE_GRAVITY", 0, "pd_simple_gravity"), ("PD_FULL_GRAVITY", 1, "pd_full_gravity"))
VELOCITY_MODES = (("EXACT", 0, "exact"), ("FILTERED", 1, "filtered"))
# The batch entry points: (function, inputs, outputs), each array row-major per point.
BATCHES = (
    ("sigma", ("q",), ("qp",)),
    ("sigma_from", ("q", "guess"), ("qp", "residual")),
    ("model", ("q", "qdot"), ("qp", "D", "Cqdot", "g")),
    ("coriolis", ("q", "qdot"), ("C",)),
    ("gravity", ("q",), ("g",)),
    ("potential", ("q",), ("V",)),
    ("det", ("q",), ("det",)),
    ("forward_dynamics", ("q", "qdot", "u"), ("qddot",)),
)
MAX_SUBSTEPS = 100000   # plant substeps per control period: bounds the integration loop


def comment_text(text: str) -> str:
    """Text safe inside a C block comment and a Python comment: printable ASCII, no comment terminator."""
    clean = "".join(c if " " <= c <= "~" else "_" for c in text)
    clean = clean.replace("*/", "*_").replace("/*", "_*")
    while "??" in clean:          # no trigraphs (??/ would splice the next line into the comment)
        clean = clean.replace("??", "?_")
    return clean


def _literal(x: float) -> str:
    """A C double literal that round-trips."""
    text = repr(float(x))
    return text if any(c in text for c in ".eEn") else text + ".0"


REALS = ("double", "float")


def context(mech: Mechanism, registry: Registry, sigma: Sigma, options: Options) -> dict[str, Any]:
    """Everything the templates substitute; they compute nothing themselves."""
    if options.real not in REALS:
        raise SpecError(f"--real: expected one of {', '.join(REALS)}, got {options.real!r}")
    suffix = "f" if options.real == "float" else ""

    def _lit(x: float) -> str:
        return _literal(x) + suffix

    name = mech.name
    kernels = []
    for k in registry.kernels:
        f = k.function
        kernels.append({
            "name": k.name,
            "cname": f.name(),
            "doc": k.doc,
            "inputs": [{"name": a, "size": s} for a, s in k.inputs],
            "outputs": [{"name": b, "size": s} for b, s in k.outputs],
            "sz_arg": f.sz_arg(), "sz_res": f.sz_res(),
            "sz_iw": max(1, f.sz_iw()), "sz_w": max(1, f.sz_w()),
        })
    n = registry.n
    sizes = {"q": n, "qdot": n, "u": n, "qp": registry.n_full, "guess": registry.n_full, "residual": 1, "D": n * n, "C": n * n, "Cqdot": n,
             "g": n, "V": 1, "det": 1, "qddot": n, "cs": 2 * registry.n_full}
    passive_names = list(mech.passive)
    return {
        "name": name,
        "NAME": name.upper(),
        "version": __version__,
        "preamble": comment_text(f"Generated by ccgen {__version__} from mechanism '{name}' ({mech.source}); "
                                 "do not edit."),
        "description": comment_text(mech.description),
        "digest": build_digest(mech, options),
        "assembly": options.assembly,
        "n": n,
        "nn": n * n,
        "n2": 2 * n,
        "n_full": registry.n_full,
        "n2_full": 2 * registry.n_full,
        "batches": [
            {"fn": fn, "ins": [(a, sizes[a]) for a in ins], "outs": [(b, sizes[b]) for b in outs],
             "in_names": list(ins), "in_sizes": [sizes[a] for a in ins], "out_sizes": [sizes[b] for b in outs]}
            for fn, ins, outs in BATCHES
        ],
        "n_loops": registry.n_loops,
        "n_log": 1 + 3 * n,
        "coordinates": list(mech.coordinates),
        "independent": list(mech.independent),
        "passive": passive_names,
        "passive_columns": list(mech.passive_columns),
        "det_tol": _lit(mech.singular_det_tol),
        "max_substeps": MAX_SUBSTEPS,
        "input_limit": _lit(INPUT_LIMIT),
        "dt_min": _lit(DT_MIN),
        "pivot_min": _lit(PIVOT_MIN[options.real]),
        "py": {"input_limit": _literal(INPUT_LIMIT), "det_tol": _literal(mech.singular_det_tol),
               "default_hysteresis_deg": _literal(DEFAULT_REGION_HYSTERESIS_DEG)},   # Python literals
        "default_watchdog": DEFAULT_WATCHDOG_LIMIT,
        "safe_actions": [{"name": f"{name.upper()}_SAFE_{s}", "value": v, "key": key} for s, v, key in SAFE_ACTIONS],
        "statuses": [{"name": f"{name.upper()}_STATUS_{s}", "suffix": s, "value": v, "doc": d}
                     for s, v, d in STATUSES],
        "laws": [{"name": f"{name.upper()}_LAW_{s}", "value": v, "key": key} for s, v, key in LAWS],
        "velocity_modes": [{"name": f"{name.upper()}_VELOCITY_{s}", "value": v, "key": key}
                           for s, v, key in VELOCITY_MODES],
        "kernels": kernels,
        "real": options.real,
        "f": suffix,
        "mf": suffix,        # the libm function suffix: sinf, fabsf, ... in a float build
        "float_math": ["sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log",
                       "sqrt", "pow", "fabs", "floor", "ceil", "fmin", "fmax", "fmod"],
        # step_s must divide period_s to this relative accuracy: a few ulps of the real type
        "divides_rtol": _lit(1e-5 if options.real == "float" else 1e-9),
        "np_real": "float32" if options.real == "float" else "float64",
        "newton": sigma.kind == "newton",
        "sigma_doc": ("Closed form (circle intersection)." if sigma.kind == "closed" else
                      "Damped Newton: a cold start continues from the reference configuration."),
        "det_sign": sigma.det_sign,
        "n_passive": len(mech.passive),
        "mm": len(mech.passive) ** 2,
        "passive_index": [mech.coordinates.index(c) for c in mech.passive],
        "indep_index": [mech.coordinates.index(c) for c in mech.independent],
        "indep_angle": [int(mech.joints[mech.coordinates.index(c)].kind == "revolute") for c in mech.independent],
        "reference": [_lit(x) for x in sigma.reference],
        # (q' index, cs index of its cos, of its sin) of every dependent angle: the closed form's atan2
        # calls, and the angles the Newton solve wraps to (-pi, pi]
        "angle_slots": [(i, 2 * i, 2 * i + 1) for i in (mech.coordinates.index(c) for c in mech.passive)
                        if mech.joints[i].kind == "revolute"],
        "model_angles": int(registry.model_angles),
        # (q index, cq index of its cos, of its sin) of every independent angle: the closed form's sincos calls
        "indep_prismatic": any(mech.joints[mech.coordinates.index(c)].kind != "revolute" for c in mech.independent),
        "indep_trig": [(k, 2 * k, 2 * k + 1) for k, c in enumerate(mech.independent)
                       if mech.joints[mech.coordinates.index(c)].kind == "revolute"],
        "newton_tol": _lit(mech.sigma.newton_tol),
        "max_iterations": mech.sigma.max_iterations,
        "max_halvings": mech.sigma.max_halvings,
        "continuation_steps": mech.sigma.continuation_steps,
        "k": {k["name"]: k for k in kernels},
        "casadi_inc": f"{name}_casadi.inc",
        "casadi_h": f"{name}_casadi.h",
        "two_pi": _lit(6.283185307179586),
    }
