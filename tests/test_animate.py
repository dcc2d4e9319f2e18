"""test_animate.py - `ccgen animate` looked at as a user would: frames read back, the end effector found by its colour where an independent forward kinematics puts it."""
from __future__ import annotations

import math
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import numeric_rpdr
import numeric_spatial
from helpers import CCGEN, ROOT

# The end effector's pixels: the marker is drawn in pure magenta (#ff00ff) and nothing else is; the GIF's
# palette and the anti-aliased rim move a pixel's colour a little, so "magenta" is a box around it that no
# other colour drawn (blues, greys, black, white) comes near.
MAGENTA_MIN_RB, MAGENTA_MAX_G = 200, 90
# The brief's tolerance: 3 px, a third of the marker's diameter (7 pt at 80 dpi is 7.8 px); the centroid of a
# whole disc is within a fraction of a pixel of its centre, so this leaves room for a cut rim, not a wrong pose.
PIXEL_TOL = 3.0


def _frames(path: Path) -> list[np.ndarray]:
    """Every frame of a GIF as an RGB array (rows, columns, 3), read back by Pillow."""
    im = Image.open(path)
    out = []
    for k in range(im.n_frames):
        im.seek(k)
        out.append(np.asarray(im.convert("RGB")).astype(int))
    return out


def _effector_pixel(frame: np.ndarray) -> np.ndarray:
    """The centroid (column, row) of the magenta pixels, in the continuous image frame (pixel k spans
    [k, k + 1), so its centre is k + 0.5): the coordinates Layout.pixels gives."""
    r, g, b = frame[..., 0], frame[..., 1], frame[..., 2]
    rows, cols = np.nonzero((r > MAGENTA_MIN_RB) & (b > MAGENTA_MIN_RB) & (g < MAGENTA_MAX_G))
    assert len(rows) >= 15, f"the end effector's marker is not in the frame ({len(rows)} magenta pixels)"
    return np.array([cols.mean() + 0.5, rows.mean() + 0.5])


def _read(csv_path: Path) -> tuple[np.ndarray, np.ndarray, int]:
    data = np.genfromtxt(csv_path, delimiter=",", names=True)
    n = sum(1 for c in data.dtype.names if c.startswith("q") and c[1:].isdigit())
    return data["t"], np.column_stack([data[f"q{i + 1}"] for i in range(n)]), n


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The paper's run and the Delta's run, by `ccgen simulate` as a user makes them."""
    out = tmp_path_factory.mktemp("animate")
    for name in ("paper", "delta"):
        run = subprocess.run(CCGEN + ["simulate", "--experiment", str(ROOT / "experiments" / f"{name}.toml"),
                                      "--output", str(out / f"{name}.csv")], capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
    return out


def test_rpdr_end_effector_drawn_where_the_kinematics_puts_it(runs, lib, tmp_path):
    """A short GIF of the paper's run: in the first and last frames the magenta marker sits, to 3 px, where
    the independent model (numeric_rpdr: its own Newton σ and tip E) puts the end effector, mapped to
    pixels by the axes' recorded box and limits (the affine map of an equal-aspect 2D plot, written out)."""
    from codegen.figures import animate
    from codegen.spec.mechanism import load
    t, q, _ = _read(runs / "paper.csv")
    out = tmp_path / "paper.gif"
    layout = animate.render(load("rpdr"), lib, t, q, out, every=100, goal=(math.radians(30), math.radians(180)))
    frames = _frames(out)
    assert len(frames) == len(layout.frames) == 21          # rows 0, 100, ..., 2000 of 2001
    assert frames[0].shape == (layout.size[1], layout.size[0], 3) == (384, 512, 3)
    x0, y0, w, h = layout.box
    (xa, xb), (ya, yb) = layout.xlim, layout.ylim
    assert w / (xb - xa) == pytest.approx(h / (yb - ya), rel=1e-3)     # equal aspect: one metre, one length
    seen = []
    for k in (0, len(frames) - 1):
        row = layout.frames[k]
        E = numeric_rpdr.end_effector(numeric_rpdr.sigma_newton(q[row]))
        expect = np.array([x0 + (E[0] - xa) / (xb - xa) * w, layout.size[1] - (y0 + (E[1] - ya) / (yb - ya) * h)])
        got = _effector_pixel(frames[k])
        assert np.linalg.norm(got - expect) < PIXEL_TOL, (k, got, expect)
        seen.append(got)
    assert np.linalg.norm(seen[1] - seen[0]) > 50       # it moved across the picture: not a still image


