"""test_rtloop.py - the real-time loop: builds warning-free, runs 1 s at 1 kHz, prints statistics, refuses bad input."""
from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
import sys
import time

import pytest

from codegen import pipeline
from helpers import ROOT
from codegen.runtime import compile as build_mod
from codegen.spec import experiment
from codegen.spec import mechanism
from codegen.spec import contract
from codegen.runtime import rt_loop as rtloop

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: builds and runs the real-time loop

PAPER = ROOT / "experiments" / "paper.toml"
COMPILERS = [c for c in ("cc", "gcc", "clang") if shutil.which(c)]
# The real-time loop against the simulator after 1 s: see test_final_q_near_simulation.
Q_TOL = 1e-3     # rad (0.057 deg); the loop travels about 1 rad from q0 to the goal
STAT_ROW = re.compile(r"^(jitter_us|exec_us)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\S+)$")
COUNT = re.compile(r"^(misses|steps|skipped_periods)\s+(\d+)$")
NONZERO = re.compile(r"^nonzero_status\s+(\d+)((?:\s+[A-Z_]+=\d+)*)$")
VECTOR = re.compile(r"^(q_final_rad|goal_rad|q_error_deg)((?:\s+\S+)+)$")


@pytest.fixture(scope="module")
def rpdr():
    return mechanism.load("rpdr")


@pytest.fixture(scope="module")
def built(rpdr, tmp_path_factory):
    """(program, its config exported from experiments/paper.toml), in a private directory."""
    out = tmp_path_factory.mktemp("rt")
    exe = pipeline.rt_loop_for(rpdr, out)
    cfg = out / "paper.cfg"
    cfg.write_text(rtloop.export_config(experiment.load(PAPER)), encoding="utf-8")
    return exe, cfg


def parse(stdout: str) -> dict:
    """The statistics lines of a run's output."""
    stats: dict = {}
    for line in stdout.splitlines():
        line = line.strip()
        if m := STAT_ROW.match(line):
            stats[m[1]] = [float(m[i]) for i in range(2, 6)]
        elif m := COUNT.match(line):
            stats[m[1]] = int(m[2])
        elif m := NONZERO.match(line):
            stats["nonzero_status"] = int(m[1])
            stats["by_status"] = {k: int(v) for k, v in (kv.split("=") for kv in m[2].split())}
        elif m := VECTOR.match(line):
            stats[m[1]] = [float(x) for x in m[2].split()]
    return stats


@pytest.fixture(scope="module")
def one_second(built, tmp_path_factory):
    """`--rate 1000 --duration 1` on the paper's experiment: (completed process, parsed statistics, wall time, log)."""
    exe, cfg = built
    log = tmp_path_factory.mktemp("rtlog") / "steps.csv"
    t0 = time.monotonic()
    run = subprocess.run([str(exe), "--config", str(cfg), "--rate", "1000", "--duration", "1", "--log", str(log)],
                         capture_output=True, text=True, timeout=60)
    return run, parse(run.stdout), time.monotonic() - t0, log


def test_runs_one_second_and_prints_statistics(one_second):
    run, stats, wall, _ = one_second
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stderr == ""
    for key in ("jitter_us", "exec_us", "misses", "steps", "skipped_periods", "nonzero_status",
                "q_final_rad", "goal_rad", "q_error_deg"):
        assert key in stats, f"no {key} line in:\n{run.stdout}"
    for key in ("jitter_us", "exec_us"):
        lo, median, p99, hi = stats[key]
        assert 0.0 <= lo <= median <= p99 <= hi, (key, stats[key])
    assert stats["exec_us"][0] > 0.0
    # every one of the 1000 periods was either stepped or skipped (the plant moved on through a stall)
    assert abs(stats["steps"] + stats["skipped_periods"] - 1000) <= 1
    assert stats["steps"] >= 500, "the loop kept up less than half the time"
    assert 0 <= stats["misses"] <= stats["steps"]
    assert stats["nonzero_status"] == sum(stats["by_status"].values())
    assert wall >= 0.99, f"1000 periods at 1 kHz took {wall:.3f} s: not paced in real time"


