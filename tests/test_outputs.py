"""test_outputs.py - where ccgen writes: symlinks, FIFOs and devices are never replaced, bad paths are one line and exit 2.

Every node is made here, in tmp_path: a FIFO with os.mkfifo and a reader
thread, a private twin of /dev/null (and of /dev/full) with os.mknod as root, a
socket, a block-device node (never opened), symlinks to files in tmp_path. The
real /dev/null is never touched. The issue's cases: writing through each kind
of node, then each command that writes given a bad destination, which must be
refused before any work (nothing computed, nothing written).
"""
from __future__ import annotations

import ast
import json
import os
import socket
import stat
import subprocess
import threading
from pathlib import Path

import pytest

from codegen.files import destinations
from codegen.spec.errors import SpecError, shown
from helpers import ROOT, ccgen

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: a CLI process per destination case

EXPERIMENTS = ROOT / "experiments"
PRECIOUS = "precious,content\n1,2\n"
POINTS = "q1,q2,qd1,qd2\n0.1,2.5,0.0,0.0\n"
ROOT_ONLY = pytest.mark.skipif(os.geteuid() != 0, reason="os.mknod of a device node needs root")


def one_line_exit_2(r: subprocess.CompletedProcess, *culprits: str) -> str:
    """The run was refused: exit 2, one line on stderr naming every culprit, no traceback."""
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for c in culprits:
        assert c in lines[0], lines[0]
    return lines[0]


class Reader:
    """A thread reading a FIFO to its end (the writer blocks in open until a reader is there)."""

    def __init__(self, path: Path) -> None:
        self.data = b""
        self.thread = threading.Thread(target=self._read, args=(path,), daemon=True)
        self.thread.start()

    def _read(self, path: Path) -> None:
        with open(path, "rb") as f:
            self.data = f.read()

    def join(self) -> bytes:
        self.thread.join(timeout=60)
        assert not self.thread.is_alive()
        return self.data


def _null_twin(path: Path, minor: int = 3) -> Path:
    """A private character device node: 1,3 is what /dev/null is, 1,7 what /dev/full is."""
    os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
    return path


# ---- item 7: writing through nodes, in process ------------------------------------------

def test_symlink_is_kept_and_its_target_written(tmp_path):
    (tmp_path / "data").mkdir()
    target = tmp_path / "data" / "real.csv"
    target.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(Path("data") / "real.csv")            # relative, into another folder
    destinations.write_file(link, "new\n")
    assert link.is_symlink() and os.readlink(link) == os.path.join("data", "real.csv")
    assert target.read_text() == "new\n"
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == ["real.csv"]     # no temporary left
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "build") == ["data", "link.csv"]


def test_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "link.csv"
    link.symlink_to(tmp_path / "later.csv")
    destinations.write_file(link, b"x")
    assert link.is_symlink() and (tmp_path / "later.csv").read_bytes() == b"x"


def test_symlink_chain_to_a_fifo_is_written_in_place(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    (tmp_path / "a").symlink_to("pipe")
    (tmp_path / "b").symlink_to("a")
    reader = Reader(fifo)
    destinations.write_file(tmp_path / "b", "through two links\n")
    assert reader.join() == b"through two links\n"
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode) and (tmp_path / "b").is_symlink()


def test_fifo_is_streamed_into_not_replaced(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    reader = Reader(fifo)
    with destinations.open_output(fifo) as f:
        for k in range(1000):
            f.write(f"{k}\n")
    assert reader.join() == "".join(f"{k}\n" for k in range(1000)).encode()
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "build") == ["pipe"]


@ROOT_ONLY
def test_character_device_is_written_not_replaced(tmp_path):
    null = _null_twin(tmp_path / "null")
    before = os.lstat(null)
    destinations.write_file(null, "discarded\n")
    after = os.lstat(null)
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev and after.st_ino == before.st_ino
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "build") == ["null"]


@ROOT_ONLY
def test_write_failure_on_a_device_is_one_spec_error_and_keeps_the_node(tmp_path):
    full = _null_twin(tmp_path / "full", minor=7)          # every write: ENOSPC
    with pytest.raises(SpecError, match="writing failed: No space left on device"):
        destinations.write_file(full, b"x" * 100_000)
    assert stat.S_ISCHR(os.lstat(full).st_mode)


