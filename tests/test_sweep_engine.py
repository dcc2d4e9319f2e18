"""test_sweep_engine.py - `ccgen sweep` on Dask: a 2-worker LocalCluster against `ccgen simulate`, the same bytes
whatever the engine and chunking, and an existing cluster started as `dask scheduler` / `dask worker` subprocesses."""
from __future__ import annotations

import math
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from codegen.sweep.engine import run_sweep
from helpers import ROOT, ccgen

PAPER = ROOT / "experiments" / "paper.toml"
KP, KV = [5.0, 10.0, 20.0], [0.3, 0.65]
SWEEP = f"""experiment = "{PAPER.as_posix()}"
settle_deg = 1.0

[grid]
"controller.kp" = {KP}
"controller.kv" = {KV}

[random]
samples = 4
seed = 7
"plant.friction.coulomb" = [0.0, 0.1]
"""
N_RUNS = len(KP) * len(KV) * 4          # 24
DEG = 180.0 / math.pi


def write_sweep(folder: Path, text: str = SWEEP, name: str = "s.toml") -> Path:
    p = folder / name
    p.write_text(text, encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def cluster_run(tmp_path_factory):
    """The 24-run sweep on a 2-worker LocalCluster started in this process, trajectories kept: (folder, rows)."""
    d = tmp_path_factory.mktemp("sweep")
    (d / "traj").mkdir()
    s = run_sweep(write_sweep(d), d / "cluster.parquet", workers=2, keep=d / "traj", quiet=True)
    assert s.engine == "LocalCluster of 2 workers" and s.n_runs == N_RUNS and s.resumed == 0
    assert not (d / "cluster.parquet.chunks").exists(), "the chunk folder goes once the output is written"
    return d, pq.read_table(d / "cluster.parquet").to_pylist()


def experiment_text(row: dict) -> str:
    """paper.toml with the row's kp, kv and Coulomb friction written in by hand (repr: the exact doubles)."""
    text = PAPER.read_text(encoding="utf-8")
    for key, cols in (("kp", "controller.kp"), ("kv", "controller.kv"), ("coulomb", "plant.friction.coulomb")):
        values = f"[{row[cols + '[1]']!r}, {row[cols + '[2]']!r}]"
        text, n = re.subn(rf"^{key} = \[[^\]]*\]", f"{key} = {values}", text, flags=re.M)
        assert n == 1, key
    return text


def plain_metrics(csv: Path) -> dict:
    """The metrics of a `ccgen simulate` CSV by plain loops over its rows (not sweep_metrics)."""
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    t, q, u, status = data[:, 0], data[:, 1:3], data[:, 5:7], data[:, 7].astype(int)
    goal = [math.radians(30.0), math.radians(180.0)]            # paper.toml's goal_deg, read by hand
    direction = [1.0, 1.0]                                      # from q_deg = (-26, 122): both joints move in +q
    band = math.radians(1.0)
    last_out = -1
    for k in range(len(t)):
        if any(abs(q[k, i] - goal[i]) > band for i in range(2)):
            last_out = k
    settle = None if last_out == len(t) - 1 else t[last_out + 1]
    over = 0.0
    for k in range(len(t)):
        for i in range(2):
            over = max(over, (q[k, i] - goal[i]) * direction[i])
    return {"settled": settle is not None, "settle_time_s": settle, "overshoot_deg": over * DEG,
            "peak_abs_u": max(abs(x) for x in u.ravel()),
            "final_error_deg": max(abs(q[-1, i] - goal[i]) for i in range(2)) * DEG,
            "worst_status": next((int(s) for s in status if s != 0), 0)}


@pytest.mark.parametrize("run", [0, 13, 23])
def test_cluster_rows_equal_ccgen_simulate_runs(cluster_run, tmp_path, run):
    d, rows = cluster_run
    assert [r["run"] for r in rows] == list(range(N_RUNS))
    row = rows[run]
    j, i = divmod(run, 4)
    assert (row["grid_index"], row["sample"]) == (j, i)
    assert row["controller.kp[1]"] == row["controller.kp[2]"] == KP[j // 2]     # the last grid key is fastest
    assert row["controller.kv[1]"] == row["controller.kv[2]"] == KV[j % 2]
    assert all(0.0 <= row[f"plant.friction.coulomb[{k}]"] <= 0.1 for k in (1, 2))
    (tmp_path / "e.toml").write_text(experiment_text(row), encoding="utf-8")
    r = ccgen("simulate", "--experiment", "e.toml", "--output", "r.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    # the CSV carries every double exactly and the loops do the metrics' arithmetic, so they agree exactly
    expected = plain_metrics(tmp_path / "r.csv")
    assert {k: row[k] for k in expected} == expected
    kept = d / "traj" / f"run-{run:06d}.csv"
    assert kept.read_bytes() == (tmp_path / "r.csv").read_bytes(), "--keep-trajectories writes what simulate does"


def test_some_runs_settle_and_some_do_not(cluster_run):
    """The 24 runs are not all alike, so the comparisons above are not of one trivial row."""
    _, rows = cluster_run
    settled = [r["settled"] for r in rows]
    assert any(settled) and not all(settled)
    assert all((r["settle_time_s"] is None) == (not r["settled"]) for r in rows)


@pytest.mark.slow      # starts a Dask cluster (several processes): make test, not the quick tier
def test_identical_across_workers_and_chunking(cluster_run, tmp_path):
    d, _ = cluster_run
    ref = (d / "cluster.parquet").read_bytes()
    s = write_sweep(tmp_path)
    for name, kw in (("one.parquet", dict(workers=1)), ("one5.parquet", dict(workers=1, chunk_size=5)),
                     ("one24.parquet", dict(workers=1, chunk_size=24))):
        run_sweep(s, tmp_path / name, quiet=True, **kw)
        assert (tmp_path / name).read_bytes() == ref, name
    run_sweep(s, tmp_path / "two7.parquet", workers=2, chunk_size=7, quiet=True)
    assert (tmp_path / "two7.parquet").read_bytes() == ref


@pytest.mark.slow      # starts a Dask cluster (several processes): make test, not the quick tier
def test_plant_parameters_identical_across_engines(tmp_path):
    """Drawn link masses and payload (run-time plant parameters) give the same bytes in process and on 2 workers,
    and change the runs (the plant differs from the controller's model)."""
    text = SWEEP.replace('"plant.friction.coulomb" = [0.0, 0.1]',
                         '"scale.mass" = [0.8, 1.2]\n"payload.mass" = [0.0, 0.2]')
    s = write_sweep(tmp_path, text)
    run_sweep(s, tmp_path / "one.parquet", workers=1, quiet=True)
    run_sweep(s, tmp_path / "two.parquet", workers=2, chunk_size=3, quiet=True)
    assert (tmp_path / "one.parquet").read_bytes() == (tmp_path / "two.parquet").read_bytes()
    rows = pq.read_table(tmp_path / "one.parquet").to_pylist()
    assert all(0.8 <= r["scale.mass"] <= 1.2 and 0.0 <= r["payload.mass"] <= 0.2 for r in rows)
    assert len({r["final_error_deg"] for r in rows[:4]}) == 4, "one grid point, four plants: four runs"


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


@pytest.fixture
def dask_cluster(tmp_path):
    """`dask scheduler` and `dask worker` (2 processes) on 127.0.0.1 as subprocesses; stopped whatever happens."""
    dask = Path(sys.executable).with_name("dask")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    log = open(tmp_path / "dask.log", "w")
    try:
        procs.append(subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard", "--dashboard-address", "127.0.0.1:0"],
                                      stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path))
        deadline = time.monotonic() + 60
        while True:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                assert procs[0].poll() is None and time.monotonic() < deadline, (tmp_path / "dask.log").read_text()
                time.sleep(0.2)
        procs.append(subprocess.Popen([str(dask), "worker", address, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard", "--host", "127.0.0.1",
                                       "--local-directory", str(tmp_path / "dw")],
                                      stdout=log, stderr=subprocess.STDOUT, cwd=tmp_path))
        yield address
    finally:
        for p in reversed(procs):
            stop(p)
        log.close()


@pytest.mark.slow      # starts a Dask cluster (several processes): make test, not the quick tier
def test_existing_cluster_through_scheduler(cluster_run, dask_cluster, tmp_path):
    d, _ = cluster_run
    write_sweep(tmp_path)
    r = ccgen("sweep", "s.toml", "--output", "sched.parquet", "--scheduler", dask_cluster, "--chunk-size", "3",
              cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert dask_cluster in r.stderr and "24 runs" in r.stderr
    assert (tmp_path / "sched.parquet").read_bytes() == (d / "cluster.parquet").read_bytes()


def test_unreachable_scheduler_is_bad_input(tmp_path, monkeypatch, capsys):
    from codegen import cli
    from codegen.sweep import engine as sweep_run
    monkeypatch.setattr(sweep_run, "CONNECT_TIMEOUT_S", 1)        # refused at once; 1 s keeps the test short
    monkeypatch.chdir(tmp_path)
    write_sweep(tmp_path)
    code = cli.main(["sweep", "s.toml", "--output", "o.parquet", "--scheduler", f"tcp://127.0.0.1:{free_port()}"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach a Dask scheduler" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o.parquet").exists()


def test_shipped_example_sweeps(tmp_path):
    """The RPDR and Delta examples in experiments/sweeps load; the Delta's runs with one worker."""
    from codegen.spec import sweep
    paper = sweep.load(ROOT / "experiments" / "sweeps" / "paper_gains.toml")
    assert paper.n_runs == 96 and paper.experiment.mechanism == "rpdr"
    run_sweep(ROOT / "experiments" / "sweeps" / "delta_gains.toml", tmp_path / "d.parquet", workers=1, quiet=True)
    rows = pq.read_table(tmp_path / "d.parquet").to_pylist()
    assert len(rows) == 9 and [r["controller.kp[3]"] for r in rows] == [10.0] * 3 + [20.0] * 3 + [40.0] * 3
    nominal = rows[4]                                  # kp 20, kv 2: experiments/delta.toml itself
    assert nominal["settled"] and nominal["worst_status"] == 0
    assert nominal["peak_abs_u"] == pytest.approx(15.9, abs=0.05)   # delta.toml's measured 15.9 N m (its header)


def test_stewart_sweep_uses_settle_m(tmp_path):
    """Prismatic legs: the band is settle_m; a 0.5 mm band settles later than a 5 mm one, both reported in m."""
    stewart = ROOT / "experiments" / "stewart.toml"
    times = {}
    for band in (0.005, 0.0005):
        s = write_sweep(tmp_path, f'experiment = "{stewart.as_posix()}"\nsettle_m = {band}\n'
                                  f'[grid]\n"controller.kv" = [1500.0]\n', f"s{band}.toml")
        run_sweep(s, tmp_path / f"{band}.csv", workers=1, quiet=True)
        header, row = (tmp_path / f"{band}.csv").read_text().splitlines()
        rec = dict(zip(header.split(","), row.split(",")))
        assert rec["settled"] == "true", rec
        assert float(rec["final_error_deg"]) <= band           # metres, within the band at the end
        times[band] = float(rec["settle_time_s"])
    assert times[0.0005] > times[0.005]