def test_says_whether_realtime_was_granted(one_second):
    out = one_second[0].stdout
    assert re.search(r"^realtime: (SCHED_FIFO priority \d+|not SCHED_FIFO: sched_setscheduler: .+)$", out, re.M), out
    assert re.search(r"^realtime: (memory locked \(mlockall|memory not locked: mlockall: .+)", out, re.M), out


def test_log_has_one_row_per_step(one_second):
    _, stats, _, log = one_second
    with open(log, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == stats["steps"]
    assert list(rows[0]) == ["period", "jitter_ns", "exec_ns", "dt_ns", "status"]
    periods = [int(r["period"]) for r in rows]
    assert periods == sorted(set(periods)) and periods[-1] <= 999
    assert int(rows[0]["dt_ns"]) == 1_000_000 * (periods[0] + 1)      # the first sample gets the nominal dt
    assert all(int(r["exec_ns"]) > 0 and int(r["jitter_ns"]) >= 0 for r in rows)


def test_final_q_near_simulation(one_second, lib):
    """The final q is the simulated run's at t = 1 s, within Q_TOL, not exactly.

    The plant is the same RK4 code advancing exactly one period per period in
    both, but the real-time controller gets dt = the measured wake-to-wake
    interval (codegen.runtime.simulate.simulate uses the nominal period): the filtered
    velocity estimate (q_m - q_m,prev) / dt and its gain 1 - exp(-2 pi fc dt) see
    the jitter, and a stall makes a late sample. Observed here: 2e-5 rad under
    SCHED_FIFO, under 1e-4 rad without it on a loaded machine.
    """
    from codegen.runtime.simulate import simulate
    _, stats, _, _ = one_second
    exp = experiment.load(PAPER)
    sim = simulate(exp, lib)
    k = 1000
    assert sim.t[k] == pytest.approx(1.0)
    assert stats["goal_rad"] == pytest.approx(list(exp.goal), abs=1e-8)
    for got, want in zip(stats["q_final_rad"], sim.q[k]):
        assert abs(got - want) <= Q_TOL, (stats["q_final_rad"], list(sim.q[k]))
    # and it is not still at the start: it travelled most of the way to the goal
    assert max(abs(g - q) for g, q in zip(stats["q_final_rad"], exp.goal)) < math.radians(1.0)
    assert "SAFE_WATCHDOG" not in stats["by_status"]


@pytest.mark.parametrize("args, message", [
    (["--rate"], "--rate: needs a value"),
    (["--rate", "abc"], "--rate: expected a rate"),
    (["--rate", "0"], "--rate: expected a rate"),
    (["--rate", "1e6"], "--rate: expected a rate"),
    (["--rate", "nan"], "--rate: expected a rate"),
    (["--duration", "-1"], "--duration: expected a positive duration"),
    (["--duration", "inf"], "--duration: expected a positive duration"),
    (["--duration", "1e-6"], "0 steps; 1 to 10000000 are allowed"),
    (["--bogus"], "--bogus: unknown option"),
    (["--log", "/nonexistent-dir/x.csv"], "--log: /nonexistent-dir/x.csv: cannot write"),
])
def test_bad_option_exits_2(built, args, message):
    exe, cfg = built
    run = subprocess.run([str(exe), "--config", str(cfg), *args], capture_output=True, text=True, timeout=30)
    assert run.returncode == 2, run.stdout + run.stderr
    assert message in run.stderr
    assert "steps" not in run.stdout         # refused before the loop


def test_missing_config_option_exits_2(built):
    run = subprocess.run([str(built[0])], capture_output=True, text=True, timeout=30)
    assert run.returncode == 2 and "--config: is required" in run.stderr and "usage:" in run.stderr


def test_help_exits_0(built):
    run = subprocess.run([str(built[0]), "--help"], capture_output=True, text=True, timeout=30)
    assert run.returncode == 0 and run.stdout.startswith("usage: rpdr_rt_loop --config FILE")


def _edit(key: str, value: str | None):
    """A config edit: `key value` instead of the key's line (None: drop the line)."""
    def f(text: str) -> str:
        lines = [ln for ln in text.splitlines() if not ln.startswith(f"{key} ")]
        return "\n".join(lines + ([f"{key} {value}"] if value is not None else [])) + "\n"
    return f


@pytest.mark.parametrize("edit, message", [
    (_edit("kp", "10.0"), "kp: expected 2 values, got 1"),
    (_edit("kv", "0.65 nan"), "kv: expected a number, got 'nan'"),
    (_edit("kv", "0.65 1e999"), "kv: expected a number, got '1e999'"),
    (_edit("law", "pid"), "law: expected one of pd_simple_gravity, pd_full_gravity; got 'pid'"),
    (_edit("encoder_counts", "1.5"), "encoder_counts: expected a whole number >= 0, got '1.5'"),
    (_edit("watchdog_limit", "99999999999"), "watchdog_limit: expected a whole number >= 0"),
    (_edit("goal", None), "missing key 'goal'"),
    (lambda t: t + "kp 1 1\n", "kp: given twice"),
    (lambda t: t + "foo 1\n", "foo: unknown key"),
    (_edit("mechanism", "fourbar"), "this program runs mechanism 'rpdr', not 'fourbar'"),
    (lambda t: t + "x" * 600 + "\n", "line longer than"),
    (lambda t: t + "kp" + " 1" * 70 + "\n", "more than 63 values"),
    (_edit("q0", "3.14159 0.0"), "rpdr_plant_init refused the configuration: the loop cannot be closed"),
    (_edit("kp", "-1.0 10.0"), "rpdr_controller_init refused the configuration: a configuration value is invalid"),
    (_edit("step_s", "0.0"), "step_s: expected a positive step"),
    (_edit("rate_hz", "0.5"), "rate_hz: 0.5 Hz is outside"),
    (lambda t: "\0", "missing key 'mechanism'"),
])
def test_bad_config_exits_2(built, tmp_path, edit, message):
    exe, cfg = built
    bad = tmp_path / "bad.cfg"
    bad.write_text(edit(cfg.read_text(encoding="utf-8")), encoding="utf-8")
    run = subprocess.run([str(exe), "--config", str(bad), "--duration", "0.01"], capture_output=True, text=True,
                         timeout=30)
    assert run.returncode == 2, run.stdout + run.stderr
    assert message in run.stderr, run.stderr
    assert str(bad) in run.stderr            # the message names the file


def test_nonexistent_config_exits_2(built, tmp_path):
    run = subprocess.run([str(built[0]), "--config", str(tmp_path / "nope.cfg")], capture_output=True, text=True,
                         timeout=30)
    assert run.returncode == 2 and "cannot open the config: No such file or directory" in run.stderr


def test_export_config_lists_every_key_once():
    exp = experiment.load(PAPER)
    text = rtloop.export_config(exp)
    assert text.startswith("# Generated by ccgen ") and "do not edit" in text.splitlines()[0]
    lines = [ln.split("#")[0].split() for ln in text.splitlines() if ln.split("#")[0].strip()]
    assert [ln[0] for ln in lines] == [k.key for k in contract.KEYS]
    values = {ln[0]: ln[1:] for ln in lines}
    assert [float(x) for x in values["goal"]] == list(exp.goal)          # repr round-trips
    assert [float(x) for x in values["q0"]] == list(exp.q0)
    assert values["torque_limit"] == ["inf", "inf"] and values["region_min"] == ["-inf", "-inf"]
    assert values["law"] == ["pd_simple_gravity"] and values["velocity"] == ["filtered"]
    assert values["encoder_counts"] == ["8000"] and values["mechanism"] == ["rpdr"]


def test_source_is_generated_and_byte_identical(rpdr, tmp_path):
    """The program's C is one of the generated files (rendered with the rest, listed in the manifest), and a
    fresh interpreter (another hash seed) renders the same bytes; no absolute path."""
    committed = (ROOT / "generated" / "rpdr" / "rpdr_rt_loop.c.txt").read_text(encoding="utf-8")
    code = ("import sys; from codegen.spec import mechanism; from codegen.emit.generate import sources; "
            "from codegen.spec.mechanism import Options; "
            "sys.stdout.write(sources(mechanism.load('rpdr'), Options())['rpdr_rt_loop.c.txt'])")
    fresh = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                           env={"PYTHONHASHSEED": "12345", "PATH": "/usr/bin:/bin"}, check=True).stdout
    assert fresh == committed
    assert committed.splitlines()[0] == "/* Generated by ccgen 0.1.0 from mechanism 'rpdr' (rpdr.toml); do not edit. */"
    assert str(ROOT) not in committed and "/tmp" not in committed
    manifest = json.loads((ROOT / "generated" / "rpdr" / "manifest.json").read_text(encoding="utf-8"))
    assert "rpdr_rt_loop.c.txt" in manifest["files"]


