"""test_sweep_plot.py - `ccgen sweep-plot`: cell aggregates of hand-made results files, the image, and its refusals."""
from __future__ import annotations

import csv
import statistics

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from codegen import cli
from codegen.sweep import plot as sweep_plot
from codegen.spec.errors import SpecError

KP, KV, SAMPLES = (5.0, 10.0, 20.0), (0.3, 0.65), 4


def settles(kp: float, kv: float, i: int) -> bool:
    """The made-up rule: kp 5 with kv 0.3 never settles, and draw 0 at kp 5 never does."""
    return not (kp == 5.0 and kv == 0.3) and not (kp == 5.0 and i == 0)


def rows(kp2_offset: float = 0.0) -> list[dict]:
    """24 runs of a 3 x 2 grid with 4 draws: per-joint kp, a drawn payload, known metrics."""
    out, r = [], 0
    for j, (kp, kv) in enumerate((a, b) for a in KP for b in KV):
        for i in range(SAMPLES):
            ok = settles(kp, kv, i)
            out.append({"run": r, "grid_index": j, "sample": i, "controller.kp[1]": kp,
                        "controller.kp[2]": kp + (kp2_offset if i == 1 else 0.0), "controller.kv": kv,
                        "payload.mass": 0.05 * i, "payload.point": "link3.tip", "settled": ok,
                        "settle_time_s": 1.0 / kp + kv + 0.01 * i if ok else None, "overshoot_deg": kp * 0.5 + i,
                        "peak_abs_u": kp, "final_error_deg": 0.1, "worst_status": 0 if ok else 3})
            r += 1
    return out


@pytest.fixture
def parquet(tmp_path):
    path = tmp_path / "r.parquet"
    pq.write_table(pa.Table.from_pylist(rows()), path)
    return path


