"""importer.py - `ccgen import`: a MuJoCo MJCF model, read by MuJoCo itself, as a ccgen mechanism file (TOML).

MuJoCo compiles the file (defaults, classes, <include>, fromto geoms, quaternions and Euler angles mean what
MuJoCo says), and everything is read from the compiled MjModel and one forward-kinematics pass at qpos = 0,
where every ccgen coordinate is zero too: ccgen's q' is MuJoCo's qpos, joint for joint, in MuJoCo's order
(a hinge's `ref` is folded into the frames, so the numbers a user sees in MuJoCo are the coordinates).

- A moving body (one with joints) becomes a link in its own body frame; bodies without joints are merged into
  the nearest moving ancestor (mass, centre of mass and inertia combined). A body with several joints becomes
  a chain of massless frames (spatial form), or one universal joint when it has two hinges `P_1`, `P_2` at one
  point. Mass, centre of mass and full inertia are MuJoCo's (from <inertial>, or inferred from the geoms).
- `connect` equalities become point loops; `weld`, tendons, other equalities, ball and free joints are refused.
- A joint driven by a force actuator (<motor>) is actuated; `armature` is its motor inertia; gravity is
  <option gravity>; a joint's stiffness, springref and damping are its spring and damper. Every other setting
  (<option>, <flag>, gravcomp, limits, fluid forces, ...) is modelled, refused or noted by the table in
  codegen/mjcf/settings.py.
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

from codegen.mjcf import forms as mjcf_forms
from codegen.mjcf import settings as mjcf_settings
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError

# Unit axes are parallel when |a x b| is below this (MuJoCo normalises axes to ~1e-16).
PARALLEL_TOL = 1e-9
ZERO = mjcf_forms.ZERO     # m: coordinates below it are rounding and written as 0
# m: the loops must close to this at the assembly reference (MuJoCo's rounding is ~1e-16 m).
CLOSE_TOL = 1e-10
# m: the spatial form's Newton tolerance per loop component (codegen/mechanisms/delta.toml's reason).
SPATIAL_NEWTON_TOL = 1e-13
# Relative singular-value floor of the loop Jacobian's passive columns: below it a direction is free.
RANK_TOL = 1e-9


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
    import mujoco
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise SpecError(f"{path.name}: MuJoCo cannot load it: {' '.join(str(exc).split())}") from None


def _loops(m, where: str, notes: list[str]) -> list[tuple[str, int, np.ndarray, int, np.ndarray]]:
    """(name, body1, anchor in body1, body2, anchor in body2) of every active connect; refuses other equalities."""
    import mujoco
    out = []
    for i in range(m.neq):
        nm, kind = _name(m, mujoco.mjtObj.mjOBJ_EQUALITY, i), int(m.eq_type[i])
        nm = nm or f"#{i + 1}"            # an unnamed one, in messages
        label = f"equality {nm!r}"
        if kind == int(mujoco.mjtEq.mjEQ_WELD):
            raise SpecError(f"{where}: {label} (weld): weld (frame) closures are not imported: ccgen parses "
                            "spatial frame loops but cannot derive their dynamics yet; close the loop with "
                            "connect equalities (cut spherical joints)")
        if kind != int(mujoco.mjtEq.mjEQ_CONNECT):
            raise SpecError(f"{where}: {label} ({mujoco.mjtEq(kind).name[5:].lower()}): only connect equalities "
                            "become loop closures")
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


def _actuated(m, where: str) -> set[int]:
    """Joint ids driven by a force actuator; refuses servos, dynamic actuators and non-joint transmissions."""
    import mujoco
    out = set()
    for a in range(m.nu):
        nm = _name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or f"#{a + 1}"
        if int(m.actuator_trntype[a]) not in (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)):
            raise SpecError(f"{where}: actuator {nm!r}: it drives a "
                            f"{mujoco.mjtTrn(int(m.actuator_trntype[a])).name[6:].lower()}, not a joint")
        if (int(m.actuator_dyntype[a]) != int(mujoco.mjtDyn.mjDYN_NONE)
                or int(m.actuator_gaintype[a]) != int(mujoco.mjtGain.mjGAIN_FIXED)
                or int(m.actuator_biastype[a]) != int(mujoco.mjtBias.mjBIAS_NONE)):
            raise SpecError(f"{where}: actuator {nm!r} is not a <motor> (a servo or an actuator with dynamics): "
                            "ccgen's actuated joints take a force or torque")
        out.add(int(m.actuator_trnid[a, 0]))
    return out


def _path(m, b: int) -> list[int]:
    out = []
    while b:
        out.append(b)
        b = int(m.body_parentid[b])
    return out


def _in_loop(m, b: int, loops) -> bool:
    """Whether body b's joints lie on a loop (between a connect's body and the two sides' common ancestor)."""
    for _, b1, _, b2, _ in loops:
        p1, p2 = _path(m, b1), _path(m, b2)
        if (b in p1) != (b in p2):
            return True
    return False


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


