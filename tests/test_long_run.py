"""test_long_run.py - long runs streamed to disk: chunked = whole run bit for bit, bounded memory, atomic output."""
from __future__ import annotations

import csv
import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers import CCGEN, ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: long simulations and killed processes

EXPERIMENTS = ROOT / "experiments"
PRECIOUS = "precious,content\n1,2\n"


def variant(tmp_path: Path, name: str, base: str = "paper_ideal", changes: dict[str, str] | None = None) -> Path:
    """experiments/<base>.toml with each line `old` of `changes` replaced by its new text."""
    text = (EXPERIMENTS / f"{base}.toml").read_text(encoding="utf-8")
    for old, new in (changes or {}).items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def reference_csv(log: np.ndarray, status: np.ndarray) -> str:
    """The trajectory CSV as ccgen wrote it before streaming: csv.writer, repr(float) per value, int status."""
    n = (log.shape[1] - 1) // 3
    buf = io.StringIO(newline="")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["t"] + [f"q{i + 1}" for i in range(n)] + [f"qd{i + 1}" for i in range(n)]
               + [f"u{i + 1}" for i in range(n)] + ["status"])
    for k in range(log.shape[0]):
        w.writerow([repr(float(x)) for x in log[k]] + [int(status[k])])
    return buf.getvalue()


def whole_run(lib, path: Path):
    """The binding's whole-run call (one C call, the log held in memory) on an experiment file."""
    from codegen.spec import experiment
    from codegen.runtime.simulate import configs
    exp = experiment.load(path)
    c, p = configs(exp, lib)
    return lib.simulate(c, p, exp.q0, exp.qdot0, exp.n_samples)


# ---- chunked = whole run, bit for bit ------------------------------------------------

UNDAMPED = {"kv = [0.65, 0.6]": "kv = [0.0, 0.0]"}   # the swing stops at a singularity (test_physics)


@pytest.mark.parametrize("base, changes", [("paper_ideal", {}), ("paper", {}), ("paper_ideal", UNDAMPED)],
                         ids=["paper_ideal", "paper_filtered_friction", "stops_at_singularity"])
@pytest.mark.parametrize("rows", [1, 7, 1000])
def test_chunks_equal_the_whole_run(lib, tmp_path, base, changes, rows):
    """The resumable C run, a chunk of `rows` at a time, gives the whole-run call's log and statuses exactly."""
    from codegen.spec import experiment
    from codegen.runtime.simulate import chunks, start
    path = variant(tmp_path, "e.toml", base, changes)
    log, status, st = whole_run(lib, path)
    run = start(experiment.load(path), lib)
    parts = list(chunks(run, rows))
    assert all(p[0].shape[0] <= rows for p in parts)
    got_log = np.concatenate([p[0] for p in parts])
    got_status = np.concatenate([p[1] for p in parts])
    assert got_log.tobytes() == log.tobytes()          # bit for bit, -0.0 and all
    assert np.array_equal(got_status, status)
    assert run.status == st
    assert (st != 0) == bool(changes)                  # the undamped case really stops early
    assert run.over and run.rows == log.shape[0]
    assert run.chunk(5)[0].shape == (0, 7)             # an ended run writes nothing more


@pytest.mark.parametrize("base, changes", [("paper", {}), ("paper_ideal", UNDAMPED)],
                         ids=["paper_filtered_friction", "stops_at_singularity"])
def test_cli_csv_in_small_chunks_is_the_whole_run_csv(lib, tmp_path, monkeypatch, base, changes):
    """`ccgen simulate` in chunks of 7 samples, formatted 5 rows at a time: byte for byte the CSV of the whole run."""
    from codegen import cli
    from codegen.runtime import simulate as runtime
    from codegen.runtime import trajectory
    path = variant(tmp_path, "e.toml", base, changes)
    monkeypatch.setattr(runtime, "CHUNK_ROWS", 7)
    monkeypatch.setattr(trajectory, "FORMAT_ROWS", 5)
    code = cli.main(["simulate", "--experiment", str(path), "--output", str(tmp_path / "out.csv")])
    log, status, st = whole_run(lib, path)
    assert code == (1 if st else 0)
    assert log.shape[0] > 100 * 7                      # many chunks
    assert (tmp_path / "out.csv").read_text(encoding="utf-8") == reference_csv(log, status)


