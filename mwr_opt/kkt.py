"""Whether a point is a strict local minimum of a smooth NLP: its KKT certificate.

The NLP: minimise f(x) subject to ``lower ≤ g(x) ≤ upper`` (rows; equal bounds for an
equality) and ``lbx ≤ x ≤ ubx``. :func:`kkt_certificate` takes the numbers at one point
x (the rows' values and bounds, the gradient ∇f, the rows' Jacobian, the Hessian of the
Lagrangian as a callback of the multipliers) and returns a :class:`Certificate` when

1. the gradient and the rows are finite, every row and bound holds (slack ≥
   −``active``, in the rows' scale);
2. the rows within ``active`` of a bound (and the equalities, and the variables at a
   bound) have multipliers y with ∇f + Aᵀy = 0 (least squares over the active set,
   residual within ``stationarity`` of ‖∇f‖) of the right signs (y ≥ 0 at an upper
   bound, ≤ 0 at a lower one, the Lagrangian being ``f + yᵀg``);
3. the Hessian of the Lagrangian H is positive definite on the null space of the
   strictly active rows (second-order sufficiency), tested as H + ρ·AₛᵀAₛ positive
   definite (Finsler's lemma: sufficient for any ρ ≥ 0; the active rows normalised,
   ρ = :data:`PENALTY` × the largest entry of H); and
4. the Newton step to the KKT point that this predicts, ``(H + ρAₛᵀAₛ)⁻¹(∇f + Aᵀy)``,
   is at most ``step`` in every coordinate (so x is that point to within ``step``).

Such a point is an isolated local minimum (the second-order sufficient conditions hold),
the kind of point IPOPT converges to. Otherwise (any test fails, or the
linear algebra is singular) the answer is None: nothing is certified, the caller solves.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

__all__ = ["Certificate", "kkt_certificate"]

PENALTY = 1e4
"""ρ of the second-order test, relative to the largest entry of the Hessian (at least 1)."""

REGULARISATION = 1e-12
"""Added to the diagonal of AAᵀ (the active rows normalised) in the multipliers' least
squares, so that rows with parallel gradients (two rows of one bound) still solve."""

WEAK = 1e-8
"""A multiplier below this fraction of the largest one counts as zero (weakly active row:
left out of the second-order test's null space, which makes the test stricter)."""


@dataclass(frozen=True)
class Certificate:
    """The KKT certificate of a point (see the module).

    multipliers: (m,) of the rows (0 for the inactive ones); bound_multipliers: (n,) of
    the variable bounds; residual: ‖∇f + Aᵀy‖∞; step: the predicted Newton step's
    largest coordinate; active: (m,) which rows were taken as active.
    """

    multipliers: np.ndarray
    bound_multipliers: np.ndarray
    residual: float
    step: float
    active: np.ndarray


def kkt_certificate(
    x: np.ndarray,
    gradient: np.ndarray,
    jacobian: sp.spmatrix,
    values: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    scale: np.ndarray,
    lbx: np.ndarray,
    ubx: np.ndarray,
    hessian: Callable[[np.ndarray], sp.spmatrix],
    active: float = 1e-9,
    stationarity: float = 1e-12,
    step: float = 1e-9,
) -> Certificate | None:
    """The certificate of x (n,), or None (see the module).

    gradient: (n,) ∇f(x); jacobian: (m, n) of the rows g at x; values, lower, upper,
    scale: (m,) the rows' values, bounds (±inf where none) and the scale of their slack;
    lbx, ubx: (n,) the variable bounds; hessian(y): (n, n) the Hessian of f + yᵀg at x
    (symmetric).
    """
    n = len(x)
    if not (np.all(np.isfinite(gradient)) and np.all(np.isfinite(values))):
        return None
    with np.errstate(invalid="ignore"):
        above, below = (values - lower) / scale, (upper - values) / scale
    if not (np.all(above >= -active) and np.all(below >= -active)):  # NaN fails too
        return None
    equality = lower == upper
    rows_active = equality | (above <= active) | (below <= active)
    at_upper = below <= above  # the side a row's multiplier points to
    x_above, x_below = x - lbx, ubx - x
    if not (np.all(x_above >= -active) and np.all(x_below >= -active)):
        return None
    bounds_active = (x_above <= active) | (x_below <= active)
    rows = np.flatnonzero(rows_active)
    fixed = np.flatnonzero(bounds_active)
    a = sp.vstack(
        [
            sp.csr_matrix(jacobian)[rows],
            sp.csr_matrix((np.ones(len(fixed)), (np.arange(len(fixed)), fixed)), (len(fixed), n)),
        ],
        format="csr",
    )
    norms = np.sqrt(np.asarray(a.multiply(a).sum(axis=1)).ravel())
    if np.any(norms == 0):  # an active row that x does not move: no multiplier to find
        return None
    a = sp.diags(1 / norms) @ a
    g = np.asarray(gradient, dtype=float)
    try:
        normal = spla.splu(sp.csc_matrix(a @ a.T + REGULARISATION * sp.eye(a.shape[0])))
        y = normal.solve(-(a @ g))
        y += normal.solve(-(a @ (g + a.T @ y)))  # one refinement
    except (RuntimeError, ValueError):
        return None
    residual = g + a.T @ y
    size = max(1.0, float(np.max(np.abs(g), initial=0.0)))
    if not np.all(np.isfinite(y)) or np.max(np.abs(residual), initial=0.0) > stationarity * size:
        return None
    largest = float(np.max(np.abs(y), initial=0.0))
    tolerance = WEAK * max(largest, 1e-300)
    side = np.concatenate([at_upper[rows], x_below[fixed] <= x_above[fixed]])
    free = np.concatenate([equality[rows], np.zeros(len(fixed), dtype=bool)])
    wrong = ~free & np.where(side, y < -tolerance, y > tolerance)
    if np.any(wrong):
        return None
    y_rows, y_bounds = y[: len(rows)] / norms[: len(rows)], y[len(rows) :]
    multipliers = np.zeros(len(values))
    multipliers[rows] = y_rows
    strict = free | (np.abs(y) > tolerance)
    h = sp.csc_matrix(hessian(multipliers))
    h = 0.5 * (h + h.T)
    strong = a[np.flatnonzero(strict)]
    rho = PENALTY * max(1.0, float(np.max(np.abs(h.data), initial=0.0)))
    augmented = sp.csc_matrix(h + rho * (strong.T @ strong))
    predicted = _positive_definite_solve(augmented, residual)
    if predicted is None:
        return None
    largest_step = float(np.max(np.abs(predicted), initial=0.0))
    if largest_step > step:
        return None
    bound_multipliers = np.zeros(n)
    bound_multipliers[fixed] = y_bounds
    return Certificate(
        multipliers=multipliers,
        bound_multipliers=bound_multipliers,
        residual=float(np.max(np.abs(residual), initial=0.0)),
        step=largest_step,
        active=rows_active,
    )


def _positive_definite_solve(matrix: sp.csc_matrix, right: np.ndarray) -> np.ndarray | None:
    """matrix⁻¹·right if the symmetric matrix is positive definite, else None.

    LU with a symmetric ordering and diagonal pivots only is LDLᵀ of the reordered
    matrix: positive definite exactly when every pivot is positive (Sylvester's law of
    inertia); any off-diagonal pivot (a zero diagonal) counts as not definite.
    """
    try:
        lu = spla.splu(
            matrix,
            permc_spec="MMD_AT_PLUS_A",
            diag_pivot_thresh=0.0,
            options={"SymmetricMode": True},
        )
    except RuntimeError:  # exactly singular
        return None
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return None
    if not np.all(lu.U.diagonal() > 0) or not np.all(lu.L.diagonal() == 1):
        return None
    solved = lu.solve(right)
    return solved if np.all(np.isfinite(solved)) else None
