"""template_context.py - the template contexts: names, sizes and pre-formatted literals for one mechanism; no I/O.

A mechanism's facts are computed once, into small frozen dataclasses; each template's context function
gives it exactly what it reads: values, and `view`s holding only the fields of a dataclass it reads
(a field read but not given is a render error: StrictUndefined). Templates compute nothing. Which
template renders a file (the path of sigma) is render.py's choice, from Contexts.path: no context key.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Union

from codegen.version import __version__
from codegen.emit import layouts
from codegen.emit.kernel_registry import Registry
from codegen.emit.template_view import View, view, views
from codegen.spec import contract as rt, plant_params
from codegen.spec.contract import (ACTUATOR_BATCHES, BATCHES, BINDING_API, COLD_BUDGET_STEPS, CONTINUATION_STEP_MAX,
                                   CONTINUATION_THETA_FIRST, CONTINUATION_THETA_NEXT, CORRECTOR_ITERATIONS,
                                   ACTUATOR_LAWS, DROPPED_ROW, DT_MIN, FLT_EPSILON, GIMBAL_COS_MIN, INPUT_LIMIT, LAWS,
                                   MAX_SUBSTEPS, NEWTON_FLOAT_ULPS, PASSIVE_BATCHES, PIVOT_MIN, SAFE_ACTIONS, STATUSES,
                                   VELOCITY_MODES, WARM_BUDGET_STEPS, comment_text)
from codegen.spec.mechanism import Mechanism, Options, build_digest
from codegen.derive.dynamics_planar import regressor_columns
from codegen.derive.scale import length_scale
from codegen.derive.sigma_planar import Sigma

# the libm functions CasADi's C calls: a float build maps each to its float version
FLOAT_MATH = ("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp", "log",
              "sqrt", "pow", "fabs", "floor", "ceil", "fmin", "fmax", "fmod")


@dataclass(frozen=True)
class Sizes:
    """The lengths of the generated arrays, each quantity under one name."""
    n: int              # independent coordinates q (and qdot, u, g, qddot)
    n_full: int         # free-system coordinates q'
    n_passive: int      # dependent coordinates p: phi, the Newton step
    n_loops: int        # closure loops (the closed form's reach and margin)
    n_outputs: int      # values of out[]; 0: the mechanism has no outputs
    n_log: int          # a run log row: t, q, qdot, u
    n_matrix: int       # an n x n matrix (D, C), row-major
    n_state: int        # the plant's state x = (q, qdot)
    n_trig: int         # (cos, sin) of every independent coordinate: cq
    n_trig_full: int    # (cos, sin) of every coordinate of q': cs
    n_jacobian: int     # phi_p, n_passive x n_passive
    n_actuators: int = 0; n_B: int = 0  # [[actuator]] tables (f, ctrl, L, Ldot; 0: none), B(q) n x m row-major
    n_params: int = 0       # the regressor's columns p (dynamics.regressor_columns)
    n_regressor: int = 0    # Y, n x p row-major


@dataclass(frozen=True)
class Literals:
    """The contract's limits and tolerances, as C literals of the real type (py_*: as Python literals)."""
    det_tol: str
    input_limit: str
    dt_min: str
    pivot_min: str
    max_substeps: int
    two_pi: str
    divides_rtol: str       # step_s must divide period_s to this relative accuracy: a few ulps of the real type
    divides_rtol_doc: str   # the same, for a comment: 1e-9
    psd_rtol: str           # an inertia tensor is PSD to within this of its trace: rounding, with margin
    py_det_tol: str
    py_input_limit: str
    gimbal_cos_min: str     # a spherical joint's chart is near-singular where |cos q2| is below this


