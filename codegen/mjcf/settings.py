"""settings.py - what `ccgen import` does with each MuJoCo setting beyond the bodies, joints and loops: one table
(modelled, refused, noted or no-op, with the reason) of every <option> field and <flag>, and of the body, joint, geom,
actuator, tendon and equality attributes, and `apply`, which holds a compiled MjModel to it.

The table is keyed by MuJoCo's own names: a flag by its MJCF name (`mjDSBL_GRAVITY` is `<flag gravity>`), an option
by its MjOption field, an element attribute by its MjSpec field (`solref_limit` is MJCF's `solreflimit`).
tests/test_mjcf_settings.py checks that it covers every member of mjtDisableBit and mjtEnableBit, every MjOption
field and every MjsBody, MjsJoint, MjsGeom, MjsActuator, MjsTendon and MjsEquality field, and that docs/mjcf.md lists
the same.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from codegen.spec.errors import SpecError

Outcome = Literal["modelled", "refused", "noted", "no-op"]


@dataclass(frozen=True)
class Row:
    """One line of the table: MuJoCo names of one element type that the import treats alike, and why."""

    element: Literal["flag", "option", "body", "joint", "geom", "actuator", "tendon", "equality"]
    names: tuple[str, ...]
    outcome: Outcome
    reason: str


_SOLVER = "MuJoCo's simulation (integration, constraint solver, collision): ccgen's D, C q̇, g do not depend on it"
_CONTACT = "contacts: ccgen models none (they act only where geoms touch; on by default, so no note)"
_BOOK = "names and bookkeeping"
TABLE: tuple[Row, ...] = (
    # <flag>: mjtDisableBit
    Row("flag", ("constraint", "equality"), "refused",
        "disabled with connect equalities present: MuJoCo closes no loop, so the file's mechanism is not closed"),
    Row("flag", ("gravity",), "modelled", "disabled: gravity = 0"),
    Row("flag", ("spring",), "modelled", "disabled: no stiffness note (MuJoCo applies none)"),
    Row("flag", ("damper",), "modelled", "disabled: no damping note (MuJoCo applies none)"),
    Row("flag", ("frictionloss",), "modelled", "disabled: no friction-loss note"),
    Row("flag", ("limit",), "modelled", "disabled: no joint-range note"),
    Row("flag", ("actuation",), "noted", "disabled: MuJoCo applies no actuator force; the motors' joints stay "
        "ccgen's inputs"),
    Row("flag", ("clampctrl",), "modelled", "disabled: no control-range note"),
    Row("flag", ("contact", "filterparent", "midphase", "nativeccd", "multiccd"), "no-op", _CONTACT),
    Row("flag", ("warmstart", "refsafe", "eulerdamp", "autoreset", "island"), "no-op", _SOLVER),
    Row("flag", ("sensor",), "no-op", "sensors measure, they exert nothing"),
    # <flag>: mjtEnableBit
    Row("flag", ("override",), "no-op", "it overrides contact parameters: " + _CONTACT),
    Row("flag", ("energy", "fwdinv", "invdiscrete"), "no-op", "diagnostics and inverse dynamics: exert nothing"),
    Row("flag", ("sleep", "diagexact", "ipc"), "no-op", _SOLVER),
    # <option>
    Row("option", ("gravity",), "modelled", "`gravity` (the planar form drops its part along the hinges, noted)"),
    Row("option", ("density", "viscosity", "wind"), "noted", "either density or viscosity > 0: fluid drag (a "
        "passive force that needs velocity, and wind) is not part of ccgen's model; wind alone does nothing"),
    Row("option", ("disableflags", "enableflags"), "modelled", "the <flag> element: the rows above"),
    Row("option", ("disableactuator",), "noted", "MJCF's actuatorgroupdisable: an actuator in a disabled group "
        "exerts nothing in MuJoCo; its joint stays one of ccgen's inputs"),
    Row("option", ("magnetic",), "no-op", "only magnetometer sensors read it"),
    Row("option", ("timestep", "integrator", "solver", "iterations", "tolerance", "ls_iterations", "ls_tolerance",
                   "noslip_iterations", "noslip_tolerance", "ccd_iterations", "ccd_tolerance", "sdf_iterations",
                   "sdf_initpoints", "sleep_tolerance", "jacobian", "cone", "impratio"), "no-op", _SOLVER),
    Row("option", ("o_margin", "o_solref", "o_solimp", "o_friction"), "no-op", "contact overrides: " + _CONTACT),
    # <body>
    Row("body", ("pos", "quat", "alt", "mass", "inertia", "fullinertia", "ipos", "iquat", "ialt", "explicitinertial"),
        "modelled", "the link frame and mass properties, as MuJoCo compiles them"),
    Row("body", ("gravcomp",), "refused", "non-zero on a body that moves, with gravity and passive forces on: "
        "ccgen's links all feel the whole of gravity"),
    Row("body", ("mocap",), "noted", "a mocap body carrying moving bodies: imported fixed where the model puts it"),
    Row("body", ("plugin",), "refused", "any plugin instance: its forces are unknown to ccgen"),
    Row("body", ("sleep",), "no-op", _SOLVER),
    Row("body", ("name", "classname", "childclass", "info", "userdata", "id", "signature", "parent", "frame",
                 "compiler", "bodies", "frames", "geoms", "joints", "sites", "cameras", "lights", "simple", "fuse"),
        "no-op", _BOOK + " (the tree itself is modelled)"),
    # <joint>
    Row("joint", ("type", "pos", "axis", "ref", "align"), "modelled", "the joint (hinge and slide; ball: a "
        "spherical joint; free: refused, or held with --fix-base)"),
    Row("joint", ("armature",), "modelled", "`motor_inertia`"),
    Row("joint", ("damping", "stiffness", "springref", "springdamper"), "modelled", "the joint's `stiffness`, "
        "`springref` and `damping` (their polynomial terms `stiffnesspoly`, `dampingpoly`), as MuJoCo compiles "
        "them: springdamper gives stiffness and damping; the rest position is springref (qpos_spring), not ref"),
    Row("joint", ("frictionloss",), "noted", "dry friction is an experiment's, not the mechanism's"),
    Row("joint", ("range", "limited", "margin"), "noted", "joint limits are not part of ccgen's model"),
    Row("joint", ("actfrclimited", "actfrcrange"), "noted", "a clamp on the actuator force at the joint"),
    Row("joint", ("actgravcomp",), "no-op", "only with gravcomp, refused"),
    Row("joint", ("solref_limit", "solimp_limit", "solref_friction", "solimp_friction"), "no-op",
        "the softness of the limits and friction loss, themselves noted"),
    Row("joint", ("name", "classname", "info", "userdata", "id", "signature", "parent", "frame", "compiler",
                  "group"), "no-op", _BOOK),
    # <geom>
    Row("geom", ("type", "size", "fromto", "pos", "quat", "alt", "mass", "density", "typeinertia", "meshname",
                 "hfieldname", "fitscale"), "modelled", "the body's inertia MuJoCo infers from its geoms"),
    Row("geom", ("contype", "conaffinity", "condim", "friction", "solmix", "solref", "solimp", "margin", "gap",
                 "priority", "adhesion", "surfacevel"), "no-op", _CONTACT),
    Row("geom", ("fluid_ellipsoid", "fluid_coefs"), "no-op", "only with <option density viscosity>, noted"),
    Row("geom", ("plugin",), "refused", "any plugin instance: its forces are unknown to ccgen"),
    Row("geom", ("name", "classname", "info", "userdata", "id", "signature", "parent", "frame", "compiler", "group",
                 "rgba", "material"), "no-op", _BOOK + " and looks"),
    # <actuator>
    Row("actuator", ("trntype", "target"), "modelled", "a joint or a fixed tendon of joints: an [[actuator]] with "
        "`joint` or `tendon` (all gear-1 motors on joints: `actuated = true`); site, body, slider-crank "
        "transmissions and spatial tendons refused"),
    Row("actuator", ("dyntype", "refsite", "slidersite", "cranklength"), "refused",
        "activation dynamics, and site or slider-crank transmissions"),
    Row("actuator", ("gaintype", "biastype"), "modelled", "fixed gain and none or affine bias: the [[actuator]]'s "
        "force law; other types refused"),
    Row("actuator", ("armature",), "modelled", "`motor_inertia` += gear² × armature (MuJoCo adds it to M so); "
        "refused on a tendon"),
    Row("actuator", ("gear", "gainprm", "biasprm"), "modelled", "`gear`, `gain` (gainprm[0]) and `bias` "
        "(biasprm[0:3], affine bias only)"),
    Row("actuator", ("ctrllimited", "ctrlrange", "forcelimited", "forcerange"), "modelled",
        "`ctrlrange` (when limited and clampctrl is on) and `forcerange` (when limited)"),
    Row("actuator", ("damping",), "noted", "a passive force, as joint damping"),
    Row("actuator", ("delay", "nsample", "interp"), "noted", "a delay > 0: ccgen's input acts at once"),
    Row("actuator", ("dynprm", "actdim", "actearly", "actlimited", "actrange", "lengthrange",
                     "inheritrange", "ffrange", "velrange", "ctrlspec"), "no-op",
        "they act only with dynamics or other gain and bias types, all refused"),
    Row("actuator", ("plugin",), "refused", "any plugin instance: its forces are unknown to ccgen"),
    Row("actuator", ("name", "classname", "info", "userdata", "id", "signature", "compiler", "group", "type"),
        "no-op", _BOOK + " (a group counts with actuatorgroupdisable)"),
    # <tendon>
    Row("tendon", ("path",), "modelled", "a fixed tendon's joints and coefficients, when an actuator drives it: that "
        "[[actuator]]'s `tendon`; a spatial tendon, or one no actuator drives, refused"),
    Row("tendon", ("armature",), "refused", "the tendon's own inertia: ccgen's motor inertia sits at a joint"),
    Row("tendon", ("stiffness", "springlength", "damping", "frictionloss"), "noted",
        "passive forces and friction along the tendon are not part of ccgen's model: left out"),
    Row("tendon", ("limited", "range"), "noted", "the tendon's length limits: left out"),
    Row("tendon", ("actfrclimited", "actfrcrange"), "noted", "a clamp on the actuators' total force on the tendon: "
        "left out"),
    Row("tendon", ("margin", "solref_limit", "solimp_limit", "solref_friction", "solimp_friction"), "no-op", _SOLVER),
    Row("tendon", ("name", "info", "userdata", "id", "signature", "compiler", "group", "rgba", "width", "material"),
        "no-op", _BOOK + " and looks"),
    # <equality>
    Row("equality", ("type", "objtype", "name1", "name2", "data"), "modelled", "connect: a point loop; joint "
        "(two joints): a [[coupling]], polycoef kept; other types refused"),
    Row("equality", ("active",), "noted", "inactive: not imported as a loop or coupling"),
    Row("equality", ("solref", "solimp"), "no-op", "MuJoCo's softness; ccgen's loops are exact"),
    Row("equality", ("name", "classname", "info", "id", "signature", "compiler"), "no-op", _BOOK),
)


def outcome(element: str, name: str) -> Outcome:
    """The table's outcome for one name; KeyError if it has no row."""
    for row in TABLE:
        if row.element == element and name in row.names:
            return row.outcome
    raise KeyError((element, name))


