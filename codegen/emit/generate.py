"""generate.py - the pipeline as a recipe: mechanism to committed C, one call per stage."""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from codegen.emit.template_context import Options, context
from codegen.files.manifest import MANIFEST, manifest
from codegen.derive.dynamics import free_dynamics
from codegen.emit.casadi_c import emit_casadi
from codegen.emit.kernels import Registry, register
from codegen.derive.kinematics import Kinematics, kinematics
from codegen.spec.mechanism import Mechanism
from codegen.derive.reduce import Reduced, reduce
from codegen.emit.render import render, with_preamble, write_tree
from codegen.derive.sigma import Sigma, closed_form_possible, parameterization


@dataclass(frozen=True)
class Derivation:
    """The stages the C is generated from."""

    kin: Kinematics
    red: Reduced
    sig: Sigma
    registry: Registry


def derivation(mech: Mechanism, assembly: str = "default",
               stage: Callable[[str], None] = lambda label: None) -> Derivation:
    """Kinematics to CasADi kernels. Where σ has a closed form, the dependent joints' coordinates are
    their links' angles (see kinematics()), which makes the model kernels shorter."""
    link_angles = closed_form_possible(mech)
    while True:
        kin = kinematics(mech, link_angles)
        free = free_dynamics(kin)                   # SymPy: D', C', g'
        stage("derive D', C', g'")
        red = reduce(free)                          # φ, ψ_q', ρ, ρ̇; reduced D, C, g
        sig = parameterization(red, assembly)       # σ(q): closed form or Newton
        stage("reduce and sigma")
        registry = register(red, sig)               # named CasADi functions
        stage("translate to CasADi")
        if not (link_angles and registry.model_angles):
            return Derivation(kin, red, sig, registry)
        link_angles = False     # a model kernel needs an angle itself: use the joint coordinates


def sources(mech: Mechanism, options: Options, progress: Callable[[str], None] | None = None) -> dict[str, str]:
    """Every generated file for `mech`, as {file name: text}; `progress` is told each stage's time."""
    clock = [time.perf_counter()]

    def stage(label: str) -> None:
        if progress:
            now = time.perf_counter()
            progress(f"{label:<32s}{now - clock[0]:6.2f} s")
            clock[0] = now

    der = derivation(mech, options.assembly, stage)
    ctx = context(mech, der.registry, der.sig, options)
    files = with_preamble(ctx["preamble"], emit_casadi(der.registry, options.real))
    stage("emit CasADi C")
    files.update(render(ctx))
    stage("render templates")
    return files


def generate(mech: Mechanism, options: Options, out_root: Path,
             progress: Callable[[str], None] | None = None) -> list[str]:
    """Write generated/<mechanism>/ and its manifest under `out_root` atomically; return the changed file names."""
    files = sources(mech, options, progress)
    files[MANIFEST] = manifest(mech, options, files)
    return write_tree(out_root / mech.name, files)
