"""report.py - what `ccgen identify` writes: the friction TOML, the fit's figure, its summary lines, the identified
mechanism file (identified_toml: the nominal file's text with the inertial values replaced); for --inertial, the
measured-vs-predicted torque figure (plot_torques) and --friction's friction TOML (inertial_friction_toml)."""
from __future__ import annotations

import io
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.identification.fit import Fit
from codegen.identification.inertial_fit import LinkParams
from codegen.identification.inertial_friction import FrictionEstimate
from codegen.identification.logs import Log
from codegen.files.destinations import image_format, write_file
from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError, shown


def _units(mech) -> list[tuple[str, str, str]]:
    """(position, viscous, force) units of each independent coordinate."""
    out = []
    for c in mech.independent:
        lin = mech.coordinate_kinds[mech.coordinates.index(c)] == "prismatic"
        out.append(("m", "N·s/m", "N") if lin else ("rad", "N·m·s/rad", "N·m"))
    return out


def _num(x: float, digits: int) -> str:
    x = float(x)
    if not math.isfinite(x):
        return repr(x)
    return repr(float(f"{x:.{digits}g}"))


def _vec(xs, digits: int) -> str:
    return "[" + ", ".join(_num(x, digits) for x in xs) + "]"


def _str(s: str) -> str:
    """A TOML basic string (JSON's string escapes are TOML's)."""
    return json.dumps(s, ensure_ascii=False, allow_nan=False)


def friction_toml(f: Fit, exp: experiment_mod.Experiment, logs: list[Log]) -> str:
    """The output file: [plant.friction] to paste into an experiment, [uncertainty] and [fit]."""
    units = _units(exp.mech)
    vu = "/".join(sorted({u[1] for u in units}))
    fu = "/".join(sorted({u[2] for u in units}))
    pu = "/".join(sorted({u[0] for u in units}))
    stribeck_note = "fitted" if f.stribeck_velocity_std is not None else "fixed, from the experiment"
    lines = [
        f"# Joint friction of {exp.mechanism} identified by `ccgen identify` from {len(logs)} step-response log(s),",
        f"# with the plant of {exp.source} (step_s = {exp.step_s!r} s, period {exp.period_s!r} s).",
        "# Paste [plant.friction] into an experiment file; the other tables are for the record.",
        "# Model (§5 of the model sheet): tau_f = b qdot + (f_c + (f_s - f_c) exp(-(qdot/v_s)^2)) tanh(qdot/eps).",
        "",
        "[plant.friction]",
        f"viscous = {_vec(f.viscous, 6)}    # {vu}",
        f"coulomb = {_vec(f.coulomb, 6)}    # {fu}",
        f"static = {_vec(f.static, 6)}    # {fu}",
        f"stribeck_velocity = {_num(f.stribeck_velocity, 6)}    # {pu}/s, {stribeck_note}",
        f"smoothing_velocity = {_num(f.smoothing_velocity, 6)}    # {pu}/s, fixed, from the experiment",
        "",
        "[uncertainty]",
        "# One standard error, from cov = s^2 (J^T J)^-1 at the solution, s^2 = RSS/(m - p);",
        "# inf: the logs do not determine the parameter.",
        f"viscous_std = {_vec(f.viscous_std, 3)}",
        f"coulomb_std = {_vec(f.coulomb_std, 3)}",
        f"static_std = {_vec(f.static_std, 3)}",
    ]
    if f.stribeck_velocity_std is not None:
        lines.append(f"stribeck_velocity_std = {_num(f.stribeck_velocity_std, 3)}")
    i, j, c = _max_correlation(f)
    lines += [
        f"max_correlation = {_num(c, 3)}",
        f"max_correlation_between = [{_str(f.names[i]) if c == c else _str('')}, "
        f"{_str(f.names[j]) if c == c else _str('')}]",
        "",
        "[fit]",
        f"rms_position_error = {_num(f.rms, 4)}    # {pu}, over every sample "
        f"{'' if f.start_offsets is not None else 'after the first '}of every log",
        f"max_position_error = {_num(f.max_abs, 4)}    # {pu}",
        f"rms_position_error_initial = {_num(f.rms_initial, 4)}    # {pu}, at the starting point",
        f"residual_std = {_num(f.residual_std, 4)}    # s, {pu}",
        f"residuals = {f.samples}",
        f"start_fitted = {'true' if f.start_offsets is not None else 'false'}",
        f"parameters = {f.parameters}",
        f"iterations = {f.iterations}    # Jacobian evaluations",
        f"function_evaluations = {f.function_evaluations}",
        f"simulations = {f.simulations}",
        f"seconds = {_num(f.seconds, 3)}",
        f"converged = {_str(f.message)}",
        f"at_lower_bound = [{', '.join(_str(s) for s in f.at_bound)}]",
        f"logs = [{', '.join(_str(shown(lg.path)) for lg in logs)}]",    # escaped: TOML holds no raw control
        f"samples_per_log = [{', '.join(str(lg.q.shape[0]) for lg in logs)}]",
    ]
    if f.start_offsets is not None:
        lines.append(f"start_offsets = [{', '.join(_vec(o, 4) for o in f.start_offsets)}]    "
                     f"# {pu}, fitted start - first logged q, per log")
    lines.append("")
    return "\n".join(lines)


