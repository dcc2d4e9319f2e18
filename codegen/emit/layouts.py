"""layouts.py - the C structs of the generated interface, once: the header's members and the binding's ctypes fields.

Each struct is a list of fields (name, kind, count, comment). The header renders
them as C members and the binding as ctypes fields, so the two cannot drift; the
only per-mechanism differences are the sizes, the real type and whether the
controller keeps a warm start of sigma (an iterative sigma needs one).
"""
from __future__ import annotations

from typing import TypedDict

# kind: "real", "int", "long", "uchar", or one of the structs below (by its key); count: None, "n" or "n_full".
# A bare string is a comment line of its own. "{name}" in a comment is the mechanism's name.
Field = tuple[str, str, str | None, str]

CONTROLLER_CONFIG: list[Field | str] = [
    ("law", "int", None, "{name}_law"),
    ("velocity", "int", None, "{name}_velocity_mode"),
    ("rate_hz", "real", None, "sampling rate, > 0"),
    ("filter_cutoff_hz", "real", None, "low-pass cutoff of the velocity estimate, > 0 when filtered"),
    ("encoder_counts", "long", None, "per revolution; 0 = ideal position"),
    ("goal", "real", "n", "q_d, rad"),
    ("kp", "real", "n", "N m/rad, finite, >= 0"),
    ("kv", "real", "n", "N m s/rad, finite, >= 0"),
    ("coulomb_feedforward", "real", "n", "N m, added to the gravity term"),
    ("torque_limit", "real", "n", "N m, > 0; INFINITY for none"),
    "safety (see {name}_controller_step_timed)",
    ("region_min", "real", "n", "safe region, rad; -INFINITY / INFINITY for none"),
    ("region_max", "real", "n", ""),
    ("region_hysteresis", "real", None, "rad, >= 0: back inside by this to leave safe mode"),
    ("safety_det_min", "real", None, "|det psi_q'| below this enters safe mode; 0 = off (no sigma online)"),
    ("det_hysteresis", "real", None, ">= 0: leave once |det| >= safety_det_min + this"),
    ("safe_action", "int", None, "{name}_safe_action"),
    ("max_jitter_s", "real", None, "|dt - 1/rate| beyond this is a late sample; > 0"),
    ("watchdog_limit", "int", None, "consecutive bad or late samples that trip the watchdog; 0 = off"),
]

_CONTROLLER_HEAD: list[Field | str] = [
    ("goal", "real", "n", "q_d, rad"),
    ("kp", "real", "n", ""),
    ("kv", "real", "n", ""),
    ("g_goal", "real", "n", "g(q_d), computed once at init"),
    ("feedforward", "real", "n", "Coulomb feed-forward, N m"),
    ("torque_limit", "real", "n", ""),
    ("region_min", "real", "n", ""),
    ("region_max", "real", "n", ""),
    ("period_s", "real", None, "1 / rate_hz"),
    ("alpha", "real", None, "filter gain at the nominal period: 1 - exp(-2 pi fc T)"),
    ("quantum", "real", None, "encoder step, rad; 0 = ideal"),
    ("region_hysteresis", "real", None, ""),
    ("safety_det_min", "real", None, ""),
    ("det_hysteresis", "real", None, ""),
    ("max_jitter_s", "real", None, ""),
    ("q_prev", "real", "n", "previous measured position"),
    ("v_filt", "real", "n", "filtered velocity estimate"),
]
_WARM_START: Field = ("qp", "real", "n_full", "sigma at the previous sample (full gravity: the warm start)")
_CONTROLLER_TAIL: list[Field | str] = [
    ("misses", "int", None, "consecutive bad or late samples"),
    ("watchdog_limit", "int", None, ""),
    ("late_total", "int", None, "late samples since init or reset (saturating)"),
    ("bad_total", "int", None, "refused samples since init or reset (saturating)"),
    ("law", "uchar", None, "{name}_law"),
    ("velocity", "uchar", None, "{name}_velocity_mode"),
    ("safe_action", "uchar", None, "{name}_safe_action"),
    ("primed", "uchar", None, "a previous sample exists"),
    ("safe", "uchar", None, "0, or the SAFE_* status that holds the controller in safe mode"),
    ("guarded", "uchar", None, "a safe region or a det threshold is configured"),
]

PLANT_PARAMS: list[Field | str] = [
    "per link, in the file's order (see {name}_plant_theta for what is accepted)",
    ("mass", "real", "n_links", "kg, >= 0"),
    ("com", "real", "n_link_com", "centre of mass, m, link frame: x, y[, z] per link"),
    ("inertia", "real", "n_link_inertia", "about the com, kg m^2: Izz (planar); xx yy zz xy xz yz"),
    ("motor_inertia", "real", "n_joints", "per joint, kg m^2 (kg: prismatic), >= 0"),
    "a payload: a point mass carried by one link",
    ("payload_mass", "real", None, "kg, >= 0"),
    ("payload_link", "int", None, "the link's index, file order"),
    ("payload_point", "real", "dim", "m, in that link's frame"),
]

PLANT_CONFIG: list[Field | str] = [
    ("period_s", "real", None, "control period: u is held constant over it"),
    ("step_s", "real", None, "RK4 step; must divide period_s"),
    ("viscous", "real", "n", "b, N m s/rad"),
    ("coulomb", "real", "n", "f_c, N m"),
    ("static_friction", "real", "n", "f_s, N m (break-away)"),
    ("stribeck_velocity", "real", None, "v_s, rad/s, > 0"),
    ("smoothing_velocity", "real", None, "eps, rad/s, > 0"),
    ("inertial", "int", None, "0: the nominal model (constants folded); 1: params"),
    ("params", "plant_params", None, "the plant's inertial parameters when inertial = 1"),
]