@dataclass(frozen=True)
class Inertials:
    """The plant's run-time inertial parameters (spec.plant_params; theta as dynamics.inertial_theta)."""
    links: int
    joints: int
    dim: int                # 2 planar, 3 spatial: com entries per link
    n_inertia: int          # inertia entries per link: 1 (Izz) or 6
    links_com: int
    links_inertia: int
    n_theta: int
    stride: int             # theta entries per link: m, com, inertia
    inertia_offset: int     # where a link's inertia starts in its theta entries
    motor_offset: int       # where the motor inertias start in theta
    spatial: bool
    link_names: list[str]
    joint_names: list[str]
    mass: str               # the file's values, as C initializer lists
    com: str
    inertia: str
    motor: str
    payload_link: int
    payload_point: str
    payload_point_name: str
    regressor_columns: tuple[str, ...] = ()     # the names of the regressor's columns (pi's entries)


@dataclass(frozen=True)
class Coordinates:
    """The coordinates of q and q', and where the independent and dependent ones sit in q'."""
    names: list[str]            # q'
    independent: list[str]      # q
    passive: list[str]          # p
    passive_columns: list[str]
    passive_index: list[int]
    indep_index: list[int]
    indep_angle: list[int]      # 1 for an angle, 0 for a length
    indep_prismatic: bool       # an independent coordinate is a length
    # (q index, cq index of its cos, of its sin) of every independent angle: the closed form's sincos calls
    indep_trig: list[tuple[int, int, int]]
    # (q' index, cs index of its cos, of its sin) of every dependent angle: the closed form's atan2 calls,
    # and the angles the Newton solve wraps to (-pi, pi]
    angle_slots: list[tuple[int, int, int]]
    # q' index of every spherical joint's middle angle, whose |cos| below GIMBAL_COS_MIN is near-singular
    gimbal: list[int]


@dataclass(frozen=True)
class Continuation:
    """The Newton continuation's constants (contract.py says why each), as C literals."""
    tol: str
    corrector_iterations: int
    theta_first: str
    theta_next: str
    step_max: str
    step_weight: list[str]      # per dependent coordinate: 1/rad, or 1/m of the mechanism's size
    cold_h: str
    cold_h_min: str
    cold_budget: int
    warm_h_min: str
    warm_budget: int
    psi_sign: int               # det psi_q' = psi_sign det phi_p (the planar path's LU gives the latter)
    det_sign: int               # the sign of det psi_q' on the generated branch
    reference: list[str]        # the reference configuration a cold start follows from
    polish: bool                # float: the path's end takes one more Newton step
    step_kernel: bool           # the Newton step is a kernel (spatial: a sparse QR), not the C's dense LU
    n_dropped: int = 0          # the loops' dropped rows, checked after the solve (kernel `dropped`)


@dataclass(frozen=True)
class Kernel:
    """A CasADi kernel: its name, its C function's, its doc, its arguments' and results' names, its work sizes."""
    name: str; cname: str; doc: str
    inputs: list[str]; outputs: list[str]
    sz_arg: int; sz_res: int; sz_iw: int; sz_w: int


@dataclass(frozen=True)
class Batch:
    """A batch entry point: its function and (array, row width) of its inputs and outputs."""
    fn: str
    ins: list[tuple[str, int]]; outs: list[tuple[str, int]]
    in_names: list[str]; in_sizes: list[int]; out_sizes: list[int]     # the same, as the binding lists them


@dataclass(frozen=True)
class Choice:
    """One value of a C enum of the controller: its C name, value and the key that names it in files."""
    name: str; value: int; key: str


@dataclass(frozen=True)
class Status:
    """A status code: its C enum name, the name's suffix, its value, its meaning, that as a C string literal."""
    name: str; suffix: str; value: int; doc: str; text: str


@dataclass(frozen=True)
class Struct:
    """One C struct of the interface: its header lines, and its ctypes mirror in the binding."""
    key: str; cls: str; base: str; doc: str     # the struct's key, its binding class, base class, doc's rest
    c_lines: list[str]; py_fields: list[str]


@dataclass(frozen=True)
class RtKey:
    """A key of the program's config file (spec/contract.Key), its index, and how many choices it has."""
    key: str; kind: str; vector: bool; field: str; limit: str; index: int; choice_count: int
    count: str          # the C count of its values: <NAME>_N or 1


@dataclass(frozen=True)
class RtChoice:
    kind: str; count: int
    keys: list[str]; names: list[str]     # the choices' keys, and their C enum names