def _keyframe_hint(m, keyframe: str | None) -> str:
    """For a failure at qpos0 in a file with named keyframes: which ones, and the --keyframe to pass (issue 21
    item 7: ccgen's own export has qpos0 at a collinear, singular pose and its assembly in keyframe 'reference')."""
    import mujoco
    keys = [k for k in (_name(m, mujoco.mjtObj.mjOBJ_KEY, i) for i in range(m.nkey)) if k]
    if keyframe is not None or not keys:
        return ""
    pick = "reference" if "reference" in keys else keys[0]
    return (f"; the file has keyframe(s) {', '.join(repr(k) for k in keys)}: pass --keyframe {pick} to start "
            "from an assembled pose")


def _reference(m, loops, actuated: list[int], q0: np.ndarray, where: str, what: str, notes: list[str],
               hint: str = ""):
    """q0 with the passive joints moved (least squares on MuJoCo's kinematics) so that every loop closes; `hint`
    ends the refusal's message."""
    import mujoco
    from scipy.optimize import least_squares
    d = mujoco.MjData(m)
    passive = [j for j in range(m.njnt) if j not in actuated]

    def residual(p):
        q = q0.copy()
        q[passive] = p
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        return np.concatenate([d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ a1 - d.xpos[b2] - d.xmat[b2].reshape(3, 3) @ a2
                               for _, b1, a1, b2, a2 in loops]) if loops else np.zeros(0)

    r = residual(q0[passive])
    q = q0.copy()
    if loops and passive and float(np.max(np.abs(r))) > ZERO:
        method = "lm" if r.size >= len(passive) else "trf"     # lm needs as many residuals as unknowns
        sol = least_squares(residual, q0[passive], xtol=1e-15, ftol=1e-15, gtol=1e-15, method=method)
        q[passive] = sol.x
        r = residual(sol.x)
        notes.append(f"{what} does not close the loops exactly; the passive joints were moved by up to "
                     f"{float(np.max(np.abs(sol.x - q0[passive]))):.3g} to close them")
    if loops and float(np.max(np.abs(r))) > CLOSE_TOL:
        raise SpecError(f"{where}: the loops cannot be closed near {what} (max residual "
                        f"{float(np.max(np.abs(r))):.3g} m with the actuated joints held): it gives no assembly mode"
                        f"{hint}")
    return q


def _check_determined(m, loops, actuated, q, rows: np.ndarray, where: str, hint: str = "") -> None:
    """Every passive joint is fixed by the loops (rank of the loop Jacobian's passive columns), and the loops
    leave exactly one degree of freedom per actuated joint."""
    import mujoco
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    blocks = []
    for _, b1, a1, b2, a2 in loops:
        J = []
        for b, a in ((b1, a1), (b2, a2)):
            jp = np.zeros((3, m.nv))
            mujoco.mj_jac(m, d, jp, None, d.xpos[b] + d.xmat[b].reshape(3, 3) @ a, b)
            J.append(jp)
        blocks.append(rows @ (J[0] - J[1]))
    E = np.vstack(blocks) if blocks else np.zeros((0, m.nv))
    passive = [j for j in range(m.njnt) if j not in actuated]
    jname = lambda j: _name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j + 1}"     # noqa: E731
    Ep = E[:, [int(m.jnt_dofadr[j]) for j in passive]]
    if passive:
        u, s, vt = np.linalg.svd(Ep) if Ep.size else (None, np.zeros(0), np.eye(len(passive)))
        floor = RANK_TOL * max(float(s[0]) if s.size else 0.0, 1e-300)
        free = len(passive) - int(np.sum(s > floor))
        if free:
            v = vt[-1]
            j = passive[int(np.argmax(np.abs(v)))]
            raise SpecError(f"{where}: joint {jname(j)!r} is neither actuated nor fixed by a loop: nothing makes "
                            "it well-defined (drive it with a <motor>, or close a loop through it)" + (
                                f"; qpos0 may be a singular pose{hint}" if hint else ""))
    if E.shape[0] != len(passive):
        raise SpecError(f"{where}: connect {', '.join(repr(nm) for nm, *_ in loops)} give {E.shape[0]} loop "
                        f"equations for {len(passive)} passive joints: the loops must leave one degree of freedom "
                        f"per actuated joint ({', '.join(repr(jname(j)) for j in actuated) or 'none'}), exactly")


