"""Evidence for the "reason" column of docs/model.md's departures table (Eqs. 1–4).

The paper's printed formulas are transcribed below as printed, with the
equation they come from; the references they are checked against are the
contract's points (written out here from the table of docs/design.md, base at the world
origin, y = 0) and Pinocchio's TCP Jacobian, which is built from the contract
independently of the screw model. Run ``python tests/test_model_claims.py``
for the numbers docs/model.md quotes.
"""

from __future__ import annotations

import numpy as np
from conftest import PAPER_GEOMETRY, lp_speed_range, regular_configurations
from test_paper_departures import paper_linear_rates, paper_screws

from mwr_opt.robot import robot_model
from mwr_opt.screw import speed_interval

G = PAPER_GEOMETRY
PAPER_START = np.array([0.0, 0.0, -np.pi / 3, np.pi / 3, 0.0, 0.0])
PAPER_LIMITS = np.array([0.05, 0.5, 0.5, 0.5, 0.5, 0.5])  # problems/paper_line.toml


def _trig(q: np.ndarray) -> dict[str, float]:
    _, t1, t2, t3, _, _ = q
    return {
        "s1": np.sin(t1),
        "c1": np.cos(t1),
        "s2": np.sin(t2),
        "c2": np.cos(t2),
        "s3": np.sin(t3),
        "c3": np.cos(t3),
        "s23": np.sin(t2 + t3),
        "c23": np.cos(t2 + t3),
    }


def _configurations(rng: np.random.Generator, count: int = 200) -> np.ndarray:
    q = regular_configurations(rng, count, margin=0.1)
    q[:, 0] = 0.0  # the paper's formulas assume the vehicle at y = 0
    return q


def contract_points(q: np.ndarray) -> dict[str, np.ndarray]:
    """p2, p3, p4 and the J2–J4 axis n from the table of docs/design.md (base at the origin)."""
    k = _trig(q)
    t1, t2, t3 = q[1], q[2], q[3]

    def u(phi: float) -> np.ndarray:
        return np.array([np.sin(phi) * np.cos(t1), np.sin(phi) * np.sin(t1), np.cos(phi)])

    p2 = np.array([0.0, 0.0, G.a1])
    p3 = p2 + G.a2 * u(t2)
    p4 = p3 + G.a3 * u(t2 + t3)
    return {"p2": p2, "p3": p3, "p4": p4, "n": np.array([-k["s1"], k["c1"], 0.0])}


# --------------------------------------------------------------------------- transcriptions


def eq1_moment_rows(q: np.ndarray, rates: np.ndarray, typo: bool = True) -> np.ndarray:
    """Eq. 1, rows 4–6 as printed; rates = (v_wl, ω1, ..., ω5).

    Row 4 prints ``ω2·c1·s2·ω3`` where Eq. 2 prints ``a2·c1·s2·ω3``; ``typo=False``
    reads it as Eq. 2 does.
    """
    k = _trig(q)
    a1, a2, a3 = G.a1, G.a2, G.a3
    v_wl, _, w2, w3, w4, w5 = rates
    first = (w2 if typo else a2) * k["c1"] * k["s2"] * w3
    return np.array(
        [
            first + k["c1"] * (a3 * k["s23"] + a2 * k["s2"]) * (w4 + w5),
            v_wl
            + a2 * k["s1"] * k["s2"] * w3
            + k["s1"] * (a3 * k["s23"] + a2 * k["s2"]) * (w4 + w5),
            a1 * w2 + (a1 + a2 * k["c2"]) * w3 + (a1 + a3 * k["c23"] + a2 * k["c2"]) * (w4 + w5),
        ]
    )


