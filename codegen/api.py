"""api.py - the documented Python API: load a mechanism, build its model, evaluate it, run and analyse experiments.

    import codegen as cg
    mech = cg.load_mechanism("rpdr")          # a built-in name or a path to a TOML file
    model = cg.build(mech)                    # derive (cached), generate, compile
    out = model.eval(q, qdot)                 # dict of arrays: qp, D, Cqdot, g, status
    qddot, status = model.forward_dynamics(q, qdot, u)
    u, status = model.inverse_dynamics(q, qdot, qddot)   # u = D q̈ + C q̇ + g
    exp = cg.load_experiment("experiments/paper.toml")
    run = cg.simulate(exp)                    # cg.Run: .t .q .qdot .u .status; .to_csv(path)

The analyses, each the library function its `ccgen` command calls (the same numbers):

    report = cg.certify(exp)                  # Theorem 2.1 over a region: `ccgen certify --json`'s object
    sing = cg.singularities(mech)             # the singularity map: `ccgen singularities`'s JSON object
    summary = cg.run_sweep("sweep.toml", "results.parquet")    # `ccgen sweep`
    cg.export_mjcf(mech, "model.xml")         # `ccgen export`: the MJCF model, written atomically
    fit = cg.identify_friction(exp, ["step1.csv", "step2.csv"])  # `ccgen identify`'s fitted friction
    res = cg.identify_inertial(exp, ["run.csv"], output="identified.toml")   # `ccgen identify --inertial`
    exc = cg.excite(exp, output="traj.csv", region=(-30, 30, 120, 180))      # `ccgen excite`

Nothing here imports SymPy or CasADi: they are loaded only when a model's
generated code is missing or stale and has to be derived again.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from codegen.pipeline import library_for
from codegen.runtime import simulate as runs
from codegen.runtime.ctypes_binding import Library
from codegen.runtime.simulate import Run
from codegen.spec import experiment as experiment_mod
from codegen.spec import mechanism as mechanism_mod
from codegen.spec.errors import SpecError
from codegen.spec.experiment import Experiment
from codegen.spec.mechanism import AssemblyMode, Mechanism, Options, Real

if TYPE_CHECKING:     # the analyses' types: their modules are imported on first use
    from codegen.files.destinations import JsonObject
    from codegen.identification.excitation import ExciteResult
    from codegen.identification.fit import Fit
    from codegen.identification.inertial import InertialResult
    from codegen.identification.logs import Log
    from codegen.spec.sweep import Sweep
    from codegen.sweep.engine import Summary

__all__ = ["Experiment", "Mechanism", "Model", "Options", "Run", "build", "certify", "excite", "export_mjcf",
           "identify_friction", "identify_inertial", "load_experiment", "load_mechanism", "run_sweep", "simulate",
           "singularities"]


def load_mechanism(spec: str | Path) -> Mechanism:
    """A validated mechanism: a built-in name ("rpdr", "fourbar", "slidercrank", "rrr3", "delta",
    "stewart": `codegen.spec.mechanism.builtin_names()`) or a TOML file's path.

    Raises SpecError, naming the file and key, for anything malformed.
    """
    return mechanism_mod.load(str(spec))


def load_experiment(spec: str | Path) -> Experiment:
    """A validated experiment: a TOML file's path, or the name of a shipped one ("paper",
    "paper_ideal", "delta", "stewart": the files of the package's `experiments`)."""
    return experiment_mod.load(spec)


