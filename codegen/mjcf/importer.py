"""importer.py - `ccgen import`: a MuJoCo MJCF model, read by MuJoCo itself, as a ccgen mechanism file (TOML).

MuJoCo compiles the file (defaults, classes, <include>, fromto geoms, quaternions and Euler angles mean what
MuJoCo says), and everything is read from the compiled MjModel and one forward-kinematics pass at qpos = 0,
where every ccgen coordinate is zero too: ccgen's q' is MuJoCo's qpos, joint for joint, in MuJoCo's order
(a hinge's `ref` is folded into the frames, so the numbers a user sees in MuJoCo are the coordinates).

- A moving body (one with joints) becomes a link in its own body frame; bodies without joints are merged into
  the nearest moving ancestor (mass, centre of mass and inertia combined). A body with several joints becomes
  a chain of massless frames (spatial form), or one universal joint when it has two hinges `P_1`, `P_2` at one
  point. Mass, centre of mass and full inertia are MuJoCo's (from <inertial>, or inferred from the geoms).
- `connect` equalities become point loops, and `joint` equalities of two hinges or slides `[[coupling]]` closures
  (polycoef kept whole, `ref`/`of_ref` the joints' qpos0); `weld`, a joint equality of one joint, other
  equalities, spatial tendons and free joints are refused, all of a file's blockers at once, each with a next
  step (codegen/mjcf/checks.py, which also refuses SDF and URDF files and a singular reference).
- A joint driven by a gear-1 <motor> is actuated; other <motor>, <position> and <general> actuators (no dynamics,
  fixed gain, affine bias) on a joint or a fixed tendon become [[actuator]] tables (mjcf/actuators.py), which also
  choose the independent coordinates; `armature` is a joint's motor inertia; gravity is <option gravity>; a
  joint's stiffness, springref and damping are its spring and damper. Every other setting (<option>, <flag>,
  gravcomp, limits, fluid forces, ...) is modelled, refused or noted by the table in codegen/mjcf/settings.py.
- A ball joint becomes a spherical joint (three Euler angles, codegen/mjcf/balls.py); a ball's spin about its
  connect's anchor (a chart angle the loops never see) comes out an independent coordinate. --fix-base holds a
  floating base where the keyframe puts it.
- Planar (every joint a hinge or slide, one per body, hinge axes parallel, slides normal to them): the planar
  form in the plane normal to the hinges; otherwise the spatial form. The assembly mode is `[assembly]
  reference`: qpos0, or a keyframe's qpos, with the passive joints moved to close the loops exactly.
"""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from codegen.derive.scale import length_scale, power
from codegen.mjcf import actuators as mjcf_actuators
from codegen.mjcf import balls as mjcf_balls
from codegen.mjcf import checks as mjcf_checks
from codegen.mjcf import forms as mjcf_forms
from codegen.mjcf import settings as mjcf_settings
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError

# Unit axes are parallel when |a x b| is below this (MuJoCo normalises axes to ~1e-16).
PARALLEL_TOL = 1e-9
ZERO = mjcf_forms.ZERO     # m: coordinates below it are rounding and written as 0
CLOSE_TOL = mjcf_checks.CLOSE_TOL     # m: the loops must close to this at the assembly reference
# m: the spatial form's Newton tolerance per loop component (codegen/mechanisms/delta.toml's reason).
SPATIAL_NEWTON_TOL = 1e-13
# The file format's default |det psi_q'| floor (spec/mechanism_planar.py, mechanism_spatial.py), for metre sizes
DEFAULT_SINGULAR_DET_TOL = 1e-6


def _name(m, obj, i: int) -> str:
    import mujoco
    return mujoco.mj_id2name(m, obj, i) or ""


