"""Tests of mwr_opt.weave: the patterns against their formulas, the rounded corners against
the tolerance, the derivatives against finite differences, measured() against the weaves
it measures, and every bad entry.

The sharp patterns, their corners and the corner windows are computed here from the
contract's formulas, not from the module.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from mwr_opt.errors import InputError
from mwr_opt.weave import PATTERNS, Weave, WeaveError, measured

A = 0.002  # [m]
WAVELENGTH = 0.004  # [m]
TOLERANCE = 1e-4  # [m]
ROUNDED = [("triangle", 0.2), ("trapezoid", 0.2), ("trapezoid", 0.0), ("trapezoid", 0.35)]
ROUNDED_IDS = ["triangle", "trapezoid", "trapezoid-hold-0", "trapezoid-hold-0.35"]


# ---- the contract, written independently --------------------------------------------------


def _triangle(u: np.ndarray) -> np.ndarray:
    """The zigzag through 0, +1, 0, −1 at u = 0, ¼, ½, ¾, period 1."""
    v = np.mod(u, 1.0)
    return np.where(v < 0.25, 4.0 * v, np.where(v < 0.75, 2.0 - 4.0 * v, 4.0 * v - 4.0))


def _sharp(weave: Weave, s: np.ndarray) -> np.ndarray:
    """The sharp pattern w(s) = A·f(s/λ) [m]."""
    u = s / weave.wavelength
    if weave.pattern == "sine":
        f = np.sin(2 * np.pi * u)
    elif weave.pattern == "triangle":
        f = _triangle(u)
    else:
        f = np.clip(_triangle(u) / (1 - 2 * weave.edge_hold), -1.0, 1.0)
    return weave.amplitude * f


def _corner_phases(pattern: str, edge_hold: float) -> list[float]:
    """The sharp pattern's corners in one period, as fractions of it."""
    if pattern == "triangle" or edge_hold == 0:
        return [0.25, 0.75]
    return [0.25 - edge_hold / 2, 0.25 + edge_hold / 2, 0.75 - edge_hold / 2, 0.75 + edge_hold / 2]


def _corners(weave: Weave, periods: range) -> np.ndarray:
    """Arc lengths [m] of the sharp corners in these periods."""
    phases = _corner_phases(weave.pattern, weave.edge_hold)
    return np.array([(n + p) * weave.wavelength for n in periods for p in phases])


def _turn(weave: Weave) -> float:
    """|k2 − k1|: how much the sharp slope dw/ds jumps at a corner [m/m]."""
    if weave.pattern == "triangle" or weave.edge_hold == 0:
        return 8 * weave.amplitude / weave.wavelength  # from +4A/λ to −4A/λ
    return 4 * weave.amplitude / (weave.wavelength * (1 - 2 * weave.edge_hold))  # ramp to hold


def _window(weave: Weave) -> float:
    """δ [m] such that the smoothstep rounding cuts the corner by the tolerance:
    cut = |Δk|·2δ·∫₀^½ S = |Δk|·δ·3/16."""
    return weave.corner_tolerance / (3 / 16 * _turn(weave))


def _largest_tolerance(pattern: str, amplitude: float, edge_hold: float) -> float:
    """The largest corner tolerance [m] whose windows 2δ fit between neighbouring corners."""
    phases = _corner_phases(pattern, edge_hold)
    gap = min(np.diff([*phases, phases[0] + 1]))  # in periods
    turn = 8 * amplitude if len(phases) == 2 else 4 * amplitude / (1 - 2 * edge_hold)  # per λ
    return 3 / 16 * turn * gap / 2  # (λ cancels)


def _distance_to_corners(s: np.ndarray, corners: np.ndarray) -> np.ndarray:
    return np.abs(s[..., None] - corners).min(axis=-1)


# ---- the patterns ---------------------------------------------------------------------------


