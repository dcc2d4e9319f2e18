"""plot.py - `ccgen sweep-plot`: a sweep's results file (Parquet or CSV) as heat maps over two swept columns.

The results file has one row per run (issue 14 §2): run, grid_index, sample, one
column per swept key, settled, settle_time_s (null when the run never settled),
overshoot_deg, peak_abs_u, final_error_deg, worst_status, and with --certify beta
and certified. `read` loads it (pyarrow; no pandas), `heat_map` aggregates the runs
per (x, y) cell and draws two panels side by side:

- left: the median of the metric over the cell's runs that have a value. A null
  (settle_time_s of a run that never settled) or NaN is left out of the median
  and the cell says how many runs had a value ("k/n"); a cell where none has one
  is hatched ("none settled" for settle_time_s). A boolean metric (certified) is
  drawn as the fraction of true runs instead of a median;
- right: the fraction of the cell's runs that settled, annotated "settled/n".

Every run counts in one cell: the other swept keys and the draws are aggregated
over. A column with more than MAX_LEVELS distinct values (a drawn key) is cut into
BINS equal-width bins. A per-joint key may be named without its index
(`controller.kp`) when its joint columns are equal in every row.
"""
from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, BinaryIO

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from codegen.files.destinations import JsonObject  # noqa: E402
from codegen.spec.errors import SpecError, shown  # noqa: E402

if TYPE_CHECKING:
    import pyarrow as pa
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

MAX_LEVELS = 40          # distinct values of an axis drawn one cell each; above this, binned
BINS = 10
ANNOTATE_CELLS = 400     # cells written into (value, counts) up to this many per panel
# the result columns that are not swept keys (the swept ones are every other column)
FIXED = ("run", "grid_index", "sample", "settled", "settle_time_s", "overshoot_deg", "peak_abs_u",
         "final_error_deg", "worst_status", "beta", "certified")
# no timestamp in any format's metadata, so one results file gives one image, byte for byte
NO_DATE = {"pdf": {"CreationDate": None}, "svg": {"Date": None}, "ps": {"CreationDate": None},
           "eps": {"CreationDate": None}}


@dataclass(frozen=True)
class Results:
    """A results file's columns: name -> float array (NaN for null), bool array, or object array (strings)."""

    source: str
    columns: dict[str, np.ndarray]
    kinds: dict[str, str]           # "number", "bool" or "text"
    rows: int

    @property
    def swept(self) -> tuple[str, ...]:
        """The swept keys' columns, in file order (every column that is not a fixed one)."""
        return tuple(c for c in self.columns if c not in FIXED)

    def available(self, kind: str = "number") -> str:
        return ", ".join(c for c in self.columns if self.kinds[c] == kind) or "none"

    def column(self, name: str, what: str = "column") -> np.ndarray:
        """A numeric column as floats; `key` for a per-joint key whose `key[i]` columns agree in every row."""
        if name in self.columns:
            if self.kinds[name] != "number":
                raise SpecError(f"{self.source}: {what} '{shown(name)}' is not numeric ({self.kinds[name]}); "
                                f"numeric columns: {self.available()}")
            return self.columns[name]
        joints: list[str] = []
        while f"{name}[{len(joints) + 1}]" in self.columns:
            joints.append(f"{name}[{len(joints) + 1}]")
        if not joints:
            raise SpecError(f"{self.source}: no column '{shown(name)}'; the columns are: {', '.join(self.columns)}")
        vals = [self.column(j, what) for j in joints]
        same = np.all([(v == vals[0]) | (np.isnan(v) & np.isnan(vals[0])) for v in vals[1:]], axis=0)
        if not np.all(same):
            raise SpecError(f"{self.source}: {what} '{shown(name)}' differs between its joints in "
                            f"{int(np.count_nonzero(~same))} of {self.rows} rows; name one of {', '.join(joints)}")
        return vals[0]


def _array(col: pa.ChunkedArray) -> tuple[np.ndarray, str]:
    import pyarrow as pa
    t = col.type
    if pa.types.is_boolean(t):
        if col.null_count:
            return np.array(col.to_pylist(), dtype=object), "text"    # a bool with nulls is no truth value
        return np.asarray(col.to_numpy(zero_copy_only=False), dtype=bool), "bool"
    if pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_null(t):
        # null -> NaN (a CSV column with no value at all, settle_time_s when nothing settled, reads as null)
        return np.asarray(col.cast(pa.float64(), safe=False).to_numpy(zero_copy_only=False), dtype=float), "number"
    return np.array([None if v is None else str(v) for v in col.to_pylist()], dtype=object), "text"


