"""The weld NLP: joint and vehicle velocities per seam segment, Eq. 4 limits as bounds.

The seam is cut into K segments of arc length Δσ_k. Decision variables:

- q_k (K+1 knots, 6 each): configurations; q_0 is the start;
- q̇_k (K segments, 6 each): the vehicle and joint velocities of segment k, with
  the velocity limits (the paper's Eq. 4, asymmetric min/max allowed) as
  **bounds**;
- s: the weld speed [m/s] (fixed for ``track``, free for ``min_time``);
- μ: the largest limit-normalised rate over the seam (``track`` only).

Constraints:

- every knot's TCP lies on the seam, ``p(q_k) = p_0 + d·σ_k``, with the start
  orientation (three linear equations in q: θ1, θ2+θ3+θ4 and θ5 fixed for a
  tilted torch; θ2+θ3+θ4 and θ5 − cos φ·θ1 fixed for a vertical one, where J1
  and J5 counter-rotating leave θ1 free);
- the segment's velocities move between its knots in the segment's time
  ``Δσ_k / s``: ``Δσ_k·q̇_k = s·(q_{k+1} − q_k)``, so the TCP moves along the
  seam at speed s and the torch does not turn;
- acceleration limits between segments: ``s·|q̇_{k+1} − q̇_k| ≤ a·Δσ_k``;
- ``min_time`` only: the screw model's instantaneous rates at every knot inside
  the same box, as two-sided rows (the mean rates alone let a segment whose
  rates grow fast, towards a singular set, pass the limit inside it: on
  long_seam_y the NLP's 90.7 mm/s was lowered to 78.4 mm/s by the tracking);
- joint position limits as bounds on the knots, narrowed so that θ1 and θ3
  stay on the start's side of the singular sets cos θ1 = 0 and sin θ3 = 0
  (``SINGULARITY_CLEARANCE``; the constraints hold at the knots only, so a knot
  must not land across one).

Objectives: ``track`` minimises normalised effort, vehicle rate, rate changes
and μ (maximising the minimum speed margin 1/μ − 1) at the requested speed;
``min_time`` maximises the constant weld speed s. The bilinear equalities make
this an NLP, solved with IPOPT through CasADi, warm-started from a screw-model
(hybrid) path (``min_time``: at the fastest speed that path allows). With a
tilted torch the knots are fixed by the seam (the problem is square in q) and
the NLP reproduces the screw model's rates; with a vertical torch it uses the
J1/J5 redundancy when that helps the objective.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from mwr_opt.errors import MwrError
from mwr_opt.feasibility import speed_profile
from mwr_opt.ik import VERTICAL_TOLERANCE
from mwr_opt.kinematics import torch_angles
from mwr_opt.ops import ARRAY_OPS, SYMBOLIC_OPS
from mwr_opt.path import SeamPath, torch_direction, torch_direction_rate
from mwr_opt.problem import Geometry, Problem
from mwr_opt.screw import linear_rates_expr, path_rates_expr, tcp_position_expr
from mwr_opt.solution import NLPSummary

__all__ = [
    "Layout",
    "NLPError",
    "NLPInputs",
    "NLPResult",
    "WeldNLP",
    "build_weld_nlp",
    "nlp_inputs",
    "solve_weld_nlp",
]


SEGMENTS_PER_WAVELENGTH = 8
"""Fewest NLP segments per wavelength of a woven seam (its rates change within a period)."""

MAX_ITERATIONS = 200
"""IPOPT's iteration limit (``ipopt.max_iter``), read at each solve (in the solver cache key)."""

VELOCITY_HEADROOM = 1e-3
"""Fraction of each velocity box the NLP leaves free for the tracking that follows it."""

SINGULARITY_CLEARANCE = 0.1
"""Distance [rad] the knots keep from the singular sets cos θ1 = 0 and sin θ3 = 0.

The constraints hold at the knots only; without this bound a knot could land
on the far side of a singular set (θ1 jumping across −π/2 within a segment on a
5 m seam) with rates no tracker can follow between the knots."""


class NLPError(MwrError):
    """IPOPT did not solve the weld NLP; keeps the raw solver status and the problem."""

    def __init__(self, message: str, status: str, problem: Problem) -> None:
        self.status = status
        self.problem = problem
        super().__init__(message)