def test_socket_is_refused_and_kept(tmp_path):
    path = tmp_path / "sock"
    s = socket.socket(socket.AF_UNIX)
    try:
        s.bind(str(path))
        with pytest.raises(SpecError, match="is a socket"):
            destinations.write_file(path, "x")
    finally:
        s.close()
    assert stat.S_ISSOCK(os.lstat(path).st_mode)


@ROOT_ONLY
def test_block_device_is_refused_and_kept(tmp_path):
    path = tmp_path / "blk"
    os.mknod(path, stat.S_IFBLK | 0o600, os.makedev(7, 0))     # a loop-device node; never opened
    with pytest.raises(SpecError, match="is a block device"):
        destinations.write_file(path, "x")
    assert stat.S_ISBLK(os.lstat(path).st_mode)


def test_failure_inside_the_stream_leaves_the_target_whole(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text(PRECIOUS)
    with pytest.raises(RuntimeError):
        with destinations.open_output(target) as f:
            f.write("half")
            raise RuntimeError("stopped")
    assert target.read_text() == PRECIOUS
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "build") == ["out.csv"]


def test_replaced_file_keeps_its_permissions(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old")
    os.chmod(target, 0o600)
    destinations.write_file(target, "new")
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o600 and target.read_text() == "new"


# ---- item 7 through the command line --------------------------------------------------------

def test_eval_output_symlink_writes_the_target(tmp_path):
    (tmp_path / "in.csv").write_text(POINTS)
    (tmp_path / "real.csv").write_text(PRECIOUS)
    (tmp_path / "out.csv").symlink_to("real.csv")
    r = ccgen("eval", "rpdr", "--input", "in.csv", "--output", "out.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out.csv").is_symlink()
    assert (tmp_path / "real.csv").read_text().startswith("q1,q2,qd1,qd2,q3,q4,D11")


def test_eval_output_fifo_is_written_directly(tmp_path):
    (tmp_path / "in.csv").write_text(POINTS)
    fifo = tmp_path / "out.csv"
    os.mkfifo(fifo)
    reader = Reader(fifo)
    r = ccgen("eval", "rpdr", "--input", "in.csv", "--output", "out.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    text = reader.join().decode()
    assert text.splitlines()[0].startswith("q1,q2,qd1,qd2,q3,q4") and len(text.splitlines()) == 2
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


@ROOT_ONLY
def test_eval_output_private_null_device_is_kept(tmp_path):
    """The issue's case (`--output /dev/null` as root replaced /dev/null), on a private twin of the node."""
    (tmp_path / "in.csv").write_text(POINTS)
    null = _null_twin(tmp_path / "null")
    ino = os.lstat(null).st_ino
    r = ccgen("eval", "rpdr", "--input", "in.csv", "--output", null, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    st = os.lstat(null)
    assert stat.S_ISCHR(st.st_mode) and st.st_rdev == os.makedev(1, 3) and st.st_ino == ino
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "build") == ["in.csv", "null"]


# ---- item 8: bad destinations, refused before any work ---------------------------------------

@pytest.fixture()
def immutable(tmp_path):
    """A folder with the immutable attribute (chattr +i), removed again afterwards; skipped where unsupported."""
    folder = tmp_path / "frozen"
    folder.mkdir()
    try:
        r = subprocess.run(["chattr", "+i", str(folder)], capture_output=True, text=True)
    except FileNotFoundError:
        pytest.skip("no chattr")
    if r.returncode != 0:
        pytest.skip(f"chattr +i not supported here: {r.stderr.strip()}")
    try:
        yield folder
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=True)


def _bad_case(tmp_path: Path, case: str, immutable_dir: Path | None = None):
    """(argv, culprits in the message, files that must not appear) for one bad destination."""
    ideal = EXPERIMENTS / "paper_ideal.toml"
    (tmp_path / "in.csv").write_text(POINTS)
    (tmp_path / "afile").write_text(PRECIOUS)
    (tmp_path / "log.csv").write_text("t,q1,q2,u1,u2\n0,0,2,0,0\n0.001,0,2,0,0\n")
    (tmp_path / "traj.csv").write_text("t,q1,q2,qd1,qd2,u1,u2,status\n0,0,2,0,0,0,0,0\n0.001,0,2,0,0,0,0,0\n")
    sim = ["simulate", "--experiment", ideal, "--output", "sim.csv"]
    cases = {
        "eval_proc": (["eval", "rpdr", "--input", "in.csv", "--output", "/proc/ccgen-x.csv"], ["/proc"], []),
        "eval_sys": (["eval", "rpdr", "--input", "in.csv", "--output", "/sys/ccgen-x.csv"], ["/sys"], []),
        "eval_parent_is_a_file": (["eval", "rpdr", "--input", "in.csv", "--output", "afile/x.csv"],
                                  ["afile", "not a directory"], []),
        "eval_trailing_slash": (["eval", "rpdr", "--input", "in.csv", "--output", "newdir/"], ["newdir/"],
                                ["newdir"]),
        "eval_output_is_the_input": (["eval", "rpdr", "--input", "in.csv", "--output", "./sub/../in.csv"],
                                     ["in.csv", "--input"], []),
        "simulate_unknown_plot_format": (sim + ["--plot", "fig.xyz"], ["fig.xyz", "xyz", "png"], ["sim.csv"]),
        "simulate_plot_is_output": (sim + ["--plot", "sim.csv"], ["--plot", "--output"], ["sim.csv"]),
        "simulate_plot_is_output_relative": (sim + ["--plot", f"../{tmp_path.name}/sim.csv"],
                                             ["--plot", "--output"], ["sim.csv"]),
        "simulate_plot_is_a_directory": (sim + ["--plot", "."], ["--plot", "directory"], ["sim.csv"]),
        "simulate_output_is_the_experiment": (["simulate", "--experiment", "exp.toml", "--output", "exp.toml"],
                                              ["exp.toml"], []),
        "simulate_sys": (["simulate", "--experiment", ideal, "--output", "/sys/ccgen-sim.csv"], ["/sys"], []),
        "plot_unknown_format": (["plot", "traj.csv", "--output", "fig.xyz"], ["fig.xyz"], ["fig.xyz"]),
        "plot_output_is_the_trajectory": (["plot", "traj.csv", "--output", "traj.csv"], ["traj.csv"], []),
        "figures_output_dir_is_a_file": (["figures", "--output-dir", "afile"], ["--output-dir", "afile"], []),
        "figures_output_dir_in_proc": (["figures", "--output-dir", "/proc/ccgen-figs"], ["/proc"], []),
        "rtloop_build_dir_is_a_file": (["rt-loop", "--experiment", ideal, "--build-dir", "afile", "--build-only"],
                                       ["--build-dir", "afile"], []),
        "rtloop_log_parent_is_a_file": (["rt-loop", "--experiment", ideal, "--build-dir", "b", "--log",
                                         "afile/log.csv"], ["--log", "afile"], ["b"]),
        "singularities_unknown_plot_format": (["singularities", "rpdr", "--output", "s.json", "--plot", "s.xyz"],
                                              ["s.xyz"], ["s.json"]),
        "singularities_plot_is_output": (["singularities", "rpdr", "--output", "s.json", "--plot", "link.json"],
                                         ["--plot", "--output"], ["s.json"]),
        "identify_plot_is_output": (["identify", ideal, "--data", "log.csv", "--output", "f.toml",
                                     "--plot", "./f.toml"], ["--plot", "--output"], ["f.toml"]),
        "identify_unknown_plot_format": (["identify", ideal, "--data", "log.csv", "--output", "f.toml",
                                          "--plot", "f.xyz"], ["f.xyz"], ["f.toml"]),
        "identify_output_is_a_log": (["identify", ideal, "--data", "log.csv", "--output", "log.csv"],
                                     ["log.csv"], []),
        "report_proc": (["report", ideal, "--output", "/proc/ccgen-report.html"], ["/proc"], []),
        "animate_proc": (["animate", "traj.csv", "--mechanism", "rpdr", "--output", "/proc/ccgen-run.gif"],
                         ["/proc"], []),
        "animate_output_is_the_trajectory": (["animate", "traj.csv", "--mechanism", "rpdr", "--output",
                                              "./traj.csv"], ["traj.csv"], []),
        "animate_output_is_a_directory": (["animate", "traj.csv", "--mechanism", "rpdr", "--output", "."],
                                          ["directory"], []),
        "report_output_is_a_directory": (["report", ideal, "--output", "."], ["directory"], []),
        "generate_output_dir_is_a_file": (["generate", "--mechanism", "rpdr", "--output-dir", "afile"],
                                          ["--output-dir", "afile"], []),
        "build_build_dir_is_a_file": (["build", "--build-dir", "afile"], ["--build-dir", "afile"], []),
    }
    if case == "simulate_output_is_the_experiment":
        (tmp_path / "exp.toml").write_text(ideal.read_text())
    if case == "singularities_plot_is_output":
        (tmp_path / "link.json").symlink_to("s.json")
    if case == "eval_immutable_folder":
        return (["eval", "rpdr", "--input", "in.csv", "--output", immutable_dir / "x.csv"], ["frozen"], [])
    if case == "simulate_immutable_folder":
        return (sim[:-1] + [immutable_dir / "sim.csv"], ["frozen"], [])
    return cases[case]


BAD = ["eval_proc", "eval_sys", "eval_parent_is_a_file", "eval_trailing_slash", "eval_output_is_the_input",
       "simulate_unknown_plot_format", "simulate_plot_is_output", "simulate_plot_is_output_relative",
       "simulate_plot_is_a_directory", "simulate_output_is_the_experiment", "simulate_sys",
       "plot_unknown_format", "plot_output_is_the_trajectory",
       "figures_output_dir_is_a_file", "figures_output_dir_in_proc",
       "rtloop_build_dir_is_a_file", "rtloop_log_parent_is_a_file",
       "singularities_unknown_plot_format", "singularities_plot_is_output",
       "identify_plot_is_output", "identify_unknown_plot_format", "identify_output_is_a_log",
       "report_proc", "report_output_is_a_directory",
       "animate_proc", "animate_output_is_the_trajectory", "animate_output_is_a_directory",
       "generate_output_dir_is_a_file", "build_build_dir_is_a_file"]


@pytest.mark.parametrize("case", BAD)
def test_bad_destination_is_one_line_exit_2_before_any_work(tmp_path, case):
    work = tmp_path / "w"
    work.mkdir()
    argv, culprits, absent = _bad_case(work, case)
    before = {p.name: p.read_bytes() for p in work.iterdir() if p.is_file() and not p.is_symlink()}
    r = ccgen(*argv, cwd=work)
    one_line_exit_2(r, *culprits)
    after = {p.name: p.read_bytes() for p in work.iterdir() if p.is_file() and not p.is_symlink()}
    assert after == before                       # nothing written, nothing changed, no temporary left
    for name in absent:
        assert not (work / name).exists(), name
    assert not any(p.name.startswith(".") for p in work.iterdir())


@pytest.mark.parametrize("case", ["eval_immutable_folder", "simulate_immutable_folder"])
def test_immutable_folder_is_one_line_exit_2(tmp_path, immutable, case):
    argv, culprits, _ = _bad_case(tmp_path, case, immutable)
    r = ccgen(*argv, cwd=tmp_path)
    one_line_exit_2(r, *culprits)
    assert list(immutable.iterdir()) == []


def test_two_outputs_to_one_null_device_are_allowed(tmp_path):
    """Character devices are exempt from the same-file check: both outputs may be discarded."""
    if os.geteuid() != 0:
        pytest.skip("os.mknod needs root")
    null = _null_twin(tmp_path / "null")
    dests = destinations.check_output([("--output", null), ("--plot", null)])
    assert all(d.direct for d in dests)


def test_hard_link_counts_as_the_same_file(tmp_path):
    (tmp_path / "a.csv").write_text(PRECIOUS)
    os.link(tmp_path / "a.csv", tmp_path / "b.csv")
    with pytest.raises(SpecError, match="same file"):
        destinations.check_output([("--output", tmp_path / "a.csv"), ("--plot", tmp_path / "b.csv")])


@pytest.mark.parametrize("name", ["fig.png", "fig.PDF", "fig.svg", "fig"])
def test_known_image_formats_are_accepted(name):
    assert destinations.image_format(name) in ("png", "pdf", "svg")


# ---- item 9: strict JSON everywhere ---------------------------------------------------------

def strict_loads(text: str):
    """json.loads that refuses NaN, Infinity and -Infinity (which Python's parser accepts by default)."""
    def refuse(name: str):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def test_json_text_turns_non_finite_numbers_into_null_with_a_reason():
    import numpy as np
    obj = {"beta_upper": float("inf"), "beta_sampled": 2.5, "nested": {"x": float("nan")},
           "list": [1.0, float("-inf")], "array": np.array([np.inf, 1.0]), "scalar": np.float64("nan")}
    text = destinations.json_text(obj, {"beta_upper": "singular configuration in the region"})
    data = strict_loads(text)
    assert data["beta_upper"] is None and data["beta_upper_reason"] == "singular configuration in the region"
    assert data["beta_sampled"] == 2.5 and "beta_sampled_reason" not in data
    assert data["nested"] == {"x": None, "x_reason": "not a finite number (nan)"}
    assert data["list"] == [1.0, None] and "-inf" in data["list_reason"]
    assert data["array"] == [None, 1.0] and "+inf" in data["array_reason"]
    assert data["scalar"] is None and data["scalar_reason"]


def test_every_json_dump_is_strict():
    """Each json.dump/json.dumps in the product passes allow_nan=False, or goes through outputs.json_text."""
    loose = []
    for path in [*(ROOT / "codegen").rglob("*.py"), *(ROOT / "bench").rglob("*.py")]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and node.func.attr in ("dump", "dumps") and getattr(node.func.value, "id", "") == "json"):
                strict = any(k.arg == "allow_nan" and isinstance(k.value, ast.Constant) and k.value.value is False
                             for k in node.keywords)
                if not strict:
                    loose.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert loose == []


