"""compile.py - compiling the generated C into content-addressed shared libraries and programs, via argument lists."""
from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

from codegen.files.destinations import writing_into
from codegen.spec.errors import BuildError

# how to build into another folder, for the message of one that cannot take the build
ELSEWHERE = ("build elsewhere: builds go to ./build of the current folder, so run from a folder you can write to "
             "(`ccgen build` and `ccgen rt-loop` take --build-dir DIR; Python: cg.build(..., workdir=DIR))")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
CFLAGS = ["-O2", *STRICT]
SOURCE_SUFFIXES = (".c", ".h", ".inc")


def compiler() -> list[str]:
    """The C compiler: $CC (split like a shell word list) or cc."""
    return shlex.split(os.environ.get("CC", "cc"))


def c_sources(src_dir: Path) -> list[Path]:
    """The compilable files of a generated directory, in a stable order."""
    return sorted(src_dir.glob("*.c"))


def _snapshot(src_dir: Path) -> dict[str, bytes]:
    """The generated sources of src_dir, read once: what is hashed is exactly what is compiled."""
    return {p.name: p.read_bytes() for p in sorted(src_dir.iterdir())
            if p.suffix in SOURCE_SUFFIXES and p.is_file()}


def _digest(files: dict[str, bytes], cmd: list[str]) -> str:
    h = hashlib.sha256(" ".join(cmd).encode())
    for name, data in sorted(files.items()):
        h.update(name.encode() + b"\0" + hashlib.sha256(data).digest())
    return h.hexdigest()


def _link(alias: Path, target: Path) -> bool:
    """Point the convenience name `alias` at the newest build, atomically (a symlink renamed into place).

    False where that failed: the alias is a convenience; the content-addressed file is what loads or runs.
    """
    tmp = alias.with_name(f".{alias.name}.{os.getpid()}.link")
    try:
        tmp.unlink(missing_ok=True)
        os.symlink(target.name, tmp)
        os.replace(tmp, alias)
        return True
    except OSError:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:     # a read-only folder refuses even the unlink of a missing name (EROFS)
            pass
        return False


def _compile(files: dict[str, bytes], cmd_base: list[str], out: Path, what: str) -> None:
    """Compile the .c files of the snapshot `files` with `cmd_base` into `out`, in a private folder beside it.

    The output is linked under a temporary name there and renamed into place, so
    `out` is whole or absent; compiler messages name the files, not the folder. A
    folder that cannot take the build (read-only, full) is a SpecError naming it
    and how to build elsewhere.
    """
    with writing_into(out.parent, "build folder", ELSEWHERE):
        out.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=f".build-{out.name}-", dir=out.parent))
        _compile_in(work, files, cmd_base, out, what)


def _compile_in(work: Path, files: dict[str, bytes], cmd_base: list[str], out: Path, what: str) -> None:
    """_compile's work in its private folder `work`, which is removed whatever happens."""
    try:
        for fname, data in files.items():
            (work / fname).write_bytes(data)
        tmp = work / out.name
        cmd = [*cmd_base, "-o", str(tmp), *[str(work / n) for n in sorted(files) if n.endswith(".c")], "-lm"]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as exc:
            raise BuildError(f"cannot run the C compiler {cmd[0]!r}: {exc}") from None
        if run.returncode != 0:
            raise BuildError(f"compiling {what} failed:\n{run.stderr.replace(str(work) + os.sep, '').strip()}")
        os.replace(tmp, out)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def shared_library(src_dir: Path, build_dir: Path, name: str, *, force: bool = False) -> Path:
    """Compile src_dir/*.c into build_dir/lib<name>-<hash>.so and return its path.

    The file name carries the hash of the sources and the compiler command, so a
    distinct build always has a distinct file: a process never gets a library it
    loaded earlier under the same name, and concurrent builds never write the same
    path with different contents. The sources are read once and compiled from that
    snapshot in a private folder, so the hash describes exactly what was compiled.
    build_dir/lib<name>.so is a symlink to the newest build, for linking by hand.
    """
    files = _snapshot(src_dir)
    if not any(n.endswith(".c") for n in files):
        raise BuildError(f"{src_dir}: no generated C sources (run `ccgen generate`)")
    cmd_base = [*compiler(), *CFLAGS, "-fPIC", "-shared"]
    out = build_dir / f"lib{name}-{_digest(files, cmd_base)[:16]}.so"
    if force or not out.is_file():
        _compile(files, cmd_base, out, str(src_dir))
    _link(build_dir / f"lib{name}.so", out)
    return out


def program(src_dir: Path, main: str, build_dir: Path, name: str, flags: Sequence[str] = ()) -> Path:
    """Compile src_dir/`main` (C text under any file name) with src_dir/*.c into a program; return its path.

    Content-addressed like shared_library: the program is build_dir/<name>-<hash>,
    the hash of the sources (`main` included) and the command with `flags`, built
    only when that file is missing; build_dir/<name> is a symlink to the newest
    build, and is what is returned unless it could not be made. `main` must not
    be a .c name (shared_library would compile it too); it is compiled as <name>.c.
    """
    if main.endswith(".c"):
        raise ValueError(f"{main}: a program's main source must not be a .c name (the library build takes those)")
    files = _snapshot(src_dir)
    if not any(n.endswith(".c") for n in files):
        raise BuildError(f"{src_dir}: no generated C sources (run `ccgen generate`)")
    try:
        files[f"{name}.c"] = (src_dir / main).read_bytes()
    except OSError as exc:
        raise BuildError(f"{src_dir / main}: cannot read the program's source ({exc.strerror}; "
                         "run `ccgen generate`)") from None
    cmd_base = [*compiler(), *CFLAGS, *flags]
    out = build_dir / f"{name}-{_digest(files, cmd_base)[:16]}"
    if not out.is_file():
        _compile(files, cmd_base, out, str(src_dir / main))     # the linker makes it executable (umask applied)
    alias = build_dir / name
    return alias if _link(alias, out) else out
