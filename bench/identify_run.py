"""identify_run.py - issue 25's worked run, measured: excite, run, identify, validate, on the RPDR and the Delta.

For each plant of tests/ident_plants.py (the built-in with every inertial parameter changed by 5-25%, a
payload, and a known joint friction), the route a user takes on the real robot:

1. `ccgen excite` on the nominal experiment: the excitation trajectory, its condition number against a plain
   multi-sine of the same amplitude;
2. the run along that trajectory under the nominal model's PD + gravity compensation at 1 kHz with zero-order
   hold (the oracle's loop: exact, and with a 4096-count encoder and 1% torque noise), logged in `ccgen
   simulate`'s layout;
3. `ccgen identify --inertial --friction --plot` on each log, timed;
4. the identified file's validation error on a held-out trajectory against the independent numpy model
   (tests/ident_models.py), beside the nominal model's, and the friction against the known one.

Prints a markdown table; writes everything under --out (default out/identify/); `--figures DIR` also copies
the noisy runs' torque figures there (docs/figures/ for the docs). About 2 minutes on a 2-core machine.

    .venv/bin/python bench/identify_run.py [--out out/identify] [--figures docs/figures] [--which rpdr delta]
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

import ident_plants as ip                                       # noqa: E402  (tests/ on the path)
from codegen.files.trajectory_file import read_trajectory       # noqa: E402

CCGEN = [sys.executable, "-m", "codegen.cli"]
# the known friction per joint, viscous N m s/rad and Coulomb N m: 3-8% of the runs' torques
FRICTION = {"rpdr": (np.array([0.05, 0.03]), np.array([0.04, 0.06])),
            "delta": (np.array([0.05, 0.03, 0.04]), np.array([0.04, 0.06, 0.05]))}


def ccgen(*args: object, cwd: Path) -> subprocess.CompletedProcess[str]:
    r = subprocess.run([*CCGEN, *map(str, args)], cwd=cwd, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        raise SystemExit(f"ccgen {' '.join(map(str, args))} failed ({r.returncode}):\n{r.stderr}")
    return r


def number_after(text: str, key: str) -> float:
    """The number that follows `key` in the first line containing it."""
    line = next(ln for ln in text.splitlines() if key in ln)
    return float(line.split(key, 1)[1].split()[0].strip(";,()"))


def one(which: str, out: Path) -> dict[str, object]:
    d = out / which
    d.mkdir(parents=True, exist_ok=True)
    plant = ip.make_plant(which, d)
    exp = ip.write_experiment(plant, d / f"{which}_experiment.toml")
    traj_csv = d / f"{which}_excite.csv"
    r = ccgen("excite", exp, "--output", traj_csv, cwd=d)
    cond = number_after(r.stderr, "condition number")
    plain = number_after(r.stderr, "multi-sine of the same amplitude:")
    traj = read_trajectory(traj_csv, plant.n)
    plant_lib, nominal_lib = ip.library(plant.toml, d), ip.library(plant.nominal, d)
    runs = {"exact": ip.run(plant, plant_lib, nominal_lib, traj.at, duration=traj.duration,
                            friction=FRICTION[which]),
            "noisy": ip.run(plant, plant_lib, nominal_lib, traj.at, duration=traj.duration,
                            counts=ip.ENCODER_COUNTS, noise=ip.TORQUE_NOISE, seed=303, friction=FRICTION[which])}
    u_true = ip.true_torque(plant)
    ip.write_validation(plant, d / f"{which}_validation.csv")
    row: dict[str, object] = {"plant": which, "cond": cond, "plain": plain,
                              "nominal": ip.validation_error(plant.nominal, plant, d, u_true)}
    for kind, log in runs.items():
        path = ip.write_log(log, d / f"{which}_{kind}.csv")
        ident = d / f"{which}_{kind}_identified.toml"
        t0 = time.perf_counter()
        r = ccgen("identify", exp, "--data", path, "--inertial", "--friction", "--output", ident, cwd=d)
        row[f"{kind}_s"] = time.perf_counter() - t0
        row[f"{kind}_cond"] = number_after(r.stderr, "condition number")
        row[kind] = ip.validation_error(ident, plant, d, u_true)
        fr = tomllib.loads(ident.with_name(ident.stem + "_friction.toml").read_text(encoding="utf-8"))
        b, fc = FRICTION[which]
        got = fr["plant"]["friction"]
        row[f"{kind}_friction"] = float(max(np.max(np.abs(np.array(got["viscous"]) / b - 1)),
                                            np.max(np.abs(np.array(got["coulomb"]) / fc - 1))))
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "identify")
    ap.add_argument("--figures", type=Path, help="copy the noisy runs' torque figures here")
    ap.add_argument("--which", nargs="+", default=["rpdr", "delta"], choices=["rpdr", "delta"])
    args = ap.parse_args()
    rows = []
    for which in args.which:
        print(f"identify_run: {which} ...", file=sys.stderr, flush=True)
        rows.append(one(which, args.out.resolve()))
        if args.figures:
            args.figures.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(args.out / which / f"{which}_noisy_identified.png",
                            args.figures / f"identify_{which}.png")
    print("\n| plant | excite cond (plain multi-sine) | nominal model | exact log | noisy log | friction, exact / "
          "noisy | identify time, exact / noisy |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['plant']} | {r['cond']:.4g} ({r['plain']:.4g}) | {100 * r['nominal']:.1f} % "
              f"| {r['exact']:.2g} | {r['noisy']:.2g} | {100 * r['exact_friction']:.2g} % / "
              f"{100 * r['noisy_friction']:.2g} % | {r['exact_s']:.1f} s / {r['noisy_s']:.1f} s |")
    print("\nValidation: relative RMS of u = D q̈ + C q̇ + g on a held-out trajectory against the independent "
          "model; the issue's targets 0.05 % (exact log) and 0.5 % (noisy).")


if __name__ == "__main__":
    main()
