"""test_sweep_cli.py - `ccgen sweep`'s contract: exact columns and types, bad input exit 2 naming it, resuming."""
from __future__ import annotations

import signal
import subprocess
import time

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from codegen.sweep import engine as sweep_run
from codegen.sweep.engine import run_sweep
from codegen.spec.errors import SpecError
from helpers import CCGEN, ROOT, ccgen

PAPER = (ROOT / "experiments" / "paper.toml").as_posix()
SWEEP = f"""experiment = "{PAPER}"
[grid]
"controller.kp" = [5.0, 20.0]
"controller.kv" = [0.3, 0.65, 1.0]
"controller.encoder_counts" = [8000]
[random]
samples = 2
seed = 3
"plant.friction.coulomb" = [0.0, 0.1]
"""
COLUMNS = ["run", "grid_index", "sample", "controller.kp[1]", "controller.kp[2]", "controller.kv[1]",
           "controller.kv[2]", "controller.encoder_counts", "plant.friction.coulomb[1]",
           "plant.friction.coulomb[2]", "settled", "settle_time_s", "overshoot_deg", "peak_abs_u",
           "final_error_deg", "worst_status"]                        # issue 14 §2, in its order
TYPES = {"run": pa.int64(), "grid_index": pa.int64(), "sample": pa.int64(), "controller.encoder_counts": pa.int64(),
         "settled": pa.bool_(), "worst_status": pa.int64()}          # every other column is float64


@pytest.fixture
def sweep_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SWEEP, encoding="utf-8")
    return p


def test_parquet_and_csv_have_the_exact_columns(sweep_file, tmp_path):
    run_sweep(sweep_file, tmp_path / "r.parquet", workers=1, quiet=True)
    run_sweep(sweep_file, tmp_path / "r.csv", workers=1, quiet=True)
    t = pq.read_table(tmp_path / "r.parquet")
    assert t.column_names == COLUMNS
    assert {f.name: f.type for f in t.schema} == {c: TYPES.get(c, pa.float64()) for c in COLUMNS}
    lines = (tmp_path / "r.csv").read_text(encoding="utf-8").splitlines()
    assert lines[0].split(",") == COLUMNS and len(lines) == 1 + 12
    rows = t.to_pylist()
    unsettled = [r["run"] for r in rows if not r["settled"]]
    assert unsettled, "kv = 1.0 at kp = 5 does not settle within 1 degree in 2 s: a null to check"
    for r, line in zip(rows, lines[1:]):
        fields = dict(zip(COLUMNS, line.split(",")))
        assert fields["settled"] == ("true" if r["settled"] else "false")
        assert fields["settle_time_s"] == ("" if r["settle_time_s"] is None else repr(r["settle_time_s"]))
        assert float(fields["overshoot_deg"]) == r["overshoot_deg"]    # repr reads back to the same double
        assert int(fields["controller.encoder_counts"]) == 8000


BAD = [
    ('"controller.kpp" = [1.0]', "grid", "controller.kpp"),
    ('"controller.kp" = [-1.0]', "grid", "controller.kp"),
    ('"controller.kp" = []', "grid", "controller.kp"),
    ('"plant.friction.coulomb" = [0.1]', "random", "plant.friction.coulomb"),
    ('"plant.friction.coulomb" = [0.2, 0.1]', "random", "plant.friction.coulomb"),
    ('"link.nolink.mass" = [0.1, 0.2]', "random", "nolink"),
    ("settle_m = 0.0", "top", "settle_m"),
    ("settle_dg = 1.0", "top", "settle_dg"),
]


@pytest.mark.parametrize("line, table, key", BAD)
def test_bad_sweep_files_exit_2_naming_the_key(tmp_path, line, table, key):
    body = {"top": f'experiment = "{PAPER}"\n{line}\n[grid]\n"controller.kp" = [5.0]\n',
            "grid": f'experiment = "{PAPER}"\n[grid]\n{line}\n',
            "random": f'experiment = "{PAPER}"\n[random]\nsamples = 2\nseed = 1\n{line}\n'}[table]
    (tmp_path / "s.toml").write_text(body, encoding="utf-8")
    r = ccgen("sweep", "s.toml", "--output", "o.parquet", "--workers", "1", cwd=tmp_path)
    assert r.returncode == 2 and key in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "o.parquet").exists() and not (tmp_path / "o.parquet.chunks").exists()


