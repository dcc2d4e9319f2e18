"""checks.py - what `ccgen import` checks of a compiled MJCF model before it writes a mechanism: the file is MJCF,
the tendons and joint types ccgen cannot take (each with a next step), and the assembly reference: that it closes
the loops, and that the loops then fix every passive joint (a joint nothing fixes, told apart from a singular pose).

Each check returns its refusals as lines, or raises one SpecError; codegen/mjcf/importer.py's `convert` gathers the
lines of a group and refuses the file with all of them at once (issue 23 item 9).
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from codegen.mjcf import forms as mjcf_forms
from codegen.spec.errors import SpecError

ZERO = mjcf_forms.ZERO     # m or rad: a move or a gap below it is rounding
# m: the loops must close to this at the assembly reference (MuJoCo's rounding is ~1e-16 m).
CLOSE_TOL = 1e-10
# Relative singular-value floor of the loop Jacobian's passive columns: below it a direction is free.
RANK_TOL = 1e-9


def _name(m, obj, i: int) -> str:
    import mujoco
    return mujoco.mj_id2name(m, obj, i) or ""


def not_mjcf(path: Path) -> None:
    """Refuse an XML file whose root element is not <mujoco> (ElementTree, up to the root's start tag only)."""
    import xml.etree.ElementTree as ET
    tag = "mujoco"
    try:
        with open(path, "rb") as fh:
            for _, el in ET.iterparse(fh, events=("start",)):
                tag = el.tag
                break
    except (OSError, ET.ParseError):
        return                                   # not XML, or unreadable: MuJoCo's own message
    tag = tag.rsplit("}", 1)[-1]
    f = path.name
    if tag == "sdf":
        raise SpecError(f"{f}: ccgen reads MJCF (MuJoCo XML); {f} is SDF, which neither ccgen nor MuJoCo reads: "
                        "convert it to URDF (third-party tools do, e.g. sdf2urdf of sdformat_tools or of pysdf; a "
                        "URDF is a tree, so the loop-closing joints cannot come along), compile the URDF in MuJoCo and "
                        "save its MJCF (mujoco.mj_saveLastXML), then add the loops back as <equality><connect>")
    if tag == "robot":
        raise SpecError(f"{f}: ccgen reads MJCF: compile the URDF in MuJoCo and save its MJCF (e.g. python -c "
                        f"'import mujoco; m=mujoco.MjModel.from_xml_path(\"{f}\"); "
                        f"mujoco.mj_saveLastXML(\"{path.stem}_mjcf.xml\", m)'), then add the loops as "
                        "<equality><connect> (a URDF has none)")
    if tag != "mujoco":
        raise SpecError(f"{f}: ccgen reads MJCF (MuJoCo XML, root element <mujoco>); the root element of {f} is "
                        f"<{tag}>")


def tendons(m, where: str) -> list[str]:
    """One line per spatial tendon: it cannot be a transmission (fixed ones are importer._tendons' to judge)."""
    import mujoco
    out = []
    for t in range(m.ntendon):
        nm = _name(m, mujoco.mjtObj.mjOBJ_TENDON, t) or f"#{t + 1}"
        wraps = m.wrap_type[int(m.tendon_adr[t]):int(m.tendon_adr[t] + m.tendon_num[t])]
        if any(int(w) != int(mujoco.mjtWrap.mjWRAP_JOINT) for w in wraps):
            out.append(f"{where}: tendon {nm!r} (spatial: through sites, geoms or pulleys): its length is not a "
                       "linear combination of joint positions, so it is not imported; ccgen's tendons are fixed ones "
                       "(<tendon><fixed>: joints and their coefficients)")
    return out


def joint_types(m, where: str, loops) -> list[str]:
    """One line per free or ball joint, with the way ccgen can take the mechanism."""
    import mujoco
    out = []
    free, ball = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)
    for j in range(m.njnt):
        if int(m.jnt_type[j]) not in (free, ball):
            continue
        b = int(m.jnt_bodyid[j])
        inside = _in_loop(m, b, loops)
        if int(m.jnt_type[j]) == free:
            carries = inside or any(m.body_jntnum[c] and b in _path(m, c)[1:] for c in range(1, m.nbody))
            hint = ("a floating base: ccgen's mechanisms have a fixed base (a floating one is not modelled); pass "
                    "--fix-base to hold its body at its keyframe (or qpos0) pose" if carries else
                    "a floating body is not part of a mechanism: remove it, or give it hinges and slides")
        else:
            hint = ("ball joints are not imported yet: give its body three hinges about orthogonal axes through "
                    "the ball's centre instead (a gimbal, singular where two axes line up)" +
                    (", or cut the loop at it with a <connect>, if its body may be rigid on the loop's other side"
                     if inside else ""))
        kind = "free" if int(m.jnt_type[j]) == free else "ball"
        out.append(f"{where}: joint {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f'#{j + 1}'!r} ({kind})"
                   f"{' is inside a loop' * inside}: ccgen imports hinge and slide joints only ({hint})")
    return out


