"""vectors.py - host reference vectors for the embedded check: runs the host's compiled library (rpdr, delta), writes a C header.

The header holds inputs and the host's outputs for <m>_sigma, <m>_model,
<m>_controller_init + two <m>_controller_step calls, and <m>_plant_init +
one <m>_plant_step, in the build's real type. embedded/check.c compares the
Cortex-M4F's results against them under QEMU.

    python embedded/vectors.py --real double --output build/embedded/double/vectors.h
    python embedded/vectors.py --real float --generated build/embedded/float-gen \\
        --build build/embedded/float-lib --output build/embedded/float/vectors.h
    python embedded/vectors.py --mechanism delta --real float --generated build/embedded/float-gen \\
        --build build/embedded/float-lib --output build/embedded/delta-float/vectors.h
"""
from __future__ import annotations

import argparse
import ctypes
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from codegen.spec import experiment as experiment_mod  # noqa: E402
from codegen.runtime.binding import library  # noqa: E402
from codegen.runtime.simulate import configs  # noqa: E402

# Relative tolerances (normwise: max |target - host| / max |host| over each output array).
# Both sides run the same C, compiled with -std=c99 (ISO mode: no FMA contraction, and the
# host's x86-64 baseline has no FMA anyway), with IEEE binary64/binary32 arithmetic
# (FLT_EVAL_METHOD 0 on both). What differs is libm: newlib's fdlibm-derived sin, cos, acos,
# atan2, exp, tanh, pow against glibc's (nearly) correctly rounded ones, a few ulps apart.
# Those ulps pass through sigma (acos/atan2 of the loop closure) and rho, whose conditioning on
# the paper's box D is bounded by 1/|det psi_q'| with |det| >= 0.038 (README), and through up
# to 10 RK4 substeps of the plant: an amplification of 10^2 to 10^3 at most.
#   double: eps 1.1e-16 x a few ulps x 10^3 ~ 1e-13, so 1e-12 leaves a factor of ~10.
#   float:  eps 6.0e-8 x a few ulps x 10^2 ~ 1e-6 .. 1e-5; 1e-5 is the bound the float build
#           already meets against double over D (tests/test_float.py).
TOLERANCE = {"double": 1e-12, "float": 1e-5}
# The Delta's σ is in closed form (three spheres; no stopping rule), so its float build is held to the
# RPDR's bound: the same few-ulp libm differences through σ, ρ (|det ψ_q'| >= 0.02 over its test box)
# and the RK4 substeps. (With the generic Newton it needed 2e-4: host and target could stop one
# iteration apart.)
DELTA_TOLERANCE = {"double": 1e-12, "float": 1e-5}
NUMPY = {"double": np.float64, "float": np.float32}
SEED = 20240613


def literal(x: float, real: str) -> str:
    """A C literal that reads back exactly as the value x of the build's real type."""
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    s = repr(float(x)) if real == "double" else str(np.float32(x))
    if not any(c in s for c in ".e"):
        s += ".0"
    return s + ("f" if real == "float" else "")


def array(xs: Any, real: str) -> str:
    return "{" + ", ".join(literal(float(x), real) for x in np.ravel(xs)) + "}"


def struct_init(s: ctypes.Structure, real: str) -> str:
    """A C99 designated initializer of a ctypes mirror of a generated config struct."""
    parts = []
    for name, ctype in s._fields_:
        v = getattr(s, name)
        if issubclass(ctype, ctypes.Array):
            parts.append(f".{name} = {array(list(v), real)}")
        elif issubclass(ctype, ctypes.Structure):          # a nested struct (the plant's params)
            parts.append(f".{name} = {struct_init(v, real)}")
        elif ctype in (ctypes.c_double, ctypes.c_float):
            parts.append(f".{name} = {literal(v, real)}")
        else:
            parts.append(f".{name} = {int(v)}")
    return "{ " + ", ".join(parts) + " }"


