"""Garbage in, TypeError/ValueError out: never a panic, a crash or another exception.

pyo3's PanicException derives from BaseException, so everything is caught here and anything
but TypeError/ValueError (or a valid result) fails the test.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import globalmatch as gm

SETTINGS = settings(
    max_examples=200,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

NUMERIC = [
    np.float64,
    np.float32,
    np.float16,
    np.int8,
    np.int64,
    np.uint8,
    np.uint64,
    np.bool_,
    np.complex128,
    np.dtype(">f8"),
]
OTHER = ["U3", "S2", "datetime64[s]", "timedelta64[ms]"]

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.complex_numbers(allow_nan=True),
    st.text(max_size=3),
    st.binary(max_size=3),
)


@st.composite
def arrays(draw, max_dims=3, max_side=5):
    shape = draw(hnp.array_shapes(min_dims=0, max_dims=max_dims, min_side=0, max_side=max_side))
    kind = draw(st.sampled_from(["numeric", "other", "object"]))
    if kind == "numeric":
        dtype = draw(st.sampled_from(NUMERIC))
        return draw(hnp.arrays(dtype, shape))
    if kind == "other":
        return draw(hnp.arrays(np.dtype(draw(st.sampled_from(OTHER))), shape))
    return draw(hnp.arrays(object, shape, elements=scalars))


@st.composite
def sparse_matrices(draw):
    n1 = draw(st.integers(0, 5))
    n2 = draw(st.integers(0, 5))
    dtype = draw(st.sampled_from([np.float64, np.float32, np.int32, np.bool_, np.complex128]))
    dense = draw(hnp.arrays(dtype, (n1, n2)))
    fmt = draw(st.sampled_from(["csr", "csc", "coo", "lil", "dok", "csr_matrix"]))
    m = sp.csr_matrix(dense) if fmt == "csr_matrix" else getattr(sp, f"{fmt}_array")(dense)
    if fmt == "coo" and draw(st.booleans()) and m.nnz:
        # duplicated entries
        m = sp.coo_array(
            (
                np.concatenate([m.data, m.data]),
                (np.concatenate([m.row, m.row]), np.concatenate([m.col, m.col])),
            ),
            shape=m.shape,
        )
    return m


ints_like = st.one_of(
    st.integers(-(2**70), 2**70),
    st.integers(-3, 8),
    st.integers(-3, 8).map(np.int64),
    st.integers(0, 8).map(np.uint8),
    st.floats(allow_nan=True),
    st.booleans(),
    st.none(),
    st.text(max_size=2),
)

shapes = st.one_of(
    st.tuples(st.integers(1, 6), st.integers(1, 6)),
    st.tuples(st.integers(0, 6), st.integers(0, 6)),
    st.tuples(ints_like, ints_like),
    st.lists(st.integers(-2, 6), max_size=4).map(tuple),
    scalars,
    arrays(max_dims=1, max_side=3),
)

index_arrays = st.one_of(
    hnp.arrays(np.int64, st.integers(0, 6), elements=st.integers(-3, 8)),
    st.lists(st.integers(-3, 8), max_size=6),
    arrays(max_dims=2, max_side=6),
)

costs = st.one_of(
    arrays(),
    sparse_matrices(),
    scalars,
    st.lists(st.lists(st.floats(allow_nan=False, width=32), max_size=4), max_size=4),
)
ks = st.one_of(ints_like, arrays(max_dims=1, max_side=2), scalars)
constraints = st.one_of(st.sampled_from(["k", "rows", "free"]), st.text(max_size=5), scalars)
maximizes = st.one_of(
    st.booleans(),
    st.none(),
    st.integers(-1, 2),
    st.text(max_size=2),
    st.just(np.bool_(True)),
    arrays(max_dims=1, max_side=2),
)


def outcome(fn, *args, **kwargs):
    """Call fn; return its result, or None after a TypeError/ValueError; fail on anything else."""
    try:
        return fn(*args, **kwargs)
    except (TypeError, ValueError):
        return None
    except KeyboardInterrupt:
        raise
    except BaseException as e:  # PanicException, SystemError, OverflowError, warnings...
        pytest.fail(f"{type(e).__module__}.{type(e).__qualname__}: {e!r}")


def check_sane(res, shape):
    assert isinstance(res, gm.AssignmentResult)
    p1, p2 = shape
    assert res.row_ind.dtype == np.int64 and res.col_ind.dtype == np.int64
    assert res.row_ind.size == res.col_ind.size == res.k <= min(p1, p2)
    assert np.all((res.row_ind >= 0) & (res.row_ind < p1))
    assert np.all((res.col_ind >= 0) & (res.col_ind < p2))
    assert np.isfinite(res.cost)
    assert res.row_dual.shape == (p1,) and res.col_dual.shape == (p2,)


@SETTINGS
@given(
    cost=costs,
    support=st.one_of(st.none(), arrays()),
    k=ks,
    constraint=constraints,
    maximize=maximizes,
)
def test_solve_assignment_garbage(cost, support, k, constraint, maximize):
    res = outcome(
        gm.solve_assignment, cost, support=support, k=k, constraint=constraint, maximize=maximize
    )
    if res is not None:
        check_sane(res, np.shape(cost))


@SETTINGS
@given(
    cost=arrays(max_dims=2, max_side=5),
    k=st.one_of(st.none(), st.integers(-2, 6)),
    constraint=st.sampled_from(["k", "rows", "free"]),
    maximize=st.booleans(),
    with_support=st.booleans(),
    data=st.data(),
)
def test_solve_assignment_plausible_garbage(cost, k, constraint, maximize, with_support, data):
    # closer to valid input, so that more of it reaches the Rust core
    support = None
    if with_support and cost.ndim == 2:
        support = data.draw(hnp.arrays(np.bool_, cost.shape))
    res = outcome(
        gm.solve_assignment, cost, support=support, k=k, constraint=constraint, maximize=maximize
    )
    if res is not None:
        check_sane(res, cost.shape)


@SETTINGS
@given(
    shape=shapes,
    rows=index_arrays,
    cols=index_arrays,
    values=st.one_of(arrays(max_dims=2, max_side=6), st.lists(scalars, max_size=6)),
    k=st.one_of(st.none(), st.integers(-2, 7)),
    constraint=st.sampled_from(["k", "rows", "free"]),
    maximize=st.booleans(),
)
def test_sparse_cost_garbage(shape, rows, cols, values, k, constraint, maximize):
    c = outcome(gm.SparseCost, shape, rows, cols, values)
    if c is None:
        return
    p1, p2 = (int(x) for x in c.shape)
    if max(p1, p2) > 10**7:
        return  # absurd shapes are exercised in a subprocess (test_assignment_errors.py)
    res = outcome(gm.solve_assignment, c, k=k, constraint=constraint, maximize=maximize)
    if res is not None:
        check_sane(res, (p1, p2))


@SETTINGS
@given(n1=st.integers(0, 6), n2=st.integers(0, 6), m=st.integers(0, 12), data=st.data())
def test_sparse_cost_valid_types_random_indices(n1, n2, m, data):
    # right dtypes, random (often out-of-range or duplicated) indices and random values
    rows = data.draw(hnp.arrays(np.int64, m, elements=st.integers(-2, n1 + 1)))
    cols = data.draw(hnp.arrays(np.int64, m, elements=st.integers(-2, n2 + 1)))
    values = data.draw(hnp.arrays(np.float64, m))
    c = outcome(gm.SparseCost, (n1, n2), rows, cols, values)
    if c is None:
        return
    for constraint in ("k", "rows", "free"):
        res = outcome(
            gm.solve_assignment, c, constraint=constraint, maximize=data.draw(st.booleans())
        )
        if res is not None:
            check_sane(res, (n1, n2))
