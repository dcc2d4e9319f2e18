"""store.py - where a sweep's rows go: their columns and Arrow types, the resumable chunk folder, Parquet or CSV.

Columns (issue 14 §2), in order: run, grid_index, sample (int64); the swept
columns as `Point.row` names them (float64 for numbers and per-joint values,
int64, bool or string where the base value is one); settled (bool),
settle_time_s (float64, null when the run never settles), overshoot_deg,
peak_abs_u, final_error_deg (float64), worst_status (int64); then the columns
of any extras (`--certify`'s beta and certified).

The chunk folder sits beside the output, `<output>.chunks/`. Its manifest.json
names the sweep it belongs to (the sweep file's and the base experiment's
SHA-256, the library's build digest, the ccgen version, the run count, the
chunk size, the columns, the extras and the trajectory folder); each finished
chunk is one Parquet file `runs-<start>-<stop>.parquet`, written atomically
(a temporary renamed into place), so a killed sweep leaves only whole chunks.
A folder whose manifest differs is refused (SpecError naming the differences
and the folder to delete), never mixed in. The final output is written
atomically from the chunks in run order; the folder is then removed.
"""
from __future__ import annotations

import csv
import hashlib
import io
import json
import re
import shutil
from collections.abc import Sequence
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from codegen.version import __version__
from codegen.files import destinations
from codegen.files.destinations import JsonObject
from codegen.spec.errors import SpecError, shown
from codegen.spec.sweep import Sweep

MANIFEST = "manifest.json"
FORMAT = "ccgen sweep chunks 1"
KINDS = {"bool": pa.bool_(), "int64": pa.int64(), "float64": pa.float64(), "string": pa.string()}
LEADING = (("run", "int64"), ("grid_index", "int64"), ("sample", "int64"))
METRICS = (("settled", "bool"), ("settle_time_s", "float64"), ("overshoot_deg", "float64"),
           ("peak_abs_u", "float64"), ("final_error_deg", "float64"), ("worst_status", "int64"))
CHUNK_NAME = re.compile(r"runs-(\d{9})-(\d{9})\.parquet")

Columns = tuple[tuple[str, str], ...]     # (name, kind), kind one of KINDS


def swept_kinds(sweep: Sweep) -> Columns:
    """(column, kind) of every swept column: a number or per-joint value float64; an int, bool or string kept."""
    out: list[tuple[str, str]] = []
    for a in sweep.grid + sweep.random:
        if a.values and a.width is None and not isinstance(a.values[0], float):
            v = a.values[0]
            kind = "bool" if isinstance(v, bool) else "string" if isinstance(v, str) else "int64"
        else:
            kind = "float64"
        out += [(c, kind) for c in a.columns]
    return tuple(out)


def columns(sweep: Sweep, extra: Columns = ()) -> Columns:
    """Every column of the sweep's rows, in order (see the module docstring)."""
    return LEADING + swept_kinds(sweep) + METRICS + tuple(extra)


def schema(cols: Columns) -> pa.Schema:
    return pa.schema([pa.field(name, KINDS[kind], nullable=True) for name, kind in cols])


def to_table(cols: Columns, data: dict[str, list[object]]) -> pa.Table:
    """An Arrow table of the columns from lists of Python values (None is null); KeyError if one is missing."""
    return pa.Table.from_pydict({name: data[name] for name, _ in cols}, schema=schema(cols))


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def identity(sweep_path: Path, sweep: Sweep, library_digest: str, chunk_size: int, cols: Columns,
             extras: Sequence[str], keep: Path | None) -> JsonObject:
    """What a chunk folder must match to be resumed: everything that changes a row or which runs a chunk holds."""
    return {"format": FORMAT, "ccgen": __version__, "sweep_sha256": sha256(sweep_path),
            "experiment_sha256": sha256(sweep.experiment_path), "library_digest": library_digest,
            "n_runs": sweep.n_runs, "chunk_size": chunk_size, "columns": [list(c) for c in cols],
            "extras": list(extras), "keep_trajectories": None if keep is None else str(Path(keep).resolve())}