def _path(m, b: int) -> list[int]:
    out = []
    while b:
        out.append(b)
        b = int(m.body_parentid[b])
    return out


def loop_members(m, loops, per: int) -> np.ndarray:
    """1 where joint j (column, in joint order) lies on loop i (its rows, `per` of them): on the path from one of the
    connect's bodies to their common ancestor but not the other's; 0 for the joints that move both sides alike."""
    rows = []
    for _, b1, _, b2, _ in loops:
        p1, p2 = set(_path(m, b1)), set(_path(m, b2))
        rows += [[float((int(m.jnt_bodyid[j]) in p1) != (int(m.jnt_bodyid[j]) in p2)) for j in range(m.njnt)]] * per
    return np.array(rows).reshape(len(rows), m.njnt)


def _in_loop(m, b: int, loops) -> bool:
    """Whether body b's joints lie on a loop (between a connect's body and the two sides' common ancestor)."""
    for _, b1, _, b2, _ in loops:
        p1, p2 = _path(m, b1), _path(m, b2)
        if (b in p1) != (b in p2):
            return True
    return False


def keyframe_hint(m, keyframe: str | None) -> str:
    """For a failure at qpos0 in a file with named keyframes: which ones, and the --keyframe to pass (issue 21
    item 7: ccgen's own export has qpos0 at a collinear, singular pose and its assembly in keyframe 'reference')."""
    import mujoco
    keys = [k for k in (_name(m, mujoco.mjtObj.mjOBJ_KEY, i) for i in range(m.nkey)) if k]
    if keyframe is not None or not keys:
        return ""
    pick = "reference" if "reference" in keys else keys[0]
    return (f"; the file has keyframe(s) {', '.join(repr(k) for k in keys)}: pass --keyframe {pick} to start "
            "from an assembled pose")


def _jname(m, j: int) -> str:
    import mujoco
    return _name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"#{j + 1}"


def _unit(m, j: int) -> str:
    import mujoco
    return "m" if int(m.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_SLIDE) else "rad"


# A joint equality as the import reads it: (name, joint1 id (y), joint2 id (x), polycoef (5), y0, x0 = qpos0).
CouplingRow = tuple[str, int, int, np.ndarray, float, float]


