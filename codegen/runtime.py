"""runtime.py - loads a mechanism's compiled binding; model evaluation and closed-loop runs on numpy arrays."""
from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from .build import shared_library
from .errors import BuildError, SpecError
from .experiment import Experiment
from .locks import folder_lock
from .mechanism import Mechanism, Options, build_digest, is_builtin

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"
BUILD = ROOT / "build"
CHUNK_ROWS = 65536   # samples per C call of a run taken in chunks (a 2-DOF chunk's log is 3.7 MB)


def binding_module(name: str, generated: Path = GENERATED) -> ModuleType:
    """Import generated/<name>/<name>_binding.py, keyed by its content (a changed file is a new module)."""
    path = generated / name / f"{name}_binding.py"
    try:
        text = path.read_bytes()
    except FileNotFoundError:
        raise SpecError(f"no generated code for mechanism {name!r} in {generated} (run `ccgen generate`)") from None
    key = f"_ccgen_binding_{name}_{hashlib.sha256(text).hexdigest()[:16]}"
    if key in sys.modules:
        return sys.modules[key]
    module = ModuleType(key)
    module.__file__ = str(path)
    sys.modules[key] = module
    try:
        exec(compile(text, str(path), "exec"), module.__dict__)
    except BaseException:
        del sys.modules[key]
        raise
    return module


def library(name: str, generated: Path = GENERATED, build: Path = BUILD, expect: str | None = None) -> Any:
    """The compiled library of mechanism `name`, built first if missing or stale.

    `expect`, when given, is the build digest the caller asked for; the binding and
    the loaded library must both carry it, or this refuses.
    """
    module = binding_module(name, generated)
    if expect is not None and module.MECHANISM_DIGEST != expect:
        raise BuildError(f"{generated / name} holds another generation of {name!r} "
                         f"(digest {module.MECHANISM_DIGEST}, expected {expect})")
    try:
        return module.Library(shared_library(generated / name, build, name))
    except ImportError as exc:      # the library's digest is not the binding's
        raise BuildError(str(exc)) from None


def roots(mech: Mechanism) -> tuple[Path, Path]:
    """Where a mechanism's generated code and build live: the project's for built-ins, ./ for a user's file."""
    if is_builtin(mech):
        return GENERATED, BUILD
    return Path.cwd() / "generated", Path.cwd() / "build"


def current(mech: Mechanism, options: Options, generated: Path) -> bool:
    """Whether generated/<m> was generated from exactly this mechanism, these options and this ccgen."""
    path = generated / mech.name / f"{mech.name}_binding.py"
    try:
        text = path.read_text(encoding="utf-8")
    except (FileNotFoundError, UnicodeDecodeError):
        return False
    return f'MECHANISM_DIGEST = "{build_digest(mech, options)}"' in text


def ensure_generated(mech: Mechanism, options: Options = Options(), generated: Path | None = None,
                     progress: Callable[[str], None] | None = None) -> Path:
    """The generated tree of (mech, options), (re)generated first if missing or stale; returns its root.

    The project's committed generated/ is never rewritten: a built-in asked for with
    other options is generated into build/variants/<digest>/ instead. Call with the
    root's lock held when other processes may generate the same name there.
    """
    want = build_digest(mech, options)
    if generated is None:
        generated, build = roots(mech)
        if generated == GENERATED and not current(mech, options, generated):
            if options == Options():
                raise SpecError(f"generated/{mech.name} is missing or stale; run `make generate`")
            generated = build / "variants" / want
    if not current(mech, options, generated):
        from .generate import generate
        if progress:
            progress(f"generating {generated / mech.name} from {mech.source} "
                     f"(assembly {options.assembly}, {options.real})")
        generate(mech, options, generated, progress)
    return generated


def library_for(mech: Mechanism, generated: Path | None = None, build: Path | None = None,
                progress: Callable[[str], None] | None = None, options: Options = Options()) -> Any:
    """The compiled library of (mech, options); generated first if missing or stale, and checked after loading.

    Concurrent callers (threads or processes) that share a build folder queue on its
    lock, so two same-named mechanisms never generate or build over each other; the
    binding and the library must carry the requested digest, or this refuses.
    """
    build = build or roots(mech)[1]
    with folder_lock(build):
        root = ensure_generated(mech, options, generated, progress)
        return library(mech.name, root, build, expect=build_digest(mech, options))