def read(path: str | Path) -> Results:
    """The results file at `path`: Parquet, or CSV when its name ends in .csv; SpecError if unreadable or empty."""
    import pyarrow as pa
    p = Path(path)
    if not p.is_file():
        raise SpecError(f"{shown(p)}: no such results file")
    csv = p.suffix.lower() == ".csv"
    try:
        if csv:
            import pyarrow.csv as pcsv
            table = pcsv.read_csv(p)
        else:
            import pyarrow.parquet as pq
            table = pq.read_table(p)
    except (pa.ArrowException, ValueError, OSError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise SpecError(f"{shown(p)}: not a readable {'CSV' if csv else 'Parquet'} results file ({shown(first)})") \
            from None
    if table.num_rows == 0:
        raise SpecError(f"{shown(p)}: the results file has no runs")
    columns, kinds = {}, {}
    for name in table.column_names:
        columns[name], kinds[name] = _array(table.column(name).combine_chunks())
    for name in ("settled", "certified"):     # a CSV writer's 0/1 for a bool: read as the bool it is
        v = columns.get(name)
        if v is not None and kinds[name] == "number" and np.all((v == 0) | (v == 1)):
            columns[name], kinds[name] = v == 1, "bool"
    res = Results(shown(p), columns, kinds, table.num_rows)
    if "settled" not in columns or kinds["settled"] != "bool":
        raise SpecError(f"{res.source}: no boolean column 'settled' (without nulls): not a sweep's results file")
    return res


def default_axes(res: Results) -> tuple[str, str | None]:
    """The first two swept numeric keys (a per-joint key by its name when its joints agree): --x and --y."""
    names: list[str] = []
    for c in res.swept:
        name = c.split("[")[0] if c.endswith("]") else c
        if name in names:
            continue
        try:
            res.column(name)
        except SpecError:
            continue
        names.append(name)
    if not names:
        raise SpecError(f"{res.source}: no swept numeric column to map; the columns are: {', '.join(res.columns)}")
    return names[0], names[1] if len(names) > 1 else None


def _levels(v: np.ndarray, name: str, source: str) -> tuple[np.ndarray, list[str]]:
    """(cell index per row, tick labels): one per distinct value, or BINS equal-width bins above MAX_LEVELS."""
    if not np.all(np.isfinite(v)):
        raise SpecError(f"{source}: column '{shown(name)}' has null or non-finite values; it cannot be an axis")
    uniq = np.unique(v)
    if len(uniq) <= MAX_LEVELS:
        for digits in range(4, 18):           # as few digits as keep the labels apart
            labels = [f"{u:.{digits}g}" for u in uniq]
            if len(set(labels)) == len(labels):
                break
        return np.searchsorted(uniq, v), labels
    edges = np.linspace(uniq[0], uniq[-1], BINS + 1)
    codes = np.clip(np.searchsorted(edges, v, side="right") - 1, 0, BINS - 1)
    return codes, [f"{a:.3g}–{b:.3g}" for a, b in zip(edges[:-1], edges[1:])]


@dataclass(frozen=True)
class Map:
    """Per cell (row y, column x): runs, runs with a metric value, settled runs, and the median metric (NaN: none)."""

    x: str
    y: str | None
    metric: str
    x_labels: list[str]
    y_labels: list[str]
    runs: np.ndarray
    valid: np.ndarray
    settled: np.ndarray
    value: np.ndarray
    fraction: bool            # the metric is boolean: value is the fraction true, not a median


def aggregate(res: Results, x: str, y: str | None, metric: str) -> Map:
    """Group the runs by (x, y) cell; every other swept key and every draw is aggregated over."""
    if y is not None and y == x:
        raise SpecError(f"--x and --y name the same column '{shown(x)}'")
    if metric not in res.columns:
        raise SpecError(f"{res.source}: no metric column '{shown(metric)}'; numeric columns: {res.available()}")
    fraction = res.kinds[metric] == "bool"
    m = res.columns[metric].astype(float) if fraction else res.column(metric, "metric")
    cx, xl = _levels(res.column(x, "--x"), x, res.source)
    if y is None:
        cy, yl = np.zeros(res.rows, dtype=int), [""]
    else:
        cy, yl = _levels(res.column(y, "--y"), y, res.source)
    nx, ny = len(xl), len(yl)
    cell = cy * nx + cx
    runs = np.bincount(cell, minlength=nx * ny)
    settled = np.bincount(cell, weights=res.columns["settled"].astype(float), minlength=nx * ny).astype(int)
    ok = np.isfinite(m)
    valid = np.bincount(cell[ok], minlength=nx * ny)
    value = np.full(nx * ny, np.nan)
    order = np.argsort(cell[ok], kind="stable")
    cells, starts = np.unique(cell[ok][order], return_index=True)
    for c, chunk in zip(cells, np.split(m[ok][order], starts[1:])):
        value[c] = float(np.mean(chunk)) if fraction else float(np.median(chunk))
    shape = (ny, nx)
    return Map(x, y, metric, xl, yl, runs.reshape(shape), valid.reshape(shape), settled.reshape(shape),
               value.reshape(shape), fraction)


def _panel(fig: Figure, ax: Axes, mp: Map, data: np.ndarray, title: str, label: str, cmap: str,
           notes: np.ndarray, empty: str, limits: tuple[float, float] | None = None) -> None:
    ny, nx = data.shape
    masked = np.ma.masked_invalid(data)
    im = ax.imshow(masked, origin="lower", aspect="auto", cmap=cmap, interpolation="nearest",
                   vmin=None if limits is None else limits[0], vmax=None if limits is None else limits[1])
    fig.colorbar(im, ax=ax, label=label, shrink=0.9)
    for j in range(ny):
        for i in range(nx):
            if mp.runs[j, i] == 0:
                ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, facecolor="0.92", edgecolor="none"))
                text = "no runs"
            elif not np.isfinite(data[j, i]):
                ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, facecolor="0.85", hatch="///",
                                       edgecolor="0.45", linewidth=0))
                text = empty
            else:
                text = f"{data[j, i]:.3g}" + (f"\n{notes[j, i]}" if notes[j, i] else "")
            if nx * ny <= ANNOTATE_CELLS:
                rgb = im.cmap(im.norm(data[j, i]))[:3] if np.isfinite(data[j, i]) else (1.0, 1.0, 1.0)
                dark = 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2] < 0.5    # luminance of the cell
                ax.text(i, j, text, ha="center", va="center", fontsize=7 if nx * ny > 60 else 8,
                        color="white" if dark else "black")
    ax.set_xticks(range(nx), mp.x_labels, rotation=45 if nx > 8 or any(len(s) > 6 for s in mp.x_labels) else 0,
                  ha="right" if nx > 8 else "center", fontsize=8)
    ax.set_yticks(range(ny), mp.y_labels, fontsize=8)
    ax.set_xlabel(mp.x)
    if mp.y is not None:
        ax.set_ylabel(mp.y)
    ax.set_title(title, fontsize=10)


