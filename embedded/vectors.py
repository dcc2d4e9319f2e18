"""vectors.py - host reference vectors for the embedded check: runs the host's compiled rpdr library, writes a C header.

The header holds inputs and the host's outputs for rpdr_sigma, rpdr_model,
rpdr_controller_init + two rpdr_controller_step calls, and rpdr_plant_init +
one rpdr_plant_step, in the build's real type. embedded/check.c compares the
Cortex-M4F's results against them under QEMU.

    python embedded/vectors.py --real double --output build/embedded/double/vectors.h
    python embedded/vectors.py --real float --generated build/embedded/float-gen \\
        --build build/embedded/float-lib --output build/embedded/float/vectors.h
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
        elif ctype in (ctypes.c_double, ctypes.c_float):
            parts.append(f".{name} = {literal(v, real)}")
        else:
            parts.append(f".{name} = {int(v)}")
    return "{ " + ", ".join(parts) + " }"


def inputs(real: str) -> tuple[np.ndarray, np.ndarray]:
    """(q, qdot) rows: the paper's start and goal, 16 random points of the paper's box D
    (-30 <= q1 <= 30 deg, 120 <= q2 <= 180 deg, |qdot| <= 5 rad/s), and three refused inputs."""
    rng = np.random.default_rng(SEED)
    n = 16
    q = np.column_stack([rng.uniform(-math.radians(30), math.radians(30), n),
                         rng.uniform(math.radians(120), math.radians(180), n)])
    qd = rng.uniform(-5.0, 5.0, size=(n, 2))
    special_q = [[math.radians(-26.0), math.radians(122.0)],   # the paper's start
                 [math.radians(30.0), math.radians(180.0)],    # the paper's goal
                 [1.5, 0.0],                                   # outside the workspace: NO_ASSEMBLY
                 [math.nan, 2.0],                              # NONFINITE_INPUT
                 [2e6, 2.0]]                                   # beyond INPUT_LIMIT: NONFINITE_INPUT
    special_qd = [[0.0, 0.0], [0.3, -0.2], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]
    t = NUMPY[real]
    return (np.ascontiguousarray(np.vstack([special_q, q]), dtype=t),
            np.ascontiguousarray(np.vstack([special_qd, qd]), dtype=t))


def controller_configs(lib: Any, m: Any) -> list[tuple[str, Any]]:
    """The paper's experiment (filtered velocity, 8000-count encoders, simple gravity, feed-forward), its ideal
    form (exact velocity), and full gravity compensation with a 1 N m torque limit and a safe region."""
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


def plant_configs(lib: Any) -> list[tuple[str, Any]]:
    """The paper's plant (joint friction) and the ideal one (none); 1 ms period, 0.1 ms RK4 steps."""
    out = []
    for name in ("paper", "paper_ideal"):
        exp = experiment_mod.load(ROOT / "experiments" / f"{name}.toml")
        out.append((name, configs(exp, lib)[1]))
    return out