class _Names:
    """C identifiers for MuJoCo names: invalid characters become _, clashes get a suffix; renames are noted."""

    def __init__(self, notes: list[str]) -> None:
        self.used: set[str] = {"base"}
        self.notes = notes

    def take(self, raw: str, fallback: str, what: str) -> str:
        s = re.sub(r"[^A-Za-z0-9_]", "_", raw).lstrip("_") or fallback
        if s[0].isdigit():
            s = f"{fallback.rstrip('0123456789')}_{s}"
        try:
            mechanism_mod.check_identifier(s, what)
        except SpecError:
            s += "_"
        base, k = s, 2
        while s in self.used:
            s, k = f"{base}_{k}", k + 1
        self.used.add(s)
        if raw and s != raw:
            self.notes.append(f"{what} {raw!r} is called {s!r} (a C identifier, unique in the mechanism)")
        return s


def _load(path: Path):
    """The compiled model. An XML file that is not MJCF (SDF, URDF, any other root element) is refused in one line
    saying how to get MJCF from it, before MuJoCo reads it; anything else MuJoCo cannot load gets MuJoCo's text."""
    import mujoco
    mjcf_checks.not_mjcf(path)
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise SpecError(f"{path.name}: MuJoCo cannot load it: {' '.join(str(exc).split())}") from None


def _loops(m, where: str, notes: list[str], problems: list[str],
           couplings: list[mjcf_checks.CouplingRow] | None = None) -> list[tuple[str, int, np.ndarray, int, np.ndarray]]:
    """(name, body1, anchor in body1, body2, anchor in body2) of every active connect; a line in `problems` for
    every other equality, with what to do instead. Each active joint equality of two hinges or slides is appended
    to `couplings` as (name, joint1 id, joint2 id, polycoef, qpos0 of joint1, qpos0 of joint2)."""
    import mujoco
    out = []
    for i in range(m.neq):
        nm, kind = _name(m, mujoco.mjtObj.mjOBJ_EQUALITY, i), int(m.eq_type[i])
        nm = nm or f"#{i + 1}"            # an unnamed one, in messages
        label = f"equality {nm!r}"
        kname = mujoco.mjtEq(kind).name[5:].lower()
        if kind == int(mujoco.mjtEq.mjEQ_WELD):
            problems.append(f"{where}: {label} (weld): weld (frame) closures are not imported: ccgen parses spatial "
                            "frame loops but cannot derive their dynamics yet; close the loop with connect "
                            "equalities instead (cut it at a spherical joint), and make a weld that holds two bodies "
                            "together for good a body without joints under the other")
        elif kname.startswith("flex"):
            pass                          # a flex's own constraints: the flex is refused by name (_flexes)
        elif kind == int(mujoco.mjtEq.mjEQ_JOINT) and int(m.eq_obj2id[i]) < 0:
            j = _name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.eq_obj1id[i])) or f"#{int(m.eq_obj1id[i]) + 1}"
            problems.append(f"{where}: {label} (joint): it holds joint {j!r} at a constant, which ccgen does not "
                            "import: remove the joint instead (its body then moves with its parent, posed where the "
                            "equality holds it)")
        elif kind == int(mujoco.mjtEq.mjEQ_JOINT):
            o1, o2 = int(m.eq_obj1id[i]), int(m.eq_obj2id[i])
            if not m.eq_active0[i]:       # (MuJoCo itself refuses a joint equality of a ball or free joint)
                notes.append(f"{label} is inactive in the model (active=\"false\"): not imported as a coupling")
            elif couplings is not None:
                couplings.append((nm, o1, o2, m.eq_data[i, :5].astype(float).copy(),
                                  float(m.qpos0[m.jnt_qposadr[o1]]), float(m.qpos0[m.jnt_qposadr[o2]])))
        elif kind == int(mujoco.mjtEq.mjEQ_TENDON):
            problems.append(f"{where}: {label} (tendon): tendon couplings are not imported; ccgen's closures are "
                            "connect equalities: model the linkage that makes the coupling and close it with "
                            "<connect>, or remove the coupling")
        elif kind != int(mujoco.mjtEq.mjEQ_CONNECT):
            problems.append(f"{where}: {label} ({kname}): only connect equalities become loop closures")
        if kind != int(mujoco.mjtEq.mjEQ_CONNECT):
            continue
        if not m.eq_active0[i]:
            notes.append(f"{label} is inactive in the model (active=\"false\"): not imported as a loop")
            continue
        o1, o2 = int(m.eq_obj1id[i]), int(m.eq_obj2id[i])
        if int(m.eq_objtype[i]) == int(mujoco.mjtObj.mjOBJ_SITE):
            out.append((nm, int(m.site_bodyid[o1]), m.site_pos[o1].copy(), int(m.site_bodyid[o2]),
                        m.site_pos[o2].copy()))
        else:
            out.append((nm, o1, m.eq_data[i, 0:3].copy(), o2, m.eq_data[i, 3:6].copy()))
    return out