@dataclass(frozen=True)
class RtLoop:
    """The rt-loop program's constants (spec/contract.py), pre-formatted."""
    program: str; keys: list[RtKey]; n_keys: int; choices: list[RtChoice]; n_statuses: int
    priority: int; max_steps: int; line_max: int; max_lines: int; max_tokens: int; stack_prefault: int
    min_rate: str; max_rate: str; substep_slack: str; deg_per_rad: str
    error_scale: str    # per independent coordinate, what its final error is printed in: deg, or m


@dataclass(frozen=True)
class Facts:
    """Everything any template substitutes for one mechanism, computed once."""
    name: str; NAME: str; real: str     # the mechanism's name, its C macro prefix, the C real type
    f: str                  # the suffix of a real literal and of a libm function: "f" in a float build
    preamble: str; description: str; digest: str; assembly: str; sigma_doc: str; controller_size: str
    sizes: Sizes; literals: Literals; inertials: Inertials; coordinates: Coordinates
    continuation: Continuation; rt: RtLoop
    kernels: list[Kernel]; batches: list[Batch]; statuses: list[Status]; structs: list[Struct]
    laws: list[Choice]; velocity_modes: list[Choice]; safe_actions: list[Choice]
    output_names: list[str]; output_columns: list[str]; output_columns_c: str; actuator_names: list[str]
    model_angles: int; casadi_inc: str; np_real: str; binding_api: int
    passive_force: int      # 1 when the mechanism has a spring or damper: the passive kernel and entry points
    float_math: list[str]   # the libm functions a float build maps to their float versions; empty in double


@dataclass(frozen=True)
class Contexts:
    """Each template's context, by its entry in render.TEMPLATE_FILES; `path` picks the path's templates."""
    name: str
    path: str           # "closed" or "newton": the path of sigma, which render() picks the templates of
    preamble: str
    templates: dict[str, dict[str, object]]   # what Jinja is given: it only passes the values on


def _literal(x: float) -> str:
    """A C double literal that round-trips."""
    text = repr(float(x))
    return text if any(c in text for c in ".eEn") else text + ".0"


def _size_text(counts: dict[str, int], real: str) -> str:
    """What a struct holds directly, by member type: "27 doubles, 4 ints and 6 unsigned chars" (no padding)."""
    names = {"real": real, "int": "int", "long": "long", "uchar": "unsigned char"}
    parts = [f"{k} {names[t]}{'' if k == 1 else 's'}" for t, k in counts.items() if k]
    return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]


def _c_string(text: str) -> str:
    """A C string literal of printable ASCII text."""
    clean = "".join(c if " " <= c <= "~" else "?" for c in text)
    return '"' + clean.replace("\\", "\\\\").replace('"', '\\"').replace("?", "\\?") + '"'


