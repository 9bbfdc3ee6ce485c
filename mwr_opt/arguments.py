"""Checks of public-function arguments: a named :class:`~mwr_opt.errors.InputError` or the value.

Each checker returns the argument in the form the function works with (a
float array of the expected shape, a float) or raises an InputError naming
the argument, what would be accepted and what was given.
"""

from __future__ import annotations

import math

import numpy as np

from mwr_opt.errors import InputError
from mwr_opt.problem import Geometry

__all__ = ["check_array", "check_geometry", "check_number", "finite_real"]


def check_geometry(value: object, name: str = "geometry") -> Geometry:
    """``value`` if it is a valid :class:`~mwr_opt.problem.Geometry`, else :class:`InputError`.

    Valid: link lengths a1, a2, a3, d5 finite and > 0 [m], base_offset a tuple of 3
    finite numbers [m] (as :func:`~mwr_opt.problem.load_problem` guarantees).
    """
    if not isinstance(value, Geometry):
        raise InputError(name, value, "a mwr_opt.problem.Geometry", type(value).__name__)
    for link in ("a1", "a2", "a3", "d5"):
        length = getattr(value, link)
        if not (finite_real(length) and length > 0):
            raise InputError(f"{name}.{link}", length, "a positive finite number [m]")
    offset = value.base_offset
    if not (isinstance(offset, tuple) and len(offset) == 3 and all(map(finite_real, offset))):
        raise InputError(f"{name}.base_offset", offset, "a tuple of 3 finite numbers [m]")
    return value


def finite_real(value: object) -> bool:
    """Whether ``value`` is a finite real number (int or float, numpy too; not a bool)."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def check_array(
    value: object, name: str, shapes: tuple[tuple[int, ...], ...], *, finite: str = "all"
) -> np.ndarray:
    """``value`` as a float array of one of ``shapes`` (-1: any length), else :class:`InputError`.

    finite: ``"all"`` (no NaN or inf), ``"no_nan"`` (±inf allowed) or ``"any"``.
    """
    shown = " or ".join(str(shape).replace("-1", "N") for shape in shapes)
    kind = {"all": "finite numbers", "no_nan": "numbers (not NaN)", "any": "numbers"}[finite]
    expected = f"an array of shape {shown} of {kind}"
    try:
        with np.errstate(all="ignore"):
            array = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError) as error:
        given = f"{type(value).__name__} ({' '.join(str(error).split())[:80]})"
        raise InputError(name, value, expected, given) from None
    if not any(
        array.ndim == len(shape)
        and all(want in (-1, got) for want, got in zip(shape, array.shape, strict=True))
        for shape in shapes
    ):
        raise InputError(name, value, expected, f"shape {array.shape}")
    bad = ~np.isfinite(array) if finite == "all" else np.isnan(array)
    if finite != "any" and bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        given = f"{float(array[index])!r} at index {index[0] if len(index) == 1 else index}"
        raise InputError(name, value, expected, given)
    return array


def check_number(
    value: object, name: str, *, minimum: float | None = None, integer: bool = False
) -> float:
    """A finite real number (an int if ``integer``; not a bool) >= ``minimum``, else InputError."""
    kinds = (int, np.integer) if integer else (int, float, np.integer, np.floating)
    what = "a whole number" if integer else "a finite number"
    expected = what if minimum is None else f"{what} >= {minimum:g}"
    if isinstance(value, bool) or not isinstance(value, kinds):
        raise InputError(name, value, expected, type(value).__name__)
    try:
        number = float(value)
    except OverflowError:
        raise InputError(name, value, expected) from None
    if not math.isfinite(number) or (minimum is not None and not number >= minimum):
        raise InputError(name, value, expected)
    return number