def test_the_sine_is_its_formula_and_derivatives():
    weave = Weave("sine", A, WAVELENGTH)
    s = np.linspace(-3 * WAVELENGTH, 7 * WAVELENGTH, 10_001)
    k = 2 * np.pi / WAVELENGTH
    np.testing.assert_allclose(weave.offset(s), A * np.sin(k * s), rtol=0, atol=1e-12 * A)
    np.testing.assert_allclose(weave.offset_rate(s), A * k * np.cos(k * s), rtol=0, atol=1e-11)
    np.testing.assert_allclose(
        weave.offset_curvature(s), -A * k**2 * np.sin(k * s), rtol=0, atol=1e-9
    )
    assert weave.corner_window() == 0.0 and weave.corners(-1.0, 1.0).shape == (0,)


@pytest.mark.parametrize(("pattern", "edge_hold"), ROUNDED, ids=ROUNDED_IDS)
def test_away_from_corners_the_weave_is_the_sharp_pattern(pattern: str, edge_hold: float):
    weave = Weave(pattern, A, WAVELENGTH, edge_hold, TOLERANCE)
    s = np.linspace(-3 * WAVELENGTH, 7 * WAVELENGTH, 200_001)
    corners = _corners(weave, range(-4, 8))
    away = _distance_to_corners(s, corners) > _window(weave) * (1 + 1e-9)
    assert away.mean() > 0.5  # the test looks at most of the seam
    np.testing.assert_allclose(
        weave.offset(s[away]), _sharp(weave, s[away]), rtol=0, atol=1e-12 * A
    )
    h = 1e-3 * _window(weave)  # the sharp slope by differences; no corner within h of s[away]
    slope = (_sharp(weave, s[away] + h) - _sharp(weave, s[away] - h)) / (2 * h)
    np.testing.assert_allclose(weave.offset_rate(s[away]), slope, rtol=0, atol=1e-9)
    assert np.all(weave.offset_curvature(s[away]) == 0)


@pytest.mark.parametrize(("pattern", "edge_hold"), ROUNDED, ids=ROUNDED_IDS)
def test_the_corners_and_their_window(pattern: str, edge_hold: float):
    weave = Weave(pattern, A, WAVELENGTH, edge_hold, TOLERANCE)
    np.testing.assert_allclose(weave.corner_window(), _window(weave), rtol=1e-12)
    low, high = -2.3 * WAVELENGTH, 3.6 * WAVELENGTH
    expected = _corners(weave, range(-3, 5))
    expected = expected[(expected >= low) & (expected <= high)]
    np.testing.assert_allclose(weave.corners(low, high), np.sort(expected), rtol=0, atol=1e-18)
    at_corner = weave.corners(0.0, WAVELENGTH)[0]
    assert weave.corners(at_corner, at_corner).shape == (1,)  # both ends are included
    assert weave.corners(high, low).shape == (0,)


@pytest.mark.parametrize(("pattern", "edge_hold"), ROUNDED, ids=ROUNDED_IDS)
def test_near_corners_the_weave_departs_by_at_most_the_tolerance(pattern: str, edge_hold: float):
    weave = Weave(pattern, A, WAVELENGTH, edge_hold, TOLERANCE)
    corners = _corners(weave, range(-1, 2))
    s = (corners[:, None] + _window(weave) * np.linspace(-1.2, 1.2, 2401)).ravel()
    departure = np.abs(weave.offset(s) - _sharp(weave, s))
    assert departure.max() <= TOLERANCE * (1 + 1e-9)
    assert departure.max() >= 0.99 * TOLERANCE
    at_corners = np.abs(weave.offset(corners) - _sharp(weave, corners))
    np.testing.assert_allclose(at_corners, TOLERANCE, rtol=1e-9)
    # the rounding cuts inside the corner: never beyond the sharp pattern's extremes
    assert np.abs(weave.offset(s)).max() <= A * (1 + 1e-15)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_rates_and_curvatures_are_the_derivatives(pattern: str):
    weave = Weave(pattern, A, WAVELENGTH, 0.2, TOLERANCE)
    rng = np.random.default_rng(7)
    window = _window(weave) if pattern != "sine" else WAVELENGTH / 10
    corners = _corners(weave, range(-1, 2))
    s = np.concatenate(
        [
            rng.uniform(-WAVELENGTH, 2 * WAVELENGTH, 500),
            (corners[:, None] + rng.uniform(-1.1, 1.1, (len(corners), 100)) * window).ravel(),
        ]
    )
    h = 1e-4 * window
    rate = (weave.offset(s + h) - weave.offset(s - h)) / (2 * h)
    curvature = (weave.offset_rate(s + h) - weave.offset_rate(s - h)) / (2 * h)
    largest_rate = np.abs(weave.offset_rate(s)).max()
    largest_curvature = np.abs(weave.offset_curvature(s)).max()
    np.testing.assert_allclose(weave.offset_rate(s), rate, rtol=0, atol=1e-6 * largest_rate)
    np.testing.assert_allclose(
        weave.offset_curvature(s), curvature, rtol=0, atol=1e-3 * largest_curvature
    )


