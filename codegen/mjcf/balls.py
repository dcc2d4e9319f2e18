"""balls.py - the MjSpec rewrite `ccgen import` reads a model through: ball joints become ccgen's spherical joint, and
with --fix-base the free joint's body is held at its keyframe (or qpos0) pose (issue 23 items 6 and 7).

- A ball joint becomes three hinges at the ball's centre, named `<ball>_1`, `_2`, `_3`, about its body's z, y and x
  axes, in that order. MuJoCo composes a body's joints in order, each about its axis in the body frame, so the body's
  orientation is quat0 qz(a) qy(b) qx(c): intrinsic z-y'-x'' Euler angles about the ball's qpos0 orientation quat0
  (the unit quaternion, so the body frame as the file places it), the last turn about the body's own x axis. The
  importer writes the three as one `kind = "spherical"` joint; the chart is singular (gimbal lock) at cos b = 0.
  A keyframe's quaternion becomes its three angles (its angular velocity, the angles' rates).
- A ball's damping d (MuJoCo's torque -d omega on its angular velocity) is the spherical joint's `damping`, the
  same on its three angles, which ccgen reads as that torque (docs/mechanisms.md). Its stiffness, damping
  polynomial and armature are refused (no term per angle of the chart is any of them); its friction loss is left
  out, with a note (dry friction is an experiment's).
- --fix-base: every free joint of a body that carries other moving bodies is deleted, its body posed where the
  keyframe (or qpos0) puts it, and its 7 qpos (6 qvel) dropped from every keyframe. A free joint of a loose body is
  left, for checks.joint_types to refuse. A true floating base is not modelled.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from codegen.spec.errors import SpecError

if TYPE_CHECKING:
    import mujoco

AXES = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))     # the chart's turns, about the body's z, y', x''
# |cos b| below which a keyframe's angular velocity has no rates in the chart (gimbal lock): set to 0 there.
RATE_COS_MIN = 1e-9


@dataclass
class Rewritten:
    """The model as ccgen imports it, and what the rewrite did: `balls` maps a body id to its ball's name (the
    body's three hinges are the chart's angles, in order); `fixed` names the bodies held by --fix-base."""

    model: mujoco.MjModel
    balls: dict[int, str] = field(default_factory=dict)
    fixed: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def zyx_angles(quat: np.ndarray) -> tuple[float, float, float]:
    """The chart angles (a, b, c) of a unit quaternion: R(quat) = Rz(a) Ry(b) Rx(c), b in [-pi/2, pi/2]."""
    import mujoco
    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, np.asarray(quat, dtype=float) / np.linalg.norm(quat))
    R = flat.reshape(3, 3)
    return (float(np.arctan2(R[1, 0], R[0, 0])), float(np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))),
            float(np.arctan2(R[2, 1], R[2, 2])))


def zyx_rates(angles: tuple[float, float, float], omega: np.ndarray) -> np.ndarray:
    """The chart angles' rates for the ball's local angular velocity omega: omega = W (a', b', c')."""
    _, b, c = angles
    cb, sb, cc, sc = np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    if abs(cb) < RATE_COS_MIN:
        return np.zeros(3)
    W = np.array([[-sb, 0.0, 1.0], [cb * sc, cc, 0.0], [cb * cc, -sc, 0.0]])
    return np.linalg.solve(W, np.asarray(omega, dtype=float))


def _carries(m, b: int) -> bool:
    """Whether body b has moving descendants (a free body with nothing under it is loose)."""
    for c in range(b + 1, m.nbody):
        p = c
        while p and p != b:
            p = int(m.body_parentid[p])
        if p == b and m.body_jntnum[c]:
            return True
    return False


def rewrite(m, path: Path, src: str, fix_base: bool, keyframe: str | None, notes: list[str]) -> Rewritten:
    """The model with its ball joints as chart hinges and (fix_base) its carrying free joints deleted; `m` itself
    when there is nothing to rewrite. Refusals are gathered in `problems`."""
    import mujoco
    JT = mujoco.mjtJoint
    name = lambda j: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or ""      # noqa: E731
    balls = [j for j in range(m.njnt) if int(m.jnt_type[j]) == int(JT.mjJNT_BALL)]
    frees = [j for j in range(m.njnt) if int(m.jnt_type[j]) == int(JT.mjJNT_FREE)
             and fix_base and int(m.body_parentid[m.jnt_bodyid[j]]) == 0 and _carries(m, int(m.jnt_bodyid[j]))]
    out = Rewritten(m)
    if fix_base and not frees:
        notes.append("--fix-base: the model has no free joint carrying a mechanism: nothing to hold")
    if not balls and not frees:
        return out
    label = lambda j: name(j) or f"#{j + 1}"      # noqa: E731
    used = {name(j) for j in range(m.njnt)}
    for j in balls:
        b, ball = int(m.jnt_bodyid[j]), label(j)
        dof = int(m.jnt_dofadr[j])
        if m.body_jntnum[b] != 1:
            out.problems.append(f"{src}: joint {ball!r} (ball): its body has other joints too; ccgen imports a ball "
                                "joint as the only joint of its body (move the others to a body of their own)")
        if np.any(m.jnt_stiffness[j]):
            out.problems.append(f"{src}: joint {ball!r} (ball): its stiffness {float(np.max(np.abs(m.jnt_stiffness[j]))):g} is "
                                "refused: a ball joint's spring is not modelled in ccgen's Euler-angle chart")
        if np.any(m.dof_armature[dof:dof + 3]):
            out.problems.append(f"{src}: joint {ball!r} (ball): its armature is refused: a rotor inertia on a ball "
                                "is not a term per angle of ccgen's Euler-angle chart (remove it)")
        if np.any(m.dof_dampingpoly[dof:dof + 3]):
            out.problems.append(f"{src}: joint {ball!r} (ball): its dampingpoly is refused: ccgen's spherical joint "
                                "damps its angular velocity linearly (damping only)")
        if np.any(m.dof_frictionloss[dof:dof + 3]):
            notes.append(f"joint {ball!r} (ball): its frictionloss {float(np.max(m.dof_frictionloss[dof:dof + 3])):g} "
                         "is left out (dry friction is an experiment's)")
        base = name(j) or f"ball{j + 1}"
        clash = [f"{base}_{k}" for k in (1, 2, 3) if f"{base}_{k}" in used]
        if clash:
            out.problems.append(f"{src}: joint {ball!r} (ball): its chart's angles would be called {clash[0]!r}, "
                                "which another joint is called already; rename one of them")
    spec = mujoco.MjSpec.from_file(str(path))
    key = None
    if keyframe is not None:
        k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, keyframe)
        key = k if k >= 0 else None       # an unknown keyframe is refused by the importer
    qpose = m.qpos0 if key is None else m.key_qpos[key]
    for j in frees:
        body = spec.bodies[int(m.jnt_bodyid[j])]          # spec.bodies is in the compiled body order
        a = int(m.jnt_qposadr[j])
        body.pos, body.quat = qpose[a:a + 3].copy(), qpose[a + 3:a + 7].copy()
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT
        spec.delete(next(jt for jt in body.joints if int(jt.type) == int(JT.mjJNT_FREE)))
        out.fixed.append(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j])) or f"#{j + 1}")
    if frees:
        notes.append(f"--fix-base: body {', '.join(repr(b) for b in out.fixed)} held at the pose of "
                     f"{'keyframe ' + repr(keyframe) if key is not None else 'qpos0'} (its free joint deleted; a "
                     "floating base is not modelled)")
    for j in balls:
        b = int(m.jnt_bodyid[j])
        body = spec.bodies[b]
        old = next(jt for jt in body.joints if int(jt.type) == int(JT.mjJNT_BALL))
        pos = np.array(old.pos, dtype=float)
        damping = float(m.dof_damping[int(m.jnt_dofadr[j])])     # MuJoCo gives a ball's three dofs one value
        spec.delete(old)
        base = name(j) or f"ball{j + 1}"
        for k, axis in enumerate(AXES):
            h = body.add_joint()
            h.name, h.type, h.pos, h.axis = f"{base}_{k + 1}", JT.mjJNT_HINGE, pos, np.array(axis)
            h.damping, h.stiffness, h.armature, h.frictionloss = np.array([damping, 0, 0]), np.zeros(3), 0.0, 0.0
            h.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            h.ref, h.springref = 0.0, 0.0
        out.balls[b] = label(j)
    for k in spec.keys:
        qpos, qvel = np.asarray(k.qpos, dtype=float), np.asarray(k.qvel, dtype=float)
        if len(qpos) == m.nq:
            k.qpos = _key_qpos(m, qpos, balls, frees)
        if len(qvel) == m.nv:
            k.qvel = _key_qvel(m, qpos if len(qpos) == m.nq else m.qpos0, qvel, balls, frees)
    try:
        out.model = spec.compile()
    except ValueError as exc:
        raise SpecError(f"{src}: MuJoCo cannot compile the rewritten model (ball joints as hinges"
                        f"{', --fix-base' if frees else ''}): {' '.join(str(exc).split())}") from None
    return out


def _key_qpos(m, qpos: np.ndarray, balls: list[int], frees: list[int]) -> np.ndarray:
    """A keyframe's qpos for the rewritten model: a ball's quaternion as its chart angles, a held body's 7 dropped."""
    out: list[float] = []
    for j in range(m.njnt):
        a = int(m.jnt_qposadr[j])
        if j in frees:
            continue
        if j in balls:
            out += zyx_angles(qpos[a:a + 4])
        else:
            n = 1 if int(m.jnt_type[j]) in (2, 3) else 7        # hinge, slide: 1; free: 7
            out += list(qpos[a:a + n])
    return np.array(out)


def _key_qvel(m, qpos: np.ndarray, qvel: np.ndarray, balls: list[int], frees: list[int]) -> np.ndarray:
    out: list[float] = []
    for j in range(m.njnt):
        v = int(m.jnt_dofadr[j])
        if j in frees:
            continue
        if j in balls:
            out += list(zyx_rates(zyx_angles(qpos[int(m.jnt_qposadr[j]):int(m.jnt_qposadr[j]) + 4]), qvel[v:v + 3]))
        else:
            n = 1 if int(m.jnt_type[j]) in (2, 3) else 6
            out += list(qvel[v:v + n])
    return np.array(out)