def draw(mp: Map, out: BinaryIO | Path, fmt: str = "png", title: str = "") -> None:
    """The two panels (median metric, fraction settled) of `mp`, written to `out` in `fmt`."""
    nx, ny = len(mp.x_labels), len(mp.y_labels)
    w, h = min(6.5, 1.5 + 0.8 * nx), min(8.0, 1.6 + 0.55 * max(ny, 3))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(2 * w + 1.5, h + 0.6), constrained_layout=True)
    try:
        counts = np.where(mp.valid < mp.runs, np.char.add(np.char.add(mp.valid.astype(str), "/"),
                                                        mp.runs.astype(str)), "")
        what = f"fraction {mp.metric}" if mp.fraction else f"median {mp.metric}"
        sub = "" if mp.fraction else "\n(over the runs with a value: k/n; hatched: none)"
        empty = "none\nsettled" if mp.metric == "settle_time_s" else "no value"
        _panel(fig, a1, mp, mp.value, what + sub, what, "viridis", counts, empty,
               (0.0, 1.0) if mp.fraction else None)
        frac = np.where(mp.runs > 0, mp.settled / np.maximum(mp.runs, 1), np.nan)
        notes = np.char.add(np.char.add(mp.settled.astype(str), "/"), mp.runs.astype(str))
        _panel(fig, a2, mp, frac, "fraction settled (settled/n)", "fraction settled", "RdYlGn", notes,
               "", (0.0, 1.0))
        fig.suptitle(title, fontsize=11)
        with matplotlib.rc_context({"svg.hashsalt": "ccgen-sweep-plot"}):     # SVG ids from a fixed salt
            fig.savefig(out, format=fmt, dpi=110, metadata=NO_DATE.get(fmt, {}))
    finally:
        plt.close(fig)


def heat_map(res: Results, x: str, y: str | None, metric: str = "settle_time_s", fmt: str = "png") -> bytes:
    """The heat-map image of `res` over (x, y), in memory."""
    mp = aggregate(res, x, y, metric)
    buf = io.BytesIO()
    draw(mp, buf, fmt, f"{Path(res.source).name}: {res.rows} runs; per cell, every draw and other swept key")
    return buf.getvalue()


def summary(res: Results) -> JsonObject:
    """Runs, fraction settled, median settle time (of the settled runs), and the worst_status counts."""
    st = res.columns.get("settle_time_s")
    settled = res.columns["settled"]
    times = st[settled & np.isfinite(st)] if st is not None and res.kinds["settle_time_s"] == "number" \
        else np.array([])
    worst: dict[str, int] = {}
    if "worst_status" in res.columns:
        for v in res.columns["worst_status"]:
            k = "null" if v is None or (isinstance(v, float) and math.isnan(v)) else \
                str(int(v)) if isinstance(v, float) and v.is_integer() else str(v)
            worst[k] = worst.get(k, 0) + 1
    return {"runs": res.rows, "settled": int(np.count_nonzero(settled)),
            "fraction_settled": float(np.mean(settled)),
            "median_settle_time_s": float(np.median(times)) if times.size else None,
            "worst_status": dict(sorted(worst.items(), key=lambda kv: (-kv[1], kv[0])))}
