"""The weld NLP in its full form: knots, velocities, speed and μ all decision variables.

The formulation :mod:`mwr_opt.nlp` replaced (its module docstring describes the
problem; this module is kept as the reference the reduced NLP is tested and
benchmarked against, and the pipeline does not use it). Decision variables per
segment k: the knot q_k, the rates q̇_k (Eq. 4 as bounds), a copy of the speed
s_k and of the utilisation μ_k, chained equal; constraints: the knots on the
seam with the torch held (:func:`mwr_opt.nlp.orientation_of`),
``Δσ_k·q̇_k = s·(q_{k+1} − q_k)``, the acceleration rows, the margin rows
(``track``) or the knots' instantaneous rates (``min_time``). IPOPT via CasADi.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from mwr_opt.feasibility import speed_profile
from mwr_opt.kinematics import torch_angles
from mwr_opt.nlp import (
    MAX_ITERATIONS,
    VELOCITY_HEADROOM,
    Layout,
    NLPError,
    NLPResult,
    Orientation,
    _branch_bounds,
    _knot_rates,
    angle_bounds,
    nlp_knots,
    objective_weights,
    orientation_of,
    segment_margins,
)
from mwr_opt.ops import SYMBOLIC_OPS
from mwr_opt.path import SeamPath, torch_direction, torch_direction_rate
from mwr_opt.problem import Geometry, Problem
from mwr_opt.screw import tcp_position_expr

__all__ = [
    "NLPInputs",
    "WeldNLP",
    "build_weld_nlp",
    "nlp_inputs",
    "solve_weld_nlp",
]


SEGMENT_ROWS = {"q": slice(0, 6), "qd": slice(6, 12), "speed": slice(12, 13), "mu": slice(13, 14)}
"""The rows of each segment's block of decision variables: its start knot q_k, its rates
q̇_k, the weld speed s and the utilisation μ (a per-segment copy each, see below)."""


def variable_layout(segments: int, free_angles: bool = False) -> Layout:
    """The decision variables: per segment [q_k; q̇_k; s_k; μ_k] (14, K), then the last knot q_K,
    and with ``free_angles`` the torch angles (α_k; β_k) at every knot (2, K+1).

    The speed s and the utilisation μ are single numbers, held equal along the
    seam by s_{k+1} = s_k and μ_{k+1} = μ_k: one shared variable would couple every
    segment (a dense column in IPOPT's linear systems), the chain keeps them banded.
    """
    blocks = [("segments", (14, segments)), ("q_last", (6, 1))]
    if free_angles:
        blocks.append(("angles", (2, segments + 1)))
    return Layout(blocks)


def parameter_layout(segments: int, orientation_rows: int) -> Layout:
    """The NLP's parameters (see :func:`nlp_inputs` for their values)."""
    knots = segments + 1
    return Layout(
        [
            ("points", (3, knots)),  # the seam points of the knots [m]
            ("tangents", (3, knots)),  # the seam's unit tangent there
            ("direction_rates", (3, knots)),  # the torch direction's rate d'(σ) there [1/m]
            ("frames", (18, knots)),  # the seam frame and its rate (free angles)
            ("angle_references", (2, knots)),  # θ1, φ near which the free angles' lie
            ("angle_bounds", (2, 1)),  # the most α and β change per metre [rad/m]
            ("arc", (1, knots)),  # their arc length [m]
            ("A", (orientation_rows, 6)),  # the orientation as A·q_k = b_k
            ("b", (orientation_rows, knots)),
            ("acceleration", (6, 1)),  # the acceleration limits
            ("velocity_scale", (6, 1)),  # max(|velocity_min|, velocity_max)
            ("margin_lo", (6, 1)),  # velocity_min where it is < 0, else 0
            ("margin_hi", (6, 1)),  # velocity_max where it is > 0, else 0
            ("weights", (6, 1)),  # effort, vehicle, smoothness, margin, time, theta1
        ]
    )


@dataclass(frozen=True)
class WeldNLP:
    """A compiled IPOPT solver for one geometry, segment count and orientation structure.

    variables, parameters: the layouts of its decision vector and parameter
    vector; equalities: how many of its constraint rows are equalities (they
    come first); free_speed: whether the weld speed is free (``min_time``);
    free_angles: whether the torch angles are variables.
    """

    solver: ca.Function
    segments: int
    variables: Layout
    parameters: Layout
    equalities: int
    free_speed: bool
    build_time_s: float
    free_angles: bool = False


@functools.lru_cache(maxsize=16)
def build_weld_nlp(
    geometry: Geometry,
    segments: int,
    orientation_rows: int,
    free_speed: bool,
    max_iterations: int = MAX_ITERATIONS,
    tolerance: float = 1e-9,
    orientation: str = "hold",
    vertical: bool = False,
    free_angles: bool = False,
) -> WeldNLP:
    """Build (once per arguments and process) the weld NLP's solver; see the module docstring.

    orientation_rows, vertical, free_angles: the :class:`Orientation`'s structure
    (its row count, a vertical torch's free θ1, the torch angles as variables);
    orientation: the path's ("hold" or "seam", for the knots' instantaneous rates);
    tolerance: IPOPT's ``tol`` (the pipeline's 1e-9 when this formulation was its NLP).
    """
    started = time.perf_counter()
    K = segments
    q = ca.SX.sym("q", 6)
    tcp = ca.Function("tcp", [q], [tcp_position_expr(geometry, q)]).map(K + 1)

    variables = variable_layout(K, free_angles)
    x, blocks = variables.symbols("x")
    z = blocks["segments"]
    knots = ca.horzcat(z[SEGMENT_ROWS["q"], :], blocks["q_last"])
    rates = z[SEGMENT_ROWS["qd"], :]
    speed, mu = z[SEGMENT_ROWS["speed"], :], z[SEGMENT_ROWS["mu"], :]
    parameters = parameter_layout(K, orientation_rows)
    p, par = parameters.symbols("p")
    arc, acceleration = par["arc"], par["acceleration"]
    margin_lo, margin_hi, weights = par["margin_lo"], par["margin_hi"], par["weights"]

    delta = arc[1:] - arc[:-1]
    on_seam = tcp(knots) - par["points"]
    orientation_rows_values = [ca.mtimes(par["A"], knots) - par["b"]]
    direction_rates = par["direction_rates"]
    angle_rows: list[ca.MX] = []
    if free_angles:
        angles = blocks["angles"]
        slopes = (angles[:, 1:] - angles[:, :-1]) / ca.repmat(delta, 2, 1)
        inner = [0.5 * (slopes[:, :-1] + slopes[:, 1:])] if K > 1 else []
        knot_slopes = ca.horzcat(slopes[:, 0], *inner, slopes[:, K - 1])
        turned, direction_rates = _free_torch(
            knots, angles, knot_slopes, par["frames"], par["angle_references"]
        )
        orientation_rows_values.append(turned)
        reach_angle = ca.repmat(par["angle_bounds"], 1, K) * ca.repmat(delta, 2, 1)
        change_angle = angles[:, 1:] - angles[:, :-1]
        angle_rows = [ca.vec(change_angle - reach_angle), ca.vec(-change_angle - reach_angle)]
    motion = ca.repmat(delta, 6, 1) * rates - ca.repmat(speed, 6, 1) * (
        knots[:, 1:] - knots[:, :-1]
    )
    change = rates[:, 1:] - rates[:, :-1]
    reach = ca.repmat(acceleration, 1, K - 1) * ca.repmat(delta[:-1], 6, 1)
    step_speed = ca.repmat(speed[:-1], 6, 1)
    accel_upper = step_speed * change - reach
    accel_lower = -step_speed * change - reach
    margin_upper = rates - ca.repmat(mu, 6, 1) * ca.repmat(margin_hi, 1, K)
    margin_lower = ca.repmat(mu, 6, 1) * ca.repmat(margin_lo, 1, K) - rates
    # track: the speed is fixed by its bounds (its chain would be redundant rows);
    # min_time: the margin has no weight, μ is fixed at 0 by its bounds, no margin rows,
    # but the instantaneous rates at the knots inside the box (two-sided rows)
    if free_speed:
        chain = ca.vec(speed[1:] - speed[:-1])
        knot_rates = _knot_rates(
            geometry, orientation, vertical, knots, rates, speed, par["tangents"], direction_rates
        )
        rate_rows = [ca.vec(knot_rates)]
    else:
        chain = ca.vec(mu[1:] - mu[:-1])
        rate_rows = [ca.vec(margin_upper), ca.vec(margin_lower)]
    # knot 0 is fixed (the start): its rows would hold no variable
    equalities = ca.vertcat(
        ca.vec(on_seam[:, 1:]),
        *(ca.vec(rows[:, 1:]) for rows in orientation_rows_values),
        ca.vec(motion),
        chain,
    )
    # the rate rows of min_time are two-sided and come last (nlp_inputs sets their box)
    inequalities = ca.vertcat(ca.vec(accel_upper), ca.vec(accel_lower), *angle_rows, *rate_rows)

    normalised = rates / ca.repmat(par["velocity_scale"], 1, K)
    smooth = step_speed * change / reach  # rate change over what the acceleration allows
    objective = (
        weights[0] * ca.sumsqr(normalised) / K
        + weights[1] * ca.sumsqr(normalised[0, :]) / K
        + weights[2] * (ca.sumsqr(smooth) / max(K - 1, 1))
        + weights[3] * mu[0]
        - weights[4] * speed[0]
        + weights[5] * ca.sumsqr(normalised[1, :]) / K
    )
    nlp: dict[str, Any] = {
        "x": x,
        "p": p,
        "f": objective,
        "g": ca.vertcat(equalities, inequalities),
    }
    options: dict[str, Any] = {
        "print_time": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": float(tolerance),
        "ipopt.mu_strategy": "adaptive",
        "ipopt.constr_viol_tol": 1e-12,
        "ipopt.max_iter": int(max_iterations),
    }
    solver = ca.nlpsol("mwr_weld_nlp_full", "ipopt", nlp, options)
    return WeldNLP(
        solver,
        K,
        variables,
        parameters,
        int(equalities.shape[0]),
        free_speed,
        time.perf_counter() - started,
        free_angles,
    )


def _free_torch(
    knots: ca.MX, angles: ca.MX, slopes: ca.MX, frames: ca.MX, references: ca.MX
) -> tuple[ca.MX, ca.MX]:
    """(rows (2, K+1), direction rates (3, K+1)) of a torch at free angles α_k, β_k.

    rows: θ1_k and φ_k minus those that put the torch along d(σ_k; α_k, β_k)
    (:func:`mwr_opt.kinematics.torch_angles`, near ``references`` (2, K+1)); the
    direction's rate d'(σ_k) with the angles' rates ``slopes`` (2, K+1) [rad/m],
    from the seam frame and its rate ``frames`` (18, K+1).
    """
    q, angle, slope = ca.SX.sym("q", 6), ca.SX.sym("angle", 2), ca.SX.sym("slope", 2)
    frame, reference = ca.SX.sym("frame", 18), ca.SX.sym("reference", 2)
    axes = tuple(frame[3 * i : 3 * i + 3] for i in range(6))
    d = torch_direction(SYMBOLIC_OPS, axes[0], axes[1], axes[2], angle[0], angle[1])
    theta1, phi = torch_angles(SYMBOLIC_OPS, d, reference[0], reference[1])
    rows = ca.vertcat(q[1] - theta1, q[2] + q[3] + q[4] - phi)
    rate = torch_direction_rate(SYMBOLIC_OPS, axes, angle[0], angle[1], slope[0], slope[1])
    function = ca.Function("free_torch", [q, angle, slope, frame, reference], [rows, rate])
    mapped = function.map(knots.shape[1])
    turned, direction_rates = mapped(knots, angles, slopes, frames, references)
    return turned, direction_rates


@dataclass(frozen=True)
class NLPInputs:
    """The numbers one solve of a :class:`WeldNLP` takes (CasADi's nlpsol arguments)."""

    x0: np.ndarray
    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray


def nlp_inputs(
    problem: Problem,
    path: SeamPath,
    speed: float,
    built: WeldNLP,
    arc: np.ndarray,
    knots: np.ndarray,
    orientation: Orientation,
) -> NLPInputs:
    """Parameters, bounds and start point of the weld NLP at the knots ``arc`` (K+1,) [m].

    knots: (K+1, 6) the guess path's configurations there (knot 0 is the start);
    speed: the requested weld speed [m/s] (``track`` holds it, ``min_time`` starts
    from the fastest speed the guess path allows); orientation: the torch's hold
    (:func:`orientation_of`).
    """
    limits = problem.limits
    start_q = problem.start_q
    assert start_q is not None  # plan() has found the start
    segments, track = built.segments, not built.free_speed
    delta = np.diff(arc)
    guess_rates = speed * np.diff(knots, axis=0) / delta[:, None]
    lo, hi = limits.velocity_min, limits.velocity_max
    scale = np.maximum(np.abs(lo), np.abs(hi))
    # μ bounds a rate by μ·max where the max is a speed-up's limit (> 0), by μ·min where
    # the min is (< 0); elsewhere the row reads rate ≤ 0 (or ≥ 0), implied by the bounds
    limits_speed_up = (lo < 0) | (hi > 0)
    weights = objective_weights(problem, track)
    frames = (
        np.hstack(path.frame(arc)).T if path.orientation == "seam" else np.zeros((18, len(arc)))
    )
    torch = problem.torch
    parameters = built.parameters.pack(
        points=path.position(arc).T,
        tangents=path.tangent(arc).T,
        direction_rates=path.direction_rate(arc).T,
        frames=frames,
        angle_references=np.vstack([knots[:, 1], knots[:, 2] + knots[:, 3] + knots[:, 4]]),
        angle_bounds=np.full((2, 1), torch.max_angle_rate),
        arc=arc[None, :],
        A=orientation.rows,
        b=orientation.targets,
        acceleration=limits.acceleration[:, None],
        velocity_scale=scale[:, None],
        margin_lo=np.where(lo < 0, lo, 0.0)[:, None],
        margin_hi=np.where(hi > 0, hi, 0.0)[:, None],
        weights=np.array(weights)[:, None],
    )
    # the box shrunk by VELOCITY_HEADROOM about its centre: the step loop that follows
    # the NLP uses instantaneous rates, a little off the segments' mean rates
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * (1 - VELOCITY_HEADROOM)
    speed_bounds = (speed, speed) if track else (1e-9, np.inf)
    branch_lower, branch_upper = _branch_bounds(start_q)
    knot_lower = np.maximum(limits.position_min, branch_lower)
    knot_upper = np.minimum(limits.position_max, branch_upper)

    def per_segment(q: object, qd: object, s: object, mu: object) -> np.ndarray:
        """The (14, K) block of the segments' variables; each value (K, n), (n,) or a number."""
        block = np.empty((14, segments))
        for name, value in (("q", q), ("qd", qd), ("speed", s), ("mu", mu)):
            rows = SEGMENT_ROWS[name]
            width = rows.stop - rows.start
            block[rows, :] = np.broadcast_to(np.asarray(value, dtype=float), (segments, width)).T
        return block

    z_lower = per_segment(knot_lower, centre - half, speed_bounds[0], 0.0)
    z_upper = per_segment(knot_upper, centre + half, speed_bounds[1], np.inf if track else 0.0)
    z_lower[SEGMENT_ROWS["q"], 0] = z_upper[SEGMENT_ROWS["q"], 0] = start_q
    angles: dict[str, np.ndarray] = {}
    if built.free_angles:
        nominal, low, high = angle_bounds(problem, path, arc)
        low[:, 0] = high[:, 0] = nominal[:, 0]  # the start's torch: the nominal angles
        angles = {"low": low, "high": high, "guess": nominal}
    lbx = built.variables.pack(
        segments=z_lower, q_last=knot_lower[:, None], **_angle_block(angles, "low")
    )
    ubx = built.variables.pack(
        segments=z_upper, q_last=knot_upper[:, None], **_angle_block(angles, "high")
    )
    utilisation = np.max(np.abs(guess_rates) / scale) if track and limits_speed_up.any() else 0.0
    start_speed = speed
    if not track:  # start from the fastest speed the guess path itself allows
        rest = np.zeros(segments)
        fastest = speed_profile(rest, rest, guess_rates / speed, lo, hi).fastest
        if np.isfinite(fastest) and fastest > 0:
            start_speed = fastest * (1 - VELOCITY_HEADROOM)
            guess_rates = guess_rates * (start_speed / speed)
    x0 = built.variables.pack(
        segments=per_segment(knots[:-1], np.clip(guess_rates, lo, hi), start_speed, utilisation),
        q_last=knots[-1][:, None],
        **_angle_block(angles, "guess"),
    )
    n_eq = built.equalities
    n_g = built.solver.size1_out("g")
    lbg = np.concatenate([np.zeros(n_eq), np.full(n_g - n_eq, -np.inf)])
    ubg = np.zeros(n_g)
    if not track:  # the knots' instantaneous rates, last: inside the same box
        knot_rows = 6 * (segments + 1)
        lbg[n_g - knot_rows :] = np.tile(centre - half, segments + 1)
        ubg[n_g - knot_rows :] = np.tile(centre + half, segments + 1)
    return NLPInputs(x0=x0, p=parameters, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)


def _angle_block(angles: dict[str, np.ndarray], which: str) -> dict[str, np.ndarray]:
    """The ``angles`` block of the variables (``which``: low, high or guess), if it has one."""
    return {"angles": angles[which]} if angles else {}


def solve_weld_nlp(
    problem: Problem,
    path: SeamPath,
    speed: float,
    guess_arc: np.ndarray,
    guess_q: np.ndarray,
    objective: str | None = None,
    tolerance: float = 1e-9,
    max_iterations: int = MAX_ITERATIONS,
) -> NLPResult:
    """Solve the weld NLP of ``problem`` along ``path``, warm-started from a path on the seam.

    speed: the requested weld speed [m/s]; guess_arc: (M,) arc length of the guess
    samples [m]; guess_q: (M, 6) a path that follows the seam (e.g. the hybrid
    strategy's samples). The NLP uses ``planner.nlp_segments`` segments, at least
    :data:`SEGMENTS_PER_WAVELENGTH` per period of a weave (at most M − 1), knots at
    guess samples.

    Raises:
        NLPError: IPOPT did not converge (the raw status is kept).
    """
    objective = problem.planner.objective if objective is None else objective
    arc, knots = nlp_knots(problem, path, guess_arc, guess_q)
    segments = len(arc) - 1
    orientation = orientation_of(problem, path, arc, knots)
    built = build_weld_nlp(
        problem.geometry,
        segments,
        len(orientation.rows),
        objective == "min_time",
        max_iterations,
        tolerance,
        path.orientation,
        orientation.vertical,
        orientation.free_angles,
    )
    inputs = nlp_inputs(problem, path, speed, built, arc, knots, orientation)
    started = time.perf_counter()
    result = built.solver(
        x0=inputs.x0, p=inputs.p, lbx=inputs.lbx, ubx=inputs.ubx, lbg=inputs.lbg, ubg=inputs.ubg
    )
    solve_time = time.perf_counter() - started
    stats = built.solver.stats()
    status = str(stats["return_status"])
    # IPOPT took the Ctrl-C, or CasADi caught it as an exception inside IPOPT (the weld NLP
    # calls no Python code, so a KeyboardInterrupt is the only exception there can be)
    if status in ("User_Requested_Stop", "NonIpopt_Exception_Thrown"):
        raise KeyboardInterrupt
    if not stats["success"]:
        hint = ""
        if status == "Maximum_Iterations_Exceeded":
            hint = (
                f": the iteration limit mwr_opt.nlp.MAX_ITERATIONS = {max_iterations} was "
                "reached (raise it, or use fewer planner.nlp_segments)"
            )
        raise NLPError(
            f"the weld NLP ({objective}, {segments} segments) did not converge: IPOPT "
            f"returned {status!r} after {stats['iter_count']} iterations{hint}",
            status,
            problem,
        )
    x = np.asarray(result["x"]).ravel()
    z = built.variables.unpack(x, "segments")
    q = np.vstack([z[SEGMENT_ROWS["q"], :].T, built.variables.unpack(x, "q_last").T])
    qd = z[SEGMENT_ROWS["qd"], :].T
    nlp_speed = float(z[SEGMENT_ROWS["speed"], 0][0])
    lo, hi = problem.limits.velocity_min, problem.limits.velocity_max
    margin, binding, side = segment_margins(qd, nlp_speed, lo, hi)
    angles = built.variables.unpack(x, "angles") if built.free_angles else None
    return NLPResult(
        status=status,
        success=True,
        iterations=int(stats["iter_count"]),
        solve_time_s=solve_time,
        build_time_s=built.build_time_s,
        objective=objective,
        speed=nlp_speed,
        arc=arc,
        q=q,
        qd=qd,
        margin=margin,
        binding=binding,
        binding_side=side,
        angles=angles,
        theta1_free=orientation.vertical,
    )
