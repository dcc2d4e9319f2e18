"""ident_file_plant.py - issue 25's test plant of a user-written planar mechanism file (beside ident_plants.py).

`make_file_plant(nominal, directory, box_deg, gains, payload)` is ident_plants.make_plant for any planar
file: `perturbed_file` changes its inertial numbers as ident_plants.perturbation does the RPDR's and folds a
point-mass payload into a link's tip; the independent model is ident_models.FileModel (numeric_generic.py,
numpy). The returned ident_plants.Plant works with ident_plants' runs, logs and metric (write_logs,
true_torque, validation_error, agreement). Kept apart from ident_plants.py, which is at the house's
500-line limit.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

import ident_models as im
from helpers import write_toml
from ident_plants import GAINS, PLANT_SEED, Plant, _factor, fold_point_mass


def perturbed_file(nominal: Path, path: Path, payload: tuple[float, str], seed: int = PLANT_SEED) -> Path:
    """A planar mechanism file's plant, as `perturbation` does for the RPDR: each link's mass, along-link com
    and inertia times 1 +- U(5%, 25%), a lateral com offset of 5-25% of the along distance, each motor
    inertia times a factor, and a point mass payload = (kg, link) at that link's tip (length, 0), folded into
    the link (`fold_point_mass`, exact); written to path, named "<name>_plant"."""
    rng = np.random.default_rng(seed)
    data = tomllib.loads(Path(nominal).read_text(encoding="utf-8"))
    data["name"] = f"{data['name']}_plant"
    data["description"] = f"issue 25's test plant: {Path(nominal).name} with changed inertial parameters and a payload"
    for link in data["link"]:
        along = link["com"] if isinstance(link["com"], float) else link["com"][0]
        m, c, i = link["mass"] * _factor(rng), (along * _factor(rng), along * (_factor(rng) - 1.0)), \
            link["inertia"] * _factor(rng)
        if link["name"] == payload[1]:
            m, c, i = fold_point_mass(m, c, i, payload[0], (link["length"], 0.0))
        link.update(mass=m, com=list(c), inertia=i)
    for joint in data["joint"]:
        if "motor_inertia" in joint:
            joint["motor_inertia"] = joint["motor_inertia"] * _factor(rng)
    return write_toml(data, Path(path))


def make_file_plant(nominal: Path, directory: Path, box_deg, gains: tuple[float, float],
                    payload: tuple[float, str], seed: int = PLANT_SEED) -> Plant:
    """The test plant of a user's planar mechanism file `nominal`: `perturbed_file` into directory, its
    independent model (ident_models.FileModel on the plant file: numpy, not ccgen's code), the box (degrees
    per joint) and the loop's gains (Kp N m/rad, Kv N m s/rad; registered in GAINS under the plant's
    `which`, the file's name, for `run` and `write_experiment`). `Plant.nominal` is the nominal file's path."""
    which = tomllib.loads(Path(nominal).read_text(encoding="utf-8"))["name"]
    toml = perturbed_file(nominal, Path(directory) / f"{which}_plant.toml", payload, seed)
    GAINS[which] = gains
    box = tuple((math.radians(lo), math.radians(hi)) for lo, hi in box_deg)
    return Plant(which, str(Path(nominal).resolve()), toml, im.FileModel(toml), box)