def configs(exp: Experiment, lib: Any) -> tuple[Any, Any]:
    """The C controller and plant configurations of an experiment."""
    m = sys.modules[type(lib).__module__]
    arr = lambda xs: (m._D * m.N)(*xs)  # noqa: E731 - a fixed-size C array from a tuple
    c = m.ControllerConfig(
        law=m.LAWS[exp.law], velocity=m.VELOCITY_MODES[exp.velocity], rate_hz=exp.rate_hz,
        filter_cutoff_hz=exp.filter_cutoff_hz, encoder_counts=exp.encoder_counts, goal=arr(exp.goal),
        kp=arr(exp.kp), kv=arr(exp.kv), coulomb_feedforward=arr(exp.coulomb_feedforward),
        torque_limit=arr(exp.torque_limit),
        region_min=arr([lo for lo, _ in exp.safety.region]), region_max=arr([hi for _, hi in exp.safety.region]),
        region_hysteresis=exp.safety.region_hysteresis, safety_det_min=exp.safety.det_min,
        det_hysteresis=exp.safety.det_hysteresis, safe_action=m.SAFE_ACTIONS[exp.safety.action],
        max_jitter_s=exp.safety.max_jitter_s, watchdog_limit=exp.safety.watchdog_limit)
    f = exp.friction
    p = m.PlantConfig(
        period_s=exp.period_s, step_s=exp.step_s, viscous=arr(f.viscous), coulomb=arr(f.coulomb),
        static_friction=arr(f.static), stribeck_velocity=f.stribeck_velocity,
        smoothing_velocity=f.smoothing_velocity)
    return c, p


@dataclass(frozen=True)
class Run:
    """A closed-loop run: t (s), q (rad), qdot (rad/s), u (N m), status per sample, and the run's status."""

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    u: np.ndarray
    status: np.ndarray
    run_status: int
    n_expected: int


def check(exp: Experiment, lib: Any) -> None:
    """Refuse an experiment whose start or goal the model cannot evaluate (outside the workspace, singular)."""
    m = sys.modules[type(lib).__module__]
    for key, q in (("[initial].q_deg", exp.q0), ("[controller].goal_deg", exp.goal)):
        _, status = lib.sigma(list(q))
        if status[0]:
            deg = ", ".join(f"{np.degrees(x):.6g}" for x in q)
            raise SpecError(f"{exp.source}: {key}: the mechanism cannot be at ({deg}) deg: "
                            f"{m.status_text(status[0])}")


def start(exp: Experiment, lib: Any | None = None) -> Any:
    """The experiment's run, initialised in C, to be taken in chunks (`chunks`); nothing is computed yet.

    SpecError if its start or goal is not a valid configuration, or C rejects the configuration.
    """
    lib = lib or library_for(exp.mech)
    check(exp, lib)
    c, p = configs(exp, lib)
    try:
        return lib.simulation(c, p, exp.q0, exp.qdot0, exp.n_samples)
    except RuntimeError as exc:
        raise SpecError(f"{exp.source}: the C controller or plant rejected the configuration ({exc})") from None


def chunks(run: Any, rows: int | None = None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """The rest of a started run, at most `rows` (default CHUNK_ROWS) samples at a time: (log: t, q, q̇, u; status).

    The next chunk is computed in C (which runs without the GIL) while the caller
    handles this one, so at most two chunks are held. Read `run.status` only after
    the iteration: it is the run's status, non-zero if a plant error stopped it.
    """
    rows = rows or CHUNK_ROWS
    with ThreadPoolExecutor(max_workers=1) as pool:
        ahead = None if run.over else pool.submit(run.chunk, rows)
        while ahead is not None:
            log, status = ahead.result()
            ahead = None if run.over else pool.submit(run.chunk, rows)
            yield log, status


def simulate(exp: Experiment, lib: Any | None = None, rows: int | None = None) -> Run:
    """The experiment's whole run, held in memory (60 bytes a sample for n = 2); SpecError as for `start`.

    The run is taken from C in chunks of `rows` samples, straight into its columns:
    the same numbers, bit for bit, as one call of the binding's `simulate`.
    """
    lib = lib or library_for(exp.mech)
    run = start(exp, lib)
    m = sys.modules[type(lib).__module__]
    total, n = exp.n_samples, m.N
    t, status = np.empty(total, dtype=m.REAL), np.empty(total, dtype=np.intc)
    q, qdot, u = (np.empty((total, n), dtype=m.REAL) for _ in range(3))
    k = 0
    for log, st in chunks(run, rows):
        r = log.shape[0]
        t[k:k + r], q[k:k + r], qdot[k:k + r], u[k:k + r] = (
            log[:, 0], log[:, 1:1 + n], log[:, 1 + n:1 + 2 * n], log[:, 1 + 2 * n:])
        status[k:k + r] = st
        k += r
    return Run(t[:k], q[:k], qdot[:k], u[:k], status[:k], run.status, total)