def coupling_rows(m, couplings: Sequence[CouplingRow], q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each joint coupling's residual y − y0 − P(x − x0) at qpos q and its row of MuJoCo's equality Jacobian
    (1 at y's dof, −P′(x − x0) at x's): what mj_forward's efc rows of a joint equality hold. `couplings` are
    (name, joint1 id (y), joint2 id (x), polycoef, y0, x0)."""
    res, rows = np.zeros(len(couplings)), np.zeros((len(couplings), m.nv))
    for r, (_, jy, jx, c, y0, x0) in enumerate(couplings):
        dx = float(q[m.jnt_qposadr[jx]]) - x0
        res[r] = float(q[m.jnt_qposadr[jy]]) - y0 - sum(c[k] * dx ** k for k in range(5))
        rows[r, m.jnt_dofadr[jy]] += 1.0
        rows[r, m.jnt_dofadr[jx]] -= sum(k * c[k] * dx ** (k - 1) for k in range(1, 5))
    return res, rows


def _close(m, loops, passive: list[int], q0: np.ndarray, couplings: Sequence[CouplingRow] = ()) -> tuple[np.ndarray, float, float]:
    """q0 with the `passive` joints moved (least squares on MuJoCo's kinematics) to close every loop and joint
    coupling; the largest residual before and after, m (or rad)."""
    import mujoco
    from scipy.optimize import least_squares
    d = mujoco.MjData(m)

    def residual(p):
        q = q0.copy()
        q[passive] = p
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        return np.concatenate([d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ a1 - d.xpos[b2] - d.xmat[b2].reshape(3, 3) @ a2
                               for _, b1, a1, b2, a2 in loops] + [coupling_rows(m, couplings, q)[0]])

    r = residual(q0[passive])
    gap = float(np.max(np.abs(r))) if r.size else 0.0
    q = q0.copy()
    if passive and gap > ZERO:
        method = "lm" if r.size >= len(passive) else "trf"     # lm needs as many residuals as unknowns
        sol = least_squares(residual, q0[passive], xtol=1e-15, ftol=1e-15, gtol=1e-15, method=method)
        q[passive] = sol.x
        r = residual(sol.x)
    return q, gap, float(np.max(np.abs(r))) if r.size else 0.0


def reference(m, loops, actuated: list[int], q0: np.ndarray, where: str, what: str, notes: list[str],
              hint: str = "", couplings: Sequence[CouplingRow] = ()):
    """q0 with the passive joints moved (least squares on MuJoCo's kinematics) so that every loop closes; `hint`
    ends the refusal's message. The note names the joints moved, the most first, with how far."""
    passive = [j for j in range(m.njnt) if j not in actuated]
    q, gap, left = _close(m, loops, passive, q0, couplings)
    closures = bool(loops) or bool(couplings)
    if closures and passive and gap > ZERO:
        move = q[passive] - q0[passive]
        order = [k for k in np.argsort(-np.abs(move)) if abs(move[k]) > ZERO]
        moved = ", ".join(f"{_jname(m, passive[k])!r} by {move[k]:+.3g} {_unit(m, passive[k])}" for k in order[:4])
        more = f" and {len(order) - 4} more by less" if len(order) > 4 else ""
        unit = "m or rad" if couplings else "m"
        notes.append(f"{what} does not close the loops exactly (residual {gap:.3g} {unit}); the passive joints were "
                     f"moved to close them, the most first: {moved or 'none measurably'}{more}")
    if closures and left > CLOSE_TOL:
        raise SpecError(f"{where}: the loops cannot be closed near {what} (max residual {left:.3g} m with the "
                        f"actuated joints held): it gives no assembly mode{hint}")
    return q


def _rank_nearby(m, loops, rows: np.ndarray, actuated: list[int], passive: list[int], q: np.ndarray,
                couplings: Sequence[CouplingRow] = ()) -> int | None:
    """The largest rank of the loops' passive columns at closed configurations beside q (each actuated joint moved
    by ±1e-3, the passive ones closing the loops); None when none closes there."""
    import mujoco
    d = mujoco.MjData(m)
    cols = [int(m.jnt_dofadr[j]) for j in passive]
    found = []
    for sign in (1.0, -1.0):
        q1 = q.copy()
        q1[actuated] += sign * 1e-3                 # rad or m: far beyond rounding, near enough to stay on branch
        q1, _, left = _close(m, loops, passive, q1, couplings)
        if left <= CLOSE_TOL:
            found.append(rank(loop_jacobian(m, d, loops, rows, q1, couplings)[:, cols]))
    return max(found) if found else None


def loop_jacobian(m, d, loops, rows: np.ndarray, q: np.ndarray, couplings: Sequence[CouplingRow] = ()) -> np.ndarray:
    """The loops' Jacobian (`rows` of each connect's anchor gap, stacked, then one row per joint coupling) with
    respect to MuJoCo's dofs, at q."""
    import mujoco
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
    blocks.append(coupling_rows(m, couplings, q)[1])
    return np.vstack(blocks)


def loop_frame(m, b1: int, b2: int) -> int:
    """The moving body whose frame a connect's rows are taken in: the nearest common ancestor of the bodies that
    carry its two sides (0: the world). A loop planar in that body's frame has an identically zero row there."""
    up, b = set(), mjcf_forms.owner(m, b1)
    while True:
        up.add(b)
        if not b:
            break
        b = int(m.body_parentid[b])
    b = mjcf_forms.owner(m, b2)
    while b not in up:
        b = int(m.body_parentid[b])
    return mjcf_forms.owner(m, b)


def loop_rows(m, loops, actuated, q: np.ndarray) -> list[tuple[int, tuple[int, ...]]]:
    """Per connect (frame body, kept rows of x, y, z): the rows, in each connect's loop_frame axes, that a pivoted
    QR of all loops' passive-column Jacobian at q picks up to its rank (check_determined has made that rank the
    passive joints' count); the others are dependent there, and the generated C checks them after each solve."""
    import mujoco
    from scipy.linalg import qr
    d = mujoco.MjData(m)
    E = loop_jacobian(m, d, loops, np.eye(3), q)
    frames = [loop_frame(m, b1, b2) for _, b1, _, b2, _ in loops]
    R = [d.xmat[f].reshape(3, 3) for f in frames]        # at q: loop_jacobian ran the kinematics there
    cols = [int(m.jnt_dofadr[j]) for j in range(m.njnt) if j not in actuated]
    A = np.vstack([R[i].T @ E[3 * i:3 * i + 3] for i in range(len(loops))])[:, cols] if loops else np.zeros((0, 0))
    r = rank(A)
    piv = qr(A.T, pivoting=True, mode="r")[1] if A.size else np.zeros(0, dtype=int)
    kept = set(int(k) for k in piv[:r])
    return [(f, tuple(k for k in range(3) if 3 * i + k in kept)) for i, f in enumerate(frames)]


def rank(A: np.ndarray, scale: float | None = None) -> int:
    """A's numerical rank: its singular values above RANK_TOL times `scale` (default its largest; give a whole
    matrix's to compare a subset of its columns with it on one floor)."""
    s = np.linalg.svd(A, compute_uv=False) if A.size else np.zeros(0)
    if scale is None:
        scale = float(s[0]) if s.size else 0.0
    return int(np.sum(s > RANK_TOL * max(scale, 1e-300)))


def loop_label(m, loop) -> str:
    nm, b1, _, b2, _ = loop
    if not nm.startswith("#"):
        return f"connect {nm!r}"
    import mujoco
    body = lambda b: _name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"#{b}"     # noqa: E731
    return f"connect {nm} ({body(b1)!r} to {body(b2)!r})"


def _outside_ranges(m, q: np.ndarray, what: str) -> str:
    """'; qpos0 is outside the range of joint ...' for every limited joint whose q lies out of its range."""
    out = []
    for j in range(m.njnt):
        lo, hi = (float(x) for x in m.jnt_range[j])
        x = float(q[m.jnt_qposadr[j]])
        if m.jnt_limited[j] and not lo - ZERO <= x <= hi + ZERO:
            out.append(f"{_jname(m, j)!r} ({x:.4g} not in {lo:.4g}..{hi:.4g} {_unit(m, j)})")
    return f"; {what} is outside the range of joint(s) {', '.join(out)}" if out else ""


def check_determined(m, loops, actuated, q, rows: np.ndarray, where: str, hint: str = "",
                      what: str = "the reference", by_rank: bool = False,
                      couplings: Sequence[CouplingRow] = ()) -> None:
    """Every passive joint is fixed by the loops (rank of the loop Jacobian's passive columns), and the loops
    leave exactly one degree of freedom per actuated joint. A rank lost at every configuration (the generic rank,
    at random q: the loops need not close for it) is a joint nothing fixes; one lost only at q, a singular pose.
    `by_rank` (the spatial form, whose loops keep a subset of rows: loop_rows): the equations are counted by
    their rank at q, so overconstrained loops (a Bennett linkage, a planar loop) are taken."""
    import mujoco
    d = mujoco.MjData(m)
    E = loop_jacobian(m, d, loops, rows, q, couplings)
    passive = [j for j in range(m.njnt) if j not in actuated]
    cols = [int(m.jnt_dofadr[j]) for j in passive]
    if passive:
        rng = np.random.default_rng(23)
        hinge, slide = (m.jnt_type == int(mujoco.mjtJoint.mjJNT_HINGE)), (m.jnt_type == int(mujoco.mjtJoint.mjJNT_SLIDE))
        wide = np.pi * hinge + 0.1 * slide         # rad, m: any spread will do (the rank is analytic in q)
        generic = []
        for _ in range(3):
            qr = q.copy()
            qr[m.jnt_qposadr] += rng.uniform(-wide, wide)
            generic.append(loop_jacobian(m, d, loops, rows, qr, couplings)[:, cols])
        ranks = [rank(G) for G in generic]
        structural, here = max(ranks), rank(E[:, cols])
        if structural < len(passive):
            G = generic[ranks.index(structural)]
            vt = np.linalg.svd(G)[2] if G.size else np.eye(len(passive))
            weight = np.linalg.norm(vt[structural:], axis=0)
            free = [passive[k] for k in np.argsort(-weight) if weight[k] > 0.3 * float(np.max(weight))]
            moving = ", ".join(repr(_jname(m, j)) for j in free)
            raise SpecError(f"{where}: joint {_jname(m, free[0])!r} is not fixed by any loop and nothing drives it: "
                            f"with the actuated joints held, the loops leave {len(passive) - structural} degree(s) of "
                            f"freedom, moving {moving}, at every configuration; drive it with a <motor>, or close a "
                            "loop through it")
        nearby = _rank_nearby(m, loops, rows, actuated, passive, q, couplings) if here < len(passive) and actuated else None
        if here < len(passive) and nearby is not None and nearby <= here:
            raise SpecError(f"{where}: the loops ({', '.join(loop_label(m, lp) for lp in loops)}) fix the passive "
                            f"joints to rank {here} of {len(passive)} at {what} and at the closed configurations "
                            "beside it, though not at an arbitrary one: on this motion they are overconstrained and "
                            f"leave {len(passive) - here} more degree(s) of freedom than the actuated joints drive "
                            "(no subset of their equations fixes the passive joints); drive more joints")
        if here < len(passive):
            u, _, vt = np.linalg.svd(E[:, cols])
            nr = rows.shape[0]
            lw = [float(np.linalg.norm(u[i * nr:(i + 1) * nr, here:len(passive)])) for i in range(len(loops))]
            jw = np.linalg.norm(vt[here:], axis=0)
            named = [loop_label(m, lp) for lp, w in zip(loops, lw) if w > 0.3 * max(lw)] if loops else []
            named = named or [f"joint coupling {c[0]!r}" for c in couplings]
            joints = [repr(_jname(m, passive[k])) for k in np.argsort(-jw) if jw[k] > 0.3 * float(np.max(jw))]
            raise SpecError(f"{where}: {what} is a singular pose of {' and '.join(named)}: the loop equations do "
                            f"not fix joint(s) {', '.join(joints)} there to first order (their Jacobian loses rank "
                            f"{len(passive) - here}, which it does not at a generic configuration), so the passive "
                            f"joints' velocities are undefined{_outside_ranges(m, q, what)}"
                            + (hint or "; start from a keyframe at a regular pose"))
    e_rank = rank(E)
    if (e_rank if by_rank else E.shape[0]) != len(passive):
        names = ", ".join([loop_label(m, lp) for lp in loops] + [f"joint coupling {c[0]!r}" for c in couplings])
        act = ", ".join(repr(_jname(m, j)) for j in actuated) or "none"
        dof = m.nv - e_rank
        why = []
        if e_rank < E.shape[0] and not by_rank:
            why.append(f"{E.shape[0] - e_rank} of them are dependent at {what} (rank {e_rank}): the loops are "
                       "overconstrained, and the planar form keeps every loop equation (the spatial form keeps an "
                       "independent subset)")
        if dof < len(actuated):
            why.append(f"the mechanism has {dof} degree(s) of freedom and {len(actuated)} actuated joints "
                       f"({act}): the loops fix some of them, so drive {dof} of them only")
        elif dof > len(actuated):
            why.append(f"the mechanism has {dof} degree(s) of freedom and {len(actuated)} actuated joint(s) "
                       f"({act}): drive each degree of freedom")
        given = f"independent equations (rank {e_rank} of {E.shape[0]} at {what})" if by_rank else "equations"
        raise SpecError(f"{where}: the loops ({names}) give {e_rank if by_rank else E.shape[0]} {given} for "
                        f"{len(passive)} passive joint(s): there must be exactly one per passive joint; "
                        f"{'; '.join(why) or 'why is unclear'}")
