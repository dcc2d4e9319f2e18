"""certify.py - the `beta` and `certified` columns of `ccgen sweep --certify`: Theorem 2.1 on each run's plant.

For every run: Theorem 2.1 (PD + simple gravity compensation, the paper's law) with
the run's K_p on the run's *plant*, the Mechanism that `plant_params.perturbed`
makes from its plant values (masses, coms, inertias, motor inertias; the payload
folded into its link). β bounds ‖∂g/∂q‖₂ of the plant over the certification region
(certify.DEFAULT_REGIONS, or `region_deg`), as `ccgen certify` computes it:

- interval route (planar, closed-form σ): β = beta_upper, a proven bound (certify.
  interval_conditions on the plant's derivation; σ and det ψ_q' are the mechanism's,
  since lengths do not change); `certified` = (a) σ exists and no singularity on the
  region, proven, and (c) k_p,min > β. This is `ccgen certify`'s `certified`;
  the level set (d) is not part of it there either and is not computed here.
- sampled route (spatial, or σ by Newton): β = beta_estimate (the grid's maximum
  plus one neighbour step; NaN when the differenced ∂g/∂q is not trustworthy or σ
  fails at a grid point) and `certified` is always false: a grid proves nothing
  (`ccgen certify` reports "holds_on_samples" at best). A perturbed plant's g is the
  compiled plant's under its run-time parameters (PlantGravity).

β depends on the plant only, so it is computed once per distinct set of plant values
(a process-wide cache keyed by the mechanism, the region and the plant values), not
once per run; `stats()` says how many sets were computed and what they cost.
The certificate is of the simple law whatever the run's `law` (as `ccgen certify`'s).
The controller compensates g(q_d) of its nominal model; when the plant differs,
(a)-(c) on the plant still make g_plant(q) + K_p q strictly monotone on the (convex)
region, so the loop has at most one rest point there, but that point is not the goal
(its offset shows in final_error_deg): `certified` says Theorem 2.1's conditions hold
for the plant, not that the run ends at q_d.
"""
from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from codegen.spec import sweep as sweep_mod
from codegen.spec.errors import SpecError
from codegen.spec.mechanism import Mechanism, digest

if TYPE_CHECKING:
    from codegen.runtime.ctypes_binding import Library


@dataclass(frozen=True)
class PlantCertificate:
    """What Theorem 2.1 says of one plant: β, whether (a) is proven, and how it was found."""

    beta: float              # N m/rad; NaN when there is none
    proven: bool             # interval route, (a) proven and β a proven bound: then k_p,min > β certifies
    route: str               # "interval" or "sampled"
    seconds: float


_CACHE: dict[tuple, PlantCertificate] = {}
_LOCK = threading.Lock()
_STATS = {"sets": 0, "seconds": 0.0}


def stats() -> dict[str, float | None]:
    """Distinct plants whose β this process computed, their total and mean cost (s)."""
    with _LOCK:
        n, s = _STATS["sets"], _STATS["seconds"]
    return {"sets": n, "seconds": s, "seconds_per_set": s / n if n else None}


def clear() -> None:
    """Forget every cached β and the counts."""
    with _LOCK:
        _CACHE.clear()
        _STATS.update(sets=0, seconds=0.0)


def region_of(mech: Mechanism, region_deg: tuple[float, ...] | None) -> tuple[float, ...]:
    """The certification region (deg; m for a prismatic coordinate): given, or the mechanism's default."""
    from codegen.certification import certify
    if region_deg is not None:
        return tuple(float(x) for x in region_deg)
    if mech.name not in certify.DEFAULT_REGIONS:
        raise SpecError(f"--certify: no default certification region for {mech.name!r} (there is one for "
                        f"{', '.join(certify.DEFAULT_REGIONS)})")
    return certify.DEFAULT_REGIONS[mech.name]


