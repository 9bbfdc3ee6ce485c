"""Math namespaces for formulas written once and evaluated on floats, numpy arrays or CasADi.

The contract kinematics (:mod:`mwr_opt.kinematics`) and the closed-form IK are
written over one of these namespaces, so the same source gives the float IK,
the vectorised numpy FK of many configurations and the symbolic expressions
of the compiled step loop and the NLP. Each namespace has ``sin``, ``cos``,
``tan``, ``atan2``, ``acos`` (clipped into [−1, 1] for floats and arrays;
CasADi gives NaN outside), ``vector(x, y, z)`` (a 3-vector of components:
a tuple for floats, a (..., 3) array for arrays, a column for CasADi) and
``dot(a, b)`` of two such vectors and ``zeros_like(x)`` (a zero of x's kind and shape).
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["ARRAY_OPS", "FLOAT_OPS", "SYMBOLIC_OPS"]


def _float_dot(a: Any, b: Any) -> float:
    return float(a[0] * b[0] + a[1] * b[1] + a[2] * b[2])


def _array_dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _array_vector(x: Any, y: Any, z: Any) -> np.ndarray:
    return np.stack((x, y, z), axis=-1)


FLOAT_OPS = SimpleNamespace(
    sin=math.sin,
    cos=math.cos,
    tan=math.tan,
    atan2=math.atan2,
    acos=lambda x: math.acos(min(1.0, max(-1.0, x))),
    vector=lambda x, y, z: (x, y, z),
    dot=_float_dot,
    zeros_like=lambda x: 0.0,
)
"""Python floats (math); ``vector`` is a tuple."""

ARRAY_OPS = SimpleNamespace(
    sin=np.sin,
    cos=np.cos,
    tan=np.tan,
    atan2=np.arctan2,
    acos=lambda x: np.arccos(np.clip(x, -1.0, 1.0)),
    vector=_array_vector,
    dot=_array_dot,
    zeros_like=np.zeros_like,
)
"""numpy arrays of any shape (many configurations at once); ``vector`` stacks three
components of one shape on a new last axis."""

SYMBOLIC_OPS = SimpleNamespace(
    sin=ca.sin,
    cos=ca.cos,
    tan=ca.tan,
    atan2=ca.atan2,
    acos=ca.acos,
    vector=lambda x, y, z: ca.vertcat(x, y, z),
    dot=ca.dot,
    zeros_like=lambda x: 0,
)
"""CasADi expressions (SX or MX); ``vector`` is a 3×1 column."""
