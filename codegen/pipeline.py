"""pipeline.py - the one build path: a mechanism and its options to a loaded, checked library or the rt-loop program.

Generated code is current exactly when its manifest (files/manifest.py) says so;
otherwise it is regenerated, and SymPy and CasADi are imported only then. The library is compiled from the generated C
into content-addressed files under the build folder, and refused unless the
binding and the library both carry the digest asked for.
"""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from codegen.files import resources
from codegen.files.locks import folder_lock
from codegen.files.manifest import staleness
from codegen.files.destinations import check_folder, writing_into
from codegen.runtime import rt_loop as rtloop
from codegen.runtime.binding import library
from codegen.runtime.ctypes_binding import Library
from codegen.runtime.compile import ELSEWHERE
from codegen.spec.errors import SpecError
from codegen.spec.mechanism import Mechanism, Options, build_digest, is_builtin


def work_roots(mech: Mechanism, workdir: Path | None = None) -> tuple[Path, Path]:
    """(generated root, build folder) of `mech`: a built-in's committed code and <workdir>/build;
    a user's file <workdir>/generated and <workdir>/build. workdir defaults to the current folder.

    In ccgen's own checkout <workdir>/generated is the built-ins' committed tree, which only `ccgen
    generate` of a built-in writes: a user's file is then generated into <workdir>/build/generated.
    """
    workdir = Path.cwd() if workdir is None else Path(workdir)
    if is_builtin(mech):
        return resources.generated(), workdir / "build"
    generated = workdir / "generated"
    if generated.resolve() == resources.generated().resolve():
        generated = workdir / "build" / "generated"
    return generated, workdir / "build"


def ensure_generated(mech: Mechanism, options: Options = Options(), generated: Path | None = None,
                     progress: Callable[[str], None] | None = None, workdir: Path | None = None) -> Path:
    """The generated root of (mech, options), (re)generated first if missing or stale.

    A built-in's committed code is never rewritten: asked for with other options
    it is generated into <build>/variants/<digest>/ instead. Call with the build
    folder's lock held when other processes may generate the same name.
    """
    if generated is None:
        generated, build = work_roots(mech, workdir)
        if is_builtin(mech) and staleness(mech, options, generated):
            if options == Options():
                raise SpecError(f"the committed generated code of {mech.name!r} is stale "
                                f"({staleness(mech, options, generated)}); run `make generate`")
            generated = build / "variants" / build_digest(mech, options)
    reason = staleness(mech, options, generated)
    if reason:
        # replaced whole: no input in it (generate() checks it too; here it comes before the progress line, so a
        # refusal is the command's one line)
        check_folder(generated / mech.name, mech.inputs, "generated folder")
        from codegen.emit.generate import generate      # SymPy and CasADi: only when generating
        if progress:
            progress(f"generating {generated / mech.name} from {mech.source} "
                     f"(assembly {options.assembly}, {options.real}): {reason}")
        generate(mech, options, generated, progress)
    return generated


def library_for(mech: Mechanism, generated: Path | None = None, build: Path | None = None,
                progress: Callable[[str], None] | None = None, options: Options = Options(),
                workdir: Path | None = None) -> Library:
    """The compiled library of (mech, options); generated first if missing or stale, and checked after loading.

    Concurrent callers (threads or processes) that share a build folder queue on its
    lock, so two same-named mechanisms never generate or build over each other.
    """
    build = _build_folder(build or work_roots(mech, workdir)[1])
    with folder_lock(build):
        root = ensure_generated(mech, options, generated, progress, workdir)
        return library(mech.name, root, build, expect=build_digest(mech, options))


def _build_folder(build: Path) -> Path:
    """`build`, made if missing; a SpecError naming it and how to build elsewhere when it cannot be made."""
    with writing_into(build, "build folder", ELSEWHERE):
        build.mkdir(parents=True, exist_ok=True)
    return build


def rt_loop_for(mech: Mechanism, build: Path | None = None, progress: Callable[[str], None] | None = None,
                workdir: Path | None = None) -> Path:
    """The rt-loop program of `mech` (default options), built from its generated C; generated first if stale.

    Returns build/<m>_rt_loop (see runtime.rtloop.build): the same generated tree and
    manifest check as library_for, then a content-addressed compile, so an unchanged
    tree is never compiled twice and a changed one never runs an old program.
    """
    build = _build_folder(build or work_roots(mech, workdir)[1])
    with folder_lock(build):
        root = ensure_generated(mech, Options(), None, progress, workdir)
        return rtloop.build(root / mech.name, build, mech.name)