def _max_correlation(f: Fit) -> tuple[int, int, float]:
    c = np.abs(np.nan_to_num(f.correlation, nan=0.0))
    np.fill_diagonal(c, 0.0)
    if c.size == 0 or not np.any(c):
        return 0, 0, float("nan")
    i, j = np.unravel_index(np.argmax(c), c.shape)
    return int(i), int(j), float(f.correlation[i, j])


def plot_fit(f: Fit, exp: experiment_mod.Experiment, logs: list[Log], out: Path, what: str = "--plot") -> None:
    """Measured against fitted q for each log (a row) and joint (a column), and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(exp.mech.independent)
    units = _units(exp.mech)
    fig, axes = plt.subplots(len(logs), n + 1, figsize=(4.2 * (n + 1), 2.6 * len(logs) + 0.6), squeeze=False,
                             constrained_layout=True)
    for row, (lg, qf, qi) in enumerate(zip(logs, f.q_fit, f.q_initial)):
        t = lg.t - lg.t[0]
        for j in range(n):
            deg = units[j][0] == "rad"
            k = (180.0 / math.pi) if deg else 1.0
            ax = axes[row, j]
            ax.plot(t, k * lg.q[:, j], ".", color="0.35", markersize=2.0, label="measured")
            ax.plot(t, k * qi[:, j], "--", color="tab:orange", linewidth=1.0, label="initial guess")
            ax.plot(t, k * qf[:, j], "-", color="tab:blue", linewidth=1.3, label="fitted")
            ax.set_ylabel(f"q{j + 1} ({'deg' if deg else 'm'})")
            ax.ticklabel_format(axis="y", useOffset=False)
            ax.set_title(lg.name, fontsize=9)
            ax.grid(True, alpha=0.3)
        ax = axes[row, n]
        for j in range(n):
            k = 1e3
            ax.plot(t, k * (qf[:, j] - lg.q[:, j]), linewidth=1.0, label=f"q{j + 1}")
        ax.set_ylabel(f"fitted − measured (m{units[0][0]})")
        ax.set_title(f"{lg.name}: residual", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[0, 0].legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(f"{exp.mechanism}: friction identified from {len(logs)} step response(s); "
                 f"rms error {f.rms:.3g} {units[0][0]}", fontsize=10)
    png = io.BytesIO()
    try:
        fig.savefig(png, format=image_format(out, what), dpi=110)
    finally:
        plt.close(fig)
    write_file(out, png.getvalue(), what)


def summary(f: Fit, exp: experiment_mod.Experiment, logs: list[Log]) -> str:
    units = _units(exp.mech)
    rows = [f"identify: {exp.mechanism}, {len(logs)} log(s), {f.samples} residuals, {f.parameters} parameters; "
            f"{f.iterations} iterations, {f.simulations} simulations, {f.seconds:.2f} s",
            f"{'joint':<8}{'viscous':>26}{'coulomb':>24}{'static':>24}"]
    for j, c in enumerate(exp.mech.independent):
        cells = [f"{v[j]:.5g} ± {s[j]:.2g}" for v, s in ((f.viscous, f.viscous_std), (f.coulomb, f.coulomb_std),
                                                           (f.static, f.static_std))]
        rows.append(f"{c:<8}{cells[0]:>26}{cells[1]:>24}{cells[2]:>24}    ({units[j][1]}, {units[j][2]})")
    vs = f"v_s = {f.stribeck_velocity:.4g}" + (f" ± {f.stribeck_velocity_std:.2g} (fitted)"
                                                 if f.stribeck_velocity_std is not None else " (fixed)")
    rows.append(f"{vs}, eps = {f.smoothing_velocity:.4g} (fixed)")
    u = units[0][0]
    rows.append(f"rms position error {f.rms:.3g} {u} (max {f.max_abs:.3g} {u}; {f.rms_initial:.3g} {u} at the start)")
    if f.start_offsets is not None:
        rows.append(f"start offsets fitted: largest |fitted start - first logged q| = "
                    f"{np.max(np.abs(f.start_offsets)):.3g} {u}")
    return "\n".join(rows)


# ----------------------------------------------------------------------------------------------- --inertial

@dataclass(frozen=True)
class Torques:
    """One log's fitted samples (`ccgen identify --inertial`): the measured u (preprocessed) and the predictions,
    each (N, n)."""

    t: np.ndarray
    q: np.ndarray               # the preprocessed state the predictions are at
    qd: np.ndarray
    qdd: np.ndarray
    measured: np.ndarray
    identified: np.ndarray      # Y pi_c (+ the friction columns x the written friction): the identified model
    nominal: np.ndarray         # Y pi_nominal: the nominal file's model, without friction


def relative_residuals(tq: Sequence[Torques], which: str = "identified") -> np.ndarray:
    """Per joint, ||u - u_which|| / ||u|| over every log's fitted samples."""
    u = np.concatenate([x.measured for x in tq])
    e = u - np.concatenate([getattr(x, which) for x in tq])
    return np.sqrt(np.sum(e**2, axis=0) / np.maximum(np.sum(u**2, axis=0), 1e-300))


