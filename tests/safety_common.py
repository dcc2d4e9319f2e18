"""safety_common.py - what the safety tests (test_safety_*.py) share: the RPDR's test constants and config builders.

The controller and plant configurations are built through the generated binding module `m`
(the conftest fixture); angles are in rad unless a name says _deg, times in s, rates in Hz.
"""
from __future__ import annotations

import math

import numpy as np

from helpers import ROOT, vec

EXPERIMENTS = ROOT / "experiments"

INF = math.inf
NAN = math.nan
RATE = 1000.0
PERIOD = 1.0 / RATE
GOAL = (math.radians(30.0), math.radians(180.0))
KP = (10.0, 10.0)
KV = (0.65, 0.6)
SINGULAR_DEG = (56.944, 123.056)          # a type-2 singularity of the RPDR (det psi_q' ~ 0)
INSIDE = (0.0, math.radians(150.0))       # well inside the workspace and the test region below
REGION_DEG = ((-30.0, 40.0), (100.0, 200.0))


def ccfg(m, *, law="pd_simple_gravity", velocity="exact", rate_hz=RATE, cutoff=50.0, counts=0, goal=GOAL,
         kp=KP, kv=KV, ff=(0.0, 0.0), limit=(INF, INF), **safety):
    """A controller configuration; safety fields given by name (region_deg as ((lo, hi), (lo, hi)))."""
    fields = dict(
        law=m.LAWS[law], velocity=m.VELOCITY_MODES[velocity], rate_hz=rate_hz, filter_cutoff_hz=cutoff,
        encoder_counts=counts, goal=vec(m, *goal), kp=vec(m, *kp), kv=vec(m, *kv), coulomb_feedforward=vec(m, *ff),
        torque_limit=vec(m, *limit))
    region = safety.pop("region_deg", None)
    if region is not None:
        fields["region_min"] = vec(m, *[math.radians(lo) for lo, _ in region])
        fields["region_max"] = vec(m, *[math.radians(hi) for _, hi in region])
    if "safe_action" in safety and isinstance(safety["safe_action"], str):
        safety["safe_action"] = m.SAFE_ACTIONS[safety["safe_action"]]
    fields.update(safety)
    return m.ControllerConfig(**fields)


def pcfg(m, *, period_s=PERIOD, step_s=1e-4):
    return m.PlantConfig(period_s=period_s, step_s=step_s, viscous=vec(m, 0.1, 0.1), coulomb=vec(m, 0.05, 0.05),
                         static_friction=vec(m, 0.07, 0.07), stribeck_velocity=0.05, smoothing_velocity=0.01)


def deg(*q):
    return np.radians(np.array(q, dtype=float))


def is_plus_zero(u) -> bool:
    u = np.asarray(u)
    return bool(np.all(u == 0.0) and not np.any(np.signbit(u)))


def law_u(lib, m, q, qdot, **kw):
    """The law's torque at one sample, from a fresh controller with no safety limits."""
    u, st = lib.controller(ccfg(m, **kw)).step(q, qdot)
    assert st == 0
    return u