# What the import takes of an actuator, for its refusals
_TAKES = ("ccgen takes <motor>, <position> and <general> with dyntype none, gaintype fixed and biastype none or "
          "affine, on a joint or a fixed tendon of joints")


def _actuated(m, where: str) -> set[int]:
    """Joint ids driven by a joint actuator; refuses actuators with dynamics, gain and bias types other than fixed
    and affine, and transmissions other than a joint or a fixed tendon (mjcf/actuators.py writes the rest), all of
    them at once (one SpecError, a line per actuator with every reason)."""
    import mujoco
    out = set()
    refused = []
    for a in range(m.nu):
        nm = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a + 1}"
        trn = int(m.actuator_trntype[a])
        why = []                          # one line per actuator, every reason in it
        if trn not in (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT),
                       int(mujoco.mjtTrn.mjTRN_TENDON)):
            why.append(f"it drives a {mujoco.mjtTrn(trn).name[6:].lower()}, not a joint or a tendon")
        if trn == int(mujoco.mjtTrn.mjTRN_TENDON) and not mjcf_actuators.fixed_tendon(m, int(m.actuator_trnid[a, 0])):
            why.append(f"tendon {_name(m, mujoco.mjtObj.mjOBJ_TENDON, int(m.actuator_trnid[a, 0])) or '#?'!r} is a "
                       "spatial tendon (it wraps sites or geoms), not a fixed tendon of joints")
        if int(m.actuator_dyntype[a]) != int(mujoco.mjtDyn.mjDYN_NONE):
            why.append(f"dyntype {mujoco.mjtDyn(int(m.actuator_dyntype[a])).name[6:].lower()} (activation dynamics) "
                       "is not modelled")
        if int(m.actuator_gaintype[a]) != int(mujoco.mjtGain.mjGAIN_FIXED):
            why.append(f"gaintype {mujoco.mjtGain(int(m.actuator_gaintype[a])).name[7:].lower()} is not modelled")
        if int(m.actuator_biastype[a]) not in (int(mujoco.mjtBias.mjBIAS_NONE), int(mujoco.mjtBias.mjBIAS_AFFINE)):
            why.append(f"biastype {mujoco.mjtBias(int(m.actuator_biastype[a])).name[7:].lower()} is not modelled")
        if trn == int(mujoco.mjtTrn.mjTRN_TENDON) and m.actuator_armature[a]:
            why.append("an armature on a tendon transmission is not modelled (ccgen's motor inertia sits at a "
                       "joint); put it on the joints")
        if why:
            refused.append(f"{where}: actuator {nm!r}: {'; '.join(why)} ({_TAKES})")
        elif trn != int(mujoco.mjtTrn.mjTRN_TENDON):
            out.add(int(m.actuator_trnid[a, 0]))
    if refused:
        raise SpecError(lines=refused)
    return out


