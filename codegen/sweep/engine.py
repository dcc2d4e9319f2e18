"""engine.py - the sweep engine of issue 14 §2: runs planned into chunks, each chunk run in C on Dask, rows kept.

Runs 0..n_runs-1 are cut into chunks of `chunk_size` consecutive runs. A chunk is
one Dask task (`run_chunk`): for each of its runs it builds the run's experiment
and plant values from the run number alone (codegen.spec.sweep), makes one
whole-run C call (the binding's `simulate`), computes the metrics
(sweep_metrics.run_metrics) and returns only the metric rows: never the
trajectories, unless a trajectory folder is given, where each run's CSV is
written as `ccgen simulate` writes it (`run-<run>.csv`).

The library is built (generated and compiled if needed) once, in the client;
tasks carry its paths and digest, and each worker process loads it once and
keeps it. Workers on other machines therefore need the client's build folder
and generated tree at the same paths (a shared filesystem).

Engines: `workers=1` runs the chunks in this process, with no cluster; otherwise
a `distributed.LocalCluster` of `workers` processes (default: one per core), one
thread each; `scheduler="tcp://host:port"` uses an existing cluster instead.
Every run is computed the same way wherever it runs, so the rows are bit for
bit the same whatever the engine, the worker count or the chunking.

Extras (`Extra`) add columns per run, computed in the client as chunks come back;
`--certify` is one (`Certify`: sweep_certify's β, once per distinct plant).
"""
from __future__ import annotations

import logging
import math
import os
import re
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import pyarrow as pa

from codegen.sweep import store
from codegen.sweep.metrics import independent_kinds, report_scale, run_metrics
from codegen.runtime import simulate as sim
from codegen.runtime.binding import binding_module
from codegen.spec import sweep as sweep_mod
from codegen.spec.errors import BuildError, SpecError, shown
from codegen.spec.experiment import Experiment
from codegen.spec.mechanism import Mechanism

if TYPE_CHECKING:
    from distributed import Client, LocalCluster
    from tqdm import tqdm

    from codegen.runtime.ctypes_binding import Library

# A chunk's rows as columns of Python values (a number, a bool, a string, None for null), by column name.
Chunk = dict[str, list[object]]

TARGET_CHUNKS = 64        # chunks per sweep by default: enough to balance the workers, few enough to be cheap
MAX_CHUNK = 200           # runs per chunk at most by default (about 2 s of C for a 2 s paper run)
CONNECT_TIMEOUT_S = 10    # to reach a --scheduler
WORKER_WAIT_S = 60        # for a --scheduler's cluster to have a worker


class Extra(Protocol):
    """Extra per-run columns (`--certify`'s beta and certified), computed in the client as each chunk comes back.

    `name` goes into the chunk manifest (a resumed sweep must have the same extras);
    `columns` are (name, kind) with kind one of sweep_store.KINDS; `values(sweep,
    points)` gives {run: {column: value (None for null)}} for a chunk's points.
    In the client, so a cache there (β once per distinct plant) sees every run.
    """

    name: str
    columns: store.Columns

    def values(self, sweep: sweep_mod.Sweep, points: list[sweep_mod.Point]) -> dict[int, dict[str, object]]: ...


@dataclass(frozen=True)
class LibraryRef:
    """Where a worker finds the client's compiled library: the mechanism, its binding's tree, the .so, the digest."""

    name: str
    generated: str
    path: str
    digest: str

    @classmethod
    def of(cls, lib: Library) -> LibraryRef:
        binding = lib.binding.__file__
        assert binding is not None, "a generated binding is loaded from its file"
        return cls(lib.name, str(Path(binding).resolve().parent.parent), str(Path(lib.path).resolve()),
                   lib.binding.MECHANISM_DIGEST)


_LIBRARIES: dict[LibraryRef, Library] = {}     # per process: each worker loads the library once
_CHECKED: set[tuple[str, tuple[float, ...], tuple[float, ...]]] = set()   # (library file, q0, goal) it can be at


