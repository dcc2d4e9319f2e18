"""test_inputs_kept.py - no command overwrites a file it reads, whether named on the command line or not.

Issue 21 item 3: `sweep SWEEP --output BASE_EXPERIMENT.toml`, `sweep SWEEP --output
MECHANISM.toml`, `simulate --experiment E --output MECHANISM.toml`, `identify E
--data L --output MECHANISM.toml` and `report E --output MECHANISM.toml` each exited
0 and replaced the user's file: the same-file check knew only the paths on the
command line. Now every loaded mechanism, experiment and sweep carries `inputs`
(the files it was read from: itself, an experiment's `mechanism = "..."` file, a
sweep's experiment and its mechanism), and every command that writes checks its
outputs against them, folders included (a generated tree, a sweep's chunk folder
and kept trajectories, figures' folder). Each case: exit 2, one line naming the
output and the input, and every file byte for byte as it was.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from helpers import ROOT, ccgen

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: a CLI process per case

DATA = ROOT / "tests" / "data"
MECH = "mylink.toml"                   # a user's mechanism (not a built-in), reached through exp.toml
TRAJ = "t,q1,qd1,u1,status\n0,0.5,0,0,0\n0.001,0.5,0,0,0\n"
LOG = "t,q1,u1\n0,0.5,0\n0.001,0.5,0\n"


def _workspace(tmp: Path) -> None:
    """mylink.toml, exp.toml (its experiment, `mechanism = "mylink.toml"`), s.toml (a sweep of it) and data."""
    (tmp / MECH).write_bytes((DATA / "mylink.toml").read_bytes())
    (tmp / "exp.toml").write_bytes((DATA / "mylink_pd.toml").read_bytes())
    (tmp / "s.toml").write_text('experiment = "exp.toml"\n[grid]\n"controller.kp" = [4.0, 6.0]\n')
    (tmp / "traj.csv").write_text(TRAJ)
    (tmp / "log.csv").write_text(LOG)
    (tmp / "in.csv").write_text("q1,qd1\n0.5,0\n")
    (tmp / "r.csv").write_text("run,grid_index,sample,controller.kp,settled,settle_time_s\n0,0,0,4.0,true,0.5\n")


def _symlink(tmp: Path, link: str, target: str) -> None:
    (tmp / link).parent.mkdir(parents=True, exist_ok=True)
    os.symlink(os.path.relpath(tmp / target, (tmp / link).parent), tmp / link)


def _hard_link(tmp: Path, link: str, target: str) -> None:
    (tmp / link).parent.mkdir(parents=True, exist_ok=True)
    os.link(tmp / target, tmp / link)


def _model_and_link(tmp: Path, link: str) -> None:
    (tmp / "m.xml").write_bytes((DATA / "mjcf_fourbar.xml").read_bytes())
    _symlink(tmp, link, "m.xml")


def _included(tmp: Path) -> None:
    """main.xml, which MuJoCo reads with part.xml (an <include>) and meshes/arm.stl (a mesh asset)."""
    (tmp / "part.xml").write_bytes((DATA / "mjcf_fourbar.xml").read_bytes())
    (tmp / "meshes").mkdir()
    (tmp / "meshes" / "arm.stl").write_bytes(b"solid arm\nendsolid arm\n")
    (tmp / "main.xml").write_text('<mujoco>\n  <compiler meshdir="meshes"/>\n  <include file="part.xml"/>\n'
                                  '  <asset><mesh name="arm" file="arm.stl"/></asset>\n</mujoco>\n')


def _move(tmp: Path, name: str, folder: str) -> None:
    (tmp / folder).mkdir(parents=True)
    os.replace(tmp / name, tmp / folder / name)


def _chunks_hold_the_sweep(tmp: Path) -> None:
    folder = tmp / "r.parquet.chunks"
    folder.mkdir()
    (folder / "s.toml").write_text('experiment = "../exp.toml"\n[grid]\n"controller.kp" = [4.0, 6.0]\n')


def _mechanism_in_the_generated_tree(tmp: Path) -> None:
    _move(tmp, MECH, "generated/mylink")
    (tmp / "exp.toml").write_text((tmp / "exp.toml").read_text().replace(
        'mechanism = "mylink.toml"', 'mechanism = "generated/mylink/mylink.toml"'))


# id: (argv, setup, the input's path in tmp, the output as the message names it)
CASES = {
    # the five
    "sweep_output_is_the_base_experiment": (["sweep", "s.toml", "--output", "exp.toml"], None, "exp.toml", "exp.toml"),
    "sweep_output_is_its_mechanism": (["sweep", "s.toml", "--output", MECH], None, MECH, MECH),
    "simulate_output_is_the_mechanism": (["simulate", "--experiment", "exp.toml", "--output", MECH], None, MECH, MECH),
    "identify_output_is_the_mechanism": (["identify", "exp.toml", "--data", "log.csv", "--output", MECH], None, MECH,
                                         MECH),
    "report_output_is_the_mechanism": (["report", "exp.toml", "--output", MECH], None, MECH, MECH),
    # every other command that writes, by symlink, hard link, or into a folder
    "simulate_plot_links_to_the_mechanism": (["simulate", "--experiment", "exp.toml", "--output", "o.csv", "--plot",
                                              "fig.png"], lambda t: _symlink(t, "fig.png", MECH), MECH, "fig.png"),
    "simulate_generated_tree_holds_the_mechanism": (["simulate", "--experiment", "exp.toml", "--output", "o.csv"],
                                                    _mechanism_in_the_generated_tree, "generated/mylink/mylink.toml",
                                                    "generated/mylink"),
    "sweep_output_hard_links_the_mechanism": (["sweep", "s.toml", "--output", "r.parquet"],
                                              lambda t: _hard_link(t, "r.parquet", MECH), MECH, "r.parquet"),
    "sweep_chunk_folder_holds_the_sweep": (["sweep", "r.parquet.chunks/s.toml", "--output", "r.parquet"],
                                           _chunks_hold_the_sweep, "r.parquet.chunks/s.toml", "r.parquet.chunks"),
    "sweep_kept_trajectory_links_to_the_experiment": (
        ["sweep", "s.toml", "--output", "r.parquet", "--keep-trajectories", "kept"],
        lambda t: _symlink(t, "kept/run-000001.csv", "exp.toml"), "exp.toml", "kept"),
    "identify_plot_links_to_the_mechanism": (["identify", "exp.toml", "--data", "log.csv", "--output", "f.toml",
                                              "--plot", "f.png"], lambda t: _symlink(t, "f.png", MECH), MECH, "f.png"),
    "report_output_links_to_the_mechanism": (["report", "exp.toml", "--output", "r.html"],
                                             lambda t: _symlink(t, "r.html", MECH), MECH, "r.html"),
    "plot_output_links_to_the_mechanism": (["plot", "traj.csv", "--mechanism", MECH, "--output", "fig.png"],
                                           lambda t: _symlink(t, "fig.png", MECH), MECH, "fig.png"),
    "figures_file_links_to_the_experiments_mechanism": (
        ["figures", "--output-dir", "figs", "--experiment", "exp.toml", "--ideal", "exp.toml"],
        lambda t: _symlink(t, "figs/summary.json", MECH), MECH, "figs/summary.json"),
    "eval_output_hard_links_the_mechanism": (["eval", MECH, "--input", "in.csv", "--output", "o.csv"],
                                             lambda t: _hard_link(t, "o.csv", MECH), MECH, "o.csv"),
    "export_output_links_to_the_mechanism": (["export", MECH, "--output", "m.xml"],
                                             lambda t: _symlink(t, "m.xml", MECH), MECH, "m.xml"),
    "import_output_links_to_the_model": (["import", "m.xml", "--output", "new.toml"],
                                         lambda t: _model_and_link(t, "new.toml"), "m.xml", "new.toml"),
    "import_output_is_an_included_part": (["import", "main.xml", "--output", "part.xml"], lambda t: _included(t),
                                          "part.xml", "part.xml"),
    "import_output_is_a_mesh": (["import", "main.xml", "--output", "meshes/arm.stl"], lambda t: _included(t),
                                "meshes/arm.stl", "meshes/arm.stl"),
    "animate_output_links_to_the_experiments_mechanism": (
        ["animate", "traj.csv", "--mechanism", MECH, "--experiment", "exp.toml", "--output", "run.gif"],
        lambda t: _symlink(t, "run.gif", MECH), MECH, "run.gif"),
    "sweep_plot_output_links_to_the_results": (["sweep-plot", "r.csv", "--x", "controller.kp", "--output", "m.png"],
                                               lambda t: _symlink(t, "m.png", "r.csv"), "r.csv", "m.png"),
    "singularities_output_hard_links_the_mechanism": (["singularities", MECH, "--output", "s.json"],
                                                      lambda t: _hard_link(t, "s.json", MECH), MECH, "s.json"),
    "generate_tree_holds_the_mechanism": (["generate", "--mechanism", "gen/mylink/mylink.toml", "--output-dir", "gen"],
                                          lambda t: _move(t, MECH, "gen/mylink"),
                                          "gen/mylink/mylink.toml", "gen/mylink"),
    "rt_loop_log_is_the_experiments_mechanism": (["rt-loop", "--experiment", "exp.toml", "--log", MECH], None, MECH,
                                                 MECH),
}


def _files(root: Path) -> dict[str, bytes]:
    """Every regular file under root (symlinks not followed), by relative path: what must not change."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and not p.is_symlink()}


@pytest.mark.parametrize("case", sorted(CASES))
def test_an_output_never_overwrites_a_file_the_command_reads(tmp_path, case):
    argv, setup, source, output = CASES[case]
    _workspace(tmp_path)
    if setup is not None:
        setup(tmp_path)
    before = _files(tmp_path)
    r = ccgen(*argv, cwd=tmp_path, timeout=300)
    assert r.returncode == 2, (r.returncode, r.stderr)
    line = r.stderr.strip()
    assert "\n" not in line, line
    assert f" {output}:" in line or f" {tmp_path / output}:" in line, line       # the output, as given
    assert str((tmp_path / source).resolve()) in line or f" {source}" in line, line   # and the input it would hit
    assert "refusing" in line, line
    assert _files(tmp_path) == before            # the input, and everything else, byte for byte as it was
    assert not (tmp_path / "generated").exists() or case == "simulate_generated_tree_holds_the_mechanism"