def _tendons(m, where: str, notes: list[str]) -> list[str]:
    """Fixed tendons that an actuator drives are its transmission: one problem line per other tendon (a spatial
    one: checks.tendons; one no actuator drives) and per tendon armature; notes a driven tendon's stiffness,
    damping, friction loss and limits, which are left out."""
    import mujoco
    driven = {int(m.actuator_trnid[a, 0]) for a in range(m.nu) if mjcf_actuators.is_tendon(m, a)}
    out = mjcf_checks.tendons(m, where)
    for t in range(m.ntendon):
        nm = _name(m, mujoco.mjtObj.mjOBJ_TENDON, t) or f"#{t + 1}"
        if any(f"tendon {nm!r} (spatial" in line for line in out):
            continue
        if t not in driven:
            out.append(f"{where}: tendon {nm!r}: no actuator drives it, and tendons are imported only as an "
                       "actuator's transmission (ccgen closes loops with connect equalities and joint couplings)")
            continue
        if m.tendon_armature[t]:
            out.append(f"{where}: tendon {nm!r}: its armature is not modelled (ccgen's motor inertia sits at "
                       "a joint); put it on the joints")
        left = [what for what, on in (("stiffness", m.tendon_stiffness[t] != 0), ("damping", m.tendon_damping[t] != 0),
                                      ("friction loss", m.tendon_frictionloss[t] != 0),
                                      ("range (limits)", m.tendon_limited[t]),
                                      ("actuator force range", m.tendon_actfrclimited[t])) if on]
        if left:
            notes.append(f"the {', '.join(left)} of tendon {nm!r} is not part of ccgen's model: left out")
    return out


def _universal(m, b: int, armature: np.ndarray) -> bool:
    """A body with two hinges at one point, non-parallel, named P_1 and P_2, and no armature: ccgen's universal."""
    import mujoco
    if m.body_jntnum[b] != 2:
        return False
    j1, j2 = int(m.body_jntadr[b]), int(m.body_jntadr[b]) + 1
    n1, n2 = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j1), _name(m, mujoco.mjtObj.mjOBJ_JOINT, j2)
    hinge = int(mujoco.mjtJoint.mjJNT_HINGE)
    return (int(m.jnt_type[j1]) == hinge and int(m.jnt_type[j2]) == hinge and n1.endswith("_1") and n2 == n1[:-2] + "_2"
            and float(np.max(np.abs(m.jnt_pos[j1] - m.jnt_pos[j2]))) <= ZERO
            and float(np.linalg.norm(np.cross(m.jnt_axis[j1], m.jnt_axis[j2]))) > 1e-6
            and armature[m.jnt_dofadr[j1]] == 0 and armature[m.jnt_dofadr[j2]] == 0)


def _plane(m, d, moving: list[int], loops, where: str) -> np.ndarray | None:
    """The first hinge's unit axis n when the model is planar (else None). A hinge about −n is planar too: its
    joint has sense −1 (forms.planar_form reads each hinge's sense from its axis)."""
    import mujoco
    if any(m.body_jntnum[b] > 1 for b in moving):
        return None
    hinges = [j for j in range(m.njnt) if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)]
    if not hinges:
        return None
    n = d.xaxis[hinges[0]] / np.linalg.norm(d.xaxis[hinges[0]])
    if any(np.linalg.norm(np.cross(d.xaxis[j], n)) > PARALLEL_TOL for j in hinges):
        return None
    if any(abs(d.xaxis[j] @ n) > PARALLEL_TOL for j in range(m.njnt) if j not in hinges):
        return None
    return n


def _basis(n: np.ndarray) -> np.ndarray:
    """Columns e1, e2, n: a right-handed frame with e1 the world axis most normal to n, projected."""
    k = int(np.argmin(np.abs(n)))
    e1 = np.eye(3)[k] - n[k] * n
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(n, e1), n])


def _model_name(m, fallback: str) -> str:
    raw = bytes(m.names[:list(m.names).index(0)]).decode(errors="replace")
    return fallback if raw in ("", "MuJoCo Model") else raw