def load_library(ref: LibraryRef) -> Library:
    """The library `ref` names, loaded once per process; SpecError if this machine cannot see the client's files."""
    lib = _LIBRARIES.get(ref)
    if lib is not None:
        return lib
    where = f"worker on {socket.gethostname()}"
    if not Path(ref.path).is_file():
        raise SpecError(f"{where}: no {shown(ref.path)}: the workers need the client's build folder at the same "
                        f"path (a shared filesystem)")
    module = binding_module(ref.name, Path(ref.generated))
    if module.MECHANISM_DIGEST != ref.digest:
        raise BuildError(f"{where}: {ref.generated}/{ref.name} holds another generation of {ref.name} "
                         f"(digest {module.MECHANISM_DIGEST}, the client's {ref.digest})")
    lib = _LIBRARIES[ref] = module.Library(ref.path)
    return lib


@dataclass(frozen=True)
class Job:
    """One chunk: runs start..stop-1 of the sweep, with everything a worker needs to run them."""

    sweep: sweep_mod.Sweep
    lib: LibraryRef
    cols: store.Columns
    start: int
    stop: int
    keep: str | None = None            # the trajectory folder, if trajectories are kept


def trajectory_name(run: int, n_runs: int) -> str:
    """The CSV file of one run in --keep-trajectories: run-<run>.csv, zero-padded to at least 6 digits."""
    return f"run-{run:0{max(6, len(str(n_runs - 1)))}d}.csv"


def check_start_and_goal(exp: Experiment, lib: Library) -> None:
    """simulate.check (SpecError if the start or goal is outside the workspace), once per distinct pair per process."""
    checked = (str(lib.path), exp.q0, exp.goal)
    if checked not in _CHECKED:                     # most sweeps keep the start and goal: checked once
        sim.check(exp, lib)
        _CHECKED.add(checked)


def run_one(sweep: sweep_mod.Sweep, pt: sweep_mod.Point, lib: Library, keep: str | None = None) -> dict[str, object]:
    """One run's row: one whole-run C call, then its metrics; its CSV into `keep` if given."""
    exp, plant = sweep_mod.run_inputs(sweep, pt)
    check_start_and_goal(exp, lib)
    c, p = sim.configs(exp, lib, plant)
    log, status, run_status = lib.simulate(c, p, exp.q0, exp.qdot0, exp.n_samples)
    if log.shape[0] == 0:
        raise SpecError(f"{exp.source}: the C controller or plant rejected the configuration "
                        f"({lib.status_text(run_status)})")
    n = lib.n
    run = sim.Run(log[:, 0], log[:, 1:1 + n], log[:, 1 + n:1 + 2 * n], log[:, 1 + 2 * n:1 + 3 * n], status,
                  run_status, exp.n_samples)
    if keep is not None:
        run.to_csv(Path(keep) / trajectory_name(pt.run, sweep.n_runs))
    m = run_metrics(run, exp, sweep.settle_deg, sweep.settle_m)
    row = pt.row(sweep)
    row.update(settled=m.settled, settle_time_s=m.settle_time_s, overshoot_deg=m.overshoot_deg,
               peak_abs_u=m.peak_abs_u, final_error_deg=m.final_error_deg, worst_status=m.worst_status)
    return row


def run_chunk(job: Job) -> Chunk:
    """The Dask task: the rows of runs job.start..job.stop-1, as columns of Python values (no trajectories)."""
    lib = load_library(job.lib)
    data: Chunk = {name: [] for name, _ in job.cols}
    for pt in sweep_mod.points(job.sweep, job.start, job.stop):
        row = run_one(job.sweep, pt, lib, job.keep)
        for name, _ in job.cols:
            data[name].append(row[name])
    return data


def default_chunk_size(n_runs: int) -> int:
    """Runs per chunk by default: about TARGET_CHUNKS chunks, at most MAX_CHUNK runs each; fixed by n_runs alone,
    so that a resumed sweep finds the same chunks whatever its --workers."""
    return max(1, min(MAX_CHUNK, math.ceil(n_runs / TARGET_CHUNKS)))


def plan(n_runs: int, chunk_size: int) -> list[tuple[int, int]]:
    """The chunks (start, stop) of runs 0..n_runs-1."""
    return [(a, min(a + chunk_size, n_runs)) for a in range(0, n_runs, chunk_size)]


