"""test_harness.py - the C robustness tools of tests/c: sanitizers, valgrind, the soak (libFuzzer: `make fuzz`).

Every build goes through the Makefile's rules into build/ (never generated/ or tests/):
  build/harness/<m>-asan   tests/c/harness*.c under ASan + UBSan (+ float-divide-by-zero), no recovery
  build/harness/<m>-vg     the same harness, -O1 -g, no sanitizers, run under valgrind
  build/soak/<m>-soak      10^6 controller samples (2e5 for the spatial built-ins) against the plant with injected faults (-O2)
The jobs (build, then run) are started together on a small thread pool, so that the
valgrind runs, the soaks and the sanitizer runs overlap on a 2-core machine. The libFuzzer
target is run by `make fuzz` only (`make test` runs it after pytest), not here as well.
Timings and the soak's status table are printed (pytest -s).
"""
from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from codegen.spec.mechanism import builtin_names
from helpers import ROOT

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: sanitizers, valgrind and 10^6-sample soaks

MECHS = builtin_names()                 # every built-in, as the Makefile's C_MECHS
VALGRIND_MECHS = ["rpdr", "rrr3"]
DATA_MECHS = ["mylinkout", "rrr3out"]   # tests/data mechanisms with `outputs`, as the Makefile's DATA_C_MECHS
SOAK_SAMPLES = 1_000_000
# The spatial built-ins soak for 200 000 samples: one episode of every fault type (cycles 1-8 of 20 000; the
# last 10 % are fault-free). 10^6 would take 236 s (stewart) and 83 s (delta) of the test budget.
SPATIAL_SOAK = {"delta": 200_000, "stewart": 200_000}


def soak_samples(m: str) -> int:
    return SPATIAL_SOAK.get(m, SOAK_SAMPLES)
BUILD = ROOT / "build"

# the statuses of the headers (identical for every mechanism)
OK, INPUT, ASSEMBLY, SINGULAR, RESULT, CONFIG, NULL, CONVERGE, LATE, SAFE_REGION, SAFE_SING, WATCHDOG, BRANCH, INERTIA = range(14)
DOCUMENTED = set(range(14))

HARNESS_LINE = re.compile(r"^harness: (\d+) passed, (\d+) failed$", re.M)
VALGRIND_ERROR = re.compile(r"^==\d+== ", re.M)


# ---- jobs ---------------------------------------------------------------------------------

def _run(cmd: list[str], timeout: float, cwd: Path = ROOT) -> dict:
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired as exc:
        rc, out, err = -999, exc.stdout or "", (exc.stderr or "") + f"\n(timed out after {timeout} s)"
        out = out.decode() if isinstance(out, bytes) else out
        err = err.decode() if isinstance(err, bytes) else err
    return {"cmd": cmd, "rc": rc, "stdout": out, "stderr": err, "seconds": time.monotonic() - t0}


def _make(target: str) -> dict:
    return _run(["make", "--no-print-directory", "-s", target], timeout=600)


def _built(target: str) -> dict | None:
    """None when the build worked, else the failed make's result."""
    res = _make(target)
    return None if res["rc"] == 0 else res


# Stewart's harness runs --quick here (every group, fewer random and edge points: 313,794 checks in 11 s
# against 1,228,559 in 89 s); `make harness` runs it in full.
QUICK_HARNESS = {"stewart"}


def job_asan(m: str) -> dict:
    fail = _built(f"build/harness/{m}-asan")
    quick = ["--quick"] if m in QUICK_HARNESS else []
    return fail or _run([str(BUILD / "harness" / f"{m}-asan"), *quick], timeout=900)


def job_data_asan(m: str) -> dict:
    fail = _built(f"build/data-harness/{m}-asan")
    return fail or _run([str(BUILD / "data-harness" / f"{m}-asan")], timeout=900)


def job_valgrind(m: str) -> dict:
    fail = _built(f"build/harness/{m}-vg")
    return fail or _run(["valgrind", "-q", "--error-exitcode=1", "--leak-check=full",
                         str(BUILD / "harness" / f"{m}-vg"), "--no-fork", "--quick"], timeout=1200)