def inputs(real: str, mech: str = "rpdr") -> tuple[np.ndarray, np.ndarray]:
    """(q, qdot) rows: two valid special inputs, three the code must refuse, then 16 random points.
    rpdr: the paper's start and goal, then the paper's box D (-30 <= q1 <= 30 deg, 120 <= q2 <= 180 deg,
    |qdot| <= 5 rad/s), refused: outside the workspace, NaN, beyond INPUT_LIMIT. delta: home and a point
    near it, then θ ∈ [-0.5, 0.5]³ (tests/numeric_spatial.py's workspace draw), |qdot| <= 2 rad/s."""
    rng = np.random.default_rng(SEED)
    n = 16
    if mech == "rpdr":
        q = np.column_stack([rng.uniform(-math.radians(30), math.radians(30), n),
                             rng.uniform(math.radians(120), math.radians(180), n)])
        qd = rng.uniform(-5.0, 5.0, size=(n, 2))
        special_q = [[math.radians(-26.0), math.radians(122.0)],   # the paper's start
                     [math.radians(30.0), math.radians(180.0)],    # the paper's goal
                     [1.5, 0.0],                                   # outside the workspace: NO_ASSEMBLY
                     [math.nan, 2.0],                              # NONFINITE_INPUT
                     [2e6, 2.0]]                                   # beyond INPUT_LIMIT: NONFINITE_INPUT
        special_qd = [[0.0, 0.0], [0.3, -0.2], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    else:
        q = rng.uniform(-0.5, 0.5, size=(n, 3))
        qd = rng.uniform(-2.0, 2.0, size=(n, 3))
        special_q = [[0.0, 0.0, 0.0],                              # home: P = (0, 0, -0.3775) m
                     [0.3, -0.2, 0.1],
                     [3.0, 0.0, 0.0],                              # arm 1 folded back: refused (Newton σ: NOT_CONVERGED)
                     [math.nan, 0.0, 0.0],                         # NONFINITE_INPUT
                     [2e6, 0.0, 0.0]]                              # beyond INPUT_LIMIT: NONFINITE_INPUT
        special_qd = [[0.0] * 3, [0.3, -0.2, 0.1], [0.0] * 3, [0.0] * 3, [0.0] * 3]
    t = NUMPY[real]
    return (np.ascontiguousarray(np.vstack([special_q, q]), dtype=t),
            np.ascontiguousarray(np.vstack([special_qd, qd]), dtype=t))


def controller_configs(lib: Any, m: Any, mech: str = "rpdr") -> list[tuple[str, Any]]:
    """rpdr: the paper's experiment (filtered velocity, 8000-count encoders, simple gravity, feed-forward), its
    ideal form (exact velocity), and full gravity compensation with a 1 N m torque limit and a safe region.
    delta: the same three kinds at 1 kHz about a goal near home (Kp 10 N m/rad, Kv 0.6 N m s/rad)."""
    if mech != "rpdr":
        n = m.N
        base = dict(rate_hz=1000.0, filter_cutoff_hz=50.0, goal=[0.1, -0.1, 0.2], kp=[10.0] * n, kv=[0.6] * n,
                    coulomb_feedforward=[0.0] * n, torque_limit=[math.inf] * n)
        return [("filtered_encoder", m.ControllerConfig(law=m.LAWS["pd_simple_gravity"], velocity=1,
                                                         encoder_counts=8000, **base)),
                ("ideal", m.ControllerConfig(law=m.LAWS["pd_simple_gravity"], velocity=0, encoder_counts=0, **base)),
                ("full_gravity_limited", m.ControllerConfig(
                    law=m.LAWS["pd_full_gravity"], velocity=0, encoder_counts=0,
                    **{**base, "torque_limit": [1.0] * n}, region_min=[-0.6] * n, region_max=[0.6] * n))]
    out = []
    for name in ("paper", "paper_ideal"):
        exp = experiment_mod.load(ROOT / "experiments" / f"{name}.toml")
        out.append((name, configs(exp, lib)[0]))
    exp = experiment_mod.load(ROOT / "experiments" / "paper_ideal.toml")
    c = configs(exp, lib)[0]
    c.law = m.LAWS["pd_full_gravity"]
    c.torque_limit = (m.C_REAL * m.N)(1.0, 1.0)
    c.region_min = (m.C_REAL * m.N)(math.radians(-40.0), math.radians(110.0))
    c.region_max = (m.C_REAL * m.N)(math.radians(40.0), math.radians(190.0))
    out.append(("full_gravity_limited", c))
    return out


def plant_configs(lib: Any, m: Any, mech: str = "rpdr") -> list[tuple[str, Any]]:
    """rpdr: the paper's plant (joint friction) and the ideal one (none); delta: joint friction of the same
    form, and none; 1 ms period, 0.1 ms RK4 steps."""
    if mech != "rpdr":
        n = m.N
        common = dict(period_s=1e-3, step_s=1e-4, stribeck_velocity=0.05, smoothing_velocity=0.01)
        return [("friction", m.PlantConfig(viscous=[0.01] * n, coulomb=[0.02] * n, static_friction=[0.03] * n,
                                            **common)),
                ("ideal", m.PlantConfig(viscous=[0.0] * n, coulomb=[0.0] * n, static_friction=[0.0] * n, **common))]
    out = []
    for name in ("paper", "paper_ideal"):
        exp = experiment_mod.load(ROOT / "experiments" / f"{name}.toml")
        out.append((name, configs(exp, lib)[1]))
    return out


def header(real: str, generated: Path, build: Path, mech: str = "rpdr") -> str:
    lib = library(mech, generated, build)
    m = sys.modules[type(lib).__module__]
    if m.REAL is not NUMPY[real]:
        raise SystemExit(f"vectors.py: {generated}/{mech} is a {np.dtype(m.REAL).name} build, not {real}")
    t = NUMPY[real]
    n, nf = m.N, m.N_FULL
    tol = (TOLERANCE if mech == "rpdr" else DELTA_TOLERANCE)[real]
    q, qd = inputs(real, mech)
    L: list[str] = []
    w = L.append
    try:
        where = lib.path.resolve().relative_to(ROOT)
    except ValueError:
        where = lib.path
    w(f"/* Generated by embedded/vectors.py from the host's {real} build ({where}); do not edit. */")
    w("#ifndef EMB_VECTORS_H")
    w("#define EMB_VECTORS_H")
    w("")
    w("#include <math.h>")
    w("")
    w(f'#include "{mech}.h"')
    w("")
    w(f"typedef {real} emb_real;")
    w(f'#define EMB_REAL_NAME "{real}"')
    w(f'#define EMB_REFERENCE "{where} (host, glibc libm)"')
    w(f"#define EMB_TOL {tol!r}  /* normwise relative; see embedded/vectors.py */")
    w(f"#define EMB_N {n}")
    w(f"#define EMB_NF {nf}")
    w("")

    # sigma
    qp, st = lib.sigma(q)
    w(f"typedef struct {{ emb_real q[{n}]; int status; emb_real qp[{nf}]; }} emb_sigma_case;")
    w("static const emb_sigma_case emb_sigma[] = {")
    for i in range(q.shape[0]):
        w(f"    {{ {array(q[i], real)}, {int(st[i])}, {array(qp[i], real)} }},")
    w("};")
    w("")

    # model
    r = lib.model(q, qd)
    w(f"typedef struct {{ emb_real q[{n}], qdot[{n}]; int status; emb_real qp[{nf}], D[{n * n}], Cqdot[{n}], "
      f"g[{n}]; }} emb_model_case;")
    w("static const emb_model_case emb_model[] = {")
    for i in range(q.shape[0]):
        w(f"    {{ {array(q[i], real)}, {array(qd[i], real)}, {int(r['status'][i])}, {array(r['qp'][i], real)}, "
          f"{array(r['D'][i], real)}, {array(r['Cqdot'][i], real)}, {array(r['g'][i], real)} }},")
    w("};")
    w("")

    # controller: init, then a sample at (q1, qdot1) and one period later at (q2, qdot2)
    ccfgs = controller_configs(lib, m, mech)
    w(f"static const {mech}_controller_config emb_controller_config[] = {{")
    for name, c in ccfgs:
        w(f"    /* {name} */")
        w(f"    {struct_init(c, real)},")
    w("};")
    w(f"typedef struct {{ int config; emb_real q1[{n}], qdot1[{n}], q2[{n}], qdot2[{n}]; int init_status, status1, "
      f"status2; emb_real u1[{n}], u2[{n}]; }} emb_controller_case;")
    w("static const emb_controller_case emb_controller[] = {")
    rng = np.random.default_rng(SEED + 1)
    for k, (name, c) in enumerate(ccfgs):
        for i in range(5, 9):
            q1, qd1 = q[i], qd[i]
            qd2 = (qd1 + rng.uniform(-0.05, 0.05, n)).astype(t)
            q2 = (q1 + qd1 * t(1e-3)).astype(t)
            state = m.Controller()
            ist = getattr(lib.lib, f"{mech}_controller_init")(ctypes.byref(state), ctypes.byref(c))
            u1, u2 = np.zeros(n, dtype=t), np.zeros(n, dtype=t)
            dp = lambda a: a.ctypes.data_as(m.C_REAL_P)  # noqa: E731
            step = getattr(lib.lib, f"{mech}_controller_step")
            s1 = step(ctypes.byref(state), dp(np.ascontiguousarray(q1)), dp(np.ascontiguousarray(qd1)), dp(u1))
            s2 = step(ctypes.byref(state), dp(q2), dp(qd2), dp(u2))
            w(f"    {{ {k}, {array(q1, real)}, {array(qd1, real)}, {array(q2, real)}, {array(qd2, real)}, "
              f"{ist}, {s1}, {s2}, {array(u1, real)}, {array(u2, real)} }},")
    w("};")
    w("")

    # plant: init at (q0, qdot0), one control period under u
    pcfgs = plant_configs(lib, m, mech)
    w(f"static const {mech}_plant_config emb_plant_config[] = {{")
    for name, p in pcfgs:
        w(f"    /* {name} */")
        w(f"    {struct_init(p, real)},")
    w("};")
    w(f"typedef struct {{ int config; emb_real q0[{n}], qdot0[{n}], u[{n}]; int init_status, status; emb_real q[{n}], "
      f"qdot[{n}]; }} emb_plant_case;")
    w("static const emb_plant_case emb_plant[] = {")
    rng = np.random.default_rng(SEED + 2)
    for k, (name, p) in enumerate(pcfgs):
        for i in (0, 1, 9, 10, 11):
            q0, qd0 = q[i], qd[i]
            u = rng.uniform(-2.0, 2.0, n).astype(t)
            state = m.Plant()
            dp = lambda a: a.ctypes.data_as(m.C_REAL_P)  # noqa: E731
            ist = getattr(lib.lib, f"{mech}_plant_init")(ctypes.byref(state), ctypes.byref(p),
                                                         dp(np.ascontiguousarray(q0)), dp(np.ascontiguousarray(qd0)))
            st_ = getattr(lib.lib, f"{mech}_plant_step")(ctypes.byref(state), dp(u))
            w(f"    {{ {k}, {array(q0, real)}, {array(qd0, real)}, {array(u, real)}, {ist}, {st_}, "
              f"{array(list(state.q), real)}, {array(list(state.qdot), real)} }},")
    w("};")
    w("")
    w("#endif")
    return "\n".join(L) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real", choices=sorted(TOLERANCE), required=True)
    ap.add_argument("--mechanism", choices=("rpdr", "delta"), default="rpdr")
    ap.add_argument("--generated", type=Path, default=ROOT / "generated", help="root of the generated tree")
    ap.add_argument("--build", type=Path, default=ROOT / "build", help="where the host library is built")
    ap.add_argument("--output", type=Path, required=True)
    a = ap.parse_args()
    text = header(a.real, a.generated.resolve(), a.build.resolve(), a.mechanism)
    if not a.output.is_file() or a.output.read_text() != text:   # write only when changed
        a.output.parent.mkdir(parents=True, exist_ok=True)
        tmp = a.output.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(a.output)


if __name__ == "__main__":
    main()
