"""The KKT certificate (mwr_opt.kkt) on problems whose minima are known by construction.

Each random problem is built around a chosen point x*: a positive definite quadratic,
rows (linear and one quadratic) of which some are active at x* with chosen multipliers
of the right signs and the others strictly inside their bounds, so that x* is the strict
local minimum. The certificate must hold at x* (with those multipliers) and fail at any
point off it, at a point outside the bounds, at a saddle and where a multiplier has the
wrong sign.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from mwr_opt.kkt import kkt_certificate


def _quadratic_problem(seed: int, n: int, active: int):
    """(x*, q, c, a, lower, upper, y*): minimise ½xᵀqx + cᵀx, rows a·x in [lower, upper];
    the first ``active`` rows active at x* (alternating upper and lower bounds), with
    multipliers y*, three more rows strictly inside their bounds."""
    rng = np.random.default_rng(seed)
    x_star = rng.uniform(-1, 1, n)
    m = rng.normal(size=(n, n))
    q = m @ m.T + n * np.eye(n)
    a = rng.normal(size=(active + 3, n))
    value = a @ x_star
    y_star = np.zeros(active + 3)
    lower, upper = value - rng.uniform(0.5, 1, active + 3), value + rng.uniform(0.5, 1, active + 3)
    for i in range(active):
        if i % 2 == 0:
            upper[i], y_star[i] = value[i], rng.uniform(0.5, 2)
        else:
            lower[i], y_star[i] = value[i], -rng.uniform(0.5, 2)
    c = -(q @ x_star) - a.T @ y_star  # stationarity of f + yᵀg at x*
    return x_star, q, c, a, lower, upper, y_star


def _certify(x, q, c, a, lower, upper, lbx=None, ubx=None, hessian=None):
    n = len(x)
    return kkt_certificate(
        x,
        q @ x + c,
        sp.csr_matrix(a),
        a @ x,
        lower,
        upper,
        np.ones(len(lower)),
        np.full(n, -np.inf) if lbx is None else lbx,
        np.full(n, np.inf) if ubx is None else ubx,
        (lambda y: sp.csc_matrix(q)) if hessian is None else hessian,
    )


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 8), st.integers(0, 2))
def test_the_constructed_minimum_is_certified_with_its_multipliers(seed, n, active):
    x, q, c, a, lower, upper, y = _quadratic_problem(seed, n, min(active, n - 1))
    certificate = _certify(x, q, c, a, lower, upper)
    assert certificate is not None
    np.testing.assert_allclose(certificate.multipliers, y, rtol=1e-8, atol=1e-10)
    np.testing.assert_array_equal(certificate.active, y != 0)
    assert certificate.residual <= 1e-12 * max(1.0, np.max(np.abs(q @ x + c)))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 8), st.integers(0, 2))
def test_a_point_off_the_minimum_is_not_certified(seed, n, active):
    x, q, c, a, lower, upper, _ = _quadratic_problem(seed, n, min(active, n - 1))
    rng = np.random.default_rng(seed + 1)
    direction = rng.normal(size=n)
    for size in (1e-3, 1e-6):
        assert _certify(x + size * direction, q, c, a, lower, upper) is None


def test_a_point_outside_a_bound_is_not_certified():
    x, q, c, a, lower, upper, _ = _quadratic_problem(3, 4, 1)
    upper[0] -= 1e-6  # x* now violates row 0 by 1e-6
    assert _certify(x, q, c, a, lower, upper) is None


def test_a_point_where_the_functions_are_not_finite_is_not_certified():
    x, q, c, a, lower, upper, _ = _quadratic_problem(5, 3, 1)
    for field in ("gradient", "values"):
        arguments = dict(
            x=x,
            gradient=q @ x + c,
            jacobian=sp.csr_matrix(a),
            values=a @ x,
            lower=lower,
            upper=upper,
            scale=np.ones(len(lower)),
            lbx=np.full(3, -np.inf),
            ubx=np.full(3, np.inf),
            hessian=lambda y: sp.csc_matrix(q),
        )
        arguments[field] = arguments[field].copy()
        arguments[field][0] = np.nan
        assert kkt_certificate(**arguments) is None
    assert _certify(x, q, c, a, lower, upper) is not None  # the same point, finite


def test_a_saddle_is_not_certified_unless_a_row_fixes_its_descent():
    """f = x0² − x1² at 0: stationary, not a minimum; with the row x1 = 0 it is one."""
    q, c, x = np.diag([2.0, -2.0]), np.zeros(2), np.zeros(2)
    free = np.zeros((0, 2))
    assert _certify(x, q, c, free, np.zeros(0), np.zeros(0)) is None
    pinned = np.array([[0.0, 1.0]])
    assert _certify(x, q, c, pinned, np.zeros(1), np.zeros(1)) is not None


def test_a_multiplier_of_the_wrong_sign_is_not_certified():
    """min x at x = 1 on x ≤ 1 (the descent leaves the bound) is no minimum; on x ≥ 1 it is."""
    q, c, x, row = np.zeros((1, 1)), np.ones(1), np.ones(1), np.ones((1, 1))
    assert _certify(x, q, c, row, np.array([-np.inf]), np.array([1.0])) is None
    certificate = _certify(x, q, c, row, np.array([1.0]), np.array([np.inf]))
    assert certificate is not None and certificate.multipliers[0] == pytest.approx(-1.0)


def test_a_variable_bound_is_an_active_constraint():
    q, c, x, none = np.zeros((1, 1)), np.ones(1), np.ones(1), np.zeros((0, 1))
    bare = (np.zeros(0), np.zeros(0))
    assert _certify(x, q, c, none, *bare) is None
    certificate = _certify(x, q, c, none, *bare, lbx=np.ones(1), ubx=np.full(1, np.inf))
    assert certificate is not None and certificate.bound_multipliers[0] == pytest.approx(-1.0)
    assert _certify(x, q, c, none, *bare, lbx=np.full(1, -np.inf), ubx=np.ones(1)) is None


def test_two_rows_of_one_bound_with_parallel_gradients_are_certified():
    """Two copies of the active row x0 + x1 ≤ 0 (no unique multipliers: LICQ fails) at the
    minimum of (x0 − 1)² + (x1 − 1)²: certified, the multipliers summing to the one's."""
    q, c, x = 2 * np.eye(2), np.array([-2.0, -2.0]), np.zeros(2)
    rows = np.array([[1.0, 1.0], [2.0, 2.0]])
    certificate = _certify(x, q, c, rows, np.full(2, -np.inf), np.zeros(2))
    assert certificate is not None
    assert certificate.multipliers @ np.array([1.0, 2.0]) == pytest.approx(2.0)


def test_a_curved_row_enters_the_second_order_test():
    """min −x1 on x0² + x1² ≤ 1 at (0, 1): a minimum because the circle curves away (the
    row's Hessian, times its multiplier, is what makes it so); min −x1 on x1 − x0² ≤ 1 at
    (0, 1) is not (the parabola opens upwards: x1 grows along it)."""
    x, gradient = np.array([0.0, 1.0]), np.array([0.0, -1.0])
    for row_hessian, expected in ((2 * np.eye(2), True), (np.diag([-2.0, 0.0]), False)):
        jacobian = sp.csr_matrix(np.array([[0.0, 1.0]]) if not expected else [[0.0, 2.0]])
        value = np.array([1.0])
        certificate = kkt_certificate(
            x,
            gradient,
            jacobian,
            value,
            np.array([-np.inf]),
            np.array([1.0]),
            np.ones(1),
            np.full(2, -np.inf),
            np.full(2, np.inf),
            lambda y, h=row_hessian: sp.csc_matrix(y[0] * h),
        )
        assert (certificate is not None) is expected