def job_soak(m: str) -> dict:
    fail = _built(f"build/soak/{m}-soak")
    if fail:
        return fail
    log = BUILD / "soak" / f"{m}.bin"
    res = _run([str(BUILD / "soak" / f"{m}-soak"), str(log), str(soak_samples(m))], timeout=600)
    res["log"] = log
    return res


JOBS = {}
for _m in MECHS:
    JOBS[("asan", _m)] = job_asan
    JOBS[("soak", _m)] = job_soak
for _m in VALGRIND_MECHS:
    JOBS[("valgrind", _m)] = job_valgrind
for _m in DATA_MECHS:
    JOBS[("asan", _m)] = job_data_asan


def _needed(key) -> bool:
    kind = key[0]
    if kind == "asan":
        return shutil.which("clang") is not None
    if kind == "valgrind":
        return shutil.which("valgrind") is not None and shutil.which("gcc") is not None
    return shutil.which("cc") is not None


@pytest.fixture(scope="module")
def jobs(request) -> dict:
    """Start the jobs the selected tests need, all at once, two at a time."""
    selected = set()
    for item in request.session.items:
        key = getattr(item, "callspec", None) and item.callspec.params.get("job")
        if key in JOBS:
            selected.add(key)
    keys = [k for k in JOBS if k in selected and _needed(k)]
    # longest first: valgrind rrr3, the soaks
    order = {"valgrind": 0, "soak": 1, "asan": 2}
    keys.sort(key=lambda k: (order[k[0]], k[1] != "rrr3"))
    pool = ThreadPoolExecutor(max_workers=max(2, min(4, os.cpu_count() or 2)))
    futures: dict = {k: pool.submit(JOBS[k], k[1]) for k in keys}
    yield futures
    pool.shutdown(wait=True)


def result(jobs: dict, key) -> dict:
    if key not in jobs:
        pytest.skip(f"{key[0]} not available on this machine")
    fut: Future = jobs[key]
    res = fut.result()
    if res["cmd"][0] == "make":
        pytest.fail(f"build failed: {' '.join(res['cmd'])}\n{res['stdout'][-3000:]}\n{res['stderr'][-3000:]}")
    return res


def _failures(text: str, limit: int = 60) -> str:
    lines = [ln for ln in text.splitlines()
             if ln.startswith(("FAIL", "  in ")) or "runtime error" in ln or "ERROR: AddressSanitizer" in ln
             or ln.startswith("SUMMARY:")]
    more = f"\n... {len(lines) - limit} more lines" if len(lines) > limit else ""
    return "\n".join(lines[:limit]) + more


# ---- the sanitizer harness ------------------------------------------------------------------

@pytest.mark.parametrize("job", [("asan", m) for m in MECHS + DATA_MECHS], ids=MECHS + DATA_MECHS)
def test_harness_under_sanitizers(jobs, job):
    """Every entry point on the edge vectors, ASan + UBSan + float-divide-by-zero, no recovery."""
    res = result(jobs, job)
    match = HARNESS_LINE.search(res["stdout"])
    assert match, f"no closing line (rc {res['rc']}):\n{res['stdout'][-2000:]}\n{res['stderr'][-3000:]}"
    passed, failed = int(match[1]), int(match[2])
    print(f"\n  {job[1]}: sanitizer harness {passed} passed, {failed} failed in {res['seconds']:.1f} s", end="")
    assert passed > 50_000, "the harness ran far fewer checks than it should"
    assert failed == 0 and res["rc"] == 0, \
        f"{job[1]}: {failed} harness checks failed (rc {res['rc']}):\n{_failures(res['stderr'])}"


@pytest.mark.parametrize("job", [("valgrind", m) for m in VALGRIND_MECHS], ids=VALGRIND_MECHS)
def test_harness_under_valgrind(jobs, job):
    """The same harness, -O1 -g without sanitizers, under valgrind --error-exitcode=1."""
    res = result(jobs, job)
    errors = [ln for ln in res["stderr"].splitlines() if VALGRIND_ERROR.match(ln)]
    match = HARNESS_LINE.search(res["stdout"])
    assert match, f"no closing line (rc {res['rc']}):\n{res['stdout'][-2000:]}\n{res['stderr'][-3000:]}"
    passed, failed = int(match[1]), int(match[2])
    print(f"\n  {job[1]}: valgrind harness {passed} passed, {failed} failed, "
          f"{len(errors)} valgrind lines in {res['seconds']:.1f} s", end="")
    assert not errors, "valgrind reported errors:\n" + "\n".join(errors[:80])
    assert failed == 0 and res["rc"] == 0, \
        f"{job[1]}: valgrind is clean, but {failed} harness checks failed:\n{_failures(res['stderr'])}"


