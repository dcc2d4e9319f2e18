"""sigma_spatial.py - σ of a spatial mechanism: Newton data (the reference checked closed, det ψ_q''s sign there), or the closed form."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import sympy as sp

from codegen.derive.dynamics_spatial import FreeDynamics3D
from codegen.derive.scale import length_scale
from codegen.derive.sigma_planar import Sigma
from codegen.derive.sigma_spatial_closed import closed_parameterization, closed_qp
from codegen.derive.symbols import evaluate, permutation_sign
from codegen.spec.errors import SpecError
from codegen.spec.mechanism import AssemblyMode

# The reference configuration must close its loops to within this many metres per metre of the
# mechanism's size (scale.length_scale, the largest link dimension or joint distance): it is data typed to ~15 digits, and a looser reference would start every cold
# Newton solve (and the branch it picks) from an open mechanism.
REFERENCE_RTOL = 1e-9
# The structural rank of the loops' kept equations is their Jacobian's largest rank at this many random q'
# (analytic in q', so a rank reached at one is reached almost everywhere), singular values counted above
# STRUCTURAL_RTOL of the largest: rounding in a Jacobian of entries ~1 is ~1e-16, a genuine direction far above.
STRUCTURAL_SAMPLES = 3
STRUCTURAL_RTOL = 1e-9


def det_psi_sign(mech) -> int:
    """det ψ_q' = this · det φ_p, with ψ_q' = [φ_q'; selection of q] (columns permuted to (passive, q))."""
    names = list(mech.coordinates)
    order = [names.index(c) for c in mech.passive] + [names.index(c) for c in mech.independent]
    return permutation_sign(order)


def _det_psi(free: FreeDynamics3D, qp: list[float]) -> float:
    """det ψ_q' at q' (floats; generation-time checks only)."""
    kin = free.kin
    mech = kin.mechanism
    env = evaluate(free.defs, {**{s: float(v) for s, v in zip(kin.q, qp)}, **kin.params})
    names = list(mech.coordinates)
    passive = [names.index(c) for c in mech.passive]
    Jp = np.array([[float(free.phi_q[r, c].xreplace(env)) for c in passive] for r in range(free.phi_q.rows)])
    return det_psi_sign(mech) * float(np.linalg.det(Jp)) if passive else 1.0


def loop_label(mech, i: int) -> str:
    """loop i's name in messages: `[[loop]] <i+1> (a-b)`, with its rows when it keeps only some."""
    lp = mech.loops[i]
    rows = f", rows {', '.join(lp.rows)} in {lp.frame!r}" if lp.reduced else ""
    return f"[[loop]] {i + 1} ({lp.a.link}.{lp.a.point} - {lp.b.link}.{lp.b.point}{rows})"


def _structural_rank(free: FreeDynamics3D, ref, env: dict) -> None:
    """Refuse loops whose kept equations are dependent at every configuration (the structural rank: the rank of
    φ_q' at STRUCTURAL_SAMPLES random q', which need not close), naming the first loop that adds less rank than
    it has rows; else every evaluation would fail to converge (status NOT_CONVERGED) or be near singular."""
    kin = free.kin
    mech = kin.mechanism
    here = np.array([[float(free.phi_q[r, c].xreplace(env)) for c in range(free.phi_q.cols)]
                     for r in range(free.phi_q.rows)])
    counts = [lp.equations for lp in mech.loops]
    if _first_dependent([here], counts) is None:
        return          # full rank at the reference: so it is almost everywhere (the common case: no sampling)
    rng = np.random.default_rng(8)
    kinds = mech.coordinate_kinds
    size = length_scale(mech)
    needed = set().union(*(e.free_symbols for e in free.phi_q if e != 0))
    defs = []           # only the intermediate symbols φ_q' uses (D's and the rates' are most of them)
    for sym, e in reversed(free.defs):
        if sym in needed:
            defs.append((sym, e))
            needed |= e.free_symbols
    defs.reverse()
    mats = []
    for _ in range(STRUCTURAL_SAMPLES):
        # rad over a whole turn, m over the mechanism's size: any spread will do (the rank is analytic in q')
        qp = [float(x) + (rng.uniform(-np.pi, np.pi) if k == "revolute" else rng.uniform(-0.1, 0.1) * size)
              for x, k in zip(ref, kinds)]
        env = evaluate(defs, {**{s: v for s, v in zip(kin.q, qp)}, **kin.params})
        mats.append(np.array([[float(free.phi_q[r, c].xreplace(env)) for c in range(free.phi_q.cols)]
                              for r in range(free.phi_q.rows)]))
    found = _first_dependent(mats, counts)
    if found is not None:
        i, k, added = found
        more = "" if mech.loops[i].kind != "point" else (
            "; a planar loop's out-of-plane row is zero in the frame of the link its sides share: give "
            "frame = \"<link>\" and rows = [...] (ccgen import chooses them)")
        raise SpecError(f"{mech.source}: {loop_label(mech, i)}: its {k} equations add rank {added} to the loops "
                        f"before it at every configuration (the structural rank, at {STRUCTURAL_SAMPLES} random q'): "
                        f"{k - added} of them are dependent, so sigma could never be solved" + more)


def _first_dependent(mats: list[np.ndarray], counts: list[int]) -> tuple[int, int, int] | None:
    """(loop, its equations, the rank they add) for the first loop whose rows of φ_q' (`counts` rows per loop, in
    order) add less rank than their number to the loops before it, at the best of `mats` (φ_q' at several q');
    None if none does."""
    row, have = 0, 0
    for i, k in enumerate(counts):
        got = max(_rank(M[:row + k]) for M in mats)
        if got < have + k:
            return i, k, got - have
        row, have = row + k, got
    return None


def _rank(A: np.ndarray) -> int:
    s = np.linalg.svd(A, compute_uv=False) if A.size else np.zeros(0)
    return int(np.sum(s > STRUCTURAL_RTOL * max(float(s[0]) if s.size else 0.0, 1e-300)))


def spatial_parameterization(free: FreeDynamics3D, assembly: AssemblyMode = "default") -> Sigma:
    """σ: in closed form where spatial_closed applies, else the Newton data (the assembly reference, checked
    to close, the sign of det ψ_q' there, the wraps). `assembly` "mirror" takes the closed form's other root."""
    kin = free.kin
    mech = kin.mechanism
    ref = mech.assembly.reference
    if ref is None or len(ref) != len(kin.q):
        raise SpecError(f"{mech.source}: [assembly] reference: a spatial mechanism needs a reference configuration "
                        f"q' of {len(kin.q)} values (one per coordinate: {', '.join(mech.coordinates)})")
    env = {s: float(v) for s, v in zip(kin.q, ref)}
    env.update(kin.params)
    env = evaluate(free.defs, env)
    _structural_rank(free, ref, env)
    dropped = list(free.dropped) if free.dropped is not None else []
    phi = np.array([float(e.xreplace(env)) for e in list(free.phi) + dropped])
    size = length_scale(mech)       # m: the residual is a length, so the tolerance scales with the mechanism
    if phi.size and not (np.abs(phi).max() <= REFERENCE_RTOL * size):
        worst = int(np.argmax(np.abs(phi)))
        n_loop_rows = len(phi) - len(mech.couplings)
        if worst >= n_loop_rows:        # a coupling's row, in rad or m
            c = mech.couplings[worst - n_loop_rows]
            raise SpecError(f"{mech.source}: [assembly] reference does not satisfy [[coupling]] {c.name}: its "
                            f"residual is {phi[worst]:.3g} (at most {REFERENCE_RTOL * size:.1g})")
        raise SpecError(f"{mech.source}: [assembly] reference does not close the loops: loop residual row "
                        f"{worst} is {phi[worst]:.3g} m (at most {REFERENCE_RTOL * size:.1g} m)")
    names = list(mech.coordinates)
    det = _det_psi(free, list(ref))
    if not (abs(det) > 0.0 and math.isfinite(det)):
        raise SpecError(f"{mech.source}: [assembly] reference is a singular configuration (det phi_p = {det:.3g})")
    q = sp.Matrix([kin.q[names.index(c)] for c in mech.independent])
    wraps = tuple(k == "revolute" for k in mech.coordinate_kinds)
    newton = Sigma("newton", q, 1 if det > 0 else -1, wraps, reference=tuple(float(x) for x in ref))
    # a translating platform on three universal-joint legs (the Delta): the three-sphere closed form
    mirror = assembly == "mirror"
    closed = closed_parameterization(free, newton, mirror)
    if closed is None:
        if mirror:
            raise SpecError(f"{mech.source}: the mirror mode needs a closed-form sigma; give another reference "
                            "configuration for the other branch")
        return newton
    if mirror:
        det = _det_psi(free, closed_qp(free, closed, [ref[names.index(c)] for c in mech.independent]))
        if not (abs(det) > 0.0 and math.isfinite(det)):
            raise SpecError(f"{mech.source}: the mirror of [assembly] reference is singular (det psi_q' = {det:.3g})")
        closed = dataclasses.replace(closed, det_sign=1 if det > 0 else -1)
    return closed