def test_runtime_simulate_is_the_whole_run(lib):
    from codegen.spec import experiment
    from codegen.runtime import simulate as runtime
    path = EXPERIMENTS / "paper.toml"
    log, status, st = whole_run(lib, path)
    run = runtime.simulate(experiment.load(path), lib, rows=333)
    assert np.column_stack([run.t, run.q, run.qdot, run.u]).tobytes() == log.tobytes()
    assert np.array_equal(run.status, status) and run.run_status == st == 0


def test_format_rows_is_csv_writer_with_repr():
    """The column-wise formatter against csv.writer on hostile values: signed zero, subnormals, extremes, integers."""
    from codegen.runtime.trajectory import format_rows, header_line, row_bytes_bound
    rng = np.random.default_rng(11)
    special = [0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1.7976931348623157e308, -1e16, 1e16, 123456789.0,
               1e-5, 0.1, 1 / 3, -1.2345678901234567e-300, 2.0 ** 52, 0.5]
    values = np.concatenate([special, rng.normal(size=700) * 10.0 ** rng.integers(-20, 20, 700)])
    log = values[: 7 * (len(values) // 7)].reshape(-1, 7)
    status = rng.integers(-2**31, 2**31, size=log.shape[0]).astype(np.intc)
    assert header_line(2) + format_rows(log, status) == reference_csv(log, status)
    # the size bound holds for the widest row there is (24-character floats, an 11-character status)
    widest = np.full((1, 7), -1.7976931348623157e308)
    assert len(format_rows(widest, np.array([-2**31], dtype=np.intc))) == row_bytes_bound(2)
    assert max(len(line) + 1 for line in format_rows(log, status).splitlines()) <= row_bytes_bound(2)


# ---- bounded memory -------------------------------------------------------------------

def max_rss_mb(argv: list[str], cwd: Path) -> float:
    """Peak resident memory (MB) of one ccgen run, from a fresh wrapper that has no other child."""
    probe = ("import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
             "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, r.returncode)")
    out = subprocess.run([sys.executable, "-c", probe, *CCGEN, *argv], cwd=cwd, capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()
    assert out[1] == "0", out
    return int(out[0]) / 1024.0      # ru_maxrss is in KiB on Linux


@pytest.mark.parametrize("plot", [False, True], ids=["csv", "csv_and_plot"])
def test_a_long_runs_memory_does_not_grow_with_its_length(tmp_path, plot):
    """A 1e6-sample run's peak memory is that of a 2-sample run plus at most 64 MB; so is its `ccgen plot`.

    Before streaming, a 1e6-sample `ccgen simulate` peaked at 410 MB, 316 MB above
    a 2-sample run (about 320 bytes a sample: the log, its columns, every CSV row
    held in memory). Streamed, what a run holds beyond the interpreter is two C
    chunks of 65536 rows (3.7 MB each), 8192 rows of text and Python floats
    (about 3 MB), the plot's envelope (at most 100,000 rows of 7 doubles, 5.6 MB)
    and the allocator's slack; measured: about 13 MB. 64 MB is a fifth of the
    old growth, so the old code fails by far.
    """
    one_substep = {"step_s = 1e-4": "step_s = 1e-3"}        # the same loop, a tenth of the C work
    long_exp = variant(tmp_path, "long.toml", changes={**one_substep, "duration_s = 2.0": "duration_s = 999.999"})
    short_exp = variant(tmp_path, "short.toml", changes={**one_substep, "duration_s = 2.0": "duration_s = 0.001"})
    extra = ["--plot", "fig.png"] if plot else []
    short = max_rss_mb(["simulate", "--experiment", str(short_exp), "--output", "short.csv", *extra], tmp_path)
    long = max_rss_mb(["simulate", "--experiment", str(long_exp), "--output", "long.csv", *extra], tmp_path)
    print(f"\n  max RSS: 2 samples {short:.0f} MB, 1e6 samples {long:.0f} MB")
    with open(tmp_path / "long.csv", "rb") as f:
        lines = sum(block.count(b"\n") for block in iter(lambda: f.read(1 << 20), b""))
    assert lines == 1 + 1_000_000
    assert long - short < 64.0
    if not plot:    # `ccgen plot` of the long CSV reads it into the same envelope (it held 502 MB before)
        short = max_rss_mb(["plot", "short.csv", "--output", "short.png"], tmp_path)
        long = max_rss_mb(["plot", "long.csv", "--output", "long.png"], tmp_path)
        print(f"  plot max RSS: 2 rows {short:.0f} MB, 1e6 rows {long:.0f} MB")
        assert long - short < 64.0


# ---- atomic output, refusal up front ----------------------------------------------------

@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL], ids=["int", "term", "kill"])
def test_an_interrupted_run_leaves_the_previous_output(tmp_path, sig):
    """Stopped while its rows stream to disk, a run leaves the previous output whole and (but for SIGKILL)
    no temporary file; the rows went to a temporary beside the output, never to the output itself."""
    exp = variant(tmp_path, "long.toml", changes={"duration_s = 2.0": "duration_s = 5000.0"})
    out = tmp_path / "out.csv"
    out.write_text(PRECIOUS, encoding="utf-8")
    # SIGINT at its default in the child: a shell without job control starts background jobs with SIGINT
    # ignored, and a Python started so never turns SIGINT into KeyboardInterrupt
    proc = subprocess.Popen([*CCGEN, "simulate", "--experiment", str(exp), "--output", str(out)], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        temps: list[Path] = []
        while time.monotonic() < deadline and proc.poll() is None:
            temps = [p for p in tmp_path.glob(".out.csv.*") if p.stat().st_size > 1_000_000]
            if temps:
                break
            time.sleep(0.05)
        assert temps, "no temporary file grew beside the output while the run went on"
        assert out.read_text(encoding="utf-8") == PRECIOUS
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert out.read_text(encoding="utf-8") == PRECIOUS
    left = sorted(p.name for p in tmp_path.iterdir() if p.name != "build")
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
        assert set(left) - {"long.toml", "out.csv"} <= {p.name for p in temps}   # only the hidden temporary
    else:
        assert proc.returncode == 130, err
        assert err.strip().endswith("interrupted") and "Traceback" not in err
        assert left == ["long.toml", "out.csv"]


def test_a_run_that_cannot_fit_the_disk_is_refused_up_front(tmp_path, monkeypatch, capsys):
    """Too little free space for the run's worst-case size: exit 2 before any sample is computed, one line
    giving the limit, the previous output untouched."""
    import shutil
    from codegen import cli
    from codegen.runtime import simulate as runtime
    from codegen.runtime import trajectory
    exp = variant(tmp_path, "big.toml", changes={"duration_s = 2.0": "duration_s = 100000.0"})   # 1e8 samples
    out = tmp_path / "sub" / "out.csv"
    out.parent.mkdir()
    out.write_text(PRECIOUS, encoding="utf-8")
    free = 10**9     # 1 GB: 5.3 million worst-case rows of 187 bytes
    real = shutil.disk_usage
    monkeypatch.setattr(trajectory.shutil, "disk_usage",
                        lambda p: real(p)._replace(free=free) if Path(p) == out.parent else real(p))

    def no_run(*args, **kwargs):
        raise AssertionError("the run was started before the refusal")
    monkeypatch.setattr(runtime, "chunks", no_run)
    assert cli.main(["simulate", "--experiment", str(exp), "--output", str(out)]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines
    fit = (free - len(trajectory.header_line(2))) // trajectory.row_bytes_bound(2)
    assert f"at most {fit} samples fit: [run].duration_s must be at most {(fit - 1) / 1000.0!r} s" in lines[0]
    assert "out.csv" in lines[0] and "18.7 GB" in lines[0]          # 187 bytes x (1e8 + 1) rows
    assert out.read_text(encoding="utf-8") == PRECIOUS
    assert sorted(p.name for p in out.parent.iterdir()) == ["out.csv"]


def test_the_bound_holds_for_a_real_run(tmp_path):
    """A real run's CSV is smaller than the bound the refusal uses (typical rows are about 0.7 of it)."""
    from codegen.runtime.trajectory import header_line, row_bytes_bound
    exp = variant(tmp_path, "e.toml", base="paper")
    r = subprocess.run([*CCGEN, "simulate", "--experiment", str(exp), "--output", "out.csv"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    size = (tmp_path / "out.csv").stat().st_size
    assert size <= len(header_line(2)) + 2001 * row_bytes_bound(2)


def test_a_write_failure_mid_run_is_one_line_and_leaves_the_previous_file(tmp_path):
    """A full disk half-way (ENOSPC while streaming): SpecError naming the file, previous file whole, no temporary."""
    import errno
    from codegen.spec.errors import SpecError
    from codegen.runtime.trajectory import write_streamed
    out = tmp_path / "out.csv"
    out.write_text(PRECIOUS, encoding="utf-8")

    def blocks():
        yield "1,2\n" * 1000
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    with pytest.raises(SpecError, match="out.csv: writing failed: No space left on device"):
        write_streamed(out, "a,b\n", blocks())
    assert out.read_text(encoding="utf-8") == PRECIOUS
    assert [p.name for p in tmp_path.iterdir() if p.name != "build"] == ["out.csv"]


# ---- the plot of a long run ----------------------------------------------------------------

def test_plot_view_keeps_every_peak_within_its_size():
    """A run longer than PLOT_SAMPLES is drawn as a min/max envelope: at most PLOT_SAMPLES rows,
    and every column's extremes (a one-sample spike included) are in it, at the time of their span."""
    from codegen.runtime.trajectory import PLOT_SAMPLES, PlotView
    n_samples = 3 * PLOT_SAMPLES + 12345
    rng = np.random.default_rng(3)
    log = np.column_stack([np.arange(n_samples) / 1000.0, rng.normal(size=(n_samples, 6))])
    log[123_457, 3] = 50.0           # a spike a stride decimation would miss
    log[299_999, 6] = -60.0
    view = PlotView(n_samples)
    for i in range(0, n_samples, 65536):
        view.add(log[i:i + 65536])
    cols = view.columns(2)
    assert view.decimated and len(cols["t"]) <= PLOT_SAMPLES
    for j, name in enumerate(["q1", "q2", "qd1", "qd2", "u1", "u2"], start=1):
        assert cols[name].max() == log[:, j].max() and cols[name].min() == log[:, j].min()
    k = int(np.argmax(cols["qd1"]))   # log column 3
    assert cols["t"][k] <= log[123_457, 0] < cols["t"][k] + view.stride / 1000.0
    assert cols["t"][0] == 0.0 and cols["t"][-1] <= log[-1, 0]
    assert np.all(np.diff(cols["t"]) >= 0)


def test_plot_view_of_a_short_run_is_the_run():
    from codegen.runtime.trajectory import PlotView
    log = np.random.default_rng(4).normal(size=(2001, 7))
    view = PlotView(2001)
    view.add(log[:1000])
    view.add(log[1000:])
    cols = view.columns(2)
    assert not view.decimated
    assert np.array_equal(np.column_stack([cols[c] for c in ["t", "q1", "q2", "qd1", "qd2", "u1", "u2"]]), log)


def test_plot_view_states_are_real_samples():
    """The path of the outputs is drawn from states(): real rows of the run (an envelope's min/max rows are
    no configuration): every row of a short run, every stride-th row of a long one, in order."""
    from codegen.runtime.trajectory import PLOT_SAMPLES, PlotView
    short = np.random.default_rng(5).normal(size=(2001, 7))
    view = PlotView(2001)
    view.add(short)
    assert np.array_equal(view.states(2), short[:, 1:3])
    n_samples = 2 * PLOT_SAMPLES + 777
    log = np.column_stack([np.arange(n_samples) / 1000.0, np.random.default_rng(6).normal(size=(n_samples, 6))])
    view = PlotView(n_samples)
    for i in range(0, n_samples, 65536):
        view.add(log[i:i + 65536])
    states = view.states(2)
    assert view.decimated and len(states) <= PLOT_SAMPLES // 2 + 1
    assert np.array_equal(states, log[::view.stride, 1:3])


# ---- the binding's resumable run ---------------------------------------------------------------

def test_simulation_handle_refuses_bad_arguments(lib):
    from codegen.spec import experiment
    from codegen.runtime.simulate import configs
    c, p = configs(experiment.load(EXPERIMENTS / "paper_ideal.toml"), lib)
    bad_c, _ = configs(experiment.load(EXPERIMENTS / "paper_ideal.toml"), lib)
    bad_c.rate_hz = 0.0
    with pytest.raises(RuntimeError, match="simulate_init: BAD_CONFIG"):
        lib.simulation(bad_c, p, (-0.45, 2.13), (0.0, 0.0), 10)
    for n in (0, -1, True, 2.5, 10**10):
        with pytest.raises(ValueError, match="n_samples"):
            lib.simulation(c, p, (-0.45, 2.13), (0.0, 0.0), n)
    run = lib.simulation(c, p, (-0.45, 2.13), (0.0, 0.0), 10)
    for rows in (0, -3, False, 1.0, None):
        with pytest.raises(ValueError, match="max_rows"):
            run.chunk(rows)
    assert run.rows == 0 and not run.over
    log, status = run.chunk(4)
    assert log.shape == (4, 7) and run.rows == 4
    assert log[3, 0] == 3 / 1000.0                 # t_k = k / rate_hz, as the whole run computes it
    log, status = run.chunk(100)
    assert log.shape == (6, 7) and run.over and run.status == 0
