"""hostile.py - what the property tests (test_hypothesis_*.py) share: settings, hostile-input strategies, checks.

The strategies draw hostile floats (NaN, +-Inf, subnormals, the INPUT_LIMIT and beyond),
arrays of bad shapes, dtypes and layouts, and arbitrary Python values; the checks assert
the binding's contract on what comes back (documented statuses, finite outputs, zero where
the status says so, a ValueError naming the argument).
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

FAST = settings(deadline=None, max_examples=400, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                       HealthCheck.filter_too_much])
SLOW = settings(FAST, max_examples=200)
PARSE = settings(FAST, max_examples=800)

ZERO_STATUSES = frozenset(range(1, 8))     # the statuses whose outputs are all zero
MODEL_STATUSES = frozenset(range(0, 8))
CONTROLLER_STATUSES = frozenset(range(0, 12))

SPECIAL = [math.nan, -math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324,
           2.2250738585072014e-308, 1e-310, -0.0, 0.0, 1e6, -1e6, 1e6 + 1, -(1e6 + 1), 1e300, -1e300, 1e-300,
           math.pi, -math.pi, 2 * math.pi]


# ---- strategies -------------------------------------------------------------------

hostile_float = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True),
    st.floats(-4.0, 4.0),                   # mostly inside the workspace: the OK paths run too
    st.floats(-4.0, 4.0),
)


def good_arrays(width: int, max_rows: int = 4):
    """float64, C-contiguous, shape (n, width) or (width,), hostile values."""
    return st.one_of(
        hnp.arrays(np.float64, st.tuples(st.integers(0, max_rows), st.just(width)), elements=hostile_float),
        hnp.arrays(np.float64, st.just((width,)), elements=hostile_float),
    )


def bad_shapes(width: int):
    shapes = st.sampled_from([(), (0,), (width + 1,), (max(width - 1, 0),), (1, width + 1), (2, width - 1),
                              (2, width, 1), (1, 1, width), (width, 0), (0, 0), (3,) * 3])
    return shapes.flatmap(lambda s: hnp.arrays(np.float64, st.just(s), elements=hostile_float))


def wrong_dtypes(width: int):
    dtypes = st.sampled_from([np.int32, np.int64, np.float32, np.float16, np.complex128, np.bool_, np.uint8,
                              np.dtype(">f8"), np.longdouble])
    typed = dtypes.flatmap(lambda dt: hnp.arrays(dt, st.tuples(st.integers(1, 3), st.just(width))))
    objects = st.lists(hostile_float, min_size=width, max_size=width).map(lambda v: np.array(v, dtype=object))
    return st.one_of(typed, objects)


def non_contiguous(width: int):
    """float64 views that are not C-contiguous: column steps, row steps, Fortran order."""
    col_step = hnp.arrays(np.float64, st.tuples(st.integers(2, 4), st.just(2 * width)), elements=hostile_float) \
        .map(lambda a: a[:, ::2])
    row_step = hnp.arrays(np.float64, st.tuples(st.integers(3, 6), st.just(width)), elements=hostile_float) \
        .map(lambda a: a[::2])
    fortran = hnp.arrays(np.float64, st.tuples(st.integers(2, 4), st.just(width)), elements=hostile_float) \
        .map(np.asfortranarray)
    reversed_ = hnp.arrays(np.float64, st.tuples(st.integers(2, 4), st.just(width)), elements=hostile_float) \
        .map(lambda a: a[::-1])
    return st.one_of(col_step, row_step, fortran, reversed_)


def python_values(width: int):
    """Lists, tuples, nested lists, with numbers, strings, None, complex, bools; and non-sequences."""
    item = st.one_of(hostile_float, st.integers(-2**63, 2**63), st.booleans(), st.none(), st.text(max_size=4),
                     st.complex_numbers(max_magnitude=10), st.just(b"1"))
    return st.one_of(
        st.lists(hostile_float, min_size=width, max_size=width),
        st.lists(hostile_float, min_size=width, max_size=width).map(tuple),
        st.lists(st.lists(hostile_float, min_size=width, max_size=width), min_size=0, max_size=3),
        st.lists(item, min_size=0, max_size=width + 2),
        st.lists(st.lists(item, max_size=width + 1), max_size=3),
        st.text(max_size=8), st.binary(max_size=8), st.none(), hostile_float, st.integers(),
        st.dictionaries(st.text(max_size=2), hostile_float, max_size=2), st.just(np.float64(1.0)),
    )


def any_arg(width: int):
    """Mostly valid arrays (so that the C runs), else anything hostile."""
    return st.one_of(good_arrays(width), good_arrays(width), good_arrays(width), bad_shapes(width),
                     wrong_dtypes(width), non_contiguous(width), python_values(width))


# ---- checks -----------------------------------------------------------------------

def assert_batch_ok(outputs: list[np.ndarray], status: np.ndarray, rows_expected: int | None = None) -> None:
    assert status.dtype.kind == "i"
    if rows_expected is not None:
        assert status.shape == (rows_expected,)
    assert set(np.unique(status).tolist()) <= MODEL_STATUSES, status
    for out in outputs:
        assert out.shape[0] == status.shape[0]
        assert np.all(np.isfinite(out)), out
        flat = out.reshape(out.shape[0], int(np.prod(out.shape[1:])))
        bad = np.isin(status, list(ZERO_STATUSES))
        assert np.all(flat[bad] == 0.0), (flat[bad], status)


def assert_names_argument(exc: ValueError, names: list[str], prefix: str = "") -> None:
    msg = str(exc)
    assert any(msg.startswith(f"{prefix}{nm}:") or msg.startswith(f"{prefix}{nm} ") for nm in names), msg


def expected_rows(args):
    """The row count C sees when every argument is a valid float64 C-contiguous (n, w) or (w,) array."""
    rows = set()
    for a in args:
        if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous):
            return None
        rows.add(1 if a.ndim == 1 else a.shape[0])
    return rows.pop() if len(rows) == 1 else None