@pytest.mark.parametrize(("pattern", "edge_hold"), ROUNDED, ids=ROUNDED_IDS)
def test_nothing_jumps_at_the_window_edges(pattern: str, edge_hold: float):
    """C2: w, w' and w'' continuous where the rounding meets the straight pieces (and at
    the corner itself); a rounding of continuous slope but jumping w'' fails here."""
    weave = Weave(pattern, A, WAVELENGTH, edge_hold, TOLERANCE)
    corners = _corners(weave, range(-1, 2))
    window = _window(weave)
    places = np.concatenate([corners - window, corners, corners + window])
    step = 1e-9 * window
    before, after = places - step, places + step
    largest_curvature = 0.75 * _turn(weave) / window  # |Δk|·S'(½)/(2δ)
    assert np.abs(weave.offset_curvature(corners)).max() == pytest.approx(largest_curvature)
    for value, scale in (
        (weave.offset, A),
        (weave.offset_rate, _turn(weave)),
        (weave.offset_curvature, largest_curvature),
    ):
        assert np.abs(value(after) - value(before)).max() <= 1e-6 * scale


@pytest.mark.parametrize(("pattern", "edge_hold"), [("sine", 0.2), *ROUNDED])
def test_the_pattern_starts_upward_at_zero_and_continues_before_it(pattern: str, edge_hold: float):
    weave = Weave(pattern, A, WAVELENGTH, edge_hold, TOLERANCE)
    assert weave.offset(0.0) == 0.0 and weave.offset_rate(0.0) > 0
    s = np.linspace(0.0, WAVELENGTH, 1001)
    for periods in (-3, -1, 1, 5):
        np.testing.assert_allclose(
            weave.offset(s + periods * WAVELENGTH), weave.offset(s), rtol=0, atol=1e-12 * A
        )
    np.testing.assert_allclose(weave.offset(-s), -weave.offset(s), rtol=0, atol=1e-12 * A)


def test_any_shape_in_the_same_shape_out():
    weave = Weave("trapezoid", A, WAVELENGTH)
    grid = np.linspace(0.0, 0.01, 12).reshape(3, 4)
    for method in (weave.offset, weave.offset_rate, weave.offset_curvature):
        assert method(grid).shape == (3, 4)
        assert method(0.001).shape == ()
        np.testing.assert_array_equal(method(grid)[1], method(grid[1]))
    assert weave.frequency_per_metre == 1 / WAVELENGTH


@pytest.mark.parametrize("bad", [math.nan, math.inf, "1 mm"])
def test_arc_lengths_must_be_finite_numbers(bad: object):
    with pytest.raises(InputError, match="argument s"):
        Weave("sine", A, WAVELENGTH).offset(np.array([0.0, bad], dtype=object))


# ---- property tests ---------------------------------------------------------------------------


@st.composite
def _weaves(draw: st.DrawFn) -> Weave:
    pattern = draw(st.sampled_from(["triangle", "trapezoid"]))
    amplitude = draw(st.floats(1e-4, 2e-2))
    wavelength = draw(st.floats(1e-3, 5e-2))
    edge_hold = draw(st.one_of(st.just(0.0), st.floats(0.02, 0.48)))
    fraction = draw(st.floats(0.05, 1.0))
    tolerance = fraction * _largest_tolerance(pattern, amplitude, edge_hold)
    return Weave(pattern, amplitude, wavelength, edge_hold, tolerance)


