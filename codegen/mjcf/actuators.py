"""actuators.py - an imported MJCF model's actuators as [[actuator]] tables, and the independent coordinates they leave.

MuJoCo's <motor>, <position> and <general> with dyntype none, gaintype fixed and biastype none or affine, on a
joint or on a fixed tendon of joints (importer._actuated refuses the rest), are the mechanism file's [[actuator]]
tables: the transmission (a joint, or the tendon's (joint, coef) pairs), `gear` (MuJoCo's gear[0]), and the force
law f = gain ctrl + bias0 + bias1 L + bias2 Ldot with MuJoCo's gainprm[0] and biasprm[0:3], clamped to ctrlrange and
forcerange where MuJoCo clamps. A file whose actuators are all gear-1 motors on joints (`plain`) keeps the form it
had before: `actuated = true` joints, which are the independent coordinates.

With [[actuator]] tables the independent coordinates are chosen (`independent`): the joints the actuators drive
(a joint transmission's first, then a tendon's by the size of its coefficients), then, while the loops leave
degrees of freedom, joints with a spring, then with damping, then the rest, each taken only if the loops' Jacobian
without it keeps its rank (a greedy choice of the dependent columns, which pivoted QR makes the same way).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from codegen.mjcf.checks import coupling_rows, loop_jacobian, loop_members, rank

def _trn(m, a: int) -> int:
    return int(m.actuator_trntype[a])


def is_tendon(m, a: int) -> bool:
    import mujoco
    return _trn(m, a) == int(mujoco.mjtTrn.mjTRN_TENDON)


def fixed_tendon(m, t: int) -> bool:
    """Whether tendon t is a fixed tendon: every one of its wraps is a joint."""
    import mujoco
    adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
    return all(int(m.wrap_type[k]) == int(mujoco.mjtWrap.mjWRAP_JOINT) for k in range(adr, adr + num))


def tendon_joints(m, t: int) -> list[tuple[int, float]]:
    """A fixed tendon's (joint id, coef) pairs: its length is sum coef * qpos."""
    adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
    return [(int(m.wrap_objid[k]), float(m.wrap_prm[k])) for k in range(adr, adr + num)]


def transmission(m, a: int) -> list[tuple[int, float]]:
    """Actuator a's (joint id, coef) pairs: its joint with coef 1, or its fixed tendon's."""
    return tendon_joints(m, int(m.actuator_trnid[a, 0])) if is_tendon(m, a) else [(int(m.actuator_trnid[a, 0]), 1.0)]


def law(m, a: int) -> tuple[float, tuple[float, float, float], tuple[float, float] | None,
                            tuple[float, float] | None]:
    """(gain, bias, ctrlrange, forcerange) of actuator a as MuJoCo applies them: the bias is zero for biastype
    none, ctrl is clamped only when limited and <flag clampctrl> is on, the force only when limited."""
    import mujoco
    affine = int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
    b = [float(x) for x in m.actuator_biasprm[a, :3]] if affine else [0.0, 0.0, 0.0]
    clamp = not int(m.opt.disableflags) & int(mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL)
    lo, hi = (float(x) for x in m.actuator_ctrlrange[a])
    ctrl = (lo, hi) if m.actuator_ctrllimited[a] and clamp else None
    flo, fhi = (float(x) for x in m.actuator_forcerange[a])
    force = (flo, fhi) if m.actuator_forcelimited[a] else None
    return float(m.actuator_gainprm[a, 0]), (b[0], b[1], b[2]), ctrl, force


def plain(m) -> bool:
    """Whether every actuator is a gear-1 motor on a joint (gain 1, no bias, no clamp): the form of `actuated`
    joints, as before [[actuator]] tables existed."""
    return all(not is_tendon(m, a) and float(m.actuator_gear[a, 0]) == 1.0 and law(m, a) == (1.0, (0.0, 0.0, 0.0),
                                                                                               None, None)
               for a in range(m.nu))


