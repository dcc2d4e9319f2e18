"""build.py - compiling the generated C into a shared library, via subprocess argument lists."""
from __future__ import annotations

import hashlib
import os
import shlex
import subprocess
import tempfile
from pathlib import Path

from .errors import BuildError

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
CFLAGS = ["-O2", *STRICT]


def compiler() -> list[str]:
    """The C compiler: $CC (split like a shell word list) or cc."""
    return shlex.split(os.environ.get("CC", "cc"))


def c_sources(src_dir: Path) -> list[Path]:
    """The compilable files of a generated directory, in a stable order."""
    return sorted(src_dir.glob("*.c"))


def _digest(src_dir: Path, cmd: list[str]) -> str:
    h = hashlib.sha256(" ".join(cmd).encode())
    for p in sorted(src_dir.iterdir()):
        if p.suffix in (".c", ".h", ".inc"):
            h.update(p.name.encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def shared_library(src_dir: Path, build_dir: Path, name: str, *, force: bool = False) -> Path:
    """Compile src_dir/*.c into build_dir/lib<name>.so, unless an identical build is there already.

    The library is linked under a temporary name and renamed into place, so a
    reader never sees half a file.
    """
    out = build_dir / f"lib{name}.so"
    stamp = build_dir / f"lib{name}.so.sha256"
    srcs = c_sources(src_dir)
    if not srcs:
        raise BuildError(f"{src_dir}: no generated C sources (run `ccgen generate`)")
    cmd_base = [*compiler(), *CFLAGS, "-fPIC", "-shared"]
    digest = _digest(src_dir, cmd_base)
    if not force and out.exists() and stamp.exists() and stamp.read_text() == digest:
        return out
    build_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".lib{name}.", suffix=".so", dir=build_dir)
    os.close(fd)
    cmd = [*cmd_base, "-o", tmp, *[str(s) for s in srcs], "-lm"]
    try:
        run = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as exc:
        os.unlink(tmp)
        raise BuildError(f"cannot run the C compiler {cmd[0]!r}: {exc}") from None
    if run.returncode != 0:
        os.unlink(tmp)
        raise BuildError(f"compiling {src_dir} failed:\n{run.stderr.strip()}")
    os.replace(tmp, out)
    stamp.write_text(digest)
    return out