def _plane(m, d, moving: list[int], loops, where: str) -> np.ndarray | None:
    """The hinges' common unit axis n when the model is planar (else None); refuses hinges turning both ways."""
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
    flipped = [j for j in hinges if d.xaxis[j] @ n < 0]
    if flipped and loops:
        a, b = (_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in (flipped[0], hinges[0]))
        raise SpecError(f"{where}: joint {a!r} turns about the opposite axis to joint {b!r}: the mechanism is "
                        "planar, and ccgen's planar angles all turn one way; reverse the axis (and the sign of "
                        "its angle)")
    return None if flipped else n


def _basis(n: np.ndarray) -> np.ndarray:
    """Columns e1, e2, n: a right-handed frame with e1 the world axis most normal to n, projected."""
    k = int(np.argmin(np.abs(n)))
    e1 = np.eye(3)[k] - n[k] * n
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(n, e1), n])


def _model_name(m, fallback: str) -> str:
    raw = bytes(m.names[:list(m.names).index(0)]).decode(errors="replace")
    return fallback if raw in ("", "MuJoCo Model") else raw


def convert(path: Path | str, keyframe: str | None = None, where: str = "mechanism.toml") -> tuple[str, list[str]]:
    """The mechanism file (TOML text, checked by ccgen's own parser as `where`) for the MJCF at `path`, and
    notes on what was renamed, adjusted or left out. Raises SpecError naming the element for what it refuses."""
    import mujoco
    owner, clean = mjcf_forms.owner, mjcf_forms.clean
    path = Path(path)
    src = path.name
    notes: list[str] = []
    m = _load(path)
    J = mujoco.mjtObj.mjOBJ_JOINT
    if m.ntendon:
        raise SpecError(f"{src}: tendon {_name(m, mujoco.mjtObj.mjOBJ_TENDON, 0) or '#1'!r}: tendons are not "
                        "imported (ccgen closes loops with connect equalities only)")
    if m.nflex:
        raise SpecError(f"{src}: flex {_name(m, mujoco.mjtObj.mjOBJ_FLEX, 0) or '#1'!r}: deformable bodies are not "
                        "imported (ccgen's links are rigid)")
    loops = _loops(m, src, notes)
    for j in range(m.njnt):
        if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)):
            kind = "free" if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE) else "ball"
            inside = _in_loop(m, int(m.jnt_bodyid[j]), loops)
            hint = ("cut a spherical joint of a loop with a connect equality" if inside else
                    "a floating body is not part of a mechanism: remove it, or give it hinges and slides")
            raise SpecError(f"{src}: joint {_name(m, J, j) or f'#{j + 1}'!r} ({kind}){' is inside a loop' * inside}: "
                            f"ccgen imports hinge and slide joints only ({hint})")
    if not m.njnt:
        raise SpecError(f"{src}: the model has no joints: nothing moves")
    actuated = sorted(_actuated(m, src))
    for nm, b1, _, b2, _ in loops:
        for b in (b1, b2):
            if not owner(m, b):
                raise SpecError(f"{src}: equality {nm!r}: body {_name(m, mujoco.mjtObj.mjOBJ_BODY, b)!r} is fixed to "
                                "the world: ccgen's loops join two moving links (give the fixed side a joint)")
        if owner(m, b1) == owner(m, b2):
            raise SpecError(f"{src}: equality {nm!r} joins a body to itself")
    if keyframe is None:
        q0, what = m.qpos0.copy(), "qpos0"
    else:
        keys = [_name(m, mujoco.mjtObj.mjOBJ_KEY, k) for k in range(m.nkey)]
        if keyframe not in keys:
            raise SpecError(f"{src}: keyframe {keyframe!r}: no such keyframe (the model has "
                            f"{', '.join(repr(k) for k in keys if k) or 'no named keyframes'})")
        q0, what = m.key_qpos[keys.index(keyframe)].copy(), f"keyframe {keyframe!r}"
    applied = mjcf_settings.apply(m, src, notes, [b for b in range(1, m.nbody) if owner(m, b)])

    d = mujoco.MjData(m)
    d.qpos[:] = 0.0
    mujoco.mj_kinematics(m, d)
    moving = [b for b in range(1, m.nbody) if m.body_jntnum[b]]
    n = _plane(m, d, moving, loops, src)
    E = _basis(n) if n is not None else np.eye(3)
    for nm, b1, a1, b2, a2 in loops:
        gap = (d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ a1 - d.xpos[b2] - d.xmat[b2].reshape(3, 3) @ a2)
        if n is not None and abs(gap @ n) > CLOSE_TOL:
            raise SpecError(f"{src}: equality {nm!r}: its anchors are {abs(gap @ n):.3g} m apart along the hinge "
                            "axes, so the loop can never close in the plane of motion")
    hint = _keyframe_hint(m, keyframe)
    qref = _reference(m, loops, actuated, q0, src, what, notes, hint)
    _check_determined(m, loops, actuated, qref, E[:, :2].T if n is not None else np.eye(3), src, hint)

    names = _Names(notes)
    univ = {b for b in moving if n is None and _universal(m, b, applied.armature)}
    coord = {}
    for j in range(m.njnt):
        raw = _name(m, J, j)
        b = int(m.jnt_bodyid[j])
        if b in univ:
            if j == m.body_jntadr[b]:
                coord[j] = names.take(raw[:-2], f"u{j + 1}", "joint")
                names.used |= {f"{coord[j]}_1", f"{coord[j]}_2"}
        else:
            coord[j] = names.take(raw, f"j{j + 1}", "joint")
    mech_name = names.take(_model_name(m, Path(where).stem), "imported", "model")
    links: list[mjcf_forms.Link] = []
    last: dict[int, mjcf_forms.Link] = {}
    for b in moving:
        js = list(range(int(m.body_jntadr[b]), int(m.body_jntadr[b] + m.body_jntnum[b])))
        groups = [tuple(js)] if b in univ else [(j,) for j in js]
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
    data = form(m, d, links, actuated, coord, E, points, applied.armature,
                (applied.stiffness, applied.springref, applied.damping, applied.stiffnesspoly, applied.dampingpoly))
    gravity = applied.gravity
    data["gravity"] = clean(gravity @ E)[:2] if n is not None else clean(gravity)
    if n is not None and abs(gravity @ n) > ZERO * max(1.0, float(np.linalg.norm(gravity))):
        notes.append("gravity's component along the hinge axes does no work in the plane of motion: left out")
    data["loop"] = [{"a": f"{last[owner(m, b1)].name}.{p}", "b": f"{last[owner(m, b2)].name}.{p}"}
                    for p, (_, b1, _, b2, _) in zip(pnames, loops)]
    data["assembly"] = {"reference": [float(qref[m.jnt_qposadr[j]]) for j in range(m.njnt)]}
    head: dict[str, object] = {"name": mech_name,
                               "description": f"imported from {src} by ccgen import (MuJoCo {mujoco.__version__})"}
    if n is None:
        head["dimension"] = 3
        # as the spatial built-ins: a point loop's residual within 1e-12 m as a distance needs 1e-12/sqrt(3) per
        # component (issue 13 §4)
        data["sigma"] = {"newton_tol": SPATIAL_NEWTON_TOL}
    text = (f"# {head['description']}; the assembly mode is that of {what}.\n"
            "# ccgen's coordinates are MuJoCo's qpos, joint for joint. SI units.\n"
            + tomli_w.dumps({**head, **data}))
    mechanism_mod.parse(tomllib.loads(text), where)
    return text, notes