def convert(path: Path | str, keyframe: str | None = None, where: str = "mechanism.toml",
            fix_base: bool = False) -> tuple[str, list[str]]:
    """The mechanism file (TOML text, checked by ccgen's own parser as `where`) for the MJCF at `path`, and
    notes on what was renamed, adjusted or left out. Raises SpecError naming the element for what it refuses, with
    every blocker of the file at once (its `lines`, one each). fix_base: hold a floating base (codegen/mjcf/balls.py)."""
    import mujoco
    owner, clean = mjcf_forms.owner, mjcf_forms.clean
    path = Path(path)
    src = path.name
    notes: list[str] = []
    m = _load(path)
    rewritten = mjcf_balls.rewrite(m, path, src, fix_base, keyframe, notes)
    m = rewritten.model
    J = mujoco.mjtObj.mjOBJ_JOINT
    # Every blocker at once (issue 23 item 9), in groups: structure (tendons, flexes, equalities, joint types,
    # actuators, loop bodies, the keyframe, settings), then geometry, then the reference; a group runs only if
    # the groups before it passed, since it needs what they check.
    problems = rewritten.problems + _tendons(m, src, notes) + [
        f"{src}: flex {_name(m, mujoco.mjtObj.mjOBJ_FLEX, f) or f'#{f + 1}'!r}: deformable bodies are not imported "
        "(ccgen's links are rigid)" for f in range(m.nflex)]
    couplings: list[mjcf_checks.CouplingRow] = []
    loops = _loops(m, src, notes, problems, couplings)
    problems += mjcf_checks.joint_types(m, src, loops)
    if not m.njnt:
        problems.append(f"{src}: the model has no joints: nothing moves")
    try:
        actuated = sorted(_actuated(m, src))
    except SpecError as exc:
        problems += exc.lines
        actuated = []
    for nm, b1, _, b2, _ in loops:
        fixed = [b for b in (b1, b2) if not owner(m, b)]
        problems += [f"{src}: equality {nm!r}: body {_name(m, mujoco.mjtObj.mjOBJ_BODY, b)!r} is fixed to the "
                     "world: ccgen's loops join two moving links (give the fixed side a joint)" for b in fixed]
        if not fixed and owner(m, b1) == owner(m, b2):
            problems.append(f"{src}: equality {nm!r} joins a body to itself")
    q0, what = m.qpos0.copy(), "qpos0"
    if keyframe is not None:
        keys = [_name(m, mujoco.mjtObj.mjOBJ_KEY, k) for k in range(m.nkey)]
        if keyframe in keys:
            q0, what = m.key_qpos[keys.index(keyframe)].copy(), f"keyframe {keyframe!r}"
        else:
            problems.append(f"{src}: keyframe {keyframe!r}: no such keyframe (the model has "
                            f"{', '.join(repr(k) for k in keys if k) or 'no named keyframes'})")
    carried = [b for b in range(1, m.nbody) if owner(m, b)]
    problems += mjcf_settings.refusals(m, src, carried)
    if problems:
        raise SpecError(lines=problems)
    applied = mjcf_settings.apply(m, src, notes, carried)

    d = mujoco.MjData(m)
    d.qpos[:] = 0.0
    mujoco.mj_kinematics(m, d)
    moving = [b for b in range(1, m.nbody) if m.body_jntnum[b]]
    n = _plane(m, d, moving, loops, src)
    E = _basis(n) if n is not None else np.eye(3)
    for nm, b1, a1, b2, a2 in loops:
        gap = (d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ a1 - d.xpos[b2] - d.xmat[b2].reshape(3, 3) @ a2)
        if n is not None and abs(gap @ n) > CLOSE_TOL:
            problems.append(f"{src}: equality {nm!r}: its anchors are {abs(gap @ n):.3g} m apart along the hinge "
                            "axes, so the loop can never close in the plane of motion")
    if problems:
        raise SpecError(lines=problems)
    hint = mjcf_checks.keyframe_hint(m, keyframe)
    # The independent coordinates (issue 23 item 4): the actuators' joints, then, where degrees of freedom remain,
    # passive joints: springs first, then dampers, then the rest. [[actuator]] tables unless every actuator is a
    # gear-1 motor on a joint and every independent coordinate is actuated (the `actuated` form, as before).
    driven = {j for a in range(m.nu) for j, _ in mjcf_actuators.transmission(m, a)}
    # the choice is by the loops' Jacobian, exact only where they close: at q0 closed with the driven joints held
    # (a keyframe written to few digits, Cassie's 'home', leaves a gap; above a loop its columns are then not zero)
    try:
        q_choice = (mjcf_checks.reference(m, loops, sorted(driven), q0, src, what, [], hint, couplings)
                    if loops or couplings else q0)
    except SpecError:
        q_choice = q0
    chosen = (mjcf_actuators.independent(m, loops, q_choice, E[:, :2].T if n is not None else np.eye(3), couplings)
              if m.nu else [])
    unactuated = [j for j in chosen if j not in driven]
    with_tables = bool(m.nu) and (not mjcf_actuators.plain(m) or bool(unactuated))
    if with_tables:
        actuated = chosen
    for j in unactuated:
        held = [w for w, on in (("a spring", m.jnt_stiffness[j] > 0), ("a damper", m.dof_damping[m.jnt_dofadr[j]] > 0))
                if on]
        notes.append(f"joint {_name(m, J, j) or f'#{j + 1}'!r} is an independent coordinate that no actuator drives "
                     f"(the loops leave it free): {' and '.join(held) + ' act' if held else 'only inertia and gravity act'}"
                     " on it")
    qref = mjcf_checks.reference(m, loops, actuated, q0, src, what, notes, hint, couplings)
    mjcf_checks.check_determined(m, loops, actuated, qref, E[:, :2].T if n is not None else np.eye(3), src, hint, what,
                                 by_rank=n is None, couplings=couplings)

    names = _Names(notes)
    univ = {b for b in moving if n is None and _universal(m, b, applied.armature)}
    coord = {}
    for j in range(m.njnt):
        raw = _name(m, J, j)
        b = int(m.jnt_bodyid[j])
        if b in rewritten.balls:
            if j == m.body_jntadr[b]:
                coord[j] = names.take(raw[:-2], f"s{j + 1}", "joint")
                names.used |= {f"{coord[j]}_{k}" for k in (1, 2, 3)}
        elif b in univ:
            if j == m.body_jntadr[b]:
                coord[j] = names.take(raw[:-2], f"u{j + 1}", "joint")
                names.used |= {f"{coord[j]}_1", f"{coord[j]}_2"}
        else:
            coord[j] = names.take(raw, f"j{j + 1}", "joint")
    mech_name = names.take(_model_name(m, Path(where).stem), "imported", "model")

    def coordinate(j: int) -> str:
        """Joint j's coordinate: its own, or <name>_k for the k-th hinge of a universal or spherical joint."""
        b = int(m.jnt_bodyid[j])
        adr = int(m.body_jntadr[b])
        return f"{coord[adr]}_{j - adr + 1}" if b in univ or b in rewritten.balls else coord[j]

    links: list[mjcf_forms.Link] = []
    last: dict[int, mjcf_forms.Link] = {}
    for b in moving:
        js = list(range(int(m.body_jntadr[b]), int(m.body_jntadr[b] + m.body_jntnum[b])))
        groups = [tuple(js)] if b in univ or b in rewritten.balls else [(j,) for j in js]
        parent = last.get(owner(m, int(m.body_parentid[b])))
        bname = _name(m, mujoco.mjtObj.mjOBJ_BODY, b)
        for k, g in enumerate(groups):
            final = k == len(groups) - 1
            raw = bname if final else f"{bname or f'body{b}'}_{_name(m, J, g[0]) or g[0]}"
            parent = mjcf_forms.Link(names.take(raw, f"body{b}", "body"), b, g, parent, final)
            links.append(parent)
        assert parent is not None, "a moving body has a joint, so a link"
        last[b] = parent
    points = _Names(notes)
    points.used |= {"joint", "tip", "com"}
    pnames = [points.take("" if nm.startswith("#") else nm, f"loop{i + 1}", "equality")
              for i, (nm, *_) in enumerate(loops)]
    for p, (_, b1, a1, b2, a2) in zip(pnames, loops):
        for b, a in ((b1, a1), (b2, a2)):
            last[owner(m, b)].points[p] = d.xpos[b] + d.xmat[b].reshape(3, 3) @ a
    form = mjcf_forms.planar_form if n is not None else mjcf_forms.spatial_form
    data = form(m, d, links, [] if with_tables else actuated, coord, E, points, applied.armature,
                (applied.stiffness, applied.springref, applied.damping, applied.stiffnesspoly, applied.dampingpoly))
    gravity = applied.gravity
    data["gravity"] = clean(gravity @ E)[:2] if n is not None else clean(gravity)
    if n is not None and abs(gravity @ n) > ZERO * max(1.0, float(np.linalg.norm(gravity))):
        notes.append("gravity's component along the hinge axes does no work in the plane of motion: left out")
    if loops or not couplings:      # closed by couplings alone: no [[loop]]
        data["loop"] = [{"a": f"{last[owner(m, b1)].name}.{p}", "b": f"{last[owner(m, b2)].name}.{p}"}
                        for p, (_, b1, _, b2, _) in zip(pnames, loops)]
    if n is None and loops:     # overconstrained loops keep an independent subset of rows, in their frames (item 8)
        for entry, (fb, kept) in zip(data["loop"], mjcf_checks.loop_rows(m, loops, actuated, qref)):
            if len(kept) < 3:
                entry.update(frame=last[fb].name if fb else "base", rows=["xyz"[k] for k in kept])
    if couplings:
        data["coupling"] = [{"joint": coordinate(j1), "of": coordinate(j2), "polycoef": [float(c) for c in coef],
                             "ref": y0, "of_ref": x0} for _, j1, j2, coef, y0, x0 in couplings]
    data["assembly"] = {"reference": [float(qref[m.jnt_qposadr[j]]) for j in range(m.njnt)]}
    head: dict[str, object] = {"name": mech_name,
                               "description": f"imported from {src} by ccgen import (MuJoCo {mujoco.__version__})"}
    if with_tables:
        acts = _Names(notes)
        data["actuator"] = mjcf_actuators.tables(m, coordinate, lambda raw, fb: acts.take(raw, fb, "actuator"))
        head["independent"] = [coordinate(j) for j in actuated]
    if n is None:
        head["dimension"] = 3
        # as the spatial built-ins: a point loop's residual within 1e-12 m as a distance needs 1e-12/sqrt(3) per
        # component (issue 13 §4)
        data["sigma"] = {"newton_tol": SPATIAL_NEWTON_TOL}
    def written() -> str:
        return (f"# {head['description']}; the assembly mode is that of {what}.\n"
                + ("# ccgen's coordinates are MuJoCo's qpos, joint for joint. SI units.\n" if not rewritten.balls else
                   "# ccgen's coordinates are MuJoCo's qpos, joint for joint, but for a ball joint's three Euler "
                   "angles (docs/mjcf.md). SI units.\n")
                + tomli_w.dumps({**head, **data}))

    text = written()
    tol = _singular_det_tol(mechanism_mod.parse(tomllib.loads(text), where))
    if tol != DEFAULT_SINGULAR_DET_TOL:
        head["singular_det_tol"] = tol
        text = written()
        mechanism_mod.parse(tomllib.loads(text), where)
    return text, notes


def _singular_det_tol(mech: mechanism_mod.Mechanism) -> float:
    """|det ψ_q'| is in m^k, k the dependent revolute coordinates a point loop fixes (a coupling's row is
    dimensionless): the file format's default tolerance is for a mechanism of metre size, so an imported one
    gets it times L^k, L its own length scale (derive/scale.py; docs/mechanisms.md asks the same of a
    hand-written file). Three significant digits: the file stays readable."""
    kinds = dict(zip(mech.coordinates, mech.coordinate_kinds))
    k = max(0, sum(kinds[c] == "revolute" for c in mech.passive) - len(mech.couplings))
    tol = DEFAULT_SINGULAR_DET_TOL * power(length_scale(mech), k)
    return float(f"{tol:.3g}")