def facts(mech: Mechanism, registry: Registry, sigma: Sigma, options: Options) -> Facts:
    """What the templates substitute for (mech, options), computed once; they compute nothing themselves."""
    is_float = options.real == "float"
    suffix = "f" if is_float else ""

    def lit(x: float) -> str:
        return _literal(x) + suffix

    name, n, n_full, m_act = mech.name, registry.n, registry.n_full, registry.n_actuators
    n_passive = len(mech.passive)
    regressor_names = regressor_columns(mech)[0]
    kernels = [Kernel(k.name, k.function.name(), k.doc, [a for a, _ in k.inputs], [b for b, _ in k.outputs],
                      k.function.sz_arg(), k.function.sz_res(), max(1, k.function.sz_iw()),
                      max(1, k.function.sz_w()))
               for k in registry.kernels]
    widths = {"q": n, "qdot": n, "u": n, "qp": n_full, "guess": n_full, "residual": 1, "D": n * n, "C": n * n,
              "Cqdot": n, "g": n, "V": 1, "det": 1, "qddot": n, "out": registry.n_outputs, "passive": n,
              "B": n * m_act, "L": m_act, "Ldot": m_act, "ctrl": m_act, "f": m_act, "tau": n,
              "Y": n * len(regressor_names)}
    # batches only for what the file has: outputs, a spring or damper, [[actuator]] tables
    passive_force = int(any(k.name == "passive_force" for k in registry.kernels))
    batch_table = (BATCHES + ((("outputs", ("q",), ("out",)),) if registry.n_outputs else ())
                   + (PASSIVE_BATCHES if passive_force else ()) + (ACTUATOR_BATCHES if m_act else ()))
    batches = [Batch(fn, [(a, widths[a]) for a in ins], [(b, widths[b]) for b in outs], list(ins),
                     [widths[a] for a in ins], [widths[b] for b in outs]) for fn, ins, outs in batch_table]
    # An iterative sigma converges fastest from the last q': the controller then keeps it in its state.
    warm_start = sigma.kind == "newton"
    nominal = plant_params.nominal(mech)
    dim, n_inertia, links, joints = len(nominal.com[0]), len(nominal.inertia[0]), len(mech.links), len(mech.joints)
    stride = 1 + dim + n_inertia
    if registry.n_theta != links * stride + joints:
        raise AssertionError("theta's layout is dynamics.inertial_theta's")
    inertials = Inertials(
        links=links, joints=joints, dim=dim, n_inertia=n_inertia, links_com=dim * links,
        links_inertia=n_inertia * links, n_theta=registry.n_theta, stride=stride, inertia_offset=1 + dim,
        motor_offset=stride * links, spatial=dim == 3, link_names=[link.name for link in mech.links],
        joint_names=[j.name for j in mech.joints], mass=", ".join(lit(x) for x in nominal.mass),
        com=", ".join(lit(x) for c in nominal.com for x in c),
        inertia=", ".join(lit(x) for i in nominal.inertia for x in i),
        motor=", ".join(lit(x) for x in nominal.motor_inertia), payload_link=nominal.payload_link,
        payload_point=", ".join(lit(x) for x in nominal.payload_point),
        payload_point_name=plant_params.default_payload_point(mech), regressor_columns=tuple(regressor_names))
    layout = layouts.structs(name, options.real, n, n_full, warm_start,
                             {"n_links": links, "n_link_com": inertials.links_com,
                              "n_link_inertia": inertials.links_inertia, "n_joints": joints, "dim": dim,
                              "n_theta": registry.n_theta}, m_act)
    structs = [Struct(key, cls, base, doc, layout[key]["c_lines"], layout[key]["py_fields"])
               for key, cls, base, doc in layouts.BINDING_CLASSES]
    divides_rtol = 1e-5 if is_float else 1e-9
    literals = Literals(
        det_tol=lit(mech.singular_det_tol), input_limit=lit(INPUT_LIMIT), dt_min=lit(DT_MIN),
        pivot_min=lit(PIVOT_MIN[options.real]), max_substeps=MAX_SUBSTEPS, two_pi=lit(6.283185307179586),
        divides_rtol=lit(divides_rtol), divides_rtol_doc=f"1e{round(math.log10(divides_rtol))}",
        psd_rtol=lit(1e-5 if is_float else 1e-12), py_det_tol=_literal(mech.singular_det_tol),
        py_input_limit=_literal(INPUT_LIMIT), gimbal_cos_min=lit(GIMBAL_COS_MIN[options.real]))
    kinds = dict(zip(mech.coordinates, mech.coordinate_kinds))
    index = mech.coordinates.index
    coordinates = Coordinates(
        names=list(mech.coordinates), independent=list(mech.independent), passive=list(mech.passive),
        passive_columns=list(mech.passive_columns), passive_index=[index(c) for c in mech.passive],
        indep_index=[index(c) for c in mech.independent],
        indep_angle=[int(kinds[c] == "revolute") for c in mech.independent],
        indep_prismatic=any(kinds[c] != "revolute" for c in mech.independent),
        indep_trig=[(k, 2 * k, 2 * k + 1) for k, c in enumerate(mech.independent) if kinds[c] == "revolute"],
        angle_slots=[(i, 2 * i, 2 * i + 1) for i in (index(c) for c in mech.passive)
                     if mech.coordinate_kinds[i] == "revolute"],
        gimbal=[index(f"{j.name}_2") for j in mech.joints if j.kind == "spherical"])
    statuses = [Status(f"{name.upper()}_STATUS_{s}", s, v, d, _c_string(d))   # DROPPED_ROW only where rows drop
                for s, v, d in STATUSES + ((DROPPED_ROW,) if registry.n_dropped else ())]

    def choices(table: tuple[tuple[str, int, str], ...], kind: str) -> list[Choice]:
        return [Choice(f"{name.upper()}_{kind}_{s}", v, key) for s, v, key in table]

    laws, velocity_modes = choices(LAWS, "LAW"), choices(VELOCITY_MODES, "VELOCITY")
    safe_actions = choices(SAFE_ACTIONS, "SAFE")
    rt_laws = laws      # the rt-loop program takes the PD laws only (its open-loop input is not implemented)
    if m_act:
        laws = laws + choices(ACTUATOR_LAWS, "LAW")
    return Facts(
        name=name, NAME=name.upper(), real=options.real, f=suffix,
        preamble=comment_text(f"Generated by ccgen {__version__} from mechanism '{name}' ({mech.source}); "
                              "do not edit."),
        description=comment_text(mech.description), digest=build_digest(mech, options),
        assembly=options.assembly,
        sizes=Sizes(n=n, n_full=n_full, n_passive=n_passive, n_loops=registry.n_loops,
                    n_outputs=registry.n_outputs, n_log=1 + 3 * n, n_matrix=n * n, n_state=2 * n, n_trig=2 * n,
                    n_trig_full=2 * n_full, n_jacobian=n_passive ** 2, n_actuators=m_act, n_B=n * m_act,
                    n_params=len(regressor_names), n_regressor=n * len(regressor_names)),
        literals=literals, inertials=inertials, coordinates=coordinates,
        continuation=_continuation(mech, sigma, registry, lit, is_float),
        rt=_rt_loop(name, coordinates, statuses, {"law": rt_laws, "velocity": velocity_modes,
                                                  "safe_action": safe_actions}),
        kernels=kernels, batches=batches, statuses=statuses, laws=laws, velocity_modes=velocity_modes,
        safe_actions=safe_actions, structs=structs, output_names=[o.name for o in mech.outputs],
        output_columns=list(mech.output_columns), output_columns_c=_c_string(",".join(mech.output_columns)),
        actuator_names=[a.name for a in mech.actuators],
        sigma_doc=(f"Closed form ({'sphere' if mech.dimension == 3 else 'circle'} intersection)."
                   if sigma.kind == "closed" else
                   "Newton continuation, every step checked: a cold start follows the path from the reference "
                   "configuration, a warm one from the guess; a path it cannot follow is NOT_CONVERGED."),
        controller_size=_size_text(layout["controller"]["counts"], options.real),
        model_angles=int(registry.model_angles), casadi_inc=f"{name}_casadi.inc",
        float_math=list(FLOAT_MATH) if is_float else [], np_real="float32" if is_float else "float64",
        binding_api=BINDING_API, passive_force=passive_force)