def write_csv(path, table: list[dict]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        for row in table:
            w.writerow({k: "" if v is None else ("true" if v is True else "false" if v is False else v)
                        for k, v in row.items()})


def expected(kp: float, kv: float) -> tuple[float, int, int]:
    """(median settle time over the settled draws, settled, runs) of one cell, from the rule itself."""
    times = [1.0 / kp + kv + 0.01 * i for i in range(SAMPLES) if settles(kp, kv, i)]
    return (statistics.median(times) if times else float("nan")), len(times), SAMPLES


def test_cells_median_over_settled_runs_and_fraction_settled(parquet):
    mp = sweep_plot.aggregate(sweep_plot.read(parquet), "controller.kp", "controller.kv", "settle_time_s")
    assert mp.x_labels == ["5", "10", "20"] and mp.y_labels == ["0.3", "0.65"]
    for i, kp in enumerate(KP):
        for j, kv in enumerate(KV):
            med, settled, runs = expected(kp, kv)
            assert mp.runs[j, i] == runs and mp.settled[j, i] == settled and mp.valid[j, i] == settled
            if settled:
                assert mp.value[j, i] == pytest.approx(med, rel=1e-12)   # a median of the same doubles
            else:
                assert np.isnan(mp.value[j, i])                            # drawn hatched: none settled


def test_other_metric_and_one_row(parquet):
    res = sweep_plot.read(parquet)
    mp = sweep_plot.aggregate(res, "controller.kp[1]", None, "overshoot_deg")
    # overshoot = kp/2 + i over i = 0..3 and both kv: the median of {kp/2 + i} is kp/2 + 1.5
    assert mp.value.shape == (1, 3) and list(mp.value[0]) == [kp / 2 + 1.5 for kp in KP]
    assert list(mp.runs[0]) == [8, 8, 8]


def test_csv_reads_the_same_with_empty_fields_as_null(parquet, tmp_path):
    path = tmp_path / "r.csv"
    write_csv(path, rows())
    a = sweep_plot.aggregate(sweep_plot.read(parquet), "controller.kp", "controller.kv", "settle_time_s")
    b = sweep_plot.aggregate(sweep_plot.read(path), "controller.kp", "controller.kv", "settle_time_s")
    assert np.array_equal(a.value, b.value, equal_nan=True) and np.array_equal(a.settled, b.settled)
    # a column with no value at all (nothing settled) reads as null in a CSV: a number column of NaN
    none = [dict(r, settled=False, settle_time_s=None) for r in rows()]
    write_csv(tmp_path / "none.csv", none)
    c = sweep_plot.aggregate(sweep_plot.read(tmp_path / "none.csv"), "controller.kp", "controller.kv",
                             "settle_time_s")
    assert np.all(np.isnan(c.value)) and not c.settled.any()


def test_per_joint_key_by_name_only_when_joints_agree(tmp_path):
    path = tmp_path / "r.parquet"
    pq.write_table(pa.Table.from_pylist(rows(kp2_offset=1.0)), path)
    res = sweep_plot.read(path)
    with pytest.raises(SpecError, match=r"differs between its joints in 6 of 24 rows.*controller\.kp\[1\]"):
        sweep_plot.aggregate(res, "controller.kp", "controller.kv", "settle_time_s")
    assert sweep_plot.aggregate(res, "controller.kp[2]", "controller.kv", "settle_time_s").x_labels == \
        ["5", "6", "10", "11", "20", "21"]


def test_drawn_axis_is_binned(tmp_path):
    table = [dict(r, **{"payload.mass": 0.0005 * k}) for k, r in enumerate(rows() * 3)]  # 72 values, 0..0.0355
    path = tmp_path / "r.parquet"
    pq.write_table(pa.Table.from_pylist(table), path)
    mp = sweep_plot.aggregate(sweep_plot.read(path), "payload.mass", None, "settle_time_s")
    assert len(mp.x_labels) == sweep_plot.BINS and int(mp.runs.sum()) == 72
    # equal-width bins over [0, 0.0355]: bin k holds the values in [k, k + 1) · 0.00355, the last one closed
    hi = 0.0005 * 71                      # the largest value as the file holds it (the top edge)
    edges = [hi * k / 10 for k in range(11)]
    want = [sum(1 for k in range(72) if edges[b] <= 0.0005 * k < edges[b + 1] or (b == 9 and 0.0005 * k == hi))
            for b in range(10)]
    assert list(mp.runs[0]) == want


def test_defaults_are_the_first_two_swept_numeric_keys(parquet):
    assert sweep_plot.default_axes(sweep_plot.read(parquet)) == ("controller.kp", "controller.kv")


def test_summary(parquet):
    s = sweep_plot.summary(sweep_plot.read(parquet))
    times = [1.0 / kp + kv + 0.01 * i for kp in KP for kv in KV for i in range(SAMPLES) if settles(kp, kv, i)]
    assert s["runs"] == 24 and s["settled"] == len(times) == 19
    assert s["median_settle_time_s"] == pytest.approx(statistics.median(times), rel=1e-12)
    assert s["worst_status"] == {"0": 19, "3": 5}


def test_cli_writes_a_deterministic_png(parquet, tmp_path):
    outs = [tmp_path / "a.png", tmp_path / "b.png"]
    for out in outs:
        assert cli.main(["sweep-plot", str(parquet), "--x", "controller.kp", "--y", "controller.kv",
                         "--metric", "settle_time_s", "--output", str(out)]) == 0
    data = outs[0].read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data == outs[1].read_bytes()
    assert b"tIME" not in data                          # no time chunk in the PNG
    import matplotlib.image as mpimg
    img = mpimg.imread(outs[0])
    rgb = img[:, :, :3]
    assert ((rgb.max(axis=2) - rgb.min(axis=2)) > 0.25).sum() > 5000      # coloured cells were drawn
    svg = [tmp_path / "a.svg", tmp_path / "b.svg"]
    for out in svg:
        assert cli.main(["sweep-plot", str(parquet), "--output", str(out)]) == 0
    assert svg[0].read_bytes() == svg[1].read_bytes()


@pytest.mark.parametrize("args, message", [
    (["--x", "controller.kd"], "no column 'controller.kd'; the columns are: run, grid_index"),
    (["--x", "payload.point"], "--x 'payload.point' is not numeric (text); numeric columns: run"),
    (["--x", "controller.kp", "--metric", "settle_time"], "no metric column 'settle_time'"),
    (["--x", "controller.kv", "--y", "controller.kv"], "--x and --y name the same column"),
])
def test_cli_refuses_bad_columns(parquet, tmp_path, capsys, args, message):
    assert cli.main(["sweep-plot", str(parquet), *args, "--output", str(tmp_path / "m.png")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "m.png").exists()


def test_cli_refuses_bad_files(tmp_path, capsys):
    out = str(tmp_path / "m.png")
    (tmp_path / "junk.parquet").write_bytes(b"not parquet at all")
    (tmp_path / "zero.csv").write_bytes(b"")
    pq.write_table(pa.Table.from_pylist(rows()).slice(0, 0), tmp_path / "empty.parquet")
    pq.write_table(pa.Table.from_pylist([{k: v for k, v in r.items() if k != "settled"} for r in rows()]),
                   tmp_path / "nosettled.parquet")
    cases = [("missing.parquet", "no such results file"), ("junk.parquet", "not a readable Parquet results file"),
             ("zero.csv", "not a readable CSV results file"), ("empty.parquet", "the results file has no runs"),
             ("nosettled.parquet", "no boolean column 'settled'")]
    for name, message in cases:
        assert cli.main(["sweep-plot", str(tmp_path / name), "--output", out]) == 2, name
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "m.png").exists()


def test_report_section_table_and_maps(tmp_path):
    from codegen.figures import report
    table = [dict(r, beta=5.7 if r["sample"] % 2 else 11.4, certified=r["controller.kp[1]"] > 10.0) for r in rows()]
    path = tmp_path / "r.parquet"
    pq.write_table(pa.Table.from_pylist(table), path)
    html = report.sweep_section(sweep_plot.read(path), "controller.kp", "controller.kv", "settle_time_s",
                                status_text=lambda k: {3: "a made-up status"}.get(k, "ok"))
    assert html.startswith("<h2>Sweep</h2>")
    for cell in ("<td class='num'>24</td>", "<td>19 (79.2%)</td>", "<td>0: 19, 3 (a made-up status): 5</td>",
                 "<td>8 (33.3%)</td>", "<td>5.7 to 11.4</td>"):     # kp 20 is certified: 8 of 24 runs
        assert cell in html, cell
    times = [1.0 / kp + kv + 0.01 * i for kp in KP for kv in KV for i in range(SAMPLES) if settles(kp, kv, i)]
    assert f"<td>{statistics.median(times):.4g}</td>" in html
    assert html.count("src='data:image/png;base64,") == 2           # the settle-time map and the certified map


def test_report_refuses_a_bad_sweep_before_the_long_part(tmp_path, capsys, parquet):
    out = str(tmp_path / "r.html")
    paper = "paper"
    assert cli.main(["report", paper, "--output", out, "--sweep", str(tmp_path / "none.parquet")]) == 2
    assert "no such results file" in capsys.readouterr().err
    assert cli.main(["report", paper, "--output", out, "--sweep", str(parquet), "--x", "nope"]) == 2
    assert "no column 'nope'" in capsys.readouterr().err
    assert cli.main(["report", paper, "--output", out, "--y", "controller.kv"]) == 2
    assert "give its results with --sweep" in capsys.readouterr().err
    assert not (tmp_path / "r.html").exists()


def test_a_refusal_leaves_an_existing_image_and_the_results_alone(parquet, tmp_path, capsys):
    out = tmp_path / "m.png"
    out.write_bytes(b"precious")
    assert cli.main(["sweep-plot", str(parquet), "--x", "nope", "--output", str(out)]) == 2
    assert out.read_bytes() == b"precious" and sorted(p.name for p in tmp_path.iterdir()) == ["m.png", "r.parquet"]
    before = parquet.read_bytes()
    assert cli.main(["sweep-plot", str(parquet), "--output", str(parquet)]) == 2       # the input as the output
    assert parquet.read_bytes() == before
    capsys.readouterr()


def test_zero_one_settled_in_a_csv_is_read_as_bool(tmp_path):
    path = tmp_path / "r.csv"
    write_csv(path, [dict(r, settled=int(r["settled"])) for r in rows()])
    res = sweep_plot.read(path)
    assert res.kinds["settled"] == "bool" and int(res.columns["settled"].sum()) == 19
