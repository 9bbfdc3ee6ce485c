"""NumericFunction (mwr_opt.casadi_call) gives what CasADi's own call gives."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mwr_opt.casadi_call import NumericFunction


def _function() -> ca.Function:
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2, 2)
    rows = ca.vertcat(ca.sin(x[0]) * p[0, 1], x[1] * x[2] + p[1, 0], ca.exp(x[2]))
    return ca.Function(
        "example",
        [x, p],
        [ca.reshape(ca.vertcat(rows, x), 2, 3), ca.jacobian(rows, x), ca.sumsqr(x)],
    )


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_outputs_equal_casadis_call(seed):
    rng = np.random.default_rng(seed)
    function = _function()
    numeric = NumericFunction(function)
    for _ in range(2):  # the buffers are reused: a second call gives its own answer
        x, p = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, (2, 2))
        dense, jacobian, scalar = numeric(x, p)
        expected = function(x, p)
        np.testing.assert_array_equal(dense, np.asarray(expected[0]))
        assert dense.shape == (2, 3)
        np.testing.assert_array_equal(jacobian.toarray(), np.asarray(expected[1]))
        assert jacobian.nnz == expected[1].nnz()  # the structural zeros stay out
        assert scalar.shape == (1, 1) and scalar[0, 0] == float(expected[2])


def test_results_are_not_overwritten_by_the_next_call():
    numeric = NumericFunction(_function())
    first = numeric(np.ones(3), np.ones((2, 2)))
    kept = [np.array(first[0]), first[1].toarray()]
    numeric(np.zeros(3), np.zeros((2, 2)))
    np.testing.assert_array_equal(first[0], kept[0])
    np.testing.assert_array_equal(first[1].toarray(), kept[1])


def test_a_sparse_input_is_refused_by_name():
    x = ca.SX.sym("x", ca.Sparsity.diag(2))
    with pytest.raises(ValueError, match="input 0 of diagonal is not dense"):
        NumericFunction(ca.Function("diagonal", [x], [ca.sum1(ca.sum2(x))]))