def plot_torques(tq: Sequence[Torques], exp: experiment_mod.Experiment, names: Sequence[str], out: Path,
                 what: str = "--plot") -> None:
    """Measured against predicted u (a row per log, a column per joint, the last the residuals); `names` are
    the logs'. The title gives each joint's relative residual of the identified and the nominal model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    units = _units(exp.mech)
    n = len(units)
    fig, axes = plt.subplots(len(tq), n + 1, figsize=(4.2 * (n + 1), 2.6 * len(tq) + 0.8), squeeze=False,
                             constrained_layout=True)
    for row, (x, name) in enumerate(zip(tq, names)):
        for j in range(n):
            ax = axes[row, j]
            ax.plot(x.t, x.nominal[:, j], "--", color="tab:orange", linewidth=0.9, alpha=0.7, label="nominal")
            ax.plot(x.t, x.measured[:, j], ".", color="0.35", markersize=1.5, label="measured")
            ax.plot(x.t, x.identified[:, j], "-", color="tab:blue", linewidth=1.0, label="identified")
            ax.set_ylabel(f"u{j + 1} ({units[j][2]})")
            ax.set_title(name, fontsize=9)
            ax.grid(True, alpha=0.3)
        ax = axes[row, n]
        for j in range(n):
            ax.plot(x.t, x.measured[:, j] - x.identified[:, j], linewidth=0.8, label=f"u{j + 1}")
        ax.set_ylabel(f"measured − identified ({'/'.join(sorted({x[2] for x in units}))})")
        ax.set_title(f"{name}: residual", fontsize=9)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[0, 0].legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    rel, nom = relative_residuals(tq), relative_residuals(tq, "nominal")
    fig.suptitle(f"{exp.mechanism}: measured vs predicted torque; relative residual per joint "
                 f"{', '.join(f'{r:.2g}' for r in rel)} (nominal {', '.join(f'{r:.2g}' for r in nom)})",
                 fontsize=10)
    png = io.BytesIO()
    try:
        fig.savefig(png, format=image_format(out, what), dpi=110)
    finally:
        plt.close(fig)
    write_file(out, png.getvalue(), what)


def inertial_friction_toml(fr: FrictionEstimate, exp: experiment_mod.Experiment, logs: Sequence[Log],
                           samples: int, relative_rms: float, identified: Path | None) -> str:
    """`--inertial --friction`'s friction file: the friction route's tables ([plant.friction] to paste into an
    experiment, [uncertainty], [fit]), static = coulomb (not identifiable in the linear solve)."""
    units = _units(exp.mech)
    vu = "/".join(sorted({u[1] for u in units}))
    fu = "/".join(sorted({u[2] for u in units}))
    pu = "/".join(sorted({u[0] for u in units}))
    return "\n".join([
        f"# Joint friction of {exp.mechanism} identified by `ccgen identify --inertial --friction` with the",
        f"# inertial parameters{' of ' + _str(shown(identified))[1:-1] if identified is not None else ''}, "
        f"from {len(logs)} log(s), in one weighted",
        "# least squares.",
        "# Model (§5 of the model sheet) with static = coulomb: tau_f = b qdot + f_c tanh(qdot/eps).",
        "# Paste [plant.friction] into an experiment file; the other tables are for the record.",
        "",
        "[plant.friction]",
        f"viscous = {_vec(fr.viscous, 6)}    # {vu}",
        f"coulomb = {_vec(fr.coulomb, 6)}    # {fu}",
        f"static = {_vec(fr.coulomb, 6)}    # {fu}, = coulomb: static friction is not linear in the fit",
        f"stribeck_velocity = {_num(fr.stribeck_velocity, 6)}    # {pu}/s, from the experiment (no effect: static "
        "= coulomb)",
        f"smoothing_velocity = {_num(fr.smoothing_velocity, 6)}    # {pu}/s, fixed, from the experiment",
        "",
        "[uncertainty]",
        "# One standard error of the weighted least squares (the base parameters' and the friction's together).",
        f"viscous_std = {_vec(fr.viscous_std, 3)}",
        f"coulomb_std = {_vec(fr.coulomb_std, 3)}",
        f"static_std = {_vec(fr.coulomb_std, 3)}",
        "",
        "[fit]",
        f"relative_residual = {_num(relative_rms, 4)}    # ||u - u_identified|| / ||u|| over the fitted samples",
        f"samples = {samples}",
        f"clipped_to_zero = [{', '.join(_str(c) for c in fr.clipped)}]    # negative within noise, written as 0",
        f"logs = [{', '.join(_str(shown(lg.path)) for lg in logs)}]",
        "",
    ])


# ----------------------------------------------------------------------------------------------- the file

_HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\"-]+)\s*\]\]?")
_KEY = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*)\s*=")


def _value_end(lines: list[str], i: int, col: int) -> tuple[int, str]:
    """(last line of the value starting at lines[i][col:], the trailing comment on that line, "" if none)."""
    depth, in_str, j = 0, "", i
    while j < len(lines):
        s, k = lines[j], col if j == i else 0
        while k < len(s):
            ch = s[k]
            if in_str:
                if ch == "\\" and in_str == '"':
                    k += 1
                elif ch == in_str:
                    in_str = ""
            elif ch in "\"'":
                in_str = ch
            elif ch in "[{":
                depth += 1
            elif ch in "]}":
                depth -= 1
            elif ch == "#":
                if depth == 0:
                    return j, s[k:].rstrip("\n")
                break
            k += 1
        if depth <= 0:
            return j, ""
        j += 1
    raise SpecError("mechanism file: an array value is not closed")


def _blocks(lines: list[str], table: str) -> list[tuple[int, int, dict[str, tuple[int, int, str]]]]:
    """Each [[table]] block: (first line, end line (exclusive), {key: (first line, last line, comment)})."""
    out: list[tuple[int, int, dict[str, tuple[int, int, str]]]] = []
    cur: dict[str, tuple[int, int, str]] | None = None
    start, i = 0, 0
    while i < len(lines):
        h = _HEADER.match(lines[i])
        if h and lines[i].lstrip().startswith("["):
            if cur is not None:
                out.append((start, i, cur))
            cur = {} if lines[i].strip().replace(" ", "") == f"[[{table}]]" else None
            start = i
            i += 1
            continue
        k = _KEY.match(lines[i])
        if k:
            end, comment = _value_end(lines, i, k.end())
            if cur is not None:
                cur[k.group(2)] = (i, end, comment)
            i = end + 1
            continue
        i += 1
    if cur is not None:
        out.append((start, len(lines), cur))
    return out


def _toml_value(v: object) -> str:
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))       # type: ignore[arg-type]


def identified_toml(text: str, links: Sequence[LinkParams], motor_inertia: dict[str, float],
                    header: Sequence[str] = ()) -> str:
    """The nominal mechanism file's text with each link's mass, com, inertia (and each joint's motor_inertia)
    replaced, everything else (comments included) kept; `rod = true` becomes com and inertia; `header` lines
    are prepended as comments. Checked by reading both files back: only those values differ."""
    import tomllib

    lines = text.splitlines(keepends=True)
    edits: list[tuple[int, int, list[str]]] = []       # replace lines[a:b] by the new lines
    by_link = {lp.name: lp for lp in links}
    for table, wanted in (("link", set(by_link)), ("joint", set(motor_inertia))):
        for _, _, keys in _blocks(lines, table):
            if "name" not in keys:
                continue
            name = tomllib.loads("".join(lines[keys["name"][0]:keys["name"][1] + 1]))["name"]
            if name not in wanted:
                continue
            wanted.discard(name)
            if table == "joint":
                vals: dict[str, object] = {"motor_inertia": motor_inertia[name]}
            else:
                lp = by_link[name]
                vals = {"mass": lp.mass, "com": lp.com, "inertia": lp.inertia}
            _edit_block(lines, keys, vals, edits)
        if wanted:
            raise SpecError(f"mechanism file: no [[{table}]] named {', '.join(sorted(wanted))}")
    for a, b, new in sorted(edits, key=lambda e: (e[0], e[1]), reverse=True):
        if a == b and a > 0 and not lines[a - 1].endswith("\n"):
            lines[a - 1] += "\n"
        lines[a:b] = new
    out = "".join([f"# {h}\n" for h in header] + lines)
    _check_written(tomllib.loads(text), tomllib.loads(out), links, motor_inertia)
    return out


def _edit_block(lines: list[str], keys: dict[str, tuple[int, int, str]], vals: dict[str, object],
                edits: list[tuple[int, int, list[str]]]) -> None:
    """The edits setting `vals` in one block: a key's lines replaced (its comment kept), missing keys added after
    the block's last key, `rod` commented out."""
    added = []
    for key, v in vals.items():
        if key in keys:
            a, b, comment = keys[key]
            m = _KEY.match(lines[a])
            indent = m.group(1) if m else ""
            tail = f"    {comment}" if comment else ""
            edits.append((a, b + 1, [f"{indent}{key} = {_toml_value(v)}{tail}\n"]))
        else:
            added.append(f"{key} = {_toml_value(v)}\n")
    if added:
        last = max(e for _, e, _ in keys.values())
        edits.append((last + 1, last + 1, added))
    if "rod" in keys:
        a, b, _ = keys["rod"]
        edits.append((a, b + 1, ["# rod = true: replaced by the identified com and inertia\n"]))


def _check_written(before: dict[str, object], after: dict[str, object], links: Sequence[LinkParams],
                   motor_inertia: dict[str, float]) -> None:
    """Reading the written file back gives exactly the identified numbers and the nominal's everything else."""
    by = {lp.name: lp for lp in links}
    for key in set(before) | set(after):
        if key in ("link", "joint"):
            continue
        if before.get(key) != after.get(key):
            raise SpecError(f"identified file: [{key}] changed in writing; report this as a bug")
    for table, fields in (("link", ("mass", "com", "inertia", "rod")), ("joint", ("motor_inertia",))):
        old, new = before.get(table, []), after.get(table, [])
        assert isinstance(old, list) and isinstance(new, list)
        if len(old) != len(new):
            raise SpecError(f"identified file: the number of [[{table}]] changed in writing; report this as a bug")
        for o, w in zip(old, new):
            nm = o.get("name")
            if {k: v for k, v in o.items() if k not in fields} != {k: v for k, v in w.items() if k not in fields}:
                raise SpecError(f"identified file: [[{table}]] {nm!r} changed beyond its inertial values")
            if table == "link" and nm in by:
                lp = by[nm]
                exp = {"mass": lp.mass, "com": list(lp.com), "inertia": lp.inertia if isinstance(lp.inertia, float)
                       else [list(r) for r in lp.inertia]}
                if any(w.get(k) != v for k, v in exp.items()) or "rod" in w:
                    raise SpecError(f"identified file: link {nm!r} reads back other values; report this as a bug")
            elif table == "joint" and nm in motor_inertia and w.get("motor_inertia") != motor_inertia[nm]:
                raise SpecError(f"identified file: joint {nm!r} reads back another motor_inertia")
