"""casadi_c.py - one CasADi CodeGenerator per mechanism: every registered kernel into one C file, CSE on."""
from __future__ import annotations

import tempfile
from pathlib import Path

import casadi as ca

from codegen.emit.kernel_registry import Registry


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