def local_cores() -> int:
    """The cores this process may run on (the default worker count)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _in_process(jobs: list[Job]) -> Iterator[tuple[Job, Chunk]]:
    for job in jobs:
        yield job, run_chunk(job)


def _on_dask(client: Client, jobs: list[Job]) -> Iterator[tuple[Job, Chunk]]:
    from distributed import as_completed
    futures = {client.submit(run_chunk, job, pure=False): job for job in jobs}
    try:
        for fut in as_completed(futures):
            yield futures[fut], fut.result()      # a worker's SpecError is raised here, as itself
    finally:
        client.cancel(list(futures))


@contextmanager
def _deferred_interrupts() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while a cluster starts or closes, then act on them: a half-started cluster cannot
    be closed (its processes would be left to atexit, which fails noisily). Only in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, frame: got.append(signum))
                for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if got:
        raise KeyboardInterrupt


def _client(workers: int | None, scheduler: str | None) -> tuple[Client, LocalCluster | None]:
    """(client, local cluster or None) for the engine asked for."""
    from distributed import Client, LocalCluster
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise SpecError(f"--scheduler {shown(scheduler)}: cannot reach a Dask scheduler there "
                            f"({type(exc).__name__}: {exc})") from None
        try:
            client.wait_for_workers(1, timeout=WORKER_WAIT_S)
        except (OSError, TimeoutError) as exc:
            client.close()
            raise SpecError(f"--scheduler {shown(scheduler)}: the cluster has no worker after "
                            f"{WORKER_WAIT_S} s ({exc})") from None
        return client, None
    # ":0": the scheduler's HTTP server on a free port (with None it still tries 8787, and warns when taken)
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.CRITICAL)    # a task's error is raised here, in one line
    return Client(cluster), cluster


class Certify:
    """The `--certify` extra: beta and certified, Theorem 2.1 on each run's plant (codegen.sweep.certify)."""

    name = "certify"
    columns: store.Columns = (("beta", "float64"), ("certified", "bool"))

    def values(self, sweep: sweep_mod.Sweep, points: list[sweep_mod.Point]) -> dict[int, dict[str, object]]:
        from codegen.sweep import certify as sweep_certify
        return sweep_certify.certify(sweep, points)


@dataclass(frozen=True)
class Summary:
    """What a finished sweep did: runs, how many were resumed from the chunk folder, time, and the outcome counts."""

    n_runs: int
    resumed: int
    seconds: float
    settled: int
    flagged: int          # runs with a non-zero worst_status (a controller status, or a plant error that stopped it)
    engine: str

    @property
    def rate(self) -> float:
        """Runs computed (not resumed) per second of the whole call, cluster start included."""
        return (self.n_runs - self.resumed) / self.seconds if self.seconds > 0 else math.inf


def _progress(total: int, initial: int, quiet: bool) -> tqdm:
    """The progress bar on stderr (runs done / total, runs per second); none when quiet or stderr is no terminal."""
    import shutil
    from tqdm import tqdm
    size = shutil.get_terminal_size()          # a pty of size 0 x 0 gets 80 x 24, where tqdm would draw nothing
    return tqdm(total=total, initial=initial, unit="run", file=sys.stderr, ncols=max(40, size.columns),
                nrows=max(2, size.lines), disable=quiet or not sys.stderr.isatty())


def _check_inputs(sweep: sweep_mod.Sweep, output: Path, folder: Path, keep: Path | None) -> None:
    """No file the sweep reads (sweep.inputs: itself, its experiment, their mechanism) may be overwritten:
    not by --output, not inside the chunk folder (removed at the end), not as a kept run-<run>.csv."""
    from codegen.files import destinations
    destinations.check_output([("--output", output)], sweep.inputs)
    destinations.check_folder(folder, sweep.inputs, "chunk folder")
    if keep is not None:
        names = re.compile(r"run-(\d+)\.csv")

        def written(name: str) -> bool:
            m = names.fullmatch(name)
            return m is not None and int(m.group(1)) < sweep.n_runs and name == trajectory_name(int(m.group(1)),
                                                                                          sweep.n_runs)
        destinations.check_folder(keep, sweep.inputs, "--keep-trajectories", written)