@dataclass(frozen=True)
class NLPResult:
    """The NLP's answer. Arrays are per knot (K+1) or per segment (K).

    arc: (K+1,) [m]; q: (K+1, 6); qd: (K, 6) [m/s, rad/s]; speed: weld speed
    [m/s]; margin: (K,) speed margin per segment (how much faster than
    ``speed`` the limits allow, 0.25 = 25 %); binding: (K,) index of the joint
    that limits each segment; binding_side: (K,) "min" or "max"; angles: (2, K+1)
    the torch's travel and work angles α, β at the knots [rad] where the NLP chose
    them within the torch's tolerances, else None; theta1_free: whether θ1 was a
    free choice (a vertical torch whose J1/J5 redundancy the NLP may use).
    """

    status: str
    success: bool
    iterations: int
    solve_time_s: float
    build_time_s: float
    objective: str
    speed: float
    arc: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    margin: np.ndarray
    binding: np.ndarray
    binding_side: np.ndarray
    angles: np.ndarray | None = None
    theta1_free: bool = False

    @property
    def min_margin(self) -> float:
        """The smallest speed margin over the seam."""
        return float(self.margin.min())

    def summary(self, fallback: str = "") -> NLPSummary:
        """The part of the Solution that keeps this result (``fallback``: see NLPSummary)."""
        return NLPSummary(
            objective=self.objective,
            status=self.status,
            iterations=self.iterations,
            speed_m_s=self.speed,
            arc=self.arc,
            margin=self.margin,
            binding=self.binding.astype(np.int64),
            binding_max=self.binding_side == "max",
            fallback=fallback,
        )