def flag_name(bit) -> str:
    """The MJCF attribute of a mjtDisableBit or mjtEnableBit member: mjDSBL_GRAVITY is `gravity`."""
    return bit.name.split("_", 1)[1].lower()


def disabled(m, name: str) -> bool:
    import mujoco
    return bool(int(m.opt.disableflags) & int(getattr(mujoco.mjtDisableBit, f"mjDSBL_{name.upper()}")))


@dataclass(frozen=True)
class Applied:
    """What the settings make of the model."""

    gravity: np.ndarray       # m/s², world frame: <option gravity>, or 0 with <flag gravity="disable"/>
    armature: np.ndarray      # per dof, kg m² or kg: the joint's armature plus gear² × its actuators' armature
    # per joint (hinge and slide: one dof each), as MuJoCo applies them: stiffness (N m/rad, N/m; 0 with
    # <flag spring="disable"/>), springref (qpos_spring: rad, m) and damping (N m s/rad, N s/m; 0 with
    # <flag damper="disable"/>), each a (njnt,) array
    stiffness: np.ndarray
    springref: np.ndarray
    damping: np.ndarray
    stiffnesspoly: np.ndarray     # (njnt, 2): MuJoCo's polynomial terms (mechanism_common.Spring's)
    dampingpoly: np.ndarray


