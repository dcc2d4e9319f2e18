"""inertial.py - `ccgen identify --inertial`: from logs of a run to an identified mechanism file (issue 25).

The path: each log read and checked (`read_inertial_log`: `ccgen simulate`'s layout, a status column with a
non-zero row refused, a column of a joint the mechanism does not have refused), `logs.preprocess` (zero-phase
filter, differences, edges cut, decimation; `zoh=True` by default: the logs come from the sampled loop, whose
u_k is held over [t_k, t_k + T), see logs.preprocess), the compiled library's regressor at the preprocessed
samples (`LibRegressor`, rows whose status is not OK dropped and counted), the base parameters of the
mechanism (`base_params.mechanism_base_parameters` on the kept columns), `inertial_fit.base_fit` and
`inertial_fit.consistent_fit` with the file's π as the prior, and `report.identified_toml` on the nominal
file's text.

Massless links: a link whose file mass is 0 (the Delta's translating frames, a link that only carries a joint)
keeps its π = 0 and is left out of the fit: its columns are dropped before the base parameters are computed.
The file says it carries nothing; the consistent fit's parameterisation needs m > 0 (J ≻ 0) and would put a
spurious ε mass there. A payload on such a link must be given in the nominal file (a small mass) to be fitted.

friction=True (`--friction`): each joint's viscous and Coulomb friction in the same weighted LS
(inertial_friction: the columns, the consistent fit on the base parameters' marginal, negatives). The result
carries, per log, the measured and predicted torques at the fitted samples (report.Torques: what `plot` draws)
and the consistent parameters' relative residual beside the base fit's.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from codegen.identification import inertial_friction
from codegen.identification.inertial_fit import COND_MAX, BaseFit, Consistent, LinkParams, base_fit, consistent_fit
from codegen.identification.library import LibRegressor
from codegen.identification.inertial_friction import FrictionEstimate
from codegen.identification.logs import Log, Prepared, preprocess, read_log
from codegen.identification.report import Torques
from codegen.spec.errors import SpecError, shown
from codegen.spec.mechanism_common import MIN_LENGTH

# The automatic cutoff, this x the logs' content edge (logs.content_edge_hz), lower than logs.CUTOFF_FACTOR's 6:
# on the oracle's RPDR (edge 3.6 Hz) the noisy log's identified file is 3.1e-3 off the true plant at 6x
# (21.6 Hz: the twice-differentiated encoder noise dominates) and 2.3e-4 at 3x, while the exact log's stays
# 2.2e-6 (5.9e-7 at 6x): at 3x the filtfilt gain at the edge is 1 - 1.5e-4, on a tail of 1e-5 of the power
INERTIAL_CUTOFF_FACTOR = 3.0

if TYPE_CHECKING:
    from codegen.runtime.ctypes_binding import Library
    from codegen.spec.experiment import Experiment


def read_inertial_log(exp: Experiment, path: Path, warn: Callable[[str], None] | None = None) -> Log:
    """logs.read_log, and refused: a column q<k>/qd<k>/u<k> with k above the mechanism's n joints (a log of
    another mechanism), a status column with a non-zero row (the run failed there)."""
    from codegen.files.table import read_columns

    n = len(exp.mech.independent)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            header = next(csv.reader(f), [])
    except OSError as e:
        raise SpecError(f"{shown(path)}: cannot read: {e.strerror}") from None
    except UnicodeDecodeError:
        raise SpecError(f"{shown(path)}: not UTF-8 text") from None
    extra = [c for c in header if (m := re.fullmatch(r"(?:q|qd|u)(\d+)", c.strip())) and int(m.group(1)) > n]
    if extra:
        raise SpecError(f"{shown(path)}: column(s) {', '.join(extra)}, but {exp.mech.name} has {n} actuated "
                        "joints: the log is not of this mechanism")
    log = read_log(Path(path), n, exp.period_s, warn)
    if "status" in [c.strip() for c in header]:
        st = read_columns(Path(path), ["status"], [c for c in header if c.strip() != "status"])[:, 0]
        bad = np.flatnonzero(st != 0)
        if bad.size:
            raise SpecError(f"{shown(path)}: {bad.size} row(s) with a non-zero status, the first at line {bad[0] + 2} "
                            f"(t = {log.t[bad[0]]:g} s): the run failed there; cut the log before it")
    return log


@dataclass(frozen=True)
class InertialResult:
    """What identify_inertial found: the base fit, the consistent parameters, and how the logs were used."""

    fit: BaseFit                        # the inertial base parameters' (with --friction: their marginal)
    consistent: Consistent
    base_text: tuple[str, ...]          # the base parameters in words (base_params' text), fit.beta's order
    prepared: tuple[Prepared, ...]
    dropped_rows: int                   # preprocessed samples whose regressor did not assemble
    massless: tuple[str, ...]           # links kept at π = 0 and left out of the fit
    text: str                           # the identified mechanism file
    torques: tuple[Torques, ...] = ()   # per log, at the fitted samples
    consistent_relative_rms: float = math.nan   # ||u - u_identified|| / ||u|| over every fitted sample
    friction: FrictionEstimate | None = None    # with friction=True
    edge_rows: int = 0                  # with friction: samples cut as inside the friction column's filter edge
    joints: tuple[str, ...] = ()        # the independent coordinates, the rows of u


def identify_inertial(exp: Experiment, logs: Sequence[Log], *, lib: Library | None = None,
                      cutoff_hz: float | None = None, decimation: int | None = None, zoh: bool = True,
                      cond_max: float = COND_MAX, prior_std: float = 0.25, samples: int = 300,
                      friction: bool = False, progress: Callable[[str], None] | None = None) -> InertialResult:
    """The identified mechanism file from `logs` (read_inertial_log) of the experiment's mechanism; see the
    module docstring. friction: also each joint's viscous and Coulomb friction in the same weighted LS
    (inertial_friction; eps from the experiment's [plant.friction]). SpecError: an unexciting log (base_fit's
    condition bound), a log too short, a mechanism given by no file text, a significantly negative friction."""
    from codegen.derive.dynamics_planar import regressor_columns, standard_parameters
    from codegen.identification.base_params import base_parameters, regressor_samples
    from codegen.derive.scale import length_scale
    from codegen.identification.report import identified_toml

    mech = exp.mech
    if mech.path is None:
        raise SpecError(f"{mech.name}: no mechanism file to write the identified values into")
    if lib is None:
        from codegen.pipeline import library_for
        lib = library_for(mech, progress=progress)
    names = list(lib.regressor_columns)
    if names != regressor_columns(mech)[0]:
        raise SpecError(f"{mech.name}: the compiled library's regressor columns are not the mechanism's; rebuild")
    nominal_all = np.asarray(standard_parameters(mech), dtype=float)
    massless = tuple(link.name for link in mech.links if float(link.mass) == 0.0)
    keep = [k for k, nm in enumerate(names) if nm.split(".")[0] not in massless or nm.startswith("motor.")]
    reg = LibRegressor(lib, keep)
    bp = base_parameters(regressor_samples(mech, lib, samples)[:, :, keep], [names[k] for k in keep],
                         length_scale(mech))
    n = len(mech.independent)
    eps = float(exp.friction.smoothing_velocity)
    prepared = []
    Ys, us, Fs, states = [], [], [], []
    dropped = edge_rows = 0
    for log in logs:
        p = preprocess(log.t, log.q, log.u, cutoff_hz=cutoff_hz, decimation=decimation, zoh=zoh,
                       cutoff_factor=INERTIAL_CUTOFF_FACTOR, where=shown(log.path))
        Y, st = reg.evaluate(p.q, p.qd, p.qdd)
        ok = st == 0
        dropped += int(np.count_nonzero(~ok))
        F = np.zeros((p.t.size, n, 0))
        if friction:
            F, valid = inertial_friction.columns(log.t, log.q, p, eps)
            edge_rows += int(np.count_nonzero(ok & ~valid))
            ok &= valid
        prepared.append(p)
        Ys.append(Y[ok])
        us.append(p.u[ok])
        Fs.append(F[ok])
        states.append((p.t[ok], p.q[ok], p.qd[ok], p.qdd[ok]))
    where = ", ".join(shown(log.path) for log in logs) or "logs"
    Yall, uall, Fall = np.concatenate(Ys), np.concatenate(us), np.concatenate(Fs)
    nf = Fall.shape[2]
    K = bp.K
    if friction:        # friction first: see inertial_friction.split
        Kx = np.zeros((nf + K.shape[0], nf + K.shape[1]))
        Kx[:nf, :nf] = np.eye(nf)
        Kx[nf:, nf:] = K
        full = base_fit(np.concatenate([Fall, Yall], axis=2), uall, Kx, cond_max=cond_max, where=where)
        fit = inertial_friction.split(full, n)
    else:
        full = fit = base_fit(Yall, uall, K, cond_max=cond_max, where=where)
    cons = consistent_fit(fit, K, reg.names, reg.links, nominal_all[keep], prior_std=prior_std)
    fr = None
    phi = np.zeros(nf)
    if friction:
        phi, fr = inertial_friction.adjust(full, K @ cons.pi, list(mech.independent), eps,
                                           float(exp.friction.stribeck_velocity))    # clipped: in summary_lines
        phi = np.concatenate([fr.viscous, fr.coulomb])      # what is written: negatives within noise as 0
    torques = tuple(Torques(*x, uk, Yk @ cons.pi + Fk @ phi, Yk @ nominal_all[keep])
                    for x, uk, Yk, Fk in zip(states, us, Ys, Fs))
    rel_c = float(np.linalg.norm(uall - np.concatenate([tq.identified for tq in torques]))
                  / max(float(np.linalg.norm(uall)), 1e-300))
    header = [f"identified by `ccgen identify --inertial{' --friction' if friction else ''}` from {where}",
              f"on the nominal {shown(mech.path)}; relative residual {rel_c:.3g} (these parameters; the base fit's "
              f"{fit.relative_rms:.3g}), condition number {fit.condition:.3g}"]
    text = identified_toml(Path(mech.path).read_text(encoding="utf-8"), [_snapped(lp) for lp in cons.links],
                           cons.motor_inertia, header)
    return InertialResult(fit, cons, bp.text, tuple(prepared), dropped, massless, text, torques, rel_c, fr, edge_rows,
                          tuple(mech.independent))


def _snapped(lp: LinkParams) -> LinkParams:
    """A com within MIN_LENGTH (1 µm) of the link's origin written as the origin: the file format refuses a
    non-zero distance below it, and the fit leaves one where the data do not see the com (the Delta's
    translating platform: its first moment is in no base parameter; the prior's 0 comes out as 1e-38). The
    first moment then changes by under m x 1 µm, the inertia about the origin by under m x 1e-12 m²."""
    if 0.0 < math.sqrt(sum(x * x for x in lp.com)) < MIN_LENGTH:
        return dataclasses.replace(lp, com=tuple(0.0 for _ in lp.com))
    return lp


def plot(res: InertialResult, exp: Experiment, logs: Sequence[Log], out: Path, what: str = "--plot") -> None:
    """The figure of measured against predicted torque at the fitted samples (report.plot_torques)."""
    from codegen.identification.report import plot_torques

    plot_torques(res.torques, exp, [log.name for log in logs], out, what)


def summary_lines(res: InertialResult, top: int = 5) -> list[str]:
    """What `ccgen identify --inertial` says on stderr: preprocessing, condition, residual, the least certain
    base parameters, the consistency of the result."""
    f = res.fit
    out = []
    for p in res.prepared:
        out.append(f"identify: cutoff {p.cutoff_hz:.3g} Hz ({'given' if p.cutoff_given else 'automatic'}), edges "
                   f"{p.edge_s:.3g} s cut at each end, decimation {p.decimation}: {p.t.size} samples")
    if res.dropped_rows:
        out.append(f"identify: warning: {res.dropped_rows} sample(s) where the regressor does not assemble, dropped")
    if res.massless:
        out.append(f"identify: massless link(s) kept massless, not fitted: {', '.join(res.massless)}")
    if res.edge_rows:
        out.append(f"identify: {res.edge_rows} sample(s) inside the friction column's filter edge, not fitted")
    fr = res.friction
    out.append(f"identify: {f.beta.size} base parameters{f' and {2 * fr.viscous.size} friction' if fr else ''} "
               f"from {f.samples} samples; condition number {f.condition:.3g}; relative residual "
               f"{f.relative_rms:.3g} (base fit), {res.consistent_relative_rms:.3g} (the consistent parameters)")
    if fr is not None:
        out.append(f"identify: friction (static = coulomb, eps = {fr.smoothing_velocity:g}), value +- one standard "
                   "error:")
        out += [f"identify:   {j}: viscous {fr.viscous[i]:.5g} +- {fr.viscous_std[i]:.2g}, coulomb "
                f"{fr.coulomb[i]:.5g} +- {fr.coulomb_std[i]:.2g}" for i, j in enumerate(res.joints)]
        if fr.clipped:
            out.append(f"identify: warning: {', '.join(fr.clipped)} friction negative, within "
                       f"{inertial_friction.NEG_SIGMAS:g} standard errors of 0: written as 0")
    rel = np.abs(f.std) / np.maximum(np.abs(f.beta), 1e-300)
    order = np.argsort(-rel)[:top]
    out.append("identify: the least certain base parameters (value +- one standard error):")
    out += [f"identify:   {res.base_text[i]} = {f.beta[i]:.6g} +- {f.std[i]:.2g} ({100 * rel[i]:.2g}%)"
            for i in order]
    c = res.consistent
    if not c.unconstrained_consistent:
        out.append(f"identify: note: the unconstrained estimate was not physically consistent; the consistent "
                   f"one is {c.base_misfit:.3g} (weighted) from it")
    if not c.converged:
        out.append(f"identify: warning: the consistent fit stopped after {c.iterations} Newton steps with its gap "
                   f"bound at {c.gap:.3g}, above its tolerance: the parameters may be off the optimum")
    return out