# ---- rough edge: paths in messages are printed safely --------------------------------------

def test_shown_escapes_control_characters():
    assert shown("a\x1b[31mb") == "a\\x1b[31mb"
    assert shown("a\0b\nc\td\r") == "a\\x00b\\nc\\td\\r"
    assert shown("caf\u00e9 \u2028x") == "caf\u00e9 \\u2028x"
    assert shown(os.fsdecode(b"bad\xffname")) == "bad\\xffname"
    assert shown(shown("x\x1by")) == shown("x\x1by")                  # escaping twice changes nothing
    assert shown("line1\nline2\x1b", lines=True) == "line1\nline2\\x1b"


def test_control_characters_in_paths_do_not_reach_the_terminal(tmp_path):
    (tmp_path / "afile").write_text(PRECIOUS)
    evil_in = "no\x1b[2Jsuch\nfile.csv"
    r = ccgen("eval", "rpdr", "--input", evil_in, "--output", "out.csv", cwd=tmp_path)
    line = one_line_exit_2(r, "no\\x1b[2Jsuch\\nfile.csv")
    assert "\x1b" not in r.stderr
    evil_out = "afile/\x1b]0;pwned\x07.csv"
    (tmp_path / "in.csv").write_text(POINTS)
    r = ccgen("eval", "rpdr", "--input", "in.csv", "--output", evil_out, cwd=tmp_path)
    one_line_exit_2(r, "\\x1b]0;pwned\\x07.csv")
    assert "\x1b" not in r.stderr and "\x07" not in r.stderr
    assert line