def _names(m, obj, ids, quote: bool = True) -> str:
    import mujoco
    names = (mujoco.mj_id2name(m, obj, int(i)) or f"#{int(i) + 1}" for i in ids)
    return ", ".join(repr(n) if quote else n for n in names)


def apply(m, where: str, notes: list[str], carried: list[int]) -> Applied:
    """Refuse (SpecError naming the element), note or model each non-default setting of the compiled model `m`
    (hinge and slide joints only: one dof per joint). `carried` are the bodies whose mass a moving link carries.
    Defaults give no note."""
    gravity = _refusals(m, where, carried)
    _passive_notes(m, notes)
    _actuator_notes(m, notes)
    armature = np.array(m.dof_armature, dtype=float)
    for a in range(m.nu):
        if m.actuator_armature[a]:         # MuJoCo adds gear² × armature to M at the joint's dof
            dof = int(m.jnt_dofadr[int(m.actuator_trnid[a, 0])])
            armature[dof] += m.actuator_gear[a, 0] ** 2 * m.actuator_armature[a]
    return Applied(gravity, armature, *_springs(m))


def _springs(m) -> tuple[np.ndarray, ...]:
    """The joints' stiffness, springref (qpos_spring), damping and polynomial terms (jnt_stiffnesspoly,
    dof_dampingpoly: MJCF's second and third values of stiffness and damping) as MuJoCo applies them in its
    qfrc_passive; zero where <flag spring|damper="disable"/> turns them off. Per joint (one dof each)."""
    dof = m.jnt_dofadr
    spring, damper = not disabled(m, "spring"), not disabled(m, "damper")
    return (np.array(m.jnt_stiffness, dtype=float) * spring, np.array(m.qpos_spring[m.jnt_qposadr], dtype=float),
            np.array(m.dof_damping[dof], dtype=float) * damper,
            np.array(m.jnt_stiffnesspoly, dtype=float).reshape(m.njnt, 2) * spring,
            np.array(m.dof_dampingpoly[dof], dtype=float).reshape(m.njnt, 2) * damper)