def _continuation(mech: Mechanism, sigma: Sigma, registry: Registry, lit: Callable[[float], str],
            is_float: bool) -> Continuation:
    """The Newton continuation's constants; a prismatic coordinate's step weight is 1/m of the mechanism's
    size L (derive/scale.length_scale)."""
    from codegen.derive.sigma_spatial import det_psi_sign

    opts = mech.sigma
    steps = max(1, opts.continuation_steps)
    size = length_scale(mech)
    kinds = dict(zip(mech.coordinates, mech.coordinate_kinds))
    # float cannot resolve a loop residual much below its ulp at the mechanism's size: its Newton stops there
    tol = opts.newton_tol
    if is_float:
        tol = max(tol, NEWTON_FLOAT_ULPS * FLT_EPSILON * sum(link.length for link in mech.links))
    return Continuation(
        tol=lit(tol), corrector_iterations=max(1, min(opts.max_iterations, CORRECTOR_ITERATIONS)),
        theta_first=lit(CONTINUATION_THETA_FIRST), theta_next=lit(CONTINUATION_THETA_NEXT),
        step_max=lit(CONTINUATION_STEP_MAX),
        step_weight=[lit(1.0 if kinds[c] == "revolute" else 1.0 / size) for c in mech.passive],
        cold_h=lit(1.0 / steps), cold_h_min=lit(math.ldexp(1.0 / steps, -opts.max_halvings)),
        cold_budget=COLD_BUDGET_STEPS * steps, warm_h_min=lit(math.ldexp(1.0, -opts.max_halvings)),
        warm_budget=WARM_BUDGET_STEPS * steps, psi_sign=det_psi_sign(mech), det_sign=sigma.det_sign,
        reference=[lit(x) for x in sigma.reference],
        # float: tol is raised to the residual's float floor (above), so the path's end takes one more
        # Newton step (model_newton.c.j2); in double the tolerance is the file's, far above rounding
        polish=is_float, step_kernel=any(k.name == "newton_step" for k in registry.kernels),
        n_dropped=registry.n_dropped)