def header(real: str, generated: Path, build: Path) -> str:
    lib = library("rpdr", generated, build)
    m = sys.modules[type(lib).__module__]
    if m.REAL is not NUMPY[real]:
        raise SystemExit(f"vectors.py: {generated}/rpdr is a {np.dtype(m.REAL).name} build, not {real}")
    t = NUMPY[real]
    q, qd = inputs(real)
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
    w('#include "rpdr.h"')
    w("")
    w(f"typedef {real} emb_real;")
    w(f'#define EMB_REAL_NAME "{real}"')
    w(f'#define EMB_REFERENCE "{where} (host, glibc libm)"')
    w(f"#define EMB_TOL {TOLERANCE[real]!r}  /* normwise relative; see embedded/vectors.py */")
    w("")

    # sigma
    qp, st = lib.sigma(q)
    w("typedef struct { emb_real q[2]; int status; emb_real qp[4]; } emb_sigma_case;")
    w("static const emb_sigma_case emb_sigma[] = {")
    for i in range(q.shape[0]):
        w(f"    {{ {array(q[i], real)}, {int(st[i])}, {array(qp[i], real)} }},")
    w("};")
    w("")

    # model
    r = lib.model(q, qd)
    w("typedef struct { emb_real q[2], qdot[2]; int status; emb_real qp[4], D[4], Cqdot[2], g[2]; } emb_model_case;")
    w("static const emb_model_case emb_model[] = {")
    for i in range(q.shape[0]):
        w(f"    {{ {array(q[i], real)}, {array(qd[i], real)}, {int(r['status'][i])}, {array(r['qp'][i], real)}, "
          f"{array(r['D'][i], real)}, {array(r['Cqdot'][i], real)}, {array(r['g'][i], real)} }},")
    w("};")
    w("")

    # controller: init, then a sample at (q1, qdot1) and one period later at (q2, qdot2)
    ccfgs = controller_configs(lib, m)
    w("static const rpdr_controller_config emb_controller_config[] = {")
    for name, c in ccfgs:
        w(f"    /* {name} */")
        w(f"    {struct_init(c, real)},")
    w("};")
    w("typedef struct { int config; emb_real q1[2], qdot1[2], q2[2], qdot2[2]; int init_status, status1, status2;"
      " emb_real u1[2], u2[2]; } emb_controller_case;")
    w("static const emb_controller_case emb_controller[] = {")
    rng = np.random.default_rng(SEED + 1)
    for k, (name, c) in enumerate(ccfgs):
        for i in range(5, 9):
            q1, qd1 = q[i], qd[i]
            qd2 = (qd1 + rng.uniform(-0.05, 0.05, 2)).astype(t)
            q2 = (q1 + qd1 * t(1e-3)).astype(t)
            state = m.Controller()
            ist = lib.lib.rpdr_controller_init(ctypes.byref(state), ctypes.byref(c))
            u1, u2 = np.zeros(2, dtype=t), np.zeros(2, dtype=t)
            dp = lambda a: a.ctypes.data_as(m.C_REAL_P)  # noqa: E731
            s1 = lib.lib.rpdr_controller_step(ctypes.byref(state), dp(np.ascontiguousarray(q1)),
                                              dp(np.ascontiguousarray(qd1)), dp(u1))
            s2 = lib.lib.rpdr_controller_step(ctypes.byref(state), dp(q2), dp(qd2), dp(u2))
            w(f"    {{ {k}, {array(q1, real)}, {array(qd1, real)}, {array(q2, real)}, {array(qd2, real)}, "
              f"{ist}, {s1}, {s2}, {array(u1, real)}, {array(u2, real)} }},")
    w("};")
    w("")

    # plant: init at (q0, qdot0), one control period under u
    pcfgs = plant_configs(lib)
    w("static const rpdr_plant_config emb_plant_config[] = {")
    for name, p in pcfgs:
        w(f"    /* {name} */")
        w(f"    {struct_init(p, real)},")
    w("};")
    w("typedef struct { int config; emb_real q0[2], qdot0[2], u[2]; int init_status, status; emb_real q[2], qdot[2]; }"
      " emb_plant_case;")
    w("static const emb_plant_case emb_plant[] = {")
    rng = np.random.default_rng(SEED + 2)
    for k, (name, p) in enumerate(pcfgs):
        for i in (0, 1, 9, 10, 11):
            q0, qd0 = q[i], qd[i]
            u = rng.uniform(-2.0, 2.0, 2).astype(t)
            state = m.Plant()
            dp = lambda a: a.ctypes.data_as(m.C_REAL_P)  # noqa: E731
            ist = lib.lib.rpdr_plant_init(ctypes.byref(state), ctypes.byref(p), dp(np.ascontiguousarray(q0)),
                                          dp(np.ascontiguousarray(qd0)))
            st_ = lib.lib.rpdr_plant_step(ctypes.byref(state), dp(u))
            w(f"    {{ {k}, {array(q0, real)}, {array(qd0, real)}, {array(u, real)}, {ist}, {st_}, "
              f"{array(list(state.q), real)}, {array(list(state.qdot), real)} }},")
    w("};")
    w("")
    w("#endif")
    return "\n".join(L) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--real", choices=sorted(TOLERANCE), required=True)
    ap.add_argument("--generated", type=Path, default=ROOT / "generated", help="root of the generated tree")
    ap.add_argument("--build", type=Path, default=ROOT / "build", help="where the host library is built")
    ap.add_argument("--output", type=Path, required=True)
    a = ap.parse_args()
    text = header(a.real, a.generated.resolve(), a.build.resolve())
    if not a.output.is_file() or a.output.read_text() != text:   # write only when changed
        a.output.parent.mkdir(parents=True, exist_ok=True)
        tmp = a.output.with_suffix(".tmp")
        tmp.write_text(text)
        tmp.replace(a.output)


if __name__ == "__main__":
    main()