# Appended to PLANT_CONFIG for a mechanism with [[actuator]] tables only (every other one's struct is as it was).
PLANT_CONFIG_ACTUATORS: list[Field | str] = [
    "the actuators' inputs (the open_loop law)",
    ("open_loop", "int", None, "1: add B(q) f(ctrl, L, B^T qdot) to u at every stage"),
    ("ctrl", "real", "n_actuators", "per actuator, held constant (clamped to ctrlrange)"),
]

PLANT: list[Field | str] = [
    ("cfg", "plant_config", None, ""),
    ("substeps", "long", None, "period_s / step_s"),
    ("h", "real", None, "period_s / substeps"),
    ("q", "real", "n", "true state"),
    ("qdot", "real", "n", ""),
    ("qp", "real", "n_full", "sigma(q), the warm start of the next step"),
    ("theta", "real", "n_theta", "the inertial parameters, payload folded in, when cfg.inertial"),
]

SIMULATION: list[Field | str] = [
    ("c", "controller", None, ""),
    ("p", "plant", None, ""),
    ("u", "real", "n", "the torque held over the current period, N m"),
    ("rate_hz", "real", None, "t_k = k / rate_hz, s"),
    ("next", "long", None, "index k of the next sample"),
    ("n_samples", "long", None, ""),
    ("status", "int", None, "the run's first plant error (sticky), else OK"),
]

# struct key -> the binding's class name (its C name is <mechanism>_<key>)
CLASSES = {"controller_config": "ControllerConfig", "controller": "Controller", "plant_params": "PlantParams",
           "plant_config": "PlantConfig", "plant": "Plant", "simulation": "Simulation"}
# The binding's struct classes, in dependency order: (key, class, base class, the rest of its docstring).
# Configurations check every value set (codegen.runtime.ctypes_binding.Config); states are plain mirrors.
BINDING_CLASSES = (
    ("controller_config", "ControllerConfig", "generic.ControllerConfigBase", "; unset safety fields get defaults"),
    ("controller", "Controller", "ctypes.Structure", " (state owned by the caller)"),
    ("plant_params", "PlantParams", "generic.Config", "; Library.plant_params_nominal() gives the file's values"),
    ("plant_config", "PlantConfig", "generic.Config", ""),
    ("plant", "Plant", "ctypes.Structure", ""),
    ("simulation", "Simulation", "ctypes.Structure", " (a closed-loop run resumable in chunks)"),
)
_C_SCALAR = {"int": "int", "long": "long", "uchar": "unsigned char"}
_PY_SCALAR = {"real": "C_REAL", "int": "ctypes.c_int", "long": "_LONG", "uchar": "ctypes.c_ubyte"}
_COMMENT_COLUMN = 35    # where a member's comment starts in the header, as the hand-written header had it


def controller(warm_start: bool) -> list[Field | str]:
    """The controller's state; `warm_start` adds q' of the previous sample (an iterative sigma starts from it)."""
    return _CONTROLLER_HEAD + ([_WARM_START] if warm_start else []) + _CONTROLLER_TAIL


def _member(field: Field, name: str, real: str, sizes: dict[str, int]) -> dict[str, str]:
    """One field as the header's C member line and the binding's ctypes (name, type) entry."""
    fname, kind, count, doc = field
    if kind in CLASSES:
        c_type, py_type = f"{name}_{kind}", CLASSES[kind]
    else:
        c_type, py_type = (real if kind == "real" else _C_SCALAR[kind]), _PY_SCALAR[kind]
    decl = f"    {c_type} {fname}" + (f"[{sizes[count]}]" if count else "") + ";"
    if doc:
        decl = decl.ljust(_COMMENT_COLUMN - 1) + " /* " + doc.format(name=name) + " */"
    if count:
        py_type = f"{py_type} * {count.upper()}"
    return {"c": decl, "py": f'("{fname}", {py_type})'}


class StructLayout(TypedDict):
    """One struct's layout, as structs() gives it."""
    c_lines: list[str]          # the header's lines
    py_fields: list[str]        # the binding's ctypes entries
    counts: dict[str, int]      # members of each C type it holds directly


def structs(name: str, real: str, n: int, n_full: int, warm_start: bool,
            inertial: dict[str, int], n_actuators: int = 0) -> dict[str, StructLayout]:
    """Every struct of the interface: {key: {"c_lines": header lines, "py_fields": ctypes entries, "counts": ...}}.

    "counts" is how many members of each C type the struct holds directly, for the
    header's size statement (a count, true on every ABI, where bytes would not be).
    """
    sizes = {"n": n, "n_full": n_full, "n_actuators": n_actuators, **inertial}
    plant_config = PLANT_CONFIG + (PLANT_CONFIG_ACTUATORS if n_actuators else [])
    out: dict[str, StructLayout] = {}
    for key, fields in (("controller_config", CONTROLLER_CONFIG), ("controller", controller(warm_start)),
                        ("plant_params", PLANT_PARAMS), ("plant_config", plant_config), ("plant", PLANT), ("simulation", SIMULATION)):
        c_lines, py_fields, counts = [], [], {"real": 0, "int": 0, "long": 0, "uchar": 0}
        for f in fields:
            if isinstance(f, str):
                c_lines.append(f"    /* {f.format(name=name)} */")
                continue
            member = _member(f, name, real, sizes)
            c_lines.append(member["c"])
            py_fields.append(member["py"])
            if f[1] in counts:
                counts[f[1]] += sizes[f[2]] if f[2] else 1
        out[key] = {"c_lines": c_lines, "py_fields": py_fields, "counts": counts}
    return out