def eq2(q: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Eq. 2, S_m^0 as printed; x = (v_wl, ω2, ω3, ω45) with ω45 = ω4 + ω5."""
    k = _trig(q)
    a1, a2, a3 = G.a1, G.a2, G.a3
    v_wl, w2, w3, w45 = x
    return np.array(
        [
            a2 * k["c1"] * k["s2"] * w3 + k["c1"] * (a3 * k["s23"] + a2 * k["s2"]) * w45,
            v_wl + a2 * k["s1"] * k["s2"] * w3 + k["s1"] * (a3 * k["s23"] + a2 * k["s2"]) * w45,
            a1 * w2 + (a1 + a2 * k["c2"]) * w3 + (a1 + a3 * k["c23"] + a2 * k["c2"]) * w45,
        ]
    )


def eq3(q: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Eq. 3, left-hand sides as printed; x = (v_wl, ω2, ω3, ω45); right: (0, v_x, v_y, v_z)."""
    k = _trig(q)
    a1, a2, a3 = G.a1, G.a2, G.a3
    v_wl, w2, w3, w45 = x
    return np.array(
        [
            w2 + w3 + w45,
            a2 * k["c1"] * k["s2"] * w3 + k["c1"] * (a3 * k["s2"] * k["s3"] + a2 * k["s2"]) * w45,
            v_wl
            + a2 * k["s1"] * k["s2"] * w3
            + k["s1"] * (a3 * k["s2"] * k["s3"] + a2 * k["s2"]) * w45,
            a1 * w2 + (a1 + a2 * k["c2"]) * w3 + (a1 + a3 * k["c2"] * k["s3"] + a2 * k["c2"]) * w45,
        ]
    )


def eq3_reduced(q: np.ndarray, x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The reduced Eq. 3 ("setting ω45 = ω4 + ω5") as printed, written as left − right."""
    k = _trig(q)
    a2, a3 = G.a2, G.a3
    v_wl, w2, w3, w45 = x
    vx, vy, vz = v
    return np.array(
        [
            w2 + w3 + w45,
            a2 * k["c1"] * k["s2"] * w3
            + k["c1"] * (a3 * k["s2"] * k["s3"] + a2 * k["s2"]) * w45
            - vx,
            v_wl * k["c1"] - (vy * k["c1"] - vx * k["s1"]),
            a2 * k["c2"] * w3 + (a3 * k["c2"] * k["s3"] + a2 * k["c2"]) * w45 - vz,
        ]
    )


def eq4_intermediate_rows(q: np.ndarray, v: np.ndarray) -> dict[str, tuple[float, float]]:
    """Factors and middle terms of Eq. 4's rows, printed ``factor·ω_min ≤ middle ≤ factor·ω_max``.

    "Then", row 3: a2a3c1s3·ω3min ≤ −v_x(a3c2s + a2c2) + v_z·c1(a3s23 + a2s2) ≤ a2a3c1s3·ω3max
    ("c2s" read as c23, as in the paper's ω3); "Then", row 4: a3c1s3·(ω4min + ω5min) ≤
    v_x·c2 − v_z·c1·s2 ≤ a3c1s3·(ω4max + ω5max); "Finally", row 3: a2c1s3·ω2min ≤
    v_x·c23 − v_z·c1·s23 ≤ a2c1s3·ω2max. Returns {row: (factor, middle)}.
    """
    k = _trig(q)
    a2, a3 = G.a2, G.a3
    vx, _, vz = v
    return {
        "omega3": (
            a2 * a3 * k["c1"] * k["s3"],
            -vx * (a3 * k["c23"] + a2 * k["c2"]) + vz * k["c1"] * (a3 * k["s23"] + a2 * k["s2"]),
        ),
        "omega45": (a3 * k["c1"] * k["s3"], vx * k["c2"] - vz * k["c1"] * k["s2"]),
        "omega2": (a2 * k["c1"] * k["s3"], vx * k["c23"] - vz * k["c1"] * k["s23"]),
    }


def _paper_unknowns(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The paper's closed-form solution as (v_wl, ω2, ω3, ω45)."""
    rates = paper_linear_rates(q, v)
    return rates[[0, 2, 3, 4]]


def _matrix(function, q: np.ndarray) -> np.ndarray:
    """Coefficient matrix of a function linear in x = (v_wl, ω2, ω3, ω45)."""
    return np.column_stack([function(q, e) for e in np.eye(4)])


# --------------------------------------------------------------------------- the reduction


def test_eq3_reduction_substitutes_omega2_correctly():
    """Reduced row 4 is Eq. 3 row 4 with ω2 = −ω3 − ω45; reduced row 3 is c1·row 3 − s1·row 2."""
    rng = np.random.default_rng(7)
    for q in _configurations(rng):
        v_wl, w3, w45 = rng.normal(size=3)
        x = np.array([v_wl, -w3 - w45, w3, w45])
        v = eq3(q, x)[1:]  # the velocity these rates give by the printed Eq. 3
        np.testing.assert_allclose(eq3_reduced(q, x, v), 0.0, atol=1e-14)
    # ...and it is not vacuous: with another ω2, Eq. 3 row 4 gives a v_z that the
    # reduced row 4 misses by a1·(the change of ω2): a1·ω2 cancels only for ω2 = −ω3 − ω45
    wrong = x + np.array([0.0, 1.0, 0.0, 0.0])
    np.testing.assert_allclose(eq3_reduced(q, x, eq3(q, wrong)[1:])[3], -G.a1, rtol=1e-12)


def test_eq3_keeps_c2s3_where_the_wrist_height_has_c23():
    """Eq. 2's ω45 coefficient in row z is the wrist height (p4 − p2)_z; Eq. 3's is not."""
    rng = np.random.default_rng(7)
    eq2_errors, eq3_errors = [], []
    for q in _configurations(rng):
        wrist = (contract_points(q)["p4"] - contract_points(q)["p2"])[2]  # a2·c2 + a3·c23
        unit45 = np.array([0.0, -1.0, 0.0, 1.0])  # ω45 = 1 with ω2 = −ω45: a1 cancels
        eq2_errors.append(abs(eq2(q, unit45)[2] - wrist))
        eq3_errors.append(abs(eq3(q, unit45)[3] - wrist))
    assert max(eq2_errors) < 1e-15
    assert np.median(eq3_errors) > 0.05


def test_printed_eq3_and_its_reduction_are_singular_for_every_q():
    """Rank 3 of 4: row 4 − a1·row 1 is c2·X and row 2 is c1·s2·X, X = a2·ω3 + (a2 + a3·s3)·ω45."""
    rng = np.random.default_rng(7)
    worst_ratio = worst_reduced = 0.0
    third = []
    for q in _configurations(rng):
        sigma = np.linalg.svd(_matrix(eq3, q), compute_uv=False)
        worst_ratio = max(worst_ratio, sigma[3] / sigma[0])
        third.append(sigma[2] / sigma[0])
        # reduced rows 2 and 4 in (ω3, ω45): a 2x2 determinant of zero
        zero_v = np.zeros(3)
        rows = np.array(
            [
                [eq3_reduced(q, e, zero_v)[i] for e in np.eye(4)[2:]]
                for i in (1, 3)  # rows 2 and 4
            ]
        )
        worst_reduced = max(worst_reduced, abs(np.linalg.det(rows)) / np.abs(rows).max() ** 2)
    assert worst_ratio < 1e-14
    assert worst_reduced < 1e-14
    assert np.median(third) > 0.01  # rank exactly 3, not less
    # Eq. 2 (with s23, c23) plus row 1 is regular, with the paper's own denominator
    for q in _configurations(rng, 50):
        k = _trig(q)
        system = np.vstack([_matrix(eq3, q)[:1], _matrix(eq2, q)])
        np.testing.assert_allclose(
            np.linalg.det(system), -G.a2 * G.a3 * k["c1"] * k["s3"], rtol=1e-10
        )


# ------------------------------------------------------------------------ the point for the moment


def test_paper_rates_solve_its_eq2_exactly_not_its_eq3():
    rng = np.random.default_rng(7)
    worst_eq2 = 0.0
    eq3_misses = []
    for q in _configurations(rng):
        v = rng.normal(size=3) * 1e-3
        x = _paper_unknowns(q, v)
        scale = np.linalg.norm(v)
        worst_eq2 = max(worst_eq2, np.abs(eq2(q, x) - v).max() / scale)
        np.testing.assert_allclose(x[1] + x[2] + x[3], 0.0, atol=1e-15)
        eq3_misses.append(np.abs(eq3(q, x)[1:] - v).max() / scale)
    assert worst_eq2 < 1e-12
    assert np.median(eq3_misses) > 0.1


def _point_for_moment_velocity(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Claimed TCP velocity of the paper's rates: (−c1·v_z, v_y − v_x·tanθ1 − s1·v_z, v_x/c1)."""
    k = _trig(q)
    vx, vy, vz = v
    return np.array([-k["c1"] * vz, vy - vx * np.tan(q[1]) - k["s1"] * vz, vx / k["c1"]])


def test_paper_rates_move_the_tcp_with_the_requested_velocity_crossed_with_n():
    """With ω5 = 0 nothing turns and v_tcp = v_wl·e_y + (v_x, v_x·tanθ1, v_z) × n."""
    rng = np.random.default_rng(7)
    robot = robot_model(G)
    worst = 0.0
    for q in _configurations(rng):
        v = rng.normal(size=3) * 1e-3
        twist = robot.tcp_jacobian(q) @ paper_linear_rates(q, v)
        n = contract_points(q)["n"]
        v_wl = v[1] - v[0] * np.tan(q[1])
        crossed = v_wl * np.array([0.0, 1.0, 0.0]) + np.cross([v[0], v[0] * np.tan(q[1]), v[2]], n)
        np.testing.assert_allclose(crossed, _point_for_moment_velocity(q, v), atol=1e-15)
        scale = np.abs(crossed).max()
        worst = max(worst, np.abs(twist - np.r_[crossed, 0, 0, 0]).max() / scale)
    assert worst < 1e-12
    # at the paper's start, 1 mm/s along x moves the torch straight up
    twist = robot.tcp_jacobian(PAPER_START) @ paper_linear_rates(PAPER_START, [1e-3, 0, 0])
    np.testing.assert_allclose(twist, [0, 0, 1e-3, 0, 0, 0], atol=1e-18)


def test_paper_omega45_and_eq4_row3_are_right_for_the_velocity_turned_about_n():
    """Fed w = n × (v_x, v_x·tanθ1, v_z) instead of v, the printed ω3, ω45 and Eq. 4's ω2 are exact.

    So "sin/cos swapped, a sign lost" in ω45 and Eq. 4 row 3 is the one
    point-for-moment error, not two slips.
    """
    rng = np.random.default_rng(7)
    robot = robot_model(G)
    worst = 0.0
    for q in _configurations(rng):
        v = rng.normal(size=3) * 1e-3
        n = contract_points(q)["n"]
        w = np.cross(n, [v[0], v[0] * np.tan(q[1]), v[2]])
        rates = paper_linear_rates(q, w)
        rates[0] = v[1] - v[0] * np.tan(q[1])  # the paper's v_wl, from the true v
        factor, middle = eq4_intermediate_rows(q, w)["omega2"]
        np.testing.assert_allclose(middle / factor, rates[2], rtol=1e-10, atol=1e-15)
        twist = robot.tcp_jacobian(q) @ rates
        worst = max(worst, np.abs(twist - np.r_[v, 0, 0, 0]).max() / np.linalg.norm(v))
    assert worst < 1e-12
    # the unturned formula misses at the paper's start: ω45 = +1.65e-3 where ω4 = −2.857e-3 rad/s
    assert paper_linear_rates(PAPER_START, [1e-3, 0, 0])[4] > 0


def test_eq1_moment_rows_multiply_the_s4_point_by_omega4_plus_omega5():
    """Rows 4–6 of Eq. 1 are v_wl·e_y + ω2·p2 + ω3·p3 + (ω4 + ω5)·p4: points, and J5 at p4."""
    rng = np.random.default_rng(7)
    for q in _configurations(rng):
        rates = rng.normal(size=6)
        points = contract_points(q)
        expected = (
            rates[0] * np.array([0.0, 1.0, 0.0])
            + rates[2] * points["p2"]
            + rates[3] * points["p3"]
            + (rates[4] + rates[5]) * points["p4"]
        )
        np.testing.assert_allclose(eq1_moment_rows(q, rates, typo=False), expected, atol=1e-14)
        printed = eq1_moment_rows(q, rates)  # with ω2 for a2 only row 4 differs
        np.testing.assert_allclose(printed[1:], expected[1:], atol=1e-14)
        # ω5's coefficient is S4's point, not the printed S5 moment
        unit5 = np.eye(6)[5]
        np.testing.assert_allclose(eq1_moment_rows(q, unit5), points["p4"], atol=1e-15)
        assert np.abs(eq1_moment_rows(q, unit5) - paper_screws(q)[3:, 5]).max() > 0.05


def test_eq4_intermediate_multiplies_by_c1s3_without_flipping():
    """Positive factor: the row is the box on the paper's own rate. Negative: no v passes it."""
    rng = np.random.default_rng(7)
    negative = positive = 0
    for q in _configurations(rng):
        lower = -rng.uniform(0.01, 1.0, 6)
        upper = rng.uniform(0.01, 1.0, 6)
        v = rng.normal(size=3) * 0.05
        rates = paper_linear_rates(q, v)
        rows = eq4_intermediate_rows(q, v)
        own = {"omega3": rates[3], "omega45": rates[4], "omega2": rates[2]}
        box = {
            "omega3": (lower[3], upper[3]),
            "omega45": (lower[4] + lower[5], upper[4] + upper[5]),
            "omega2": (lower[2], upper[2]),
        }
        for name, (factor, middle) in rows.items():
            np.testing.assert_allclose(middle, factor * own[name], rtol=1e-9, atol=1e-15)
            lo, hi = box[name]
            printed_holds = factor * lo <= middle <= factor * hi
            if factor > 0:
                positive += 1
                assert printed_holds == (lo <= own[name] <= hi)
            else:
                negative += 1
                assert factor * lo > factor * hi  # an empty interval: no v passes the row,
                assert not factor * lo <= 0.0 <= factor * hi  # not even v = 0 (all rates 0)
                # flipped, it would be the box again
                assert (factor * hi <= middle <= factor * lo) == (lo <= own[name] <= hi)
    assert negative > 100 and positive > 100  # rows (three per q), both signs of c1·s3


# --------------------------------------------------------------------------- speed_interval


def test_speed_interval_on_the_vertical_torch_set_is_the_theta1_fixed_interval():
    """θ2+θ3+θ4 = 0: speed_interval equals the LP with ω1 = ω5 = 0; the LP over all six is wider."""
    rng = np.random.default_rng(7)
    robot = robot_model(G)
    configurations = regular_configurations(rng, 100, margin=0.1)
    configurations[:, 4] = -configurations[:, 2] - configurations[:, 3]
    wider = 0
    for q in configurations:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        lower = -rng.uniform(0.01, 1.0, 6)
        upper = rng.uniform(0.01, 1.0, 6)
        interval = speed_interval(G, q, direction, lower, upper)
        jacobian = robot.tcp_jacobian(q)
        fixed_lower, fixed_upper = lower.copy(), upper.copy()
        fixed_lower[[1, 5]] = fixed_upper[[1, 5]] = 0.0
        fixed = lp_speed_range(jacobian, direction, fixed_lower, fixed_upper)
        full = lp_speed_range(jacobian, direction, lower, upper)
        np.testing.assert_allclose([interval.lower, interval.upper], fixed, rtol=1e-7)
        assert full[0] <= interval.lower + 1e-12 and full[1] >= interval.upper - 1e-12
        wider += full[1] - full[0] > (interval.upper - interval.lower) * (1 + 1e-6)
    assert wider > 90


def test_speed_interval_on_the_paper_seam_equals_the_lp_along_x_not_along_y():
    """At θ1 = 0, J1/J5 move the TCP along n = e_y, which only adds to the vehicle."""
    robot = robot_model(G)
    lower, upper = -PAPER_LIMITS, PAPER_LIMITS
    rng = np.random.default_rng(7)
    # the paper's seam: θ1 = 0 and θ2+θ3+θ4 = 0 throughout, the planar arm anywhere near the start
    seam = np.tile(PAPER_START, (20, 1))
    seam[:, 2] += rng.uniform(-0.2, 0.2, 20)
    seam[:, 3] += rng.uniform(-0.2, 0.2, 20)
    seam[:, 4] = -seam[:, 2] - seam[:, 3]
    for q in seam:
        interval = speed_interval(G, q, [1, 0, 0], lower, upper)
        full = lp_speed_range(robot.tcp_jacobian(q), np.array([1.0, 0, 0]), lower, upper)
        np.testing.assert_allclose([interval.lower, interval.upper], full, rtol=1e-9)
    along_y = speed_interval(G, PAPER_START, [0, 1, 0], lower, upper)
    full_y = lp_speed_range(robot.tcp_jacobian(PAPER_START), np.array([0, 1.0, 0]), lower, upper)
    radius = G.a2 * np.sin(np.pi / 3)  # the TCP's distance from the J1 axis
    assert along_y.upper == np.float64(0.05)
    np.testing.assert_allclose(full_y[1], 0.05 + 0.5 * radius, rtol=1e-9)


if __name__ == "__main__":
    rng = np.random.default_rng(7)
    qs = _configurations(rng)
    ratios = [(lambda s: s[3] / s[0])(np.linalg.svd(_matrix(eq3, q), compute_uv=False)) for q in qs]
    print(f"printed Eq. 3: worst sigma_min/sigma_max over {len(qs)} q = {max(ratios):.1e}")
    residual2 = residual3 = 0.0
    for q in qs:
        v = rng.normal(size=3) * 1e-3
        x = _paper_unknowns(q, v)
        residual2 = max(residual2, np.abs(eq2(q, x) - v).max() / np.linalg.norm(v))
        residual3 = max(residual3, np.abs(eq3(q, x)[1:] - v).max() / np.linalg.norm(v))
    print(
        f"paper rates: worst relative residual in Eq. 2 {residual2:.1e}, in Eq. 3 {residual3:.2g}"
    )
    negative = sum(np.cos(q[1]) * np.sin(q[3]) < 0 for q in qs)
    print(f"Eq. 4: c1·s3 < 0 (printed rows empty) at {negative} of {len(qs)} q")
    robot = robot_model(G)
    twist = robot.tcp_jacobian(PAPER_START) @ paper_linear_rates(PAPER_START, [1e-3, 0, 0])
    print(f"paper rates at the start, v = (1, 0, 0) mm/s: TCP twist {np.round(twist * 1e3, 15)}")
    for name, d in (("x", [1.0, 0, 0]), ("y", [0, 1.0, 0])):
        ours = speed_interval(G, PAPER_START, d, -PAPER_LIMITS, PAPER_LIMITS)
        lp = lp_speed_range(
            robot.tcp_jacobian(PAPER_START), np.array(d), -PAPER_LIMITS, PAPER_LIMITS
        )
        print(f"paper start along {name}: speed_interval {ours.upper:.4f}, LP {lp[1]:.4f} m/s")
    rng = np.random.default_rng(7)  # the cases of the vertical-torch test
    vertical = regular_configurations(rng, 100, margin=0.1)
    vertical[:, 4] = -vertical[:, 2] - vertical[:, 3]
    widths = []
    for q in vertical:
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        lower, upper = -rng.uniform(0.01, 1.0, 6), rng.uniform(0.01, 1.0, 6)
        ours = speed_interval(G, q, direction, lower, upper)
        lp = lp_speed_range(robot.tcp_jacobian(q), direction, lower, upper)
        widths.append((lp[1] - lp[0]) / (ours.upper - ours.lower))
    widths = np.array(widths)
    print(
        f"vertical torch: LP wider in {(widths > 1 + 1e-6).sum()} of {len(widths)} cases, "
        f"median width ratio {np.median(widths):.2f}"
    )