def run_sweep(sweep_path: str | Path, output: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, chunk_size: int | None = None, keep: str | Path | None = None,
              extras: Callable[[sweep_mod.Sweep, Library], Sequence[Extra]] | None = None, quiet: bool = False,
              say: Callable[[str], None] = lambda s: None,
              library: Callable[[Mechanism], Library] | None = None) -> Summary:
    """Run a sweep file into `output` (Parquet, or CSV for a .csv name), resuming from its chunk folder.

    `extras(sweep, lib)` builds the Extra objects (in the client, after the build);
    `library(mech)` the compiled library (default: codegen.pipeline.library_for).
    Every bad input is a SpecError before any run: the sweep file, the paths, the
    engine options, a first run the model or C refuses, an unreachable scheduler.
    """
    from codegen.files import destinations
    from codegen.pipeline import library_for

    t0 = time.perf_counter()
    sweep_path, output = Path(sweep_path), Path(output)
    destinations.check_output([("--output", output)], [("SWEEP.toml", sweep_path)])
    folder = store.chunk_folder(output)
    if keep is not None:
        keep = destinations.check_output_dir(keep, "--keep-trajectories")
    sweep = sweep_mod.load(sweep_path)
    _check_inputs(sweep, output, folder, keep)
    if scheduler is not None and workers is not None:
        raise SpecError("--workers sets the size of a local cluster; with --scheduler the cluster has its own")
    if workers is not None and not 1 <= workers <= 4096:
        raise SpecError(f"--workers: expected 1 to 4096, got {workers}")
    if chunk_size is not None and chunk_size < 1:
        raise SpecError(f"--chunk-size: expected a positive number of runs, got {chunk_size}")
    lib = (library or (lambda mech: library_for(mech, progress=say)))(sweep.experiment.mech)
    exp, plant = sweep_mod.run_inputs(sweep, sweep_mod.point(sweep, 0))
    try:                                       # refused here, once, rather than in every task
        report_scale(independent_kinds(exp))
    except ValueError as exc:
        raise SpecError(f"{sweep.source}: {exp.mechanism}: {exc}") from None
    sim.check(exp, lib)
    sim.configs(exp, lib, plant)
    if any(a.key.startswith(("initial.", "controller.goal")) for a in sweep.grid):
        for j in range(1, sweep.grid_size):     # a start or goal outside the workspace: refused before any run
            check_start_and_goal(sweep_mod.run_inputs(sweep, sweep_mod.point(sweep, j * sweep.samples))[0], lib)
    made = tuple(extras(sweep, lib)) if extras else ()
    cols = store.columns(sweep, tuple(c for e in made for c in e.columns))
    task_cols = store.columns(sweep)              # what a task returns; the extras are added here
    size = chunk_size or default_chunk_size(sweep.n_runs)
    ident = store.identity(sweep_path, sweep, lib.binding.MECHANISM_DIGEST, size, cols, [e.name for e in made],
                           None if keep is None else Path(keep))
    chunks = store.ChunkStore(folder, ident, cols)
    done = chunks.open()
    ref = LibraryRef.of(lib)
    _LIBRARIES.setdefault(ref, lib)
    jobs = [Job(sweep, ref, task_cols, a, b, None if keep is None else str(Path(keep).resolve()))
            for a, b in plan(sweep.n_runs, size) if (a, b) not in done]
    resumed = sum(t.num_rows for t in done.values())
    if resumed:
        say(f"sweep: resuming from {shown(folder)}: {resumed} of {sweep.n_runs} runs already done")
    local = scheduler is None and (workers or local_cores()) == 1
    engine = "in process" if local else scheduler or f"LocalCluster of {workers or local_cores()} workers"
    bar = _progress(sweep.n_runs, resumed, quiet)
    try:
        if jobs and local:
            results: Iterator[tuple[Job, Chunk]] = _in_process(jobs)
            client = cluster = None
        elif jobs:
            with _deferred_interrupts():
                client, cluster = _client(workers or local_cores(), scheduler)
            results = _on_dask(client, jobs)
        else:
            results, client, cluster = iter(()), None, None
        try:
            for job, data in results:
                if made:
                    pts = list(sweep_mod.points(sweep, job.start, job.stop))
                    for extra in made:
                        values = extra.values(sweep, pts)
                        for name, _ in extra.columns:
                            data[name] = [values[pt.run][name] for pt in pts]
                table = store.to_table(cols, data)
                chunks.write(job.start, job.stop, table)
                done[(job.start, job.stop)] = table
                bar.update(job.stop - job.start)
        finally:
            with _deferred_interrupts():
                if client is not None:
                    client.close()
                if cluster is not None:
                    cluster.close()
    finally:
        bar.close()
    final = pa.concat_tables([done[k] for k in sorted(done)])
    store.write_output(output, final)
    chunks.remove()
    settled = sum(bool(x) for x in final.column("settled").to_pylist())
    flagged = sum(1 for x in final.column("worst_status").to_pylist() if x)
    return Summary(sweep.n_runs, resumed, time.perf_counter() - t0, settled, flagged, engine)
