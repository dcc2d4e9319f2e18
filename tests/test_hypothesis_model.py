"""test_hypothesis_model.py - property tests of the RPDR's model functions with hostile inputs.

Every public model function (sigma, sigma_from, model, coriolis, gravity, potential, det,
forward_dynamics, inverse_dynamics) either returns, with statuses in the documented set and finite outputs
(zero where the status says the outputs are zero), or raises ValueError naming the
argument. Never a crash, never another exception.
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hostile import FAST, SLOW, SPECIAL, any_arg, assert_batch_ok, assert_names_argument, expected_rows

pytestmark = pytest.mark.slow      # `make test-fast` leaves it out: property-based search over many inputs


BATCH_FUNCS = {
    "sigma": (("q", 2),),
    "sigma_from": (("q", 2), ("guess", 4)),
    "model": (("q", 2), ("qdot", 2)),
    "coriolis": (("q", 2), ("qdot", 2)),
    "gravity": (("q", 2),),
    "potential": (("q", 2),),
    "det": (("q", 2),),
    "forward_dynamics": (("q", 2), ("qdot", 2), ("u", 2)),
    "inverse_dynamics": (("q", 2), ("qdot", 2), ("qddot", 2)),
}


def call_public(lib, fn, args):
    """The public method, its outputs flattened to a list of arrays and the status."""
    res = getattr(lib, fn)(*args)
    if fn == "model":
        return [res["qp"], res["D"], res["Cqdot"], res["g"]], res["status"]
    *outs, status = res
    return list(outs), status


@pytest.mark.parametrize("fn", sorted(BATCH_FUNCS))
def test_model_functions_with_hostile_inputs(lib, fn):
    spec = BATCH_FUNCS[fn]

    @SLOW if fn in ("sigma_from", "forward_dynamics") else FAST
    @given(st.tuples(*[any_arg(w) for _, w in spec]))
    def prop(args):
        try:
            outs, status = call_public(lib, fn, args)
        except ValueError as exc:
            assert_names_argument(exc, [nm for nm, _ in spec], prefix=f"{fn}: ")
            return
        assert_batch_ok(outs, status, expected_rows(args))

    prop()


def test_model_on_hostile_floats_in_valid_arrays(lib):
    """All nine functions on one big array of hostile rows: statuses documented, outputs finite or zero."""
    rng = np.random.default_rng(7)
    pool = np.array(SPECIAL + list(rng.uniform(-4, 4, 40)))
    q = rng.choice(pool, size=(4000, 2))
    qd = rng.choice(pool, size=(4000, 2))
    guess = rng.choice(pool, size=(4000, 4))
    for fn, spec in BATCH_FUNCS.items():
        args = [{"q": q, "qdot": qd, "u": qd[::-1].copy(), "qddot": qd[::-1].copy(), "guess": guess}[nm]
                for nm, _ in spec]
        outs, status = call_public(lib, fn, args)
        assert_batch_ok(outs, status, 4000)
        assert np.any(status == 0) and np.any(status == 1)