def segment_margins(
    qd: np.ndarray, speed: float, velocity_min: np.ndarray, velocity_max: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per segment: speed margin, binding joint and side, from Eq. 4 with the rates qd (K, 6)."""
    arc = np.zeros(len(qd))
    profile = speed_profile(arc, arc, qd / speed, velocity_min, velocity_max)
    return profile.margin(speed), profile.joint_upper, profile.side_upper


def _branch_bounds(start_q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) (6,) [m, rad]: θ1 and θ3 kept on the start's side of their singular sets.

    θ1 stays within π/2 − SINGULARITY_CLEARANCE of the nearest multiple of π
    (where cos θ1 keeps its sign), θ3 within the open half turn of the start's
    sin θ3 sign, SINGULARITY_CLEARANCE away from its ends. Always contains
    the start itself (a start closer than the clearance keeps its own value).
    """
    lower = np.full(6, -np.inf)
    upper = np.full(6, np.inf)
    centre = math.pi * round(start_q[1] / math.pi)
    lower[1] = centre - math.pi / 2 + SINGULARITY_CLEARANCE
    upper[1] = centre + math.pi / 2 - SINGULARITY_CLEARANCE
    floor = math.pi * math.floor(start_q[3] / math.pi)
    lower[3] = floor + SINGULARITY_CLEARANCE
    upper[3] = floor + math.pi - SINGULARITY_CLEARANCE
    return np.minimum(lower, start_q), np.maximum(upper, start_q)


@dataclass(frozen=True)
class Orientation:
    """How the NLP holds the torch at every knot.

    rows (R, 6), targets (R, K+1): the linear rows ``rows·q_k = targets[:, k]``;
    vertical: a vertical torch whose θ1 the NLP may turn (J1 ∥ J5); free_angles: the
    torch angles α_k, β_k are decision variables (within the torch's tolerances), θ1
    and φ follow them (nonlinear rows), the linear rows hold θ5 only.
    """

    rows: np.ndarray
    targets: np.ndarray
    vertical: bool
    free_angles: bool


_THETA1, _PHI, _THETA5 = (
    np.array([0, 1, 0, 0, 0, 0], dtype=float),
    np.array([0, 0, 1, 1, 1, 0], dtype=float),
    np.array([0, 0, 0, 0, 0, 1], dtype=float),
)


def orientation_of(
    problem: Problem, path: SeamPath, arc: np.ndarray, knots: np.ndarray
) -> Orientation:
    """The torch's hold at the knots ``arc`` (K+1,) [m] (guess configurations ``knots``).

    "hold" (the start orientation): θ1, φ = θ2+θ3+θ4 and θ5 fixed for a tilted torch;
    φ and θ5 − cos φ·θ1 for a vertical one, where J1 and J5 counter-rotating leave
    θ1 free. "seam": θ5 fixed and the torch along d(σ_k): θ1 and φ from it
    (:func:`mwr_opt.kinematics.torch_angles`), or φ alone for a vertical torch (θ1
    free); with angle tolerances (a torch that is not vertical) α_k, β_k are free.
    ``planner.theta1_redundancy = "fixed"`` holds θ1 as for a tilted torch.
    """
    start_q = problem.start_q
    assert start_q is not None  # plan() has found the start
    use = problem.planner.theta1_redundancy == "use"
    count = len(arc)
    phi = start_q[2] + start_q[3] + start_q[4]
    if path.orientation == "hold":
        vertical = abs(math.sin(phi)) < VERTICAL_TOLERANCE and use
        if vertical:
            rows = np.array([_PHI, [0, -math.cos(phi), 0, 0, 0, 1]], dtype=float)
        else:
            rows = np.array([_THETA1, _PHI, _THETA5])
        return Orientation(rows, np.tile((rows @ start_q)[:, None], count), vertical, False)
    if path.vertical:
        rows = np.array([_PHI, _THETA5]) if use else np.array([_THETA1, _PHI, _THETA5])
        return Orientation(rows, np.tile((rows @ start_q)[:, None], count), use, False)
    torch = problem.torch
    if torch.travel_angle_tolerance > 0 or torch.work_angle_tolerance > 0:
        return Orientation(_THETA5[None, :], np.full((1, count), start_q[5]), False, True)
    theta1, phi_k = torch_angles(
        ARRAY_OPS, path.direction(arc).T, knots[:, 1], knots[:, 2] + knots[:, 3] + knots[:, 4]
    )
    targets = np.vstack([theta1, phi_k, np.full(count, start_q[5])])
    return Orientation(np.array([_THETA1, _PHI, _THETA5]), targets, False, False)


class Layout:
    """Named blocks of one flat vector, shared by the symbolic and the numeric side.

    Each block is a (rows, cols) matrix stored column by column (CasADi's
    ``vec``). :meth:`symbols` gives one CasADi symbol of the whole vector and
    its blocks as matrices; :meth:`pack` fills the same vector from numbers.
    """

    def __init__(self, blocks: list[tuple[str, tuple[int, int]]]) -> None:
        self.blocks = dict(blocks)
        self.offsets: dict[str, int] = {}
        offset = 0
        for name, (rows, cols) in blocks:
            self.offsets[name] = offset
            offset += rows * cols
        self.size = offset

    def symbols(self, name: str) -> tuple[ca.MX, dict[str, ca.MX]]:
        """(the whole vector, its blocks by name) as CasADi MX symbols."""
        whole = ca.MX.sym(name, self.size)
        parts = {}
        for block, (rows, cols) in self.blocks.items():
            start = self.offsets[block]
            parts[block] = ca.reshape(whole[start : start + rows * cols], rows, cols)
        return whole, parts

    def pack(self, **values: Any) -> np.ndarray:
        """The flat vector of numbers; every block given, each broadcast to its shape."""
        if set(values) != set(self.blocks):
            raise ValueError(f"expected the blocks {list(self.blocks)}, got {list(values)}")
        pieces = [
            np.broadcast_to(np.asarray(values[name], dtype=float), shape).ravel(order="F")
            for name, shape in self.blocks.items()
        ]
        return np.concatenate(pieces)

    def unpack(self, vector: np.ndarray, name: str) -> np.ndarray:
        """Block ``name`` of a flat numeric vector, as a (rows, cols) array."""
        rows, cols = self.blocks[name]
        start = self.offsets[name]
        return np.asarray(vector[start : start + rows * cols]).reshape((rows, cols), order="F")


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
    orientation: str = "hold",
    vertical: bool = False,
    free_angles: bool = False,
) -> WeldNLP:
    """Build (once per arguments and process) the weld NLP's solver; see the module docstring.

    orientation_rows, vertical, free_angles: the :class:`Orientation`'s structure
    (its row count, a vertical torch's free θ1, the torch angles as variables);
    orientation: the path's ("hold" or "seam", for the knots' instantaneous rates).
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
        "ipopt.tol": 1e-9,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.constr_viol_tol": 1e-12,
        "ipopt.max_iter": int(max_iterations),
    }
    solver = ca.nlpsol("mwr_weld_nlp", "ipopt", nlp, options)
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


def _knot_rates(
    geometry: Geometry,
    orientation: str,
    vertical: bool,
    knots: ca.MX,
    rates: ca.MX,
    speed: ca.MX,
    tangents: ca.MX,
    direction_rates: ca.MX,
) -> ca.MX:
    """(6, K+1) instantaneous joint rates at the knots (6, K+1) for the weld speed there.

    The screw model's closed form (:func:`mwr_opt.screw.path_rates_expr`) at TCP
    velocity s·p'(σ) (tangents (3, K+1)) and, with orientation "seam", the torch
    turning at s·d'(σ) (direction_rates (3, K+1)); with a vertical torch for the θ1
    rate the neighbouring segments (rates (6, K), speed (1, K)) give the knot
    (their mean inside, the one segment at either end), as the tracker will run it.
    """
    K = rates.shape[1]
    q, v, omega1 = ca.SX.sym("q", 6), ca.SX.sym("v", 3), ca.SX.sym("omega1")
    ddot = ca.SX.sym("ddot", 3)
    if orientation == "hold":
        closed_form = linear_rates_expr(geometry, q, v, omega1 if vertical else None)
    else:
        closed_form = path_rates_expr(geometry, orientation, q, v, ddot, omega1)
    at_knots = ca.Function("knot_rates", [q, v, ddot, omega1], [closed_form]).map(K + 1)
    theta1 = rates[1, :]
    inner = [0.5 * (theta1[:-1] + theta1[1:])] if K > 1 else []
    knot_theta1 = (
        ca.horzcat(theta1[0], *inner, theta1[K - 1]) if vertical else ca.MX.zeros(1, K + 1)
    )
    knot_speed = ca.horzcat(speed, speed[K - 1])
    return at_knots(
        knots,
        tangents * ca.repmat(knot_speed, 3, 1),
        direction_rates * ca.repmat(knot_speed, 3, 1),
        knot_theta1,
    )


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
    w = problem.planner.weights
    weights = (
        [w.effort, w.vehicle, w.smoothness, w.margin, 0.0, w.theta1]
        if track
        else [1e-6 * w.effort, 1e-6 * w.vehicle, 1e-6 * w.smoothness, 0.0, 1.0, 1e-6 * w.theta1]
    )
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
        nominal = np.vstack(path.angles_at(arc)[:2])
        tolerance = np.array([[torch.travel_angle_tolerance], [torch.work_angle_tolerance]])
        # the servo path's spline through the tracked knots overshoots the angles' kinks
        # where they meet a bound, by a fraction of max_angle_rate × the knots' spacing
        spacing = problem.planner.step * problem.seam.speed
        if path.feature_length is not None:
            spacing = min(spacing, path.feature_length / 16)
        tolerance = tolerance - np.minimum(tolerance / 2, torch.max_angle_rate * spacing / 2)
        low, high = nominal - tolerance, nominal + tolerance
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
    samples = len(guess_arc)
    wanted = problem.planner.nlp_segments
    if path.feature_length is not None:  # a woven seam: SEGMENTS_PER_WAVELENGTH per period
        periods = (guess_arc[-1] - guess_arc[0]) / path.feature_length
        wanted = max(wanted, math.ceil(SEGMENTS_PER_WAVELENGTH * periods))
    segments = max(1, min(wanted, samples - 1))
    index = np.unique(np.round(np.linspace(0, samples - 1, segments + 1)).astype(int))
    segments = len(index) - 1
    arc, knots = guess_arc[index], guess_q[index]
    orientation = orientation_of(problem, path, arc, knots)
    built = build_weld_nlp(
        problem.geometry,
        segments,
        len(orientation.rows),
        objective == "min_time",
        MAX_ITERATIONS,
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
                f": the iteration limit mwr_opt.nlp.MAX_ITERATIONS = {MAX_ITERATIONS} was "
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