def refusals(m, where: str, carried: list[int]) -> list[str]:
    """Every setting the import refuses, one line each, naming it: plugins, loops MuJoCo does not close, gravcomp
    on a body whose mass a moving link carries."""
    import mujoco
    out = [f"{where}: plugin {_names(m, mujoco.mjtObj.mjOBJ_PLUGIN, [p])}: a plugin's forces are unknown to ccgen"
           for p in range(m.nplugin)]
    for flag in ("constraint", "equality"):
        if m.neq and disabled(m, flag):
            out.append(f"{where}: <flag {flag}=\"disable\"/>: MuJoCo then enforces no equality, so it closes no "
                       "loop and the file's mechanism is not a closed chain; remove the flag")
    if _passive(m) and np.any(_gravity(m)):
        out += [f"{where}: body {_names(m, mujoco.mjtObj.mjOBJ_BODY, [b])}: gravcomp {m.body_gravcomp[b]:g} (MuJoCo's "
                "antigravity): ccgen's links all feel the whole of gravity; set it to 0, or disable gravity"
                for b in carried if m.body_gravcomp[b]]
    return out


def _gravity(m) -> np.ndarray:
    return np.zeros(3) if disabled(m, "gravity") else np.array(m.opt.gravity, dtype=float)


def _refusals(m, where: str, carried: list[int]) -> np.ndarray:
    """Refuse (one SpecError listing them all) what `refusals` lists; the gravity MuJoCo applies, m/s²."""
    blocked = refusals(m, where, carried)
    if blocked:
        raise SpecError(lines=blocked)
    return _gravity(m)