def tables(m, coordinate: Callable[[int], str], take: Callable[[str, str], str]) -> list[dict]:
    """The [[actuator]] tables, in MuJoCo's order: `coordinate(j)` names joint j's coordinate, `take(raw, fallback)`
    an actuator (a C identifier)."""
    import mujoco
    out = []
    for a in range(m.nu):
        entry: dict = {"name": take(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or "", f"actuator{a + 1}")}
        if is_tendon(m, a):
            entry["tendon"] = [[coordinate(j), coef] for j, coef in transmission(m, a)]
        else:
            entry["joint"] = coordinate(int(m.actuator_trnid[a, 0]))
        gain, bias, ctrl, force = law(m, a)
        if float(m.actuator_gear[a, 0]) != 1.0:
            entry["gear"] = float(m.actuator_gear[a, 0])
        if gain != 1.0:
            entry["gain"] = gain
        if any(bias):
            entry["bias"] = list(bias)
        if ctrl is not None:
            entry["ctrlrange"] = list(ctrl)
        if force is not None:
            entry["forcerange"] = list(force)
        out.append(entry)
    return out


def independent(m, loops, q: np.ndarray, rows: np.ndarray, couplings: Sequence = ()) -> list[int]:
    """The joint ids of the independent coordinates, in order: the joint actuators' joints, then the joints of
    tendon actuators, springs, dampers and the rest, each kept only if the Jacobian of the loops and the joint
    couplings (checks.coupling_rows: one row each) keeps its rank on the other columns, while they leave
    degrees of freedom.

    The degrees of freedom are njnt less the equations, or less their rank at q where some equation is
    dependent at every configuration (an overconstrained loop: the rank at three seeded random configurations,
    where the loops need not close, is below the count). The rank test is at q; a joint actuator's joint that
    fails it there is kept if it passes at the random configurations (q is then singular, and
    checks.check_determined says so, rather than a passive joint taking the motor's place)."""
    rng = np.random.default_rng(23)         # fixed: the same file always gives the same choice
    cols = [int(m.jnt_dofadr[j]) for j in range(m.njnt)]
    # at a random configuration the loops need not close, so a joint above a loop (moving both of its sides) has a
    # column r x (p_a - p_b) there that vanishes on the motion: only each loop's own joints count for its rank
    import mujoco
    member = loop_members(m, loops, rows.shape[0])
    data = mujoco.MjData(m)

    def jacobian(c: np.ndarray, own: bool = False) -> np.ndarray:
        L = loop_jacobian(m, data, loops, rows, c)[:, cols]
        return np.vstack([member * L if own else L, coupling_rows(m, couplings, c)[1][:, cols]])

    def scale(A: np.ndarray) -> float:
        return float(np.linalg.svd(A, compute_uv=False)[0]) if A.size else 1.0

    E = jacobian(q)
    generic = [jacobian(q + rng.uniform(-np.pi, np.pi, m.nq), own=True) for _ in range(3)]
    # each matrix's own floor, once: the column subsets below are ranked on it
    e_scale, g_scales = scale(E), [scale(A) for A in generic]
    full = rank(E, e_scale)
    g_full = [rank(A, s) for A, s in zip(generic, g_scales)]
    structural = max(g_full, default=0)
    dof = m.njnt - (E.shape[0] if structural == E.shape[0] else full)
    motors = list(dict.fromkeys(int(m.actuator_trnid[a, 0]) for a in range(m.nu) if not is_tendon(m, a)))
    tendons: list[int] = []
    for a in range(m.nu):
        if is_tendon(m, a):
            tendons += [j for j, _ in sorted(transmission(m, a), key=lambda p: -abs(p[1]))]
    springs = [j for j in range(m.njnt) if m.jnt_stiffness[j] > 0]
    dampers = [j for j in range(m.njnt) if m.dof_damping[m.jnt_dofadr[j]] > 0]
    chosen: list[int] = []
    for j in dict.fromkeys(motors + tendons + springs + dampers + list(range(m.njnt))):
        if len(chosen) >= dof:
            break
        rest = [k for k in range(m.njnt) if k not in chosen and k != j]
        if rank(E[:, rest], e_scale) == full or (j in motors and any(
                rank(A[:, rest], s) == r for A, s, r in zip(generic, g_scales, g_full))):
            chosen.append(j)
    return chosen