class Model:
    """A mechanism's compiled reduced model, evaluated on rows of numpy arrays.

    Every method takes (N, n) arrays of the build's real type (float64, or
    float32 for a `real="float"` build; a single row may be given as a 1-D
    array) and returns arrays with one row per input row, plus a status per
    row: 0 is success, and any other code (see `status_text`) comes with zero
    outputs for that row, never a plausible wrong value.

    A Model pickles (for multiprocessing, say) as its mechanism (the whole
    validated description), its options and its workdir, not as the loaded
    library: unpickling calls `build(mech, real=, assembly=, workdir=)`, which
    loads the content-addressed library already built there, so the same
    machine gets the very same compiled code and bit-identical results. On the
    other side there must be the same ccgen version and the workdir (an absolute
    path); whatever is missing or stale there is generated and compiled first,
    which needs a C compiler (and SymPy and CasADi for a user's mechanism whose
    generated code is missing). A workdir that does not exist is a SpecError.
    """

    def __init__(self, mech: Mechanism, options: Options, library: Library,
                 workdir: Path | str | None = None) -> None:
        self.mechanism = mech
        self.options = options
        self.library = library          # the generated binding's Library (controllers, plant, batches)
        self.n: int = len(mech.independent)
        self.n_full: int = len(mech.coordinates)
        # where it was built: <workdir>/build (and <workdir>/generated for a user's mechanism)
        self.workdir: Path = Path(workdir if workdir is not None else Path.cwd()).resolve()

    def __reduce__(self) -> tuple[Callable[[Mechanism, Options, str], Model],
                                  tuple[Mechanism, Options, str]]:
        """Pickle as (mechanism, options, workdir); unpickling rebuilds or reloads the library (see the class)."""
        return (_rebuilt, (self.mechanism, self.options, str(self.workdir)))

    def __repr__(self) -> str:
        return (f"Model({self.mechanism.name!r}, n={self.n}, n_full={self.n_full}, "
                f"real={self.options.real!r}, assembly={self.options.assembly!r})")

    def eval(self, q: ArrayLike, qdot: ArrayLike) -> dict[str, np.ndarray]:
        """The reduced model at rows of (q, q̇): {"qp": (N, n_full), "D": (N, n, n), "Cqdot": (N, n),
        "g": (N, n), "status": (N,)}; q in rad (m for prismatic joints), q̇ in rad/s."""
        return self.library.model(q, qdot)

    def forward_dynamics(self, q: ArrayLike, qdot: ArrayLike, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """q̈ (N, n) solving D q̈ = u − C q̇ − g at rows of (q, q̇, u), and the status (N,)."""
        return self.library.forward_dynamics(q, qdot, u)

    def inverse_dynamics(self, q: ArrayLike, qdot: ArrayLike, qddot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """u = D q̈ + C q̇ + g (N, n) at rows of (q, q̇, q̈): the torques (N m; N for a prismatic coordinate)
        that give q̈, and the status (N,)."""
        return self.library.inverse_dynamics(q, qdot, qddot)

    def passive(self, q: ArrayLike, qdot: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The joints' spring and damper force in q (N, n) at rows of (q, q̇), MuJoCo's sign
        (D q̈ + C q̇ + g = u + passive), and the status (N,); zeros for a mechanism with no spring or damper."""
        from codegen.runtime.binding import passive_force
        return passive_force(self.library, q, qdot)

    def sigma(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The full configuration q' = σ(q) (N, n_full) on the generated assembly branch, and the status."""
        return self.library.sigma(q)

    def outputs(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The world poses of the file's `outputs` at σ(q): (N, len(output_columns)) and the status (N,).

        Columns `output_columns`: a point's <name>_x, <name>_y (m, world frame, "." written "_"); a
        link's origin (its joint point) and its rotation matrix <name>_R11 .. <name>_R33, row-major.
        The status is σ's, with zero rows where it is non-zero. ValueError if the file lists no outputs.
        """
        return self.library.outputs(q)

    @property
    def output_columns(self) -> tuple[str, ...]:
        """The names of the columns of `outputs` (empty when the file lists none)."""
        return self.mechanism.output_columns

    def status_text(self, code: int) -> str:
        """What a status code means."""
        return self.library.status_text(code)


def build(mech: Mechanism, *, real: Real = "double", assembly: AssemblyMode = "default", workdir: Path | str = Path("."),
          progress: Callable[[str], None] | None = None) -> Model:
    """Derive (cached), generate and compile `mech`'s model, and load it; each step only when needed.

    real is the C real type ("double", or "float" for single-precision FPUs);
    assembly the branch of σ ("default" or "mirror"). A user's mechanism is
    generated into <workdir>/generated; every library is built in <workdir>/build.
    The generated code is reused exactly when its manifest records this
    mechanism, these options and this ccgen version. `progress`, if given, is
    told each slow step.
    """
    options = Options(assembly=assembly, real=real)      # checks both, as a SpecError naming the key
    lib = library_for(mech, progress=progress, options=options, workdir=Path(workdir))
    return Model(mech, options, lib, workdir)


def _rebuilt(mech: Mechanism, options: Options, workdir: str) -> Model:
    """A pickled Model on this side: its library loaded (built first only if missing or stale) in `workdir`."""
    if not Path(workdir).is_dir():
        raise SpecError(f"unpickling a Model of {mech.name!r}: its workdir {workdir} does not exist here; the "
                        f"model is rebuilt from its mechanism into <workdir>/build")
    return build(mech, real=options.real, assembly=options.assembly, workdir=workdir)


def simulate(exp: Experiment, model: Model | None = None, *, workdir: Path | str = Path("."),
             plant: Mapping[str, object] | None = None) -> Run:
    """The experiment's closed-loop run (controller against plant, in C), held in memory.

    `model` defaults to the experiment's mechanism built with default options.
    `plant`: the plant's run-time parameters, as a sweep file's plant keys
    ({"payload.mass": 0.2, "scale.mass": 1.1, "link.link1.com": 0.15, ...};
    codegen/spec/plant_params.py): the plant differs from the controller's model,
    which stays nominal. Raises SpecError if the start or goal is not a valid
    configuration, or a plant value is refused.
    """
    model = model or build(exp.mech, workdir=workdir)
    return runs.simulate(exp, model.library, plant=plant)


# ---- the analyses ----------------------------------------------------------------
# Each is the library function its `ccgen` command calls, imported on first use (the certification needs
# SymPy and CasADi; the rest of the API does not).

def certify(exp: Experiment, region: Sequence[float] | None = None, *, trials: int = 20, seed: int = 1,
            progress: Callable[[str], None] | None = None) -> JsonObject:
    """The paper's Theorem 2.1 checked for `exp` over `region`: the report `ccgen certify --json` prints.

    region is (q1min, q1max, q2min, q2max, ...) in degrees (m for a prismatic
    coordinate); by default the paper's box D for the RPDR, a box around the
    start and goal for the Delta (SpecError for another mechanism). A planar
    mechanism with a closed-form σ, and the Delta's class (a translating platform
    on three legs, σ in closed form), are proved by interval arithmetic; otherwise the
    conditions are checked on a grid (route "sampled": `certified` stays false).
    `trials` closed-loop runs start at random in the level set (random `seed`);
    `progress`, if given, is told each step. report["certified"] says whether it
    holds, report["reasons"] why not; codegen.certification.certify.json_report(report)
    is the CLI's JSON text (a non-finite number as null beside its reason).
    """
    from codegen.certification import certify as certification

    region_deg = certification.default_region(exp.mech.name) if region is None else tuple(map(float, region))
    return certification.certify(exp, region_deg, trials=trials, seed=seed, progress=progress)


def singularities(mech: Mechanism, *, plot: Path | str | None = None, region: Sequence[float] | None = None,
                  step_deg: float | None = None, progress: Callable[[str], None] | None = None) -> JsonObject:
    """The singularity map: the object `ccgen singularities --output` writes.

    A 2-DOF planar mechanism whose loop is a revolute dyad (the paper's Figure 6):
    keys type1_curves, type2_curves (polylines, degrees), type2_points,
    no_assembly_boundary, counts, residuals, runtime_s, ... (see
    codegen/certification/singularities.py). A translating platform on three legs
    (the Delta, codegen/certification/maps3d/delta.py): type2, type1 and
    gimbal_lock point sets (degrees) over `region` (min,max per motor angle,
    degrees; default [-180, 180]^3) on a grid of `step_deg` (default 1), with
    units, counts, residuals and method.
    Another spatial mechanism is searched along rays and slices
    (codegen/certification/maps3d/search.py): `region` bounds the search
    (Stewart: leg lengths, m; otherwise q, deg or m). `plot`, if given, is an
    image file (.png, .svg, .pdf) the map is drawn into; `progress` is told of
    the slow steps. SpecError for a mechanism the map does not cover, or a
    malformed region.
    """
    import time

    from codegen.certification import singularities as singular
    from codegen.files import destinations

    t0 = time.perf_counter()
    fmt = "png"
    if plot is not None:
        destinations.check_output([("plot", plot)], mech.inputs)
        fmt = destinations.image_format(plot, "plot")
    if mech.dimension == 3:
        result, figure = _spatial_singularities(mech, region, step_deg, progress)
        result["runtime_s"] = round(time.perf_counter() - t0, 3)
        if plot is not None:
            destinations.write_file(Path(plot), figure(result, fmt), "plot")
        return result
    if region is not None or step_deg is not None:
        raise SpecError(f"{mech.source}: --{'region' if region is not None else 'step'} applies to the map of a "
                        "spatial mechanism; the planar map covers the whole joint range on its own grid")
    result, grid = singular.analyse(mech)
    result["runtime_s"] = round(time.perf_counter() - t0, 3)
    if plot is not None:
        destinations.write_file(Path(plot), singular.figure6_bytes(result, grid, fmt), "plot")
    return result


def _spatial_singularities(mech: Mechanism, region: Sequence[float] | None, step_deg: float | None,
                           progress: Callable[[str], None] | None) -> tuple[JsonObject, Callable[[JsonObject, str], bytes]]:
    """The 3D map's route: the three-sphere map where it applies, else the search along rays and slices."""
    from codegen.certification.maps3d import delta as delta_map
    from codegen.certification.maps3d import search

    reg = None if region is None else tuple(float(x) for x in region)
    geom = delta_map.geometry(mech)
    if geom is not None:
        from codegen.figures import singularity_map3d
        result, data = delta_map.analyse(mech, reg, progress, geom, delta_map.GRID_STEP_DEG if step_deg is None
                                         else step_deg)
        return result, lambda r, fmt: singularity_map3d.figure_bytes(r, data, fmt)
    if step_deg is not None:
        raise SpecError(f"{mech.source}: --step applies to the grid of a three-sphere platform's map (the Delta); "
                        "this mechanism is searched along rays and slices")
    result, data = search.analyse(mech, region=reg, progress=progress)
    return result, lambda r, fmt: search.figure_bytes(r, data, fmt)


def run_sweep(sweep: Sweep | Path | str, output: Path | str, *, workers: int | None = None,
              scheduler: str | None = None, chunk_size: int | None = None,
              keep_trajectories: Path | str | None = None, certify: bool = False,
              progress: Callable[[str], None] | None = None) -> Summary:
    """Run a sweep (a sweep file's path, or a loaded codegen.spec.sweep.Sweep) into `output`, as `ccgen sweep`.

    The rows, one per run, go to `output` (Parquet; CSV for a .csv name); a
    killed sweep resumes from the chunks kept beside it. `workers` local Dask
    processes (1: in this process), or an existing cluster's `scheduler`;
    `chunk_size` runs per task; `keep_trajectories` a folder for each run's CSV;
    `certify` adds the columns beta and certified. No progress bar; `progress`,
    if given, is told of generation and resuming. Returns the engine's Summary
    (n_runs, resumed, seconds, settled, flagged, engine, rate). Every bad input is
    a SpecError before any run.
    """
    from codegen.spec.sweep import Sweep
    from codegen.sweep import engine

    if isinstance(sweep, Sweep):
        if sweep.path is None:
            raise SpecError(f"{sweep.source}: a sweep without its file's path cannot be run (load it from a file)")
        sweep = sweep.path
    extras = (lambda s, lib: [engine.Certify()]) if certify else None
    return engine.run_sweep(sweep, output, workers=workers, scheduler=scheduler, chunk_size=chunk_size,
                            keep=keep_trajectories, extras=extras, quiet=True, say=progress or (lambda s: None))


def export_mjcf(mech: Mechanism, path: Path | str, *, workdir: Path | str = Path(".")) -> Path:
    """Write `mech` as a MuJoCo MJCF model to `path` (atomically), the bytes `ccgen export` writes; the path.

    One body per link, hinge and slide joints, a connect equality per loop, a
    motor per actuated coordinate and a keyframe "reference" (σ by the generated
    model, built in <workdir>/build when needed); docs/mjcf.md has the mapping.
    SpecError if MuJoCo refuses the model or `path` is one of the mechanism's files.
    """
    from codegen.files import destinations
    from codegen.mjcf import exporter

    destinations.check_output([("path", path)], mech.inputs)
    exporter.export(mech, path, workdir=workdir)
    return Path(path)


def identify_friction(exp: Experiment, logs: Sequence[Log | Path | str], *,
                      guess: tuple[float, float, float] | None = None, fit_stribeck: bool = False,
                      fit_start: bool = False, max_nfev: int | None = None,
                      model: Model | None = None, output: Path | str | None = None,
                      progress: Callable[[str], None] | None = None) -> Fit:
    """The plant's joint friction fitted to step-response logs, as `ccgen identify`: the Fit.

    logs are CSV paths (columns t, q1..qn, u1..un at the experiment's control
    period, starting at rest) or codegen.identification.logs.Log objects. guess is the
    initial (viscous, Coulomb, static) friction of every joint (default: the
    experiment's); fit_stribeck also fits v_s, fit_start each log's start (for
    quantized encoders); max_nfev bounds the fit's evaluations. `model` defaults
    to the experiment's mechanism built with default options. The Fit has
    viscous, coulomb, static (per joint) with their *_std, rms and the fit's
    statistics; `output`, if given, gets the TOML `ccgen identify --output` writes.
    """
    from codegen.files import destinations
    from codegen.identification import identify

    if output is not None:        # checked before the fit: no log, and not the experiment, is overwritten
        given = [("log", p.path if isinstance(p, identify.Log) else Path(p)) for p in logs]
        destinations.check_output([("output", output)], [*exp.inputs, *given])
    logs = [p if isinstance(p, identify.Log) else identify.read_logs(exp, [p])[0] for p in logs]
    fit = identify.identify(exp, logs, guess, fit_stribeck=fit_stribeck, fit_start=fit_start, max_nfev=max_nfev,
                            lib=model.library if model is not None else None, progress=progress)
    if output is not None:
        destinations.write_file(Path(output), identify.friction_toml(fit, exp, logs), "output")
    return fit


def identify_inertial(exp: Experiment, logs: Sequence[Log | Path | str], *, output: Path | str | None = None,
                      cutoff_hz: float | None = None, zoh: bool = True, samples: int = 300, friction: bool = False,
                      friction_output: Path | str | None = None, plot: Path | str | None = None,
                      model: Model | None = None, progress: Callable[[str], None] | None = None) -> InertialResult:
    """The mechanism's inertial parameters identified from logs of a run, as `ccgen identify --inertial`.

    logs are CSV paths in `ccgen simulate`'s layout (t, q1..qn[, qd1..qdn], u1..un[, status]; SI units: s,
    rad or m, N m or N) at the experiment's control period, read and checked by
    identification.inertial.read_inertial_log, or Log objects. cutoff_hz is the
    zero-phase low-pass's cutoff (Hz; default automatic, 3x the logs' content
    edge); zoh aligns u for the zero-order hold (u_k held over [t_k, t_k + T));
    samples is the number of random states the base parameters are found from.
    friction: each joint's viscous and Coulomb friction in the same solve
    (.friction: viscous N m s/rad, coulomb N m, their standard errors), written
    to friction_output (the friction route's TOML) if given; plot: the figure of
    measured against predicted torque.
    `model` defaults to the experiment's mechanism built with default options.
    The InertialResult has the base fit (.fit: beta, std, condition, relative_rms),
    the physically consistent parameters (.consistent), the base parameters in
    words (.base_text) and the identified mechanism file's text (.text);
    `output`, if given, gets that text (checked first: never one of the inputs,
    the experiment, its mechanism or a log). SpecError: a bad log, a log of
    another mechanism, an unexciting log, a refused output.
    """
    from codegen.files import destinations
    from codegen.identification import inertial
    from codegen.identification.logs import Log as LogType

    if isinstance(logs, (str, Path)):
        raise SpecError(f"identify_inertial: logs is a sequence of paths or Logs, got the single path {logs!r}")
    given = [(f"log {i + 1}", p.path if isinstance(p, LogType) else Path(p)) for i, p in enumerate(logs)]
    if friction_output is not None and not friction:
        raise SpecError("identify_inertial: friction_output needs friction=True")
    outs = [(name, Path(v)) for name, v in (("output", output), ("friction_output", friction_output), ("plot", plot))
            if v is not None]
    if outs:                      # checked before the fit: no log, and not the experiment, is overwritten
        destinations.check_output(outs, [*exp.inputs, *given])
    if plot is not None:
        destinations.image_format(Path(plot), "plot")
    read = [p if isinstance(p, LogType) else inertial.read_inertial_log(exp, Path(p)) for p in logs]
    if not read:
        raise SpecError("identify_inertial: no logs given")
    lib = model.library if model is not None else library_for(exp.mech, progress=progress)
    res = inertial.identify_inertial(exp, read, lib=lib, cutoff_hz=cutoff_hz, zoh=zoh, samples=samples,
                                     friction=friction, progress=progress)
    if output is not None:
        destinations.write_file(Path(output), res.text, "output")
    if friction_output is not None and res.friction is not None:
        from codegen.identification.report import inertial_friction_toml
        destinations.write_file(Path(friction_output), inertial_friction_toml(
            res.friction, exp, read, res.fit.samples, res.consistent_relative_rms,
            Path(output) if output is not None else None), "friction_output")
    if plot is not None:
        inertial.plot(res, exp, read, Path(plot), "plot")
    return res


def excite(exp: Experiment, *, output: Path | str | None = None, duration: float = 10.0, harmonics: int = 5,
           region: Sequence[float] | None = None, qd_max: Sequence[float] | float | None = None,
           torque_max: Sequence[float] | float | None = None, samples: int = 200, maxiter: int = 200,
           rate: float | None = None, model: Model | None = None,
           progress: Callable[[str], None] | None = None) -> ExciteResult:
    """A periodic excitation trajectory for inertial identification, as `ccgen excite`: the ExciteResult.

    A finite Fourier series per joint (Swevers et al.) of `harmonics` harmonics
    over one period of `duration` s, minimising the base regressor's condition
    number inside `region` (q1min, q1max, q2min, q2max, ... in degrees, m for a
    prismatic coordinate; default the certify region, SpecError for a mechanism
    that has none), under velocity limits qd_max (rad/s, m/s; one or one per
    joint; default 2x the plain multi-sine's peak), torque limits torque_max
    (N m, N; default the experiment's finite torque_limit, else 2x the plain
    multi-sine's peak) and |det ψ_q'| above the experiment's safety_det_min
    (else the mechanism's singular_det_tol). `samples` points per period are
    checked (re-checked on a grid 10x finer), `maxiter` optimizer iterations.
    The result has .design (.condition, .baseline_condition, .improved), the
    trajectory .t .q .qd .qdd sampled at `rate` Hz (default the experiment's),
    the limits used and .csv(); `output`, if given, gets that CSV
    (t,q1..qn,qd1..qdn,qdd1..qddn), never over one of the experiment's inputs.
    """
    from codegen.certification.certify import default_region, region_si
    from codegen.files import destinations
    from codegen.identification import excitation, library

    mech = exp.mech
    n = len(mech.independent)
    if output is not None:
        destinations.check_output([("output", output)], exp.inputs)
    try:
        region_deg = default_region(mech.name) if region is None else tuple(float(x) for x in region)
    except (TypeError, ValueError):
        raise SpecError(f"region: expected numbers (min, max per coordinate, degrees), got {region!r}") from None
    if len(region_deg) != 2 * n:
        raise SpecError(f"region: expected {2 * n} numbers (min, max per coordinate), got {len(region_deg)}")
    lib = model.library if model is not None else library_for(mech, progress=progress)
    res = library.excite(exp, region_si(mech, region_deg), lib=lib, duration=duration, harmonics=harmonics,
                         qd_max=qd_max, torque_max=torque_max, samples=samples, maxiter=maxiter, rate=rate,
                         progress=progress)
    if output is not None:
        excitation.write_trajectory(Path(output), res.t, res.q, res.qd, res.qdd)
    return res
