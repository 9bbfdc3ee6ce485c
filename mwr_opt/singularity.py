"""Singularities of the linear-motion (screw) model.

The closed-form rates divide by cos θ1 (the radial speed v_x / cos θ1) and by
a2·a3·sin θ3 (the 2×2 in-plane system). Below ``SINGULAR_TOLERANCE`` the model
refuses to give rates and raises :class:`~mwr_opt.errors.SingularityError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from mwr_opt.errors import SingularityError

__all__ = ["SINGULAR_TOLERANCE", "check_not_singular", "singularity_measures"]

SINGULAR_TOLERANCE = 1e-6
"""|cos θ1| or |sin θ3| below this counts as singular: rates would exceed 1e6 × speed / length."""


def singularity_measures(q: Sequence[float] | np.ndarray) -> dict[str, float]:
    """Distances from the two singular sets: ``{"cos_theta1": |cos θ1|, "sin_theta3": |sin θ3|}``.

    q: (6,) [m, rad] in the order (y, θ1..θ5).
    """
    return {"cos_theta1": abs(math.cos(q[1])), "sin_theta3": abs(math.sin(q[3]))}


def check_not_singular(
    q: Sequence[float] | np.ndarray, tolerance: float = SINGULAR_TOLERANCE
) -> None:
    """Raise :class:`SingularityError` when q is within ``tolerance`` of a singular set."""
    for kind, measure in singularity_measures(q).items():
        if not measure >= tolerance:  # also catches NaN
            raise SingularityError(kind, q, measure, tolerance)