@settings(max_examples=80, deadline=None)
@given(_weaves())
def test_every_fitting_rounding_keeps_the_contract(weave: Weave):
    window = _window(weave)
    np.testing.assert_allclose(weave.corner_window(), window, rtol=1e-12)
    inner = _corners(weave, range(-2, 3))
    near = (inner[:, None] + window * np.linspace(-1.3, 1.3, 521)).ravel()
    corners = _corners(weave, range(-3, 4))  # beyond the samples: their windows reach in
    spread = np.linspace(-2 * weave.wavelength, 3 * weave.wavelength, 5001)
    s = np.concatenate([near, spread])
    departure = np.abs(weave.offset(s) - _sharp(weave, s))
    away = _distance_to_corners(s, corners) > window * (1 + 1e-9)
    assert departure[away].max(initial=0.0) <= 1e-12 * weave.amplitude
    assert departure.max() <= weave.corner_tolerance * (1 + 1e-9) + 1e-14 * weave.amplitude
    assert departure.max() >= 0.99 * weave.corner_tolerance
    h = 1e-4 * window
    rate = (weave.offset(near + h) - weave.offset(near - h)) / (2 * h)
    curvature = (weave.offset_rate(near + h) - weave.offset_rate(near - h)) / (2 * h)
    np.testing.assert_allclose(weave.offset_rate(near), rate, rtol=0, atol=1e-5 * _turn(weave))
    largest_curvature = 0.75 * _turn(weave) / window
    np.testing.assert_allclose(
        weave.offset_curvature(near), curvature, rtol=0, atol=2e-3 * largest_curvature
    )


@settings(max_examples=40, deadline=None)
@given(_weaves(), st.floats(-0.9, 0.0), st.floats(5.1, 8.9))
@example(  # a trapezoid's hold evaluated one unit in the last place above its amplitude
    Weave("trapezoid", 0.005859375, 0.03125, 0.4039387595180753, 0.0003662109375000002),
    -2.220446049250313e-16,
    6.0,
)
def test_measured_recovers_a_rounded_weave(weave: Weave, start: float, end: float):
    step = 0.1 * _window(weave)  # fine enough to see the rounded peak within 1% of the cut
    s = np.arange(start * weave.wavelength, end * weave.wavelength, step)
    amplitude, wavelength = measured(s, weave.offset(s))
    lowest = weave.amplitude - 1.01 * weave.corner_tolerance
    assert lowest <= amplitude <= weave.amplitude * (1 + 1e-14)  # the hold's round-off
    assert wavelength == pytest.approx(weave.wavelength, rel=1e-4)


# ---- measured ---------------------------------------------------------------------------


@pytest.mark.parametrize("pattern", PATTERNS)
def test_measured_recovers_amplitude_and_wavelength(pattern: str):
    weave = Weave(pattern, A, WAVELENGTH, 0.2, TOLERANCE)
    rng = np.random.default_rng(7)
    s = np.sort(rng.uniform(-0.37 * WAVELENGTH, 6.2 * WAVELENGTH, 3000))  # ~460 per period
    amplitude, wavelength = measured(s, weave.offset(s))
    assert wavelength == pytest.approx(WAVELENGTH, rel=0.01)
    if pattern == "sine":
        assert amplitude == pytest.approx(A, rel=0.01)
    else:
        assert abs(amplitude - A) <= TOLERANCE * 1.01


def test_measured_sees_another_amplitude_and_wavelength():
    s = np.linspace(0.0, 0.1, 20_001)
    amplitude, wavelength = measured(s, 0.003 * np.sin(2 * np.pi * (s - 0.001) / 0.007))
    assert amplitude == pytest.approx(0.003, rel=1e-6)
    assert wavelength == pytest.approx(0.007, rel=1e-6)


def test_measured_reads_the_amplitude_over_whole_periods_only():
    """A wider partial period before the first and after the last upward crossing is left out."""
    s = np.linspace(-0.3 * WAVELENGTH, 3.7 * WAVELENGTH, 8001)
    whole = (s >= 0) & (s <= 3 * WAVELENGTH)
    w = np.where(whole, A, 2 * A) * np.sin(2 * np.pi * s / WAVELENGTH)
    assert measured(s, w)[0] == pytest.approx(A, rel=1e-6)