# ---- the soak -----------------------------------------------------------------------------------

FAULTS = ["none", "nan_short", "nan_long", "jump_small", "jump_big", "jump_singular", "drop", "drop_burst", "stuck"]
F = {name: k for k, name in enumerate(FAULTS)}
EPISODE_LEN = {"nan_short": 5, "nan_long": 25, "jump_small": 200, "jump_big": 100, "jump_singular": 50,
               "drop": 20, "drop_burst": 15, "stuck": 300}
CYCLE, FAULT_AT = 20000, 5000      # tests/c/soak.c's schedule: one episode per cycle, kicked 60 samples before


def read_soak(path: Path):
    raw = path.read_bytes()
    assert raw[:8] == b"CCSOAK1\0", "not a soak log"
    n, rec_size = struct.unpack_from("<ii", raw, 8)
    (count,) = struct.unpack_from("<q", raw, 16)
    (period,) = struct.unpack_from("<d", raw, 24)
    watchdog, singular = struct.unpack_from("<ii", raw, 32)
    goal = np.frombuffer(raw, "<f8", n, 40).copy()
    header = 40 + 8 * n
    dtype = np.dtype([("seq", "<i4"), ("status", "<i2"), ("fault", "<i2"), ("plant", "<i2"), ("flags", "<i2"),
                      ("dt_ms", "<f4"), ("t", "<f8"), ("q", "<f8", (n,)), ("qdot", "<f8", (n,)),
                      ("qm", "<f8", (n,)), ("u", "<f8", (n,))])
    assert dtype.itemsize == rec_size, "the record layout differs from tests/c/soak.c's"
    assert len(raw) == header + count * rec_size, "the file length does not match the record count"
    rec = np.frombuffer(raw, dtype, count, header)
    return dict(n=n, count=count, period=period, watchdog=watchdog, singular=bool(singular), goal=goal, rec=rec)