def _rt_loop(name: str, coordinates: Coordinates, statuses: list[Status],
             choices: dict[str, list[Choice]]) -> RtLoop:
    """The rt-loop program's constants, from its contract (spec/contract.py); every value pre-formatted."""
    return RtLoop(
        program=rt.program_name(name),
        keys=[RtKey(k.key, k.kind, k.vector, k.field, k.limit, i, len(choices.get(k.kind, ())),
                    f"{name.upper()}_N" if k.vector else "1") for i, k in enumerate(rt.KEYS)],
        n_keys=len(rt.KEYS),
        choices=[RtChoice(kind, len(items), [c.key for c in items], [c.name for c in items])
                 for kind, items in choices.items()],
        n_statuses=len(statuses), priority=rt.RT_PRIORITY, max_steps=rt.MAX_STEPS,
        min_rate=repr(rt.MIN_RATE_HZ), max_rate=repr(rt.MAX_RATE_HZ), substep_slack=repr(rt.SUBSTEP_SLACK),
        deg_per_rad=repr(math.degrees(1.0)),
        error_scale=", ".join("RT_DEG_PER_RAD" if a else "1.0" for a in coordinates.indep_angle),
        line_max=rt.LINE_MAX, max_lines=rt.MAX_LINES, max_tokens=rt.MAX_TOKENS, stack_prefault=rt.STACK_PREFAULT)


# What a template is given of a field of Facts (see _give): it whole, a view of some fields, or a function
Given = Union[None, tuple[str, ...], Callable[[Facts], object]]


def _give(x: Facts, spec: dict[str, Given]) -> dict[str, object]:
    """A template's context from `spec`, {key: what of x's field `key` it is given}: None for the value
    whole, a tuple of field names for a view of them (of each item, for a list), or a function of x."""
    def one(key: str, what: Given) -> object:
        if callable(what):
            return what(x)
        value = getattr(x, key)
        if what is None:
            return value
        return views(value, *what) if isinstance(value, list) else view(value, *what)
    return {key: one(key, what) for key, what in spec.items()}


_C = {"name": None, "NAME": None, "real": None, "preamble": None}   # what every C template reads
_ENUMS = ("laws", "velocity_modes", "safe_actions")


def header(x: Facts, path: str) -> dict[str, object]:
    """model.h.j2: the interface."""
    return _give(x, {
        **_C, "description": None, "assembly": None, "digest": None, "sigma_doc": None, "controller_size": None,
        "output_names": None, "output_columns_c": None, "actuator_names": None, "passive_force": None,
        "sizes": ("n", "n_full", "n_matrix", "n_state", "n_log", "n_outputs", "n_actuators", "n_B", "n_params",
                  "n_regressor"),
        "literals": ("det_tol", "max_substeps", "input_limit", "dt_min", "pivot_min", "divides_rtol_doc"),
        "inertials": ("links", "joints", "n_theta", "link_names", "joint_names", "payload_point_name", "spatial"),
        "coordinates": ("names", "independent"), "statuses": ("name", "value", "doc"),
        **{key: ("name", "value", "key") for key in _ENUMS},
        "structs": lambda x: View({s.key: s.c_lines for s in x.structs})})


