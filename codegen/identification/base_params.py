"""base_params.py - the base inertial parameters of a mechanism: which combinations of π its regressor identifies.

A closed chain's regressor Y (u = Y π, the generated `<m>_regressor`; π per link m, m c, the inertia
about its frame's origin, then the motor inertias: dynamics.regressor_columns) has dependent columns:
a link whose centre of mass the loop's geometry ties to another's, a first moment that only moves
with a mass, a column that is zero everywhere (a link's m·c_z in the plane, a passive link's Izz in
a parallelogram, ...). On W, the regressor stacked at many states, QR with column pivoting,

    W_s P = Q R,    W_s = W S⁻¹,

each column scaled by its parameter's typical size for a unit mass, S⁻¹ = 1, L, L² for m, m c and an
inertia (L the mechanism's size): the columns are then torques of a comparable size, and a column that
is rounding (an axis component of 1e-17) stays negligible rather than being scaled up to unit norm;

the rank r is the number of R's diagonal entries above RANK_RTOL of its first. The base columns b are then
the first r columns, in the standard order, each independent of those before it (readable: a distal
mass folds into a proximal first moment, a motor inertia into its link's Izz; the pivots' own choice
where that fails), and the others their combinations: W_s[:, d] = W_s[:, b] β (least squares, exact).
So W π = W[:, b] π_base with

    π_base = K π,   K[:, b] = 1,   K[:, d] = S_b⁻¹ β S_d,

each base parameter its own standard parameter plus the dependent ones it absorbs, with
coefficients that are the mechanism's geometry (1, a length, L², ...). Those that are short
decimals to within rounding are snapped to them (a tenth of a millimetre is no rounding error,
1e-12 is) and the snapped K is kept only if it still reproduces W π as well as the unsnapped one.

`base_parameters(Y_samples, names, length)` does this on given samples; `regressor_samples(mech, lib, count)`
draws them at random states of the assembled set through the compiled library, and
`mechanism_base_parameters(mech, lib)` is the two together. The folder becomes
the identification package later (issue 25); the name stays until then.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from codegen.derive.scale import length_scale
from codegen.spec.errors import SpecError
from codegen.spec.mechanism import Mechanism

if TYPE_CHECKING:
    from codegen.runtime.ctypes_binding import Library

# A column is dependent where its pivot |R_kk| is below this fraction of the first (the columns scaled to
# a comparable torque): rounding leaves ~1e-15 there, a column the samples excite ~1e-4 and more (a few
# hundred random states; the built-ins' smallest kept pivots are 1e-3 to 3e-2)
RANK_RTOL = 1e-9
# A coefficient is snapped to a decimal of at most SNAP_DIGITS places where it is that decimal to
# within SNAP_RTOL of its size (rounding of the QR leaves ~1e-13): 0.25, 0.0625, 1.0 are exact there
SNAP_DIGITS, SNAP_RTOL = 6, 1e-9
# A scaled coefficient β below ZERO_RTOL is rounding (QR leaves ~1e-15; a dependence is O(1e-3) and more),
# and the snapped K is kept where it reproduces W π to SNAP_CHECK of its size (the snaps change a
# coefficient by at most SNAP_RTOL of itself, so they cost ~1e-9 of it; a wrong snap costs far more)
ZERO_RTOL, SNAP_CHECK = 1e-9, 1e-7


@dataclass(frozen=True)
class BaseParams:
    """The base parameters of a regressor: π_base = K π, and W π = W[:, columns] π_base for every π.

    rank r; names, the p standard parameters; columns, the r base columns' indices into names;
    base_names, their names; K (r x p); text, one line per base parameter ("link2.m + link3.m");
    unidentifiable, the standard parameters that appear in no base parameter (their column is zero).
    """

    rank: int
    names: tuple[str, ...]
    columns: tuple[int, ...]
    base_names: tuple[str, ...]
    K: np.ndarray
    text: tuple[str, ...]
    unidentifiable: tuple[str, ...]

    def explain(self) -> str:
        """The base parameters in words, one per line, then the parameters no data can identify."""
        lines = [f"{self.rank} base parameters of {len(self.names)} standard ones (pi_base = K pi):"]
        lines += [f"  {i + 1:3d}. {t}" for i, t in enumerate(self.text)]
        if self.unidentifiable:
            lines.append("not identifiable at all (their columns are zero): " + ", ".join(self.unidentifiable))
        return "\n".join(lines)


def _snap(x: float) -> float:
    """x as a decimal of at most SNAP_DIGITS places where it is one to within SNAP_RTOL of its size, else x."""
    for digits in range(SNAP_DIGITS + 1):
        r = round(x, digits)
        if abs(r - x) <= SNAP_RTOL * max(abs(x), 1.0):
            return r
    return x


def _term(coefficient: float, name: str, first: bool) -> str:
    sign = "-" if coefficient < 0 else "+"
    c = abs(coefficient)
    factor = "" if c == 1.0 else f"{c:.6g} "
    if first:
        return f"{'-' if sign == '-' else ''}{factor}{name}"
    return f" {sign} {factor}{name}"


def _in_order(Ws: np.ndarray, r: int, diag: np.ndarray) -> np.ndarray | None:
    """The first r columns of Ws (unit norm) in the standard order that are independent of those before
    them, or None where that does not give r columns. The readable choice: a link's mass or first moment
    that another's parameters determine is folded into the earlier one ("link1.mcx + 0.28 link3.m"), the
    motor inertias, last, into a link's Izz. A column is independent where its part outside the span of
    those taken is above the geometric mean of the last kept pivot and the first dropped one (the gap)."""
    if r == 0:
        return np.zeros(0, dtype=int)
    dropped = diag[r] if r < diag.size else 0.0
    tol = float(np.sqrt(diag[r - 1] * max(dropped, 1e-16 * diag[0])))
    basis: list[np.ndarray] = []
    taken: list[int] = []
    for j in range(Ws.shape[1]):
        v = Ws[:, j].copy()
        for _ in range(2):      # Gram-Schmidt twice: orthogonal to rounding
            for b in basis:
                v -= b * (b @ v)
        size = float(np.linalg.norm(v))
        if size > tol:
            basis.append(v / size)
            taken.append(j)
            if len(taken) == r:
                break
    return np.array(taken, dtype=int) if len(taken) == r else None


def _typical(name: str, length: float) -> float:
    """A parameter's typical size for a unit mass: 1 (m), L (m c), L² (an inertia), by its name's suffix."""
    kind = name.rsplit(".", 1)[-1]
    return 1.0 if kind == "m" else length if kind.startswith("mc") else length ** 2


def base_parameters(Y_samples: np.ndarray, names: tuple[str, ...] | list[str], length: float = 1.0) -> BaseParams:
    """The base parameters of the regressor samples Y_samples ((N, n, p) or (N n, p), rows at states of the
    assembled set; a few hundred random states) with column names `names` (p), by pivoted QR (module doc).
    `length`, m: the mechanism's size L (derive.scale.length_scale), which makes the columns comparable.

    SpecError for samples that are not finite or whose width is not len(names)."""
    W = np.asarray(Y_samples, dtype=float)
    W = W.reshape(-1, W.shape[-1]) if W.ndim == 3 else W
    names = tuple(names)
    if W.ndim != 2 or W.shape[1] != len(names):
        raise SpecError(f"base parameters: regressor samples of width {W.shape[-1]}, {len(names)} names")
    if not W.size or not np.all(np.isfinite(W)):
        raise SpecError("base parameters: the regressor samples are empty or not finite")
    scale = 1.0 / np.array([_typical(nm, length) for nm in names])
    Ws = W / scale
    _, R, perm = scipy.linalg.qr(Ws, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    r = int(np.sum(diag > RANK_RTOL * diag[0])) if diag.size and diag[0] > 0.0 else 0
    p = len(names)
    base = _in_order(Ws, r, diag)
    if base is None:        # the greedy choice did not find r columns: the pivots' own
        base = np.sort(perm[:r])
    dep = np.array([j for j in range(p) if j not in set(base.tolist())], dtype=int)
    beta = np.linalg.lstsq(Ws[:, base], Ws[:, dep], rcond=None)[0] if r else np.zeros((0, len(dep)))
    K = np.zeros((r, p))
    K[np.arange(r), base] = 1.0
    K[:, dep] = beta * scale[dep][None, :] / scale[base][:, None]
    # β in the scaled columns is O(1) where a column truly depends on a base one, rounding (1e-15) elsewhere
    snapped = np.where(np.abs(beta) < ZERO_RTOL, 0.0, K[:, dep])
    snapped = np.vectorize(_snap)(snapped) if snapped.size else snapped
    # keep the snapped K where it reproduces W π to within SNAP_CHECK of its size, at random π of the
    # columns' typical sizes (it cannot but do so; the check keeps a wrong snap from being printed)
    trial = K.copy()
    trial[:, dep] = snapped
    pis = np.random.default_rng(0).standard_normal((p, 8)) / scale[:, None]
    exact = W @ pis
    if np.max(np.abs(W[:, base] @ (trial @ pis) - exact)) <= SNAP_CHECK * np.max(np.abs(exact)):
        K = trial
    text = []
    for row in K:
        terms = [(row[j], names[j]) for j in range(p) if row[j] != 0.0]
        text.append("".join(_term(c, nm, i == 0) for i, (c, nm) in enumerate(terms)))
    used = np.any(K != 0.0, axis=0)
    return BaseParams(r, names, tuple(int(b) for b in base), tuple(names[b] for b in base), K, tuple(text),
                      tuple(nm for nm, u in zip(names, used) if not u))


def regressor_samples(mech: Mechanism, lib: Library, count: int = 300, seed: int = 1) -> np.ndarray:
    """Y at `count` random states of the assembled set, (count, n, p): q over the whole circle of each
    coordinate (a closed-form σ) or within ±0.8 rad (an angle) and ±0.08 L (a length, L the mechanism's
    size) of the reference (a Newton σ), q̇ and q̈ uniform in ±3 and ±20 per second (squared); only the
    states whose status is OK kept. SpecError if fewer than `count` assemble in 50 draws of as many."""
    rng = np.random.default_rng(seed)
    n = len(mech.independent)
    kinds = dict(zip(mech.coordinates, mech.coordinate_kinds))
    spread = np.array([0.8 if kinds[c] == "revolute" else 0.08 * length_scale(mech) for c in mech.independent])
    ref = mech.assembly.reference
    at = [mech.coordinates.index(c) for c in mech.independent]
    kept: list[np.ndarray] = []
    have = 0
    for _ in range(50):
        if ref is not None:
            q = np.asarray(ref, dtype=float)[at] + rng.uniform(-1.0, 1.0, (count, n)) * spread
        else:
            q = rng.uniform(-np.pi, np.pi, (count, n))
        qd, qdd = rng.uniform(-3.0, 3.0, (count, n)), rng.uniform(-20.0, 20.0, (count, n))
        Y, st = lib.regressor(q, qd, qdd)
        kept.append(Y[st == 0])
        have += int(np.count_nonzero(st == 0))
        if have >= count:
            return np.concatenate(kept)[:count]
    raise SpecError(f"{mech.name}: only {have} of {50 * count} random states assemble; the base parameters "
                    f"need {count}")


def mechanism_base_parameters(mech: Mechanism, lib: Library, count: int = 300, seed: int = 1) -> BaseParams:
    """The base parameters of `mech` from its compiled library `lib`: base_parameters of regressor_samples,
    the columns scaled by the mechanism's own size."""
    return base_parameters(regressor_samples(mech, lib, count, seed), lib.regressor_columns, length_scale(mech))