def plant_certificate(mech: Mechanism, plant: Mapping[str, object], region_deg: tuple[float, ...]) -> PlantCertificate:
    """β of the plant `plant_params.perturbed(mech, plant)` over the region, by `ccgen certify`'s route."""
    from codegen.certification import certify
    from codegen.certification import sampled_bounds
    from codegen.certification.gain_bounds import Model
    from codegen.derive.derivation import derive
    from codegen.derive.derivation import derivation
    from codegen.pipeline import library_for
    from codegen.spec.plant_params import perturbed
    t0 = time.perf_counter()
    n = len(mech.independent)
    if len(region_deg) != 2 * n:
        raise SpecError(f"--certify: the region needs {2 * n} numbers (min,max per coordinate), got {len(region_deg)}")
    region = certify.region_si(mech, region_deg)
    lib = library_for(mech)
    d = derivation(mech)
    if d.red is None or d.sig.kind != "closed":
        s = sampled_bounds.sample(PlantGravity.of(lib, mech, plant) if plant else lib, region)
        trusted = (s.assembled == s.points and math.isfinite(s.beta_sampled)
                   and s.fd_asymmetry <= sampled_bounds.FD_TRUST * s.beta_sampled)
        return PlantCertificate(s.beta_estimate if trusted else math.nan, False, "sampled",
                                time.perf_counter() - t0)
    plant_mech = perturbed(mech, plant, "--certify")
    d_plant = d if plant_mech is mech else derive(plant_mech, d.options, link_angles=d.link_angles)
    iv = certify.interval_conditions(Model(d_plant), lib, mech, region)
    beta = iv["beta_upper"]
    proven = iv["sigma_exists"] and iv["singularity_free"] and math.isfinite(beta)
    return PlantCertificate(beta if math.isfinite(beta) else math.nan, proven, "interval",
                            time.perf_counter() - t0)


class PlantGravity:
    """The compiled library seen by sampled_bounds with the g of a perturbed plant (the sampled route).

    σ and det ψ_q' are the mechanism's (lengths are fixed). g comes from the plant's run-time
    parameters θ (the C plant_theta) through forward_dynamics_theta at rest: q̈ = D⁻¹(u − g), so
    q̈(u = e_i) − q̈(0) is the column i of D⁻¹ and g = −D q̈(0): n + 1 calls per point.
    """

    def __init__(self, lib: Library, theta: np.ndarray) -> None:
        self.lib, self.theta = lib, theta

    @classmethod
    def of(cls, lib: Library, mech: Mechanism, plant: Mapping[str, object]) -> "PlantGravity":
        from codegen.runtime.simulate import plant_struct
        from codegen.spec.plant_params import resolve
        import sys
        binding = sys.modules[type(lib).__module__]
        theta, st = lib.plant_theta(plant_struct(binding, resolve(mech, plant, "--certify")))
        if st:
            raise SpecError(f"--certify: the plant {plant!r} is refused by the C plant: {binding.status_text(st)}")
        return cls(lib, theta)

    def sigma(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.lib.sigma(q)

    def det(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.lib.det(q)

    def gravity(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g of the plant at rows of q, and the status (zero g where a call failed)."""
        z = np.zeros_like(q)
        a0, status = self.lib.forward_dynamics_theta(self.theta, q, z, z)
        status = status.copy()
        cols = []
        for i in range(q.shape[1]):
            u = z.copy()
            u[:, i] = 1.0
            a, st = self.lib.forward_dynamics_theta(self.theta, q, z, u)
            status = np.where(status != 0, status, st)
            cols.append(a - a0)
        inv = np.stack(cols, axis=2)                    # [k, :, i] = D⁻¹ e_i at row k
        ok = status == 0
        g = np.zeros_like(q)
        if ok.any():
            g[ok] = -np.linalg.solve(inv[ok], a0[ok][..., None])[..., 0]
        return g, status


def _key(value: object) -> object:
    return tuple(value) if isinstance(value, (list, tuple)) else value


def cached(mech: Mechanism, plant: Mapping[str, object], region_deg: tuple[float, ...]) -> PlantCertificate:
    """plant_certificate, once per (mechanism, region, plant values) in this process."""
    key = (digest(mech), tuple(region_deg), tuple(sorted((k, _key(v)) for k, v in plant.items())))
    with _LOCK:
        hit = _CACHE.get(key)
    if hit is not None:
        return hit
    cert = plant_certificate(mech, plant, region_deg)
    with _LOCK:
        if key not in _CACHE:
            _STATS["sets"] += 1
            _STATS["seconds"] += cert.seconds
        return _CACHE.setdefault(key, cert)


def certify(sweep: sweep_mod.Sweep, points: Iterable[sweep_mod.Point],
            region_deg: tuple[float, ...] | None = None) -> dict[int, dict[str, object]]:
    """run -> {"beta": float (NaN: none), "certified": bool} for each point, β cached per distinct plant."""
    mech = sweep.experiment.mech
    region = region_of(mech, region_deg)
    out: dict[int, dict[str, object]] = {}
    for pt in points:
        _, plant = sweep_mod.apply(sweep.base, pt.values)
        cert = cached(mech, plant, region)
        kp_min = float(np.min(sweep_mod.experiment(sweep, pt).kp))
        out[pt.run] = {"beta": float(cert.beta),
                       "certified": bool(cert.proven and math.isfinite(cert.beta) and kp_min > cert.beta)}
    return out
