"""report.py - `ccgen report`: one self-contained HTML page for a hardware-test request (parameters, certificate, figures, numbers)."""
from __future__ import annotations

import base64
import dataclasses
import html
import math
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from codegen.version import __version__
from codegen.spec import experiment as experiment_mod
from codegen.spec.errors import SpecError
from codegen.pipeline import library_for
from codegen.runtime.simulate import Run, simulate

if TYPE_CHECKING:
    from codegen.runtime.ctypes_binding import Library
    from codegen.spec.mechanism import Mechanism
    from codegen.sweep.plot import Results

CSS = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { margin-top: 1.6em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; } td, th { border: 1px solid #ccc; padding: 3px 8px; }
th { background: #f0f0f0; text-align: left; } td.num { text-align: right; font-family: monospace; }
.ok { color: #1a7f37; font-weight: bold; } .bad { color: #b42318; font-weight: bold; }
img { max-width: 100%; border: 1px solid #ddd; margin: 0.5em 0; } .note { color: #555; font-size: 0.9em; }
"""
ANIMATION_FRAMES = 40       # the report's animation: about this many frames (a GIF of about 100 kB)
MAP_STEP_DEG = 3.0          # the report's 3D map: a 3° grid draws the same surfaces as the 1° map in ~10 s, not ~100 s


def _e(x: object) -> str:
    return html.escape(str(x))


def _table(header: list[str], rows: Sequence[Sequence[object]]) -> str:
    head = "".join(f"<th>{_e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(
        f"<td class='num'>{_e(c)}</td>" if isinstance(c, (int, float)) and not isinstance(c, bool) else f"<td>{c}</td>"
        for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _img(data: bytes, alt: str, mime: str = "image/png") -> str:
    return f"<img alt='{_e(alt)}' src='data:{mime};base64,{base64.b64encode(data).decode()}'>"


def _animation(exp: experiment_mod.Experiment, lib: Library, run: Run) -> str:
    """The run as a small GIF (animate.render), about ANIMATION_FRAMES frames played in real time."""
    from codegen.figures import animate
    every = max(1, math.ceil(len(run.t) / ANIMATION_FRAMES))
    fps = min(50.0, max(1.0, exp.rate_hz / every))
    gif = animate.animation_bytes(exp.mech, lib, run.t, run.q, ".gif", every=every, fps=fps, goal=exp.goal,
                                  size_in=(4.8, 3.6), dpi=64, title=f"{exp.mech.name}: {exp.source}")
    return (_img(gif, "Animation: the mechanism along the run", "image/gif")
            + f"<p class='note'>The mechanism along the run (one frame every {every} samples, {fps:.3g} frames/s: "
              "real time; the end effector in magenta, the goal pose in grey; <code>ccgen animate</code>).</p>")


def _verdict(ok: bool | None) -> str:
    if ok is None:
        return "<span class='note'>n/a</span>"
    return "<span class='ok'>yes</span>" if ok else "<span class='bad'>no</span>"


def _vec(v: Sequence[object]) -> str:
    """A vector, or a matrix as its rows, in compact numbers: (0.2, 0, 0)."""
    if v and isinstance(v[0], (tuple, list)):
        return "(" + ", ".join(_vec(r) for r in v if isinstance(r, (tuple, list))) + ")"
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


def ideal_of(exp: experiment_mod.Experiment) -> experiment_mod.Experiment:
    """The same experiment with exact velocity, ideal encoders, no friction and no feed-forward."""
    zero = (0.0,) * len(exp.goal)
    return dataclasses.replace(exp, source=f"{exp.source} (ideal)", velocity="exact", encoder_counts=0,
                               coulomb_feedforward=zero, friction=dataclasses.replace(
                                   exp.friction, viscous=zero, coulomb=zero, static=zero))


def sweep_section(res: Results, x: str, y: str | None, metric: str,
                  status_text: Callable[[int], str] | None = None) -> str:
    """The report's sweep section: a table of the runs' outcome and the heat maps (sweep_plot) over (x, y)."""
    from codegen.sweep import plot as sweep_plot
    s = sweep_plot.summary(res)
    name = Path(res.source).name

    def status(k: str) -> str:
        text = status_text(int(k)) if status_text is not None and k.lstrip("-").isdigit() else ""
        return k + (f" ({text})" if text and k != "0" else "")
    worst = ", ".join(f"{status(k)}: {n}" for k, n in s["worst_status"].items()) or "n/a"
    med = s["median_settle_time_s"]
    rows = [["runs", s["runs"]], ["settled", f"{s['settled']} ({s['fraction_settled']:.1%})"],
            ["median settle time of the settled runs (s)", "none settled" if med is None else f"{med:.4g}"],
            ["worst_status: runs", worst]]
    maps = [(metric, sweep_plot.heat_map(res, x, y, metric))]
    if "certified" in res.columns and res.kinds["certified"] == "bool":
        cert = res.columns["certified"]
        rows.append(["certified (Theorem 2.1 on the plant)", f"{int(cert.sum())} ({cert.mean():.1%})"])
        if metric != "certified":
            maps.append(("certified", sweep_plot.heat_map(res, x, y, "certified")))
    if "beta" in res.columns and res.kinds["beta"] == "number":
        beta = res.columns["beta"]
        fin = beta[beta == beta]
        rows.append(["β over the runs (N m/rad)", f"{fin.min():.5g} to {fin.max():.5g}" if fin.size else "none"])
    parts = ["<h2>Sweep</h2>", f"<p>Results file {_e(name)}: heat maps over {_e(x)}"
             + (f" and {_e(y)}" if y else "") + ", every draw and other swept key aggregated per cell.</p>",
             _table(["quantity", "value"], [[_e(a), b if isinstance(b, int) else _e(b)] for a, b in rows])]
    parts += [_img(png, f"sweep heat map: {m}") for m, png in maps]
    parts.append("<p class='note'>Left: the median of the metric over the cell's runs that have a value (k/n when "
                 "some have none; hatched when none has: for settle_time_s, none settled). Right: the fraction of "
                 "the cell's runs that settled. The results file does not name its experiment: it is reported as "
                 "given, beside this experiment.</p>")
    return "\n".join(parts)


def _map3d(mech: Mechanism, say: Callable[[str], None]) -> list[str]:
    """The 3D singularity map's figure and counts (a three-sphere platform such as the Delta), on a grid of
    MAP_STEP_DEG; SpecError for another spatial mechanism (its search is `ccgen singularities`)."""
    from codegen.certification.maps3d import delta as delta_map
    from codegen.figures import singularity_map3d
    if delta_map.geometry(mech) is None:
        raise SpecError("the report draws the 3D map of a translating platform on three legs (the Delta); "
                        "run `ccgen singularities` for this mechanism's search")
    say(f"mapping the singularities (a {MAP_STEP_DEG:g}-degree grid of the motor angles)")
    result, data = delta_map.analyse(mech, None, None, step_deg=MAP_STEP_DEG)
    c = result["counts"]
    return [_img(singularity_map3d.figure_bytes(result, data), "The singular sets over the motor angles"),
            f"<p>Over [−180°, 180°]³ on a {MAP_STEP_DEG:g}° grid: {c['type2']:,} type-2 points (the fold, which is "
            f"also the no-assembly boundary), {c['type1']:,} type-1 points, {c['gimbal_lock']:,} gimbal-lock points, "
            f"in {result['runtime_s']:.1f} s. <code>ccgen singularities {_e(mech.name)} --output SING.json</code> "
            "writes the 1° map with every point.</p>"]


def build(exp: experiment_mod.Experiment, trials: int = 10, progress: Callable[[str], None] | None = None,
          sweep: tuple[Results, str, str | None, str] | None = None) -> str:
    """The report's HTML text; `sweep` = (sweep_plot.Results, x, y, metric) adds its section."""
    from codegen.figures.plot import figure8
    from codegen.certification import certify
    from codegen.figures import paper as figures
    from codegen.certification import singularities
    say = progress or (lambda s: None)
    mech = exp.mech
    kinds = dict(zip(mech.coordinates, mech.coordinate_kinds))
    if any(kinds[c] != "revolute" for c in mech.independent):
        raise SpecError(f"{mech.source}: the report's figures and settling numbers are in degrees: it supports "
                        "mechanisms whose independent coordinates are all revolute")
    lib = library_for(mech)
    parts = [f"<h1>{_e(mech.name)}: {_e(exp.source)}</h1>",
             f"<p class='note'>ccgen {__version__}. {_e(mech.description)}</p>"]

    links = [[_e(lk.name), lk.mass, lk.length, _vec(lk.com), lk.inertia if isinstance(lk.inertia, float)
              else _vec(lk.inertia)] for lk in mech.links]
    parts += ["<h2>Mechanism</h2>", _table(["link", "mass (kg)", "length (m)", "centre of mass (m, link frame)",
                                            "inertia (kg m²)"], links)]
    joints = [[_e(j.name), j.kind, _e(j.link), _e(j.parent),
               _vec(j.position) if j.parent == "base" or getattr(j, "at", None) is None else _e(getattr(j, "at")),
               _verdict(j.actuated), j.motor_inertia] for j in mech.joints]
    parts.append(_table(["joint", "kind", "link", "parent", "at", "actuated", "motor inertia"], joints))
    if mech.actuators:       # the [[actuator]] tables: transmission, gear and force law
        acts = [[_e(a.name), _e(a.joint or " + ".join(f"{k:g} {c}" for c, k in a.tendon)), a.gear, a.gain,
                 _vec(a.bias), _e(a.ctrlrange or "none"), _e(a.forcerange or "none")] for a in mech.actuators]
        parts.append(_table(["actuator", "joint or tendon", "gear", "gain", "bias", "ctrlrange", "forcerange"], acts))
    coupled = "".join(f" Coupling: {_e(c.joint)} − {c.ref:g} = P({_e(c.of)} − {c.of_ref:g}), polycoef "
                      f"{list(c.polycoef)}." for c in mech.couplings)
    parts.append(f"<p>Loops: {', '.join(f'{_e(lp.a)} = {_e(lp.b)}' for lp in mech.loops)}.{coupled} Gravity "
                 f"{mech.gravity} m/s². Independent coordinates: {', '.join(map(_e, mech.independent))}.</p>")

    ctl: list[list[object]] = [["law", exp.law], ["goal (deg)", ", ".join(f"{math.degrees(g):.4g}" for g in exp.goal)],
           ["start (deg)", ", ".join(f"{math.degrees(g):.4g}" for g in exp.q0)],
           ["K_p (N m/rad)", ", ".join(map(str, exp.kp))], ["K_v (N m s/rad)", ", ".join(map(str, exp.kv))],
           ["rate (Hz)", exp.rate_hz], ["velocity", f"{exp.velocity} (cutoff {exp.filter_cutoff_hz:g} Hz)"],
           ["encoder (counts/rev)", exp.encoder_counts or "ideal"],
           ["Coulomb feed-forward (N m)", ", ".join(map(str, exp.coulomb_feedforward))],
           ["plant step (s)", exp.step_s],
           ["friction b, f_c, f_s", f"{exp.friction.viscous}, {exp.friction.coulomb}, {exp.friction.static}"]]
    parts += ["<h2>Experiment</h2>", _table(["setting", "value"], [[_e(a), _e(b)] for a, b in ctl])]

    say("certifying (Theorem 2.1)")
    try:
        region = certify.DEFAULT_REGIONS.get(mech.name)     # the RPDR's box D; the Delta's box around its runs
        if region is None:
            raise SpecError("no default region for this mechanism")
        rep = certify.certify(exp, region, trials=trials)
        level = rep["level_set"]
        rows = [["region", _e(certify.region_text(rep))], ["(a) σ exists on the region", _verdict(rep["sigma_exists"])],
                ["(a) singularity-free", _verdict(rep["singularity_free"])],
                ["min |det ψ_q'| (sampled / proven lower bound)",
                 f"{rep['min_abs_det']:.5g} / {rep['min_abs_det_lower_bound']:.5g}"],
                ["(b) β, proven upper bound of ‖∂g/∂q‖₂ (N m/rad)", f"{rep['beta_upper']:.5g}"],
                ["β sampled (N m/rad)", f"{rep['beta_sampled']:.5g}"],
                ["(c) k_p,min (N m/rad) > β", f"{rep['kp_min']:g} {_verdict(rep['kp_min'] > rep['beta_upper'])}"],
                ["(d) Lyapunov level set c₂ (J)", _e(level.get("c2"))],
                ["(d) simulated runs converged", _e(f"{level.get('converged')}/{level.get('trials')}")],
                ["certified (a, b, c)", _verdict(rep["certified"])]]
        parts += ["<h2>Certification (Theorem 2.1)</h2>", _table(["check", "result"], rows)]
        if rep["reasons"]:
            parts.append("<ul>" + "".join(f"<li>{_e(r)}</li>" for r in rep["reasons"]) + "</ul>")
        parts.append(f"<p class='note'>{_e(rep['method'])}</p>")
    except SpecError as exc:
        parts += ["<h2>Certification (Theorem 2.1)</h2>", f"<p class='note'>Not run: {_e(exc)}.</p>"]

    say("simulating")
    ideal = ideal_of(exp)
    runs = {f"{exp.source}": simulate(exp, lib), f"{ideal.source}": simulate(ideal, lib)}
    with tempfile.TemporaryDirectory(prefix="ccgen-report-") as tmp:
        t = Path(tmp)
        parts.append("<h2>Figures</h2>")
        try:
            if mech.dimension == 3:
                parts += _map3d(mech, say)
            else:
                result, grid = singularities.analyse(mech)
                with open(t / "f6.png", "wb") as f:
                    singularities.figure6(result, grid, f)
                parts.append(_img((t / "f6.png").read_bytes(), "Figure 6: singular configurations"))
                pts = ", ".join(f"({a:.3f}°, {b:.3f}°)" for a, b in result["type2_points"])
                parts.append(f"<p>Type-2 singularities: {_e(pts)}</p>")
        except SpecError as exc:
            parts.append(f"<p class='note'>No singularity map: {_e(exc)}</p>")
        if len(exp.goal) == 2:
            figures.figure7(runs, exp, t / "f7.png")
            parts.append(_img((t / "f7.png").read_bytes(), "Figure 7: path in joint space"))
        figure8({k: figures.run_columns(r) for k, r in runs.items()}, t / "f8.png",
                tuple(math.degrees(g) for g in exp.goal), "Figure 8: the experiment (solid) against its ideal loop "
                "(dashed)", styles=("-", "--"))
        parts.append(_img((t / "f8.png").read_bytes(), "Figure 8: time responses"))
    say("animating")
    try:
        parts.append(_animation(exp, lib, runs[exp.source]))
    except SpecError as exc:        # σ failed at every drawn sample, or at the goal: say so, draw nothing
        parts.append(f"<p class='note'>No animation: {_e(exc)}</p>")

    parts.append("<h2>Numbers</h2>")
    ms = {k: figures.metrics(r, exp) for k, r in runs.items()}
    n = len(exp.goal)
    rows = [["settling to within 2° (s)", "about 0.4"] + [m["settling_time_2deg_s"] for m in ms.values()],
            ["settling to within 1° (s)", "about 0.4"] + [m["settling_time_1deg_s"] for m in ms.values()]]
    for i in range(n):
        rows.append([f"overshoot q{i + 1} (deg)", "–"] + [round(m["overshoot_deg"][i], 3) for m in ms.values()])
    for i in range(n):
        rows.append([f"peak torque u{i + 1} (N m)", "–"] + [round(m["peak_torque_Nm"][i], 4) for m in ms.values()])
    for i in range(n):
        rows.append([f"final error q{i + 1} (deg)", "–"] + [round(m["final_error_deg"][i], 4) for m in ms.values()])
    parts.append(_table(["quantity", "paper"] + list(ms), rows))
    parts.append("<p class='note'>The paper's figure is for the RPDR's experiment (Gunawardana &amp; Ghorbel 1997, "
                 "§4.2).</p>")
    if sweep is not None:
        say("drawing the sweep")
        parts.append(sweep_section(*sweep, status_text=sys.modules[type(lib).__module__].status_text))
    body = "\n".join(parts)
    return (f"<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'><title>{_e(mech.name)} report</title>"
            f"<style>{CSS}</style></head><body>\n{body}\n</body></html>\n")
