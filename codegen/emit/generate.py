"""generate.py - the pipeline as a recipe: mechanism to committed C, one call per stage (CasADi's C from one
CodeGenerator per mechanism, every registered kernel into one C file, CSE on: emit_casadi)."""
from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import casadi as ca

from codegen.derive.derivation import derivation
from codegen.emit.kernel_registry import Registry
from codegen.emit.kernels_planar import kernels, with_plant_kernel
from codegen.emit.render import render, with_preamble, write_tree
from codegen.emit.template_context import context
from codegen.files.manifest import MANIFEST, manifest
from codegen.files.destinations import check_folder
from codegen.spec.mechanism import Mechanism, Options



def sources(mech: Mechanism, options: Options, progress: Callable[[str], None] | None = None) -> dict[str, str]:
    """Every generated file for `mech`, as {file name: text}; `progress` is told each stage's time."""
    clock = [time.perf_counter()]

    def stage(label: str) -> None:
        if progress:
            now = time.perf_counter()
            progress(f"{label:<32s}{now - clock[0]:6.2f} s")
            clock[0] = now

    der = derivation(mech, options, stage)
    nominal = kernels(der, stage)
    if der.link_angles and nominal.model_angles:     # the C fills q' with joint angles: see derivation()
        raise AssertionError(f"{mech.name}: a model kernel reads a dependent link angle that "
                             "derive.derivation.reads_dependent_angle did not see")
    registry = with_plant_kernel(der, nominal, stage)
    ctx = context(mech, registry, der.sig, options)
    files = with_preamble(ctx.preamble, emit_casadi(registry, options.real))
    stage("emit CasADi C")
    files.update(render(ctx))
    stage("render templates")
    return files


def generate(mech: Mechanism, options: Options, out_root: Path,
             progress: Callable[[str], None] | None = None) -> list[str]:
    """Write generated/<mechanism>/ and its manifest under `out_root` atomically; return the changed file names.

    The tree is replaced as a whole, so a mechanism file inside it is refused first (SpecError), before any work.
    """
    check_folder(out_root / mech.name, mech.inputs, "generated folder")
    return write_tree(out_root / mech.name, tree(mech, options, progress))


def tree(mech: Mechanism, options: Options, progress: Callable[[str], None] | None = None) -> dict[str, str]:
    """Every file of generated/<mechanism>/, its manifest included: what `generate` writes and `--check` compares."""
    files = sources(mech, options, progress)
    files[MANIFEST] = manifest(mech, options, files)
    return files


def emit_casadi(registry: Registry, real: str = "double") -> dict[str, str]:
    """CasADi's C for every kernel, as {file name: text}.

    The source is returned as `<m>_casadi.inc`: it is never compiled on its own but
    included by `<m>_model.c`, which scopes CasADi's unused-parameter warnings.
    The text is CasADi's own, unedited. CasADi's header is not asked for: nothing
    includes it (the model file declares what it calls), so it is not generated.
    """
    base = f"{registry.mechanism}_casadi"
    gen = ca.CodeGenerator(f"{base}.c", {
        "with_header": False,
        "casadi_int": "int",
        "casadi_real": real,
        "prefix": f"{registry.mechanism}_casadi_",
        "verbose": False,
    })
    for kernel in registry.kernels:
        gen.add(kernel.function)
    with tempfile.TemporaryDirectory(prefix="ccgen-casadi-") as tmp:
        gen.generate(tmp + "/")
        src = Path(tmp, f"{base}.c").read_text(encoding="utf-8")
    return {f"{base}.inc": src}