@pytest.mark.parametrize("args, says", [
    (["missing.toml", "--output", "o.parquet"], "no such sweep file"),
    (["s.toml", "--output", "adir"], "--output"),
    (["s.toml", "--output", "o.parquet", "--keep-trajectories", "afile"], "--keep-trajectories"),
    (["s.toml", "--output", "o.parquet", "--workers", "0"], "--workers"),
    (["s.toml", "--output", "o.parquet", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler"),
    (["s.toml", "--output", "o.parquet", "--chunk-size", "0"], "--chunk-size"),
    (["s.toml", "--output", "s.toml"], "same file"),
])
def test_bad_options_exit_2(sweep_file, tmp_path, args, says):
    (tmp_path / "adir").mkdir()
    (tmp_path / "afile").write_text("x", encoding="utf-8")
    r = ccgen("sweep", *args, cwd=tmp_path)
    assert r.returncode == 2 and says in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.slow      # starts a Dask cluster (several processes): make test, not the quick tier
def test_certify_adds_beta_and_certified_once_per_plant(tmp_path):
    """A gain-only sweep has one plant: one β (the nominal RPDR's, 5.70 N m/rad on box D), and
    certified exactly where kp exceeds it (sweep_certify's own tests check β against `ccgen certify`)."""
    (tmp_path / "s.toml").write_text(f'experiment = "{PAPER}"\n[grid]\n"controller.kp" = [2.0, 10.0]\n',
                                     encoding="utf-8")
    r = ccgen("sweep", "s.toml", "--output", "c.csv", "--workers", "1", "--certify", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "beta for 1 distinct plant parameter sets in" in r.stderr
    header, *rows = (tmp_path / "c.csv").read_text(encoding="utf-8").splitlines()
    assert header.split(",")[-2:] == ["beta", "certified"]
    recs = [dict(zip(header.split(","), line.split(","))) for line in rows]
    beta = float(recs[0]["beta"])
    assert all(float(x["beta"]) == beta for x in recs) and 2.0 < beta < 10.0
    assert [x["certified"] for x in recs] == ["false", "true"]


def interrupted_after(monkeypatch, chunks: int) -> list[int]:
    """Make the engine's chunk task raise KeyboardInterrupt (as Ctrl-C would) once `chunks` chunks are done."""
    real, calls = sweep_run.run_chunk, []

    def task(job):
        calls.append(job.start)
        if len(calls) > chunks:
            raise KeyboardInterrupt
        return real(job)
    monkeypatch.setattr(sweep_run, "run_chunk", task)
    return calls


def test_resume_after_an_interrupt(sweep_file, tmp_path, monkeypatch):
    run_sweep(sweep_file, tmp_path / "ref.parquet", workers=1, chunk_size=2, quiet=True)
    interrupted_after(monkeypatch, 3)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep_file, tmp_path / "r.parquet", workers=1, chunk_size=2, quiet=True)
    folder = tmp_path / "r.parquet.chunks"
    assert sorted(p.name for p in folder.iterdir()) == [
        "manifest.json", "runs-000000000-000000002.parquet", "runs-000000002-000000004.parquet",
        "runs-000000004-000000006.parquet"]
    assert not (tmp_path / "r.parquet").exists()
    monkeypatch.undo()
    calls = interrupted_after(monkeypatch, 99)
    said = []
    s = run_sweep(sweep_file, tmp_path / "r.parquet", workers=1, chunk_size=2, quiet=True, say=said.append)
    assert calls == [6, 8, 10], "only the chunks not finished before are run"
    assert s.resumed == 6 and "6 of 12 runs already done" in said[-1]
    assert (tmp_path / "r.parquet").read_bytes() == (tmp_path / "ref.parquet").read_bytes()
    assert not folder.exists()


def test_a_mismatched_chunk_folder_is_refused(sweep_file, tmp_path, monkeypatch):
    interrupted_after(monkeypatch, 2)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep_file, tmp_path / "r.parquet", workers=1, chunk_size=2, quiet=True)
    monkeypatch.undo()
    with pytest.raises(SpecError, match="chunk_size"):         # another chunking: refused, not re-cut
        run_sweep(sweep_file, tmp_path / "r.parquet", workers=1, chunk_size=3, quiet=True)
    sweep_file.write_text(SWEEP.replace("seed = 3", "seed = 4"), encoding="utf-8")
    r = ccgen("sweep", "s.toml", "--output", "r.parquet", "--workers", "1", "--chunk-size", "2", cwd=tmp_path)
    assert r.returncode == 2 and "sweep_sha256" in r.stderr and "delete the folder" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    folder = tmp_path / "r.parquet.chunks"
    assert len(list(folder.glob("runs-*.parquet"))) == 2, "the refused folder is left as it was"
    (folder / "manifest.json").unlink()
    with pytest.raises(SpecError, match="no manifest.json"):
        run_sweep(sweep_file, tmp_path / "r.parquet", workers=1, chunk_size=2, quiet=True)


def test_a_foreign_file_in_the_chunk_folder_is_refused(sweep_file, tmp_path, monkeypatch):
    interrupted_after(monkeypatch, 1)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(sweep_file, tmp_path / "r.parquet", workers=1, chunk_size=2, quiet=True)
    monkeypatch.undo()
    (tmp_path / "r.parquet.chunks" / "runs-000000001-000000003.parquet").write_bytes(b"")
    with pytest.raises(SpecError, match="is not a chunk of this sweep"):
        run_sweep(sweep_file, tmp_path / "r.parquet", workers=1, chunk_size=2, quiet=True)


@pytest.mark.slow
def test_sigterm_then_rerun_gives_the_same_output(tmp_path):
    """A real kill: the CLI terminated mid-sweep keeps whole chunks, and the same command finishes the sweep."""
    text = SWEEP.replace('"controller.encoder_counts" = [8000]', '"run.duration_s" = [8.0]')   # ~45 ms a run
    (tmp_path / "s.toml").write_text(text, encoding="utf-8")
    run_sweep(tmp_path / "s.toml", tmp_path / "ref.parquet", workers=1, quiet=True)
    folder = tmp_path / "r.parquet.chunks"
    args = [*CCGEN, "sweep", "s.toml", "--output", "r.parquet", "--workers", "1", "--chunk-size", "1"]
    proc = subprocess.Popen(args, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while len(list(folder.glob("runs-*.parquet"))) < 3:
            assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended before it was killed"
            time.sleep(0.01)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    kept = len(list(folder.glob("runs-*.parquet")))
    assert 3 <= kept < 12 and not list(folder.glob(".*")) and not (tmp_path / "r.parquet").exists()
    r = ccgen("sweep", "s.toml", "--output", "r.parquet", "--workers", "1", "--chunk-size", "1", cwd=tmp_path)
    assert r.returncode == 0 and f"{kept} of 12 runs already done" in r.stderr, r.stderr
    assert (tmp_path / "r.parquet").read_bytes() == (tmp_path / "ref.parquet").read_bytes()


def test_a_goal_outside_the_workspace_is_refused_before_any_run(tmp_path):
    """(170, 10) deg cannot be assembled (the model's NO_ASSEMBLY): refused at the start, not after run 0."""
    (tmp_path / "s.toml").write_text(f'experiment = "{PAPER}"\n[grid]\n'
                                     f'"controller.goal_deg" = [[30.0, 180.0], [170.0, 10.0]]\n', encoding="utf-8")
    r = ccgen("sweep", "s.toml", "--output", "o.parquet", "--workers", "1", cwd=tmp_path)
    assert r.returncode == 2 and "run 1: [controller].goal_deg" in r.stderr and "NO_ASSEMBLY" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "o.parquet.chunks").exists()


@pytest.mark.slow      # starts a Dask cluster (several processes): make test, not the quick tier
def test_quiet_prints_nothing_even_when_the_model_is_generated(tmp_path):
    """Issue 21 item 9: `--quiet` printed generation's progress lines; docs/sweeps.md says nothing but errors."""
    for name in ("mylink.toml", "mylink_pd.toml"):      # a user's mechanism: generated into tmp_path/generated
        (tmp_path / name).write_bytes((ROOT / "tests" / "data" / name).read_bytes())
    (tmp_path / "s.toml").write_text('experiment = "mylink_pd.toml"\n[grid]\n"controller.kp" = [4.0, 6.0]\n')
    r = ccgen("sweep", "s.toml", "--output", "r.parquet", "--workers", "1", "--quiet", cwd=tmp_path, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "generated" / "mylink" / "manifest.json").is_file()    # it did generate
    assert r.stdout == "" and r.stderr == "", (r.stdout, r.stderr)
    assert pq.read_table(tmp_path / "r.parquet").num_rows == 2