def test_library_build_does_not_take_the_program(tmp_path):
    """The shared library is compiled from generated/<m>/*.c: the program's source (with its main and POSIX
    calls) is not among them, so the library, the C harness and the embedded build never see it."""
    gen = ROOT / "generated" / "rpdr"
    assert not contract.source_name("rpdr").endswith(".c")
    assert gen / contract.source_name("rpdr") not in build_mod.c_sources(gen)
    with pytest.raises(ValueError, match="must not be a .c name"):
        build_mod.program(gen, "rpdr_model.c", tmp_path, "x")


@pytest.mark.parametrize("compiler", COMPILERS)
def test_compiles_warning_free(compiler, built, tmp_path):
    """The program and the generated library under the strict flags plus _POSIX_C_SOURCE, with each compiler."""
    gen = ROOT / "generated" / "rpdr"
    src = tmp_path / "rpdr_rt_loop.c"       # the generated text under a C name, for the compiler
    src.write_bytes((gen / contract.source_name("rpdr")).read_bytes())
    cmd = [compiler, *build_mod.CFLAGS, *rtloop.POSIX, f"-I{gen}", "-o", str(tmp_path / "loop"), str(src),
           *[str(p) for p in build_mod.c_sources(gen)], "-lm"]
    run = subprocess.run(cmd, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stderr == "", run.stderr


def test_build_is_cached(rpdr, built):
    exe, _ = built
    mtime = exe.stat().st_mtime_ns
    assert pipeline.rt_loop_for(rpdr, exe.parent) == exe and exe.stat().st_mtime_ns == mtime


def test_build_is_content_addressed(built, tmp_path):
    """Another generated tree is another program file (the one the alias names), never an overwrite: the
    build goes through compile.program like the shared library's, keyed by the sources' hash."""
    exe, _ = built
    gen = tmp_path / "gen"
    shutil.copytree(ROOT / "generated" / "rpdr", gen)
    first = rtloop.build(gen, tmp_path / "b", "rpdr")
    assert first.is_symlink() and first.name == "rpdr_rt_loop"
    assert first.resolve().read_bytes() == exe.resolve().read_bytes()
    src = gen / contract.source_name("rpdr")
    src.write_text(src.read_text(encoding="utf-8").replace("RT_PRIORITY 80", "RT_PRIORITY 79"), encoding="utf-8")
    old_target = first.resolve()
    second = rtloop.build(gen, tmp_path / "b", "rpdr")
    assert second == first and second.resolve() != old_target and old_target.is_file()


def _command(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "codegen.cli", "rt-loop", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)


def test_command_exports_builds_and_runs(built):
    out = built[0].parent
    run = _command("--experiment", str(PAPER), "--build-dir", str(out), "--duration", "0.2")
    assert run.returncode == 0, run.stdout + run.stderr
    stats = parse(run.stdout)
    assert stats["steps"] + stats["skipped_periods"] == 200
    assert (out / "rpdr_rt_loop.cfg").read_text(encoding="utf-8") == rtloop.export_config(experiment.load(PAPER))


def test_command_build_only(built):
    out = built[0].parent
    run = _command("--experiment", str(PAPER), "--build-dir", str(out), "--build-only")
    assert run.returncode == 0, run.stderr
    assert "steps" not in run.stdout and f"built {out / 'rpdr_rt_loop'}" in run.stderr


def test_command_maps_refusal_to_exit_2(built, tmp_path):
    run = _command("--experiment", str(PAPER), "--build-dir", str(built[0].parent), "--rate", "0")
    assert run.returncode == 2
    assert "--rate: expected a rate" in run.stderr and "ccgen rt-loop: error:" in run.stderr
    run = _command("--experiment", str(tmp_path / "missing.toml"), "--build-dir", str(tmp_path))
    assert run.returncode == 2 and "no such experiment file" in run.stderr