def model(x: Facts, path: str) -> dict[str, object]:
    """model_closed.c.j2 / model_newton.c.j2: the reduced model, on the path of sigma."""
    closed = path == "closed"
    return _give(x, {
        **_C, "f": None, "float_math": None, "casadi_inc": None, "kernels": None, "model_angles": None, "passive_force": None,
        "batches": ("fn", "ins", "outs"), "literals": ("psd_rtol", "gimbal_cos_min"),
        "sizes": ("n", "n_full", "n_matrix", "n_trig_full", "n_passive", "n_jacobian", "n_outputs",
                  "n_actuators", "n_B", "n_regressor", *(("n_trig", "n_loops") if closed else ())),
        "inertials": ("links", "joints", "dim", "n_inertia", "links_com", "links_inertia", "n_theta", "stride",
                      "inertia_offset", "motor_offset", "spatial", "mass", "com", "inertia", "motor",
                      "payload_link", "payload_point"),
        "coordinates": (("indep_prismatic", "indep_trig", "angle_slots", "gimbal") if closed else
                        ("passive_index", "indep_index", "indep_angle", "angle_slots", "gimbal")),
        **({} if closed else {"continuation": None})})


def controller(x: Facts, path: str) -> dict[str, object]:
    """controller_closed.c.j2 / controller_newton.c.j2 (the Newton path keeps a warm start of q')."""
    return _give(x, {**_C, "f": None, "literals": ("two_pi",), **{key: ("name",) for key in _ENUMS},
                     "sizes": ("n", "n_actuators", *(("n_full",) if path == "newton" else ()))})


def plant(x: Facts, path: str) -> dict[str, object]:
    """plant_closed.c.j2 / plant_newton.c.j2: the plant simulator and the closed-loop run."""
    return _give(x, {**_C, "f": None, "literals": ("divides_rtol",), "passive_force": None,
                     "sizes": ("n", "n_full", "n_state", "n_actuators", "n_B")})


def binding(x: Facts, path: str) -> dict[str, object]:
    """binding.py.j2: the library's layout for the generic Python binding."""
    return _give(x, {
        "name": None, "real": None, "preamble": None, "digest": None, "binding_api": None, "np_real": None,
        "output_columns": None, "actuator_names": None, "sizes": ("n", "n_full", "n_log", "n_outputs", "n_actuators"),
        "inertials": ("n_theta", "links", "joints", "dim", "links_com", "links_inertia", "regressor_columns"),
        "literals": ("py_det_tol", "py_input_limit"),
        "coordinates": ("names", "independent", "passive", "passive_columns"),
        "statuses": ("value", "suffix", "doc"), **{key: ("key", "value") for key in _ENUMS},
        "batches": ("fn", "in_names", "in_sizes", "out_sizes"), "structs": ("key", "cls", "base", "doc", "py_fields")})


def rt_loop_program(x: Facts, path: str) -> dict[str, object]:
    """rt_loop.c.j2: the rt-loop program."""
    return _give(x, {**_C, "rt": None, "statuses": ("name", "suffix", "text"), "coordinates": ("indep_prismatic",)})


# render.TEMPLATE_FILES' templates -> the context function of each ({sigma}: one for both paths)
CONTEXTS: dict[str, Callable[[Facts, str], dict[str, object]]] = {
    "model.h.j2": header, "model_{sigma}.c.j2": model, "controller_{sigma}.c.j2": controller,
    "plant_{sigma}.c.j2": plant, "binding.py.j2": binding, "rt_loop.c.j2": rt_loop_program}


def context(mech: Mechanism, registry: Registry, sigma: Sigma, options: Options) -> Contexts:
    """Every template's context for (mech, options), and the path of sigma that picks the templates."""
    x = facts(mech, registry, sigma, options)
    return Contexts(x.name, sigma.kind, x.preamble, {tpl: fn(x, sigma.kind) for tpl, fn in CONTEXTS.items()})