@pytest.mark.slow
def test_delta_gif_renders_through_the_cli(runs, tmp_path):
    """The Delta in 3D through the CLI, as the brief's user runs it: as many frames as samples drawn, the
    same bytes as the in-process render (deterministic), and the platform's marker where the independent
    closed-form σ (numeric_spatial.delta_sigma) puts P, through the recorded 3D projection, to 3 px."""
    from codegen.figures import animate
    from codegen.pipeline import library_for
    from codegen.spec.mechanism import load
    out = tmp_path / "delta.gif"
    run = subprocess.run(CCGEN + ["animate", str(runs / "delta.csv"), "--mechanism", "delta", "--experiment",
                                  "delta", "--every", "100", "--output", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert "11/11 frames" in run.stderr                 # progress on stderr
    frames = _frames(out)
    assert len(frames) == 11                            # rows 0, 100, ..., 1000 of 1001
    mech = load("delta")
    t, q, _ = _read(runs / "delta.csv")
    again = tmp_path / "again.gif"
    layout = animate.render(mech, library_for(mech), t, q, again, every=100, goal=tuple(
        math.radians(x) for x in (38.68687496, 28.04923521, 10.01775821)), title="delta: delta.csv")
    assert again.read_bytes() == out.read_bytes()
    for k in (0, 10):
        P = numeric_spatial.delta_sigma(q[layout.frames[k]])["P"]
        assert np.linalg.norm(_effector_pixel(frames[k]) - layout.pixels(P)[0]) < PIXEL_TOL


@pytest.mark.slow
def test_mp4_without_ffmpeg_is_refused(runs, tmp_path, monkeypatch, capsys):
    """No ffmpeg (as matplotlib sees it): exit 2 before any work, a message that says to use .gif, no file."""
    from matplotlib import animation
    from codegen import cli
    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    out = tmp_path / "run.mp4"
    rc = cli.main(["animate", str(runs / "paper.csv"), "--mechanism", "rpdr", "--output", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and ".gif" in err and "ffmpeg" in err and not out.exists()


@pytest.mark.slow
def test_mp4_with_ffmpeg(runs, tmp_path):
    from matplotlib import animation
    if not animation.writers.is_available("ffmpeg"):
        pytest.skip("ffmpeg not installed")
    out = tmp_path / "run.mp4"
    args = CCGEN + ["animate", str(runs / "paper.csv"), "--mechanism", "rpdr", "--every", "200", "--output"]
    run = subprocess.run(args + [str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    data = out.read_bytes()
    assert data[4:8] == b"ftyp"                          # an ISO media file
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                            "stream=nb_read_frames,width,height", "-of", "csv=p=0", str(out)],
                           capture_output=True, text=True)
    if probe.returncode == 0:
        assert probe.stdout.strip() == "512,384,11"      # rows 0, 200, ..., 2000
    twice = tmp_path / "twice.mp4"
    assert subprocess.run(args + [str(twice)], capture_output=True).returncode == 0
    assert twice.read_bytes() == data                   # bit-exact flags, one thread: the same bytes


def _bad_inputs(d: Path) -> list[tuple[list[str], str]]:
    (d / "three.csv").write_text("t,q1,q2,q3\n0,0,0,0\n", encoding="utf-8")
    (d / "text.csv").write_text("t,q1,q2\n0,0.1,abc\n", encoding="utf-8")
    (d / "empty.csv").write_text("t,q1,q2\n", encoding="utf-8")
    (d / "back.csv").write_text("t,q1,q2\n0.1,0,2\n0.0,0,2\n", encoding="utf-8")
    paper = str(d / "paper.csv")
    return [
        (["animate", str(d / "nothing.csv"), "--mechanism", "rpdr"], "nothing.csv"),
        (["animate", str(d / "three.csv"), "--mechanism", "rpdr"], "3 coordinates"),
        (["animate", str(d / "text.csv"), "--mechanism", "rpdr"], "text.csv"),
        (["animate", str(d / "empty.csv"), "--mechanism", "rpdr"], "no rows"),
        (["animate", str(d / "back.csv"), "--mechanism", "rpdr"], "non-decreasing"),
        (["animate", paper, "--mechanism", "no_such_mechanism"], "no_such_mechanism"),
        (["animate", paper, "--mechanism", "delta"], "delta has 3"),
        (["animate", paper, "--mechanism", "rpdr", "--experiment", "delta"], "delta"),
        (["animate", paper, "--mechanism", "rpdr", "--goal-deg", "30"], "--goal-deg"),
        (["animate", paper, "--mechanism", "rpdr", "--every", "0"], "--every"),
        (["animate", paper, "--mechanism", "rpdr", "--fps", "0"], "--fps"),
        (["animate", paper, "--mechanism", "rpdr", "--every", "1", "--fps", "30"], "--every"),   # 2001 frames
    ]


@pytest.mark.slow
def test_bad_inputs_exit_2_naming_them(runs, tmp_path, capsys):
    """Each refusal: exit 2, one line naming what is wrong, and no output file."""
    from codegen import cli
    import shutil
    shutil.copy(runs / "paper.csv", tmp_path / "paper.csv")
    for args, named in _bad_inputs(tmp_path):
        out = tmp_path / "run.gif"
        rc = cli.main(args + ["--output", str(out)])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and named in err and len(err.splitlines()) == 1 and not out.exists(), (args, err)
    rc = cli.main(["animate", str(tmp_path / "paper.csv"), "--mechanism", "rpdr", "--output", str(tmp_path / "a.png")])
    assert rc == 2 and ".gif or .mp4" in capsys.readouterr().err


@pytest.mark.slow
def test_drawn_end_effector_disagreeing_with_the_c_outputs_is_refused(runs, tmp_path):
    """The Delta lists `outputs`: a C whose platform is 1 µm from the drawing's (a stand-in for a drift
    between the derivation and the compiled model) is refused, not drawn."""
    from codegen.figures import animate
    from codegen.pipeline import library_for
    from codegen.spec.errors import SpecError
    from codegen.spec.mechanism import load

    class Shifted:
        def __init__(self, lib):
            self.lib = lib

        def __getattr__(self, name):
            return getattr(self.lib, name)

        def outputs(self, q):
            poses, status = self.lib.outputs(q)
            return poses + 1e-6, status

    mech = load("delta")
    t, q, _ = _read(runs / "delta.csv")
    out = tmp_path / "x.gif"
    with pytest.raises(SpecError, match="from the generated C's outputs"):
        animate.render(mech, Shifted(library_for(mech)), t, q, out, every=500)
    assert not out.exists()
