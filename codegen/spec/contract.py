"""contract.py - the C contract's constants: status codes, laws, modes, limits and the batch entry points.

The generated headers and bindings are rendered from these, and the experiment
file is validated against them; they are data, with no code, but for the one
rule of what text may go into a generated file's comments (comment_text).
"""
from __future__ import annotations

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
# The status of a mechanism whose loops drop rows (SpatialLoop.rows): listed only in such a mechanism's files.
DROPPED_ROW = ("DROPPED_ROW", 14, "sigma solved the loops' kept rows, but a dropped row exceeds the Newton tolerance "
               "(another branch of the kept equations); outputs are zero")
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
    ("inverse_dynamics", ("q", "qdot", "qddot"), ("u",)),
)
# A float build's Newton tolerance is at least NEWTON_FLOAT_ULPS float epsilons times the sum of the
# link lengths (m): the residual of a loop whose terms are that large cannot be evaluated more finely.
FLT_EPSILON = 2.0 ** -23
NEWTON_FLOAT_ULPS = 16
MAX_SUBSTEPS = 100000   # plant substeps per control period: bounds the integration loop
# The Newton solve of sigma follows a path (docs/mechanisms.md#the-newton-continuation) and checks every step:
# the corrector's first step (the predictor, rho dq to first order) is at most CONTINUATION_STEP_MAX (rad; m
# per metre of the mechanism's size for a prismatic coordinate): a fold or another branch within reach of a
# Newton step is then within a quarter radian, where a rotation is still nearly linear (1 - cos 0.25 = 3 %).
# Its first correction is at most CONTINUATION_THETA_FIRST of the predictor: the affine-covariant
# Newton-Kantorovich bound (Deuflhard, Newton Methods for Nonlinear Problems, 2004, sec. 2.1 and 5.1), with
# theta = omega |dx_0| / 2 <= 1/4, gives convergence to the one solution within 2 |dx_0| of the step's start,
# so the step lands on the path's own point, not on a branch a gap away. Each later correction is at most
# CONTINUATION_THETA_NEXT of the one before (Newton's monitor of contraction); with them quadratic
# convergence from the largest accepted predictor reaches rounding in 6 iterations, so a step that needs more
# than CORRECTOR_ITERATIONS (two spare for rounding) is halved as well.
CONTINUATION_STEP_MAX = 0.25
CONTINUATION_THETA_FIRST = 0.25
CONTINUATION_THETA_NEXT = 0.5
CORRECTOR_ITERATIONS = 8
# Steps tried (accepted or refused) per path, at most, in units of continuation_steps: a cold start may take 8
# times the nominal steps (each refusal halves the step, easy steps double it back), a warm one from the guess
# 1 (then the cold start runs). These bound the work at compile time: (8 + 1) x continuation_steps x
# (CORRECTOR_ITERATIONS + 1) Newton-step evaluations.
COLD_BUDGET_STEPS = 8
WARM_BUDGET_STEPS = 1
# The interface a generated <m>_binding.py is written against (codegen.runtime.ctypes_binding checks it).
BINDING_API = 2


def comment_text(text: str) -> str:
    """Text safe inside a C block comment and a Python comment: printable ASCII, no comment terminator."""
    clean = "".join(c if " " <= c <= "~" else "_" for c in text)
    clean = clean.replace("*/", "*_").replace("/*", "_*")
    while "??" in clean:          # no trigraphs (??/ would splice the next line into the comment)
        clean = clean.replace("??", "?_")
    return clean