def _passive(m) -> bool:
    """Whether MuJoCo computes passive forces at all: it skips them (gravcomp and fluid included) when springs and
    dampers are both disabled."""
    return not (disabled(m, "spring") and disabled(m, "damper"))


def _passive_notes(m, notes: list[str]) -> None:
    """Fluid forces, damping, friction loss, stiffness, limits, actuator force ranges at joints, mocap bases."""
    import mujoco
    if _passive(m) and (m.opt.density > 0 or m.opt.viscosity > 0):
        wind = f", wind {' '.join(f'{w:g}' for w in m.opt.wind)}" if np.any(m.opt.wind) else ""
        notes.append(f"fluid forces (<option density=\"{m.opt.density:g}\" viscosity=\"{m.opt.viscosity:g}\"{wind}>:"
                     " drag on moving bodies) are not part of ccgen's model: left out")
    J = mujoco.mjtObj.mjOBJ_JOINT
    dof = m.jnt_dofadr
    joints = lambda mask: [j for j in range(m.njnt) if mask[j]]   # noqa: E731
    # the joints' own stiffness and damping are modelled (_springs); an actuator's damping is not
    damping = np.zeros(m.njnt, dtype=bool)
    for a in range(m.nu):
        if np.any(m.actuator_damping[a]):   # MuJoCo's actuator damping acts at its joint, as joint damping
            tendon = int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_TENDON)
            t = int(m.actuator_trnid[a, 0])
            for j in (m.wrap_objid[m.tendon_adr[t]:m.tendon_adr[t] + m.tendon_num[t]] if tendon else [t]):
                damping[int(j)] = True
    constraint = not disabled(m, "constraint")
    for label, mask, on in (("actuator damping", damping, not disabled(m, "damper")),
                            ("friction loss", m.dof_frictionloss[dof] != 0,
                             constraint and not disabled(m, "frictionloss"))):
        if on and np.any(mask):
            notes.append(f"{label} of joint(s) {_names(m, J, joints(mask), quote=False)} is not part of ccgen's "
                         "model: left out")
    if constraint and not disabled(m, "limit") and np.any(m.jnt_limited):
        notes.append(f"joint ranges (limits) of {_names(m, J, joints(m.jnt_limited))} are not part of ccgen's model:"
                     " left out")
    if np.any(m.jnt_actfrclimited):
        notes.append(f"the actuator force range of joint(s) {_names(m, J, joints(m.jnt_actfrclimited))} is not part "
                     "of ccgen's model: left out")
    mocap = [b for b in range(1, m.nbody) if m.body_mocapid[b] >= 0
             and any(m.body_jntnum[c] and b in _ancestors(m, c) for c in range(1, m.nbody))]
    if mocap:
        notes.append(f"mocap body {_names(m, mujoco.mjtObj.mjOBJ_BODY, mocap)} carries moving bodies: imported fixed "
                     "where the model puts it")


def _actuator_notes(m, notes: list[str]) -> None:
    """Actuation off, disabled groups, delays (gear, gain, bias and ranges are [[actuator]] tables')."""
    import mujoco
    A = mujoco.mjtObj.mjOBJ_ACTUATOR
    acts = lambda mask: [a for a in range(m.nu) if mask[a]]   # noqa: E731
    if m.nu and disabled(m, "actuation"):
        notes.append("<flag actuation=\"disable\"/>: MuJoCo applies no actuator force; the motors' joints are "
                     "imported as ccgen's inputs all the same")
    off = acts([0 <= int(g) < 31 and bool(int(m.opt.disableactuator) >> int(g) & 1) for g in m.actuator_group])
    if off:
        notes.append(f"actuator(s) {_names(m, A, off)} are in a disabled group (<option actuatorgroupdisable>): "
                     "MuJoCo applies no force; their joints are imported as ccgen's inputs all the same")
    delayed = acts(m.actuator_delay > 0)
    if delayed:
        notes.append(f"the delay of actuator(s) {_names(m, A, delayed)} is not part of ccgen's model (its inputs act "
                     "at once): left out")


def _ancestors(m, b: int) -> list[int]:
    out = []
    while b:
        b = int(m.body_parentid[b])
        out.append(b)
    return out