def chunk_folder(output: Path) -> Path:
    """The chunk folder of an output: `<output>.chunks` beside it."""
    output = Path(output)
    return output.with_name(output.name + ".chunks")


class ChunkStore:
    """The finished chunks of one sweep, in the folder beside its output (see the module docstring)."""

    def __init__(self, folder: Path, ident: JsonObject, cols: Columns) -> None:
        self.folder, self.ident, self.cols, self.schema = Path(folder), ident, cols, schema(cols)

    def open(self) -> dict[tuple[int, int], pa.Table]:
        """Create the folder with its manifest, or check an existing one's; the finished chunks by (start, stop)."""
        f = self.folder
        label = f"chunk folder {shown(f)}"
        if f.is_symlink() or (f.exists() and not f.is_dir()):
            raise SpecError(f"{label}: exists and is not a folder; remove it or choose another --output")
        manifest = f / MANIFEST
        if f.is_dir():
            if not manifest.is_file():
                raise SpecError(f"{label}: has no {MANIFEST}, so nothing says which sweep it holds; "
                                f"delete the folder to start afresh")
            try:
                found = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError) as exc:
                raise SpecError(f"{label}: its {MANIFEST} cannot be read ({exc}); delete the folder") from None
            differ = [k for k in sorted(set(found) | set(self.ident)) if found.get(k) != self.ident.get(k)]
            if differ:
                raise SpecError(f"{label}: holds the chunks of another sweep (it differs in {', '.join(differ)}); "
                                f"delete the folder to start afresh, or restore the sweep it was made by")
            for tmp in f.glob(".runs-*"):
                tmp.unlink()         # a temporary a kill left behind: never a finished chunk
        else:
            destinations.check_output_dir(f, "chunk folder")
            text = json.dumps(self.ident, indent=2, allow_nan=False) + "\n"
            destinations.write_file(manifest, text, "chunk folder manifest")
        return self._finished()

    def _finished(self) -> dict[tuple[int, int], pa.Table]:
        size, n = self.ident["chunk_size"], self.ident["n_runs"]
        done = {}
        for p in sorted(self.folder.iterdir()):
            m = CHUNK_NAME.fullmatch(p.name)
            if p.name == MANIFEST or p.name.startswith(f".{MANIFEST}."):
                continue
            start, stop = (int(m.group(1)), int(m.group(2))) if m else (-1, -1)
            if not m or start % size or stop != min(start + size, n):
                raise SpecError(f"chunk folder {shown(self.folder)}: {shown(p.name)} is not a chunk of this "
                                f"sweep; delete the folder to start afresh")
            try:
                t = pq.read_table(p)
            except (OSError, pa.ArrowException) as exc:
                raise SpecError(f"chunk folder {shown(self.folder)}: {shown(p.name)} cannot be read ({exc}); "
                                f"delete it to recompute that chunk") from None
            if t.schema != self.schema or t.column("run").to_pylist() != list(range(start, stop)):
                raise SpecError(f"chunk folder {shown(self.folder)}: {shown(p.name)} does not hold runs "
                                f"{start}..{stop - 1} in this sweep's columns; delete it to recompute that chunk")
            done[(start, stop)] = t
        return done

    def write(self, start: int, stop: int, table: pa.Table) -> None:
        """Keep one finished chunk, atomically."""
        destinations.write_file(self.folder / f"runs-{start:09d}-{stop:09d}.parquet", parquet_bytes(table),
                           "chunk folder")

    def remove(self) -> None:
        shutil.rmtree(self.folder)


def parquet_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def _text(v: object) -> str:
    """One CSV field: null empty, bool true/false, a float by repr (it reads back to the same double)."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def csv_text(table: pa.Table) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(table.column_names)
    for row in zip(*(table.column(c).to_pylist() for c in table.column_names)):
        w.writerow([_text(v) for v in row])
    return buf.getvalue()


def write_output(path: Path, table: pa.Table) -> None:
    """The results, atomically: CSV when the name ends in .csv, else Parquet."""
    data = csv_text(table) if Path(path).suffix.lower() == ".csv" else parquet_bytes(table)
    destinations.write_file(path, data, "--output")