def test_measured_needs_a_whole_period_of_samples():
    s = np.linspace(-0.1 * WAVELENGTH, 0.8 * WAVELENGTH, 100)
    with pytest.raises(InputError, match="1 upward zero crossing"):
        measured(s, Weave("sine", A, WAVELENGTH).offset(s))
    with pytest.raises(InputError, match="shape"):
        measured(s, s[:-1])
    with pytest.raises(InputError, match="increasing"):
        measured(s[::-1], s)


# ---- bad entries ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("entries", "key", "words"),
    [
        ({"amplitude": -0.002}, "weave.amplitude", "> 0"),
        ({"amplitude": 0.0}, "weave.amplitude", "> 0"),
        ({"amplitude": math.nan}, "weave.amplitude", "finite"),
        ({"amplitude": math.inf}, "weave.amplitude", "finite"),
        ({"amplitude": "2 mm"}, "weave.amplitude", "number"),
        ({"amplitude": True}, "weave.amplitude", "number"),
        ({"wavelength": 0.0}, "weave.wavelength", "> 0"),
        ({"wavelength": math.nan}, "weave.wavelength", "finite"),
        ({"edge_hold": -0.1}, "weave.edge_hold", r"\[0, 0.5\)"),
        ({"edge_hold": 0.5}, "weave.edge_hold", r"\[0, 0.5\)"),
        ({"edge_hold": 0.7}, "weave.edge_hold", r"\[0, 0.5\)"),
        ({"edge_hold": math.nan}, "weave.edge_hold", "finite"),
        ({"pattern": "square"}, "weave.pattern", "sine, triangle, trapezoid"),
        ({"pattern": "Sine"}, "weave.pattern", "sine, triangle, trapezoid"),
        ({"pattern": None}, "weave.pattern", "sine, triangle, trapezoid"),
        ({"corner_tolerance": 0.0}, "weave.corner_tolerance", "> 0"),
        ({"corner_tolerance": -1e-4}, "weave.corner_tolerance", "> 0"),
        ({"corner_tolerance": math.nan}, "weave.corner_tolerance", "finite"),
    ],
)
def test_a_bad_entry_is_a_weave_error_naming_it(entries: dict, key: str, words: str):
    given = {"pattern": "trapezoid", "amplitude": A, "wavelength": WAVELENGTH, **entries}
    with pytest.raises(WeaveError, match=words) as error:
        Weave(**given)
    assert error.value.key == key and isinstance(error.value, ValueError)
    assert str(error.value).startswith(f"{key} = ")


_UNITS = {"nm": 1e-9, "µm": 1e-6, "mm": 1e-3, "m": 1.0}


@pytest.mark.parametrize(
    ("pattern", "edge_hold"),
    [("triangle", 0.2), ("trapezoid", 0.0), ("trapezoid", 0.2), ("trapezoid", 0.4)],
)
def test_a_tolerance_whose_windows_overlap_names_the_largest_that_fits(
    pattern: str, edge_hold: float
):
    largest = _largest_tolerance(pattern, A, edge_hold)  # 0.375 A for the triangle
    with pytest.raises(WeaveError, match="overlap") as error:
        Weave(pattern, A, WAVELENGTH, edge_hold, 1.01 * largest)
    assert error.value.key == "weave.corner_tolerance"
    found = re.search(r"at most ([\d.]+) (nm|µm|mm|m)\b", str(error.value))
    assert found is not None, str(error.value)
    stated = float(found[1]) * _UNITS[found[2]]
    assert 0.999 * largest <= stated <= largest * (1 + 1e-9)
    touching = Weave(pattern, A, WAVELENGTH, edge_hold, stated)  # the stated value fits
    corners = _corners(touching, range(2))
    s = (corners[:, None] + _window(touching) * np.linspace(-1, 1, 401)).ravel()
    assert np.abs(touching.offset(s) - _sharp(touching, s)).max() <= stated * (1 + 1e-9)


def test_the_largest_tolerance_is_the_derived_one():
    """The windows fit exactly up to 0.375 A for a triangle: a check on the helper above."""
    Weave("triangle", A, WAVELENGTH, corner_tolerance=0.375 * A)
    with pytest.raises(WeaveError):
        Weave("triangle", A, WAVELENGTH, corner_tolerance=0.376 * A)
    assert _largest_tolerance("trapezoid", A, 0.2) == pytest.approx(0.125 * A)