def test_control_characters_in_a_mechanism_path_are_escaped(tmp_path):
    """A message built elsewhere (the mechanism loader) is escaped where the command line prints it."""
    (tmp_path / "in.csv").write_text(POINTS)
    r = ccgen("eval", "robot\x1b[31m.toml", "--input", "in.csv", "--output", "out.csv", cwd=tmp_path)
    one_line_exit_2(r, "robot\\x1b[31m.toml")
    assert "\x1b" not in r.stderr


def test_usage_errors_are_escaped_too(tmp_path):
    r = ccgen("eval", "rpdr", "--input", "in.csv", "--output", "out.csv", "\x1b[2Jextra", cwd=tmp_path)
    assert r.returncode == 2 and "\\x1b[2Jextra" in r.stderr and "\x1b" not in r.stderr


def test_output_that_is_the_mechanism_file_is_refused(tmp_path):
    mech = tmp_path / "my.toml"
    mech.write_text((ROOT / "codegen" / "mechanisms" / "rpdr.toml").read_text())
    (tmp_path / "in.csv").write_text(POINTS)
    r = ccgen("eval", "my.toml", "--input", "in.csv", "--output", "my.toml", cwd=tmp_path)
    one_line_exit_2(r, "my.toml", "mechanism")
    assert mech.read_text() == (ROOT / "codegen" / "mechanisms" / "rpdr.toml").read_text()


def test_nul_in_an_output_path_is_a_spec_error(tmp_path):
    with pytest.raises(SpecError, match="NUL"):
        destinations.write_file(str(tmp_path / "a\0b.csv"), "x")