def episodes(fault: np.ndarray):
    """(type, first, last) of every fault episode: the fault samples of one schedule cycle."""
    idx = np.flatnonzero(fault)
    out = []
    for c in np.unique(idx // CYCLE):
        e = idx[idx // CYCLE == c]
        types = set(fault[e].tolist())
        assert len(types) == 1, f"cycle {c} mixes fault types {types}"
        out.append((FAULTS[types.pop()], int(e[0]), int(e[-1])))
    return out


@pytest.mark.parametrize("job", [("soak", m) for m in MECHS], ids=MECHS)
def test_soak_with_injected_faults(jobs, job):
    """10^6 samples against the plant through NaN bursts, encoder jumps, missed samples and a stuck
    sensor: every sample logged with a documented status, the faults mapped to the expected
    statuses, the goal regained after every episode and at the end."""
    res = result(jobs, job)
    m = job[1]
    assert res["rc"] == 0, f"the soak failed (rc {res['rc']}):\n{res['stdout']}\n{res['stderr'][-3000:]}"
    log = read_soak(res["log"])
    r, goal, T = log["rec"], log["goal"], log["period"]
    st, fault = r["status"].astype(int), r["fault"].astype(int)
    print(f"\n  {m}: soak {log['count']} samples in {res['seconds']:.1f} s wall\n"
          + "\n".join("    " + ln for ln in res["stdout"].splitlines()[1:]), end="")

    # nothing lost: every sample, in order, each with a documented status
    n = soak_samples(m)
    assert log["count"] == n
    assert np.array_equal(r["seq"], np.arange(n, dtype=np.int32)), "a sample is missing or out of order"
    assert set(np.unique(st).tolist()) <= DOCUMENTED, f"undocumented statuses {set(np.unique(st)) - DOCUMENTED}"
    assert np.all(r["plant"] == OK), "the plant failed during the soak"
    for col in ("q", "qdot", "u", "t"):
        assert np.all(np.isfinite(r[col])), f"non-finite {col} in the log"
    dt = np.diff(r["t"])
    assert np.all((np.abs(dt - T) < 1e-9) | (np.abs(dt - 2 * T) < 1e-9)), "t advances by neither 1 nor 2 periods"
    missed = np.isin(fault, [F["drop"], F["drop_burst"]])
    assert np.allclose(r["dt_ms"][missed], 2e3 * T) and np.allclose(r["dt_ms"][~missed], 1e3 * T)

    # the faults and their statuses
    eps = episodes(fault)
    by_type = {name: [e for e in eps if e[0] == name] for name in EPISODE_LEN}
    for name, lst in by_type.items():
        assert len(lst) >= (5 if n == SOAK_SAMPLES else 1), f"only {len(lst)} {name} episodes"
        for _, a, b in lst:
            n_fault = np.count_nonzero(fault[a:b + 1] == F[name])
            assert n_fault == EPISODE_LEN[name], f"{name} at {a}: {n_fault} samples, not {EPISODE_LEN[name]}"
    expect = {
        "nan_short": {INPUT}, "nan_long": {INPUT}, "jump_small": {OK}, "jump_big": {SAFE_REGION},
        "jump_singular": {SAFE_SING} if log["singular"] else {OK, SAFE_REGION},
        "drop": {LATE}, "drop_burst": {LATE, WATCHDOG}, "stuck": {OK},
    }
    for name, allowed in expect.items():
        seen = set(np.unique(st[fault == F[name]]).tolist())
        assert seen <= allowed, f"{name}: statuses {seen}, expected {allowed}"
    assert np.all(np.isnan(r["qm"][np.isin(fault, [F["nan_short"], F["nan_long"]])])), "a NaN burst was not injected"
    wd = log["watchdog"]
    for _, a, b in by_type["nan_long"]:
        # every refused sample is NONFINITE_INPUT; the first good one finds the watchdog tripped
        assert st[b + 1] == WATCHDOG and r["flags"][b + 1] & 1, f"nan_long at {a}: no SAFE_WATCHDOG after it"
        assert st[b + 2] == OK, f"nan_long at {a}: the reset did not bring it back"
    for _, a, b in by_type["drop_burst"]:
        seq = st[a:b + 1]
        assert np.all(seq[:wd - 1] == LATE) and seq[wd - 1] == WATCHDOG and r["flags"][a + wd - 1] & 1, \
            f"drop_burst at {a}: {seq.tolist()}"
        assert np.all(seq[wd:] == LATE)
    for _, a, b in by_type["nan_short"]:
        assert st[b + 1] == OK, f"nan_short at {a}: not OK right after"

    # recovery: back within 1e-4 rad of the goal, with status OK, within 3 s of every episode
    err = np.abs(r["q"] - goal).max(axis=1)
    for name, a, b in eps:
        cycle_end = (a // CYCLE + 1) * CYCLE + FAULT_AT - 60          # the next kick
        window = slice(b + 3000, min(cycle_end, n))
        assert err[window].max() < 1e-4, f"{name} at {a}: |q - goal| = {err[window].max():.3g} 3 s later"
        assert np.all(st[window] == OK), f"{name} at {a}: not OK 3 s later"
    # outside the episodes, and the sample after a tripped watchdog, nothing but OK
    quiet = fault == F["none"]
    after_wd = np.zeros_like(quiet)
    for _, _a, b in by_type["nan_long"]:
        after_wd[b + 1] = True
    assert np.all(st[quiet & ~after_wd] == OK), \
        f"non-OK statuses outside the fault episodes: {np.unique(st[quiet & ~after_wd], return_counts=True)}"
    # the end: at the goal, at rest, OK
    last = r[-1]
    print(f"\n    final |q - goal| = {err[-1]:.2e} rad, |qdot| = {np.abs(last['qdot']).max():.2e} rad/s", end="")
    assert last["status"] == OK
    assert err[-1] < 1e-6 and np.abs(last["qdot"]).max() < 1e-6
    del r, log
    res["log"].unlink()            # 50-120 MB; a failing run's log stays for inspection
