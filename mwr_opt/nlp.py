"""The weld NLP: the vehicle and joint velocities per seam segment, Eq. 4 limits as bounds.

The seam is cut into K segments of arc length Δσ_k, knots at σ_0..σ_K. Along the
seam at the torch's hold every knot is the closed-form IK
(:func:`mwr_opt.kinematics.arm_position_ik`) of its seam point, θ1, φ = θ2+θ3+θ4
and θ5, so the unknowns are only what the hold leaves free (:data:`KINDS`):

- ``fixed`` (a tilted torch, or one following the seam without angle tolerances,
  or θ1 held by ``planner.theta1_redundancy = "fixed"``): nothing; the knots are
  fixed by the seam (the problem is square in q);
- ``theta1`` (a vertical torch, J1 ∥ J5): θ1_k at knots 1..K, θ5 following it as
  the hold requires (θ5 − cos φ·θ1 fixed for "hold", θ5 fixed for a vertical "seam");
- ``angles`` (torch-angle tolerances): the travel and work angles α_k, β_k within
  them, θ1 and φ the torch direction's (:func:`mwr_opt.kinematics.torch_angles`);

plus the weld speed s (``min_time``; ``track`` holds the requested one) or the
utilisation μ (``track``), one per segment, chained equal (a single one would be
a dense column in IPOPT's linear systems). Knot 0 is the start configuration.
The velocities are expressions of those unknowns,
``q̇_k = s·(q_{k+1} − q_k)/Δσ_k`` (the TCP moves along the seam at s, the torch
does not turn), and the NLP's rows bound them (:data:`_BLOCKS`):

- ``velocity``: q̇_k inside the velocity box (the paper's Eq. 4, asymmetric
  min/max allowed) shrunk by :data:`VELOCITY_HEADROOM`, as expression bounds;
- ``acceleration``: ``s·|q̇_{k+1} − q̇_k| ≤ a·Δσ_k``;
- ``position``: the knots inside the position limits, narrowed so that θ1 and θ3
  stay on the start's side of the singular sets cos θ1 = 0 and sin θ3 = 0
  (:data:`SINGULARITY_CLEARANCE`; the rows hold at the knots only, so a knot must
  not land across one); θ1 of the ``theta1`` kind by its variable bounds;
- ``angle_rate`` (``angles``): the angles change by at most ``max_angle_rate``·Δσ;
- ``margin`` (``track``): ``μ·v_min ≤ q̇_k ≤ μ·v_max`` for two-sided boxes;
- ``knot_rates`` (``min_time``): the screw model's instantaneous rates at every
  knot inside the same box (the mean rates alone let a segment whose rates grow
  fast, towards a singular set, pass the limit inside it: on long_seam_y the
  NLP's 90.7 mm/s was lowered to 78.4 mm/s by the tracking).

Objectives: ``track`` minimises normalised effort, vehicle rate, rate changes
and μ (maximising the minimum speed margin 1/μ − 1) at the requested speed;
``min_time`` maximises the constant weld speed s (the effort terms at 1e-6).

This is the same problem as the full formulation :mod:`mwr_opt.nlp_full` (knots,
velocities, speed and μ all variables, the seam and the motion as equalities),
with the equalities solved in closed form; the tests compare the two. Solving:
the ``fixed`` kind needs no solver (:func:`_solve_fixed`: the rows at s = 1 give
the speed interval in closed form); the others start from the guess path's
redundancy (``min_time``: at the fastest speed the rows allow there). A start that
is already a strict local minimum, every row held (the KKT conditions of first and
second order, :mod:`mwr_opt.kkt`; on paper_line, where the seam's mirror symmetry
puts θ1 = 0), is the answer (:func:`_certified_start`, 0 iterations); otherwise IPOPT
through CasADi solves, with the rows far from their bounds screened out and checked
after the solve (:func:`_solve_slots`).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from mwr_opt.casadi_call import NumericFunction
from mwr_opt.errors import MwrError
from mwr_opt.feasibility import speed_profile
from mwr_opt.ik import VERTICAL_TOLERANCE
from mwr_opt.kinematics import arm_position_ik, torch_angles
from mwr_opt.kkt import kkt_certificate
from mwr_opt.ops import ARRAY_OPS, SYMBOLIC_OPS
from mwr_opt.path import SeamPath, torch_direction, torch_direction_rate
from mwr_opt.problem import Geometry, Problem
from mwr_opt.screw import linear_rates_expr, path_rates_expr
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

TOLERANCE = 1e-11
"""IPOPT's ``tol``. The full formulation's 1e-9 left the segments' fastest speeds of a
``min_time`` weld with the redundancy 2e-5 (relative) from their converged values on
long_seam_y; at 1e-11 they are within 1e-7, for one more iteration or none."""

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


KINDS = ("fixed", "theta1", "angles")
"""What the reduced NLP leaves free at each knot: nothing (the seam and the torch fix
the knot), θ1 (a vertical torch, J1 ∥ J5) or the torch angles α, β (tolerances)."""

_REDUNDANCY = {"fixed": 0, "theta1": 1, "angles": 2}

_BLOCKS = ("chain", "position", "velocity", "acceleration", "angle_rate", "margin", "knot_rates")
"""The constraint blocks, in the order of the NLP's rows (those a solver has)."""


def kind_of(orientation: Orientation) -> str:
    """The :data:`KINDS` entry of an :class:`Orientation`: what is free at its knots."""
    if orientation.free_angles:
        return "angles"
    return "theta1" if orientation.vertical else "fixed"


def parameter_layout(segments: int) -> Layout:
    """The reduced NLP's parameters (see :func:`nlp_inputs` for their values)."""
    knots = segments + 1
    return Layout(
        [
            ("points", (3, knots)),  # the seam points of the knots [m]
            ("tangents", (3, knots)),  # the seam's unit tangent there
            ("direction_rates", (3, knots)),  # the torch direction's rate d'(σ) there [1/m]
            ("frames", (18, knots)),  # the seam frame and its rate (free angles)
            ("angle_references", (2, knots)),  # θ1, φ near which the free angles' lie
            ("targets", (3, knots)),  # θ1, φ, θ5 (fixed), φ, θ5₀ (theta1), θ5 (angles)
            ("wraps", (2, knots)),  # the turns added to θ2, θ3 of the closed-form IK [rad]
            ("arc", (1, knots)),  # their arc length [m]
            ("start", (6, 1)),  # knot 0: the start configuration
            ("start_angles", (2, 1)),  # the torch angles there (free angles)
            ("roll", (1, 1)),  # theta1: θ5 = θ5₀ − roll·θ1 (roll = −cos φ, or 0)
            ("elbow", (1, 1)),  # the sign of θ3's branch (±1)
            ("speed", (1, 1)),  # the weld speed (track) [m/s]
            ("velocity_scale", (6, 1)),  # max(|velocity_min|, velocity_max)
            ("acceleration", (6, 1)),  # the acceleration limits
            ("margin_lo", (6, 1)),  # velocity_min where it is < 0, else 0
            ("margin_hi", (6, 1)),  # velocity_max where it is > 0, else 0
            ("weights", (6, 1)),  # effort, vehicle, smoothness, margin, time, theta1
        ]
    )


def variable_layout(segments: int, kind: str, free_speed: bool) -> Layout:
    """The decision variables: the redundancy at knots 1..K ((1 or 2, K), none for
    ``fixed``), then the weld speed s (``min_time``) or the utilisation μ (``track``)."""
    blocks: list[tuple[str, tuple[int, int]]] = []
    if _REDUNDANCY[kind]:
        blocks.append(("redundancy", (_REDUNDANCY[kind], segments)))
    blocks.append(("speed", (1, segments)) if free_speed else ("mu", (1, segments)))
    return Layout(blocks)


def _knot_function(geometry: Geometry, kind: str) -> ca.Function:
    """``knot(r, point, frame, reference, target, wrap, roll, elbow) -> q (6), θ1, φ``.

    The closed-form IK (:func:`mwr_opt.kinematics.arm_position_ik`) of one knot: the
    TCP at ``point`` (3,) with θ1, φ, θ5 from the knot's redundancy r and its targets,
    θ2 and θ3 turned by ``wrap`` (2,) onto the guess path's branch.
    """
    r = ca.SX.sym("r", _REDUNDANCY[kind])
    point, frame = ca.SX.sym("point", 3), ca.SX.sym("frame", 18)
    reference, target = ca.SX.sym("reference", 2), ca.SX.sym("target", 3)
    wrap, roll, elbow = ca.SX.sym("wrap", 2), ca.SX.sym("roll"), ca.SX.sym("elbow")
    if kind == "fixed":
        theta1, phi, theta5 = target[0], target[1], target[2]
    elif kind == "theta1":
        theta1, phi = r[0], target[0]
        theta5 = target[1] - roll * theta1
    else:
        axes = tuple(frame[3 * i : 3 * i + 3] for i in range(3))
        d = torch_direction(SYMBOLIC_OPS, axes[0], axes[1], axes[2], r[0], r[1])
        theta1, phi = torch_angles(SYMBOLIC_OPS, d, reference[0], reference[1])
        theta5 = target[0]
    y, t1, t2, t3, t4, t5 = arm_position_ik(
        SYMBOLIC_OPS, geometry, theta1, phi, theta5, point, elbow
    )
    q = ca.vertcat(y, t1, t2 + wrap[0], t3 + wrap[1], t4 - wrap[0] - wrap[1], t5)
    inputs = [r, point, frame, reference, target, wrap, roll, elbow]
    return ca.Function("knot", inputs, [q])


def _direction_rate_function() -> ca.Function:
    """``rate(angle, slope, frame) -> d'`` (3,) [1/m]: the torch direction's rate along the
    seam at torch angles ``angle`` (2,) changing at ``slope`` (2,) [rad/m]."""
    angle, slope, frame = ca.SX.sym("angle", 2), ca.SX.sym("slope", 2), ca.SX.sym("frame", 18)
    axes = tuple(frame[3 * i : 3 * i + 3] for i in range(6))
    rate = torch_direction_rate(SYMBOLIC_OPS, axes, angle[0], angle[1], slope[0], slope[1])
    return ca.Function("direction_rate", [angle, slope, frame], [rate])


@dataclass(frozen=True, eq=False)  # hashed by identity: the solver cache's key
class WeldNLP:
    """The reduced weld NLP for one geometry, segment count, kind and objective.

    x, p: its CasADi symbols (layouts ``variables``, ``parameters``); f: the objective;
    blocks: every constraint block as a matrix expression (rows per segment or knot ×
    segments or knots), in :data:`_BLOCKS` order; configuration: ``(x, p) -> (q (6,
    K+1), qd (6, K))`` the knots and the velocities as expressions of the unknowns;
    rows: ``(x, p) -> blocks`` (numbers, every row); objective: ``(x, p) -> (f, ∂f/∂x)``
    (built at its first use: only the closed-form ``min_time`` solve needs it);
    jacobian, gradient: the rows' Jacobian and ∂f/∂x for the start's certificate
    (built at their first use); numeric: these functions called on numpy arrays.
    """

    x: ca.MX
    p: ca.MX
    f: ca.MX
    blocks: dict[str, ca.MX]
    configuration: ca.Function
    rows: ca.Function
    kind: str
    segments: int
    variables: Layout
    parameters: Layout
    free_speed: bool
    max_iterations: int
    build_time_s: float

    @functools.cached_property
    def objective(self) -> ca.Function:
        """``(x, p) -> (f, ∂f/∂x)``, expanded (built once, at the first use)."""
        return ca.Function(
            "objective", [self.x, self.p], [self.f, ca.gradient(self.f, self.x)]
        ).expand()

    @functools.cached_property
    def numeric(self) -> _Numeric:
        """The functions above on numpy arrays, through CasADi's buffers (built at the first
        use; see :mod:`mwr_opt.casadi_call`)."""
        return _Numeric(self)

    @functools.cached_property
    def jacobian(self) -> ca.Function:
        """``(x, p) -> J``: the Jacobian of every row (in :data:`_BLOCKS` order, each block
        vectorised column by column) with respect to x, sparse (built at the first use; MX,
        not expanded: the SX form took 10 / 136 ms to build at 100 / 500 segments, for
        0.1 / 1.5 ms less an evaluation)."""
        rows = ca.vertcat(*(ca.vec(block) for block in self.blocks.values()))
        return ca.Function("row_jacobian", [self.x, self.p], [ca.jacobian(rows, self.x)])

    @functools.cached_property
    def gradient(self) -> ca.Function:
        """``(x, p) -> ∂f/∂x`` (built at the first use; MX, not expanded)."""
        return ca.Function("gradient", [self.x, self.p], [ca.gradient(self.f, self.x)])


class _Numeric:
    """A :class:`WeldNLP`'s functions as :class:`~mwr_opt.casadi_call.NumericFunction`,
    each built at its first use."""

    def __init__(self, built: WeldNLP) -> None:
        self._built = built

    @functools.cached_property
    def rows(self) -> NumericFunction:
        """``(x, p) -> blocks`` (arrays, rows × columns)."""
        return NumericFunction(self._built.rows)

    @functools.cached_property
    def configuration(self) -> NumericFunction:
        """``(x, p) -> (q (6, K+1), qd (6, K))``."""
        return NumericFunction(self._built.configuration)

    @functools.cached_property
    def objective(self) -> NumericFunction:
        """``(x, p) -> (f, ∂f/∂x)``."""
        return NumericFunction(self._built.objective)

    @functools.cached_property
    def jacobian(self) -> NumericFunction:
        """``(x, p) -> J`` (CSC)."""
        return NumericFunction(self._built.jacobian)

    @functools.cached_property
    def gradient(self) -> NumericFunction:
        """``(x, p) -> ∂f/∂x``."""
        return NumericFunction(self._built.gradient)


@functools.lru_cache(maxsize=16)
def build_weld_nlp(
    geometry: Geometry,
    segments: int,
    kind: str,
    free_speed: bool,
    max_iterations: int = MAX_ITERATIONS,
    orientation: str = "hold",
) -> WeldNLP:
    """Build (once per arguments and process) the reduced weld NLP; see the module docstring.

    kind: :data:`KINDS` (what is free at the knots); orientation: the path's
    ("hold" or "seam", for the knots' instantaneous rates of ``min_time``).
    """
    started = time.perf_counter()
    K = segments
    variables = variable_layout(K, kind, free_speed)
    parameters = parameter_layout(K)
    x, blocks = variables.symbols("x")
    p, par = parameters.symbols("p")
    # the speed and μ: one per segment, chained equal (a shared one is a dense column)
    chained = blocks["speed"] if free_speed else blocks["mu"]
    speed = chained if free_speed else ca.repmat(par["speed"], 1, K)
    arc = par["arc"]
    delta = arc[1:] - arc[:-1]
    width = _REDUNDANCY[kind]
    redundancy = blocks["redundancy"] if width else ca.MX(0, K)
    inner = ca.Slice(1, K + 1)
    knot = _knot_function(geometry, kind).map(K)
    moved = knot(
        redundancy,
        par["points"][:, inner],
        par["frames"][:, inner],
        par["angle_references"][:, inner],
        par["targets"][:, inner],
        par["wraps"][:, inner],
        par["roll"],
        par["elbow"],
    )
    knots = ca.horzcat(par["start"], moved)
    rates = ca.repmat(speed, 6, 1) * (knots[:, 1:] - knots[:, :-1]) / ca.repmat(delta, 6, 1)
    change = rates[:, 1:] - rates[:, :-1]
    rows: dict[str, ca.MX] = {
        "chain": chained[:, 1:] - chained[:, :-1],
        # θ1 of the theta1 kind is a variable, bounded as such (a row too would be degenerate)
        "position": moved[[0, 2, 3, 4, 5], :] if kind == "theta1" else moved,
        "velocity": rates,
        "acceleration": ca.repmat(speed[:, :-1], 6, 1) * change,
    }
    direction_rates = par["direction_rates"]
    if kind == "angles":
        angles = ca.horzcat(par["start_angles"], redundancy)
        slopes = (angles[:, 1:] - angles[:, :-1]) / ca.repmat(delta, 2, 1)
        middle = [0.5 * (slopes[:, :-1] + slopes[:, 1:])] if K > 1 else []
        knot_slopes = ca.horzcat(slopes[:, 0], *middle, slopes[:, K - 1])
        direction_rates = _direction_rate_function().map(K + 1)(angles, knot_slopes, par["frames"])
        rows["angle_rate"] = angles[:, 1:] - angles[:, :-1]
    if free_speed:
        rows["knot_rates"] = _knot_rates(
            geometry,
            orientation,
            kind == "theta1",
            knots,
            rates,
            speed,
            par["tangents"],
            direction_rates,
        )
    else:
        mu = ca.repmat(blocks["mu"], 6, 1)
        rows["margin"] = ca.vertcat(
            rates - mu * ca.repmat(par["margin_hi"], 1, K),
            mu * ca.repmat(par["margin_lo"], 1, K) - rates,
        )
    ordered = {name: rows[name] for name in _BLOCKS if name in rows}

    weights = par["weights"]
    normalised = rates / ca.repmat(par["velocity_scale"], 1, K)
    reach = ca.repmat(par["acceleration"], 1, K - 1) * ca.repmat(delta[:-1], 6, 1)
    smooth = ca.repmat(speed[:, :-1], 6, 1) * change / reach
    f = (
        weights[0] * ca.sumsqr(normalised) / K
        + weights[1] * ca.sumsqr(normalised[0, :]) / K
        + weights[2] * (ca.sumsqr(smooth) / max(K - 1, 1))
        + (weights[3] * blocks["mu"][0] if not free_speed else 0)
        - (weights[4] * blocks["speed"][0] if free_speed else 0)
        + weights[5] * ca.sumsqr(normalised[1, :]) / K
    )
    configuration = ca.Function("configuration", [x, p], [knots, rates]).expand()
    row_function = ca.Function("rows", [x, p], list(ordered.values())).expand()
    return WeldNLP(
        x,
        p,
        f,
        ordered,
        configuration,
        row_function,
        kind,
        K,
        variables,
        parameters,
        free_speed,
        int(max_iterations),
        time.perf_counter() - started,
    )


@functools.lru_cache(maxsize=32)
def _slot_solver(built: WeldNLP, slots: tuple[tuple[str, int], ...]) -> ca.Function:
    """IPOPT on ``built`` with ``slots`` rows per column of each block (see :func:`_solve_slots`).

    A block's count 0 leaves it out, its full row count keeps every row; in between,
    each slot is the sum of the block's rows weighted by a 0/1 parameter column (which
    row it holds: :func:`_select`), so the solver is built once per slot pattern and
    the rows it holds change with its parameters. Its parameters: ``p`` then the
    selections, block by block.
    """
    selections, g = [], []
    full = all(count >= built.blocks[name].shape[0] for name, count in slots)
    for name, count in slots:
        matrix = built.blocks[name]
        rows = matrix.shape[0]
        if count == 0:
            continue
        if count >= rows:
            g.append(ca.vec(matrix))
            continue
        select = ca.MX.sym(f"select_{name}", count * rows, matrix.shape[1])
        selections.append(ca.vec(select))
        slot = [ca.sum1(select[i * rows : (i + 1) * rows, :] * matrix) for i in range(count)]
        g.append(ca.vec(ca.vertcat(*slot)))
    options: dict[str, Any] = {
        "print_time": False,
        "expand": True,
        "show_eval_warnings": False,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": TOLERANCE,
        "ipopt.mu_strategy": "adaptive",
        # probing (Mehrotra's predictor) rather than the quality function: 8 instead of 10
        # iterations on paper_line (500 segments, track), 7 instead of 8 (min_time)
        "ipopt.mu_oracle": "probing",
        "ipopt.constr_viol_tol": 1e-12,
        "ipopt.max_iter": built.max_iterations
        if full
        else min(built.max_iterations, SCREENED_ITERATIONS),
    }
    problem = {
        "x": built.x,
        "p": ca.vertcat(built.p, *selections),
        "f": built.f,
        "g": ca.vertcat(*g),
    }
    return ca.nlpsol("mwr_weld_nlp", "ipopt", problem, options)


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
    """The numbers one solve of a :class:`WeldNLP` takes: start, parameters, bounds."""

    x0: np.ndarray
    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    bounds: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    """(lower, upper, scale) of each constraint block, (rows, columns) like the block."""


def angle_bounds(
    problem: Problem, path: SeamPath, arc: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(nominal, low, high), each (2, K+1) [rad]: the torch's travel and work angles at the
    knots ``arc`` (K+1,) [m] and the NLP's bounds on them, ``nominal ± tolerance`` kept in
    by what the servo path's spline through the tracked knots overshoots the angles' kinks
    where they meet a bound (a fraction of max_angle_rate × the knots' spacing)."""
    torch = problem.torch
    nominal = np.vstack(path.angles_at(arc)[:2])
    tolerance = np.array([[torch.travel_angle_tolerance], [torch.work_angle_tolerance]])
    spacing = problem.planner.step * problem.seam.speed
    if path.feature_length is not None:  # the tracking's 16 steps per wavelength
        spacing = min(spacing, path.feature_length / 16)
    tolerance = tolerance - np.minimum(tolerance / 2, torch.max_angle_rate * spacing / 2)
    return nominal, nominal - tolerance, nominal + tolerance


def objective_weights(problem: Problem, track: bool) -> list[float]:
    """The objective's weights in the parameter layout's order (effort, vehicle, smoothness,
    margin, speed, θ1): ``planner.weights`` for ``track``; for ``min_time`` the speed alone,
    the others 1e-6 of theirs to break ties."""
    w = problem.planner.weights
    if track:
        return [w.effort, w.vehicle, w.smoothness, w.margin, 0.0, w.theta1]
    return [1e-6 * w.effort, 1e-6 * w.vehicle, 1e-6 * w.smoothness, 0.0, 1.0, 1e-6 * w.theta1]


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
    from the fastest speed the rows allow at the guess redundancy); orientation: the
    torch's hold (:func:`orientation_of`). The guess redundancy: θ1 of the guess knots
    (``theta1``), the nominal torch angles (``angles``).
    """
    limits = problem.limits
    start_q = problem.start_q
    assert start_q is not None  # plan() has found the start
    K, kind, track = built.segments, built.kind, not built.free_speed
    lo, hi = limits.velocity_min, limits.velocity_max
    scale = np.maximum(np.abs(lo), np.abs(hi))
    limits_speed_up = (lo < 0) | (hi > 0)
    weights = objective_weights(problem, track)
    torch = problem.torch
    frames = (
        np.hstack(path.frame(arc)).T if path.orientation == "seam" else np.zeros((18, len(arc)))
    )
    targets = np.zeros((3, K + 1))
    rows, values = orientation.rows, orientation.targets
    targets[: len(rows)] = values
    roll = rows[-1, 1] if kind == "theta1" else 0.0  # the θ5 row: θ5 + roll·θ1 = target
    floor = math.floor(start_q[3] / math.pi)
    elbow = 1.0 if floor % 2 == 0 else -1.0  # θ3 on the start's side of sin θ3 = 0
    angles: dict[str, np.ndarray] = {}
    if kind == "angles":
        nominal, lowest, highest = angle_bounds(problem, path, arc)
        angles = {"low": lowest, "high": highest, "guess": nominal}
    guess_redundancy = {
        "fixed": np.zeros((0, K)),
        "theta1": knots[1:, 1][None, :],
        "angles": angles["guess"][:, 1:] if angles else np.zeros((2, K)),
    }[kind]

    fixed = {
        "points": path.position(arc).T,
        "tangents": path.tangent(arc).T,
        "direction_rates": path.direction_rate(arc).T,
        "frames": frames,
        "angle_references": np.vstack([knots[:, 1], knots[:, 2] + knots[:, 3] + knots[:, 4]]),
        "targets": targets,
        "arc": arc[None, :],
        "start": start_q[:, None],
        "start_angles": angles["guess"][:, :1] if angles else np.zeros((2, 1)),
        "roll": roll,
        "elbow": elbow,
        "velocity_scale": scale[:, None],
        "acceleration": limits.acceleration[:, None],
        "margin_lo": np.where(lo < 0, lo, 0.0)[:, None],
        "margin_hi": np.where(hi > 0, hi, 0.0)[:, None],
        "weights": np.array(weights)[:, None],
    }

    def parameters(wraps: np.ndarray, weld_speed: float) -> np.ndarray:
        return built.parameters.pack(**fixed, wraps=wraps, speed=weld_speed)

    def pack(redundancy: np.ndarray, last: float) -> np.ndarray:
        values: dict[str, Any] = {"speed" if built.free_speed else "mu": last}
        if kind != "fixed":
            values["redundancy"] = redundancy
        return built.variables.pack(**values)

    # the closed-form IK at the guess redundancy picks θ2 and θ3 on the guess path's turns
    unit = pack(guess_redundancy, 1.0)
    bare, unit_rates = built.numeric.configuration(unit, parameters(np.zeros((2, K + 1)), 1.0))
    turns = np.round((knots[:, 2:4].T - np.asarray(bare)[2:4]) / (2 * math.pi))
    turns[:, 0] = 0.0  # the start is a parameter, not a knot of the IK
    wraps = 2 * math.pi * turns
    p = parameters(wraps, speed)
    _, unit_rates = built.numeric.configuration(unit, parameters(wraps, 1.0))
    guess_rates = speed * np.asarray(unit_rates).T  # (K, 6) at the requested speed

    # the box shrunk by VELOCITY_HEADROOM about its centre: the step loop that follows
    # the NLP uses instantaneous rates, a little off the segments' mean rates
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * (1 - VELOCITY_HEADROOM)
    branch_lower, branch_upper = _branch_bounds(start_q)
    knot_lower = np.maximum(limits.position_min, branch_lower)
    knot_upper = np.minimum(limits.position_max, branch_upper)
    utilisation = np.max(np.abs(guess_rates) / scale) if limits_speed_up.any() else 0.0
    joints = [0, 2, 3, 4, 5] if kind == "theta1" else list(range(6))
    reach = limits.acceleration[:, None] * np.diff(arc)[None, :-1]
    tile = np.tile
    # each block's bounds and the scale of its slack (what 1 of it means), row × column
    bounds: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {
        "chain": (np.zeros((1, K - 1)), np.zeros((1, K - 1)), np.ones((1, K - 1))),
        "position": (
            tile(knot_lower[joints, None], K),
            tile(knot_upper[joints, None], K),
            np.ones((len(joints), K)),
        ),
        "velocity": (
            tile((centre - half)[:, None], K),
            tile((centre + half)[:, None], K),
            tile(half[:, None], K),
        ),
        "acceleration": (-reach, reach, reach),
        "margin": (  # slack in fractions of the start's utilisation μ0
            np.full((12, K), -np.inf),
            np.zeros((12, K)),
            tile(np.concatenate([scale, scale])[:, None], K) * max(utilisation, 1e-12),
        ),
        "knot_rates": (
            tile((centre - half)[:, None], K + 1),
            tile((centre + half)[:, None], K + 1),
            tile(half[:, None], K + 1),
        ),
    }
    if kind == "angles":
        angle_reach = np.tile(torch.max_angle_rate * np.diff(arc), (2, 1))
        bounds["angle_rate"] = (-angle_reach, angle_reach, np.maximum(angle_reach, 1e-12))
    bounds = {name: bounds[name] for name in built.blocks}

    if track:
        x0 = pack(guess_redundancy, utilisation)
        lbx, ubx = _pack_bounds(built, kind, knot_lower, knot_upper, angles, (0.0, np.inf))
        return NLPInputs(x0=x0, p=p, lbx=lbx, ubx=ubx, bounds=bounds)
    # min_time starts from the fastest speed the rows allow at the guess redundancy (the
    # closed form of the fixed kind), else from the fastest the guess path's rates allow
    start_speed = speed
    rest = np.zeros(K)
    fastest = speed_profile(rest, rest, guess_rates / speed, lo, hi).fastest
    if np.isfinite(fastest) and fastest > 0:
        start_speed = fastest * (1 - VELOCITY_HEADROOM)
    lbx, ubx = _pack_bounds(built, kind, knot_lower, knot_upper, angles, (1e-9, np.inf))
    inputs = NLPInputs(x0=pack(guess_redundancy, start_speed), p=p, lbx=lbx, ubx=ubx, bounds=bounds)
    low, high = _speed_interval(built, inputs, inputs.x0)
    if low <= high < np.inf:
        inputs = dataclasses.replace(inputs, x0=pack(guess_redundancy, high))
    return inputs


def _pack_bounds(
    built: WeldNLP,
    kind: str,
    knot_lower: np.ndarray,
    knot_upper: np.ndarray,
    angles: dict[str, np.ndarray],
    last: tuple[float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """(lbx, ubx): θ1's position bounds (theta1), the angles' tolerances (angles) and
    ``last`` for the speed (min_time) or μ (track)."""
    name = "speed" if built.free_speed else "mu"
    lower: dict[str, Any] = {name: last[0]}
    upper: dict[str, Any] = {name: last[1]}
    if kind == "theta1":
        lower["redundancy"], upper["redundancy"] = knot_lower[1], knot_upper[1]
    elif kind == "angles":
        lower["redundancy"], upper["redundancy"] = angles["low"][:, 1:], angles["high"][:, 1:]
    return built.variables.pack(**lower), built.variables.pack(**upper)


SCREEN_SLACK = 0.5
"""Slack (in the rows' scale: the box's half width, the acceleration reach, 1 m or rad,
the start's utilisation for the margin rows) within which a row counts as near its
bound: a block enters the solver with as many slots per column as the column with most
near rows has (none: the block is left out), see :func:`_solve_slots`."""

VIOLATION = 1e-9
"""Slack (in the rows' scale) below which a row left out of the solver counts as violated."""

ACTIVE = 1e-6
"""Slack below which a row held in a slot counts as active (a second slot is then needed)."""

FULL_BLOCKS = ("chain", "knot_rates")
"""Blocks held whole: the speed chain (equalities), and min_time's knot rates, which bind
beside the velocity rows of the same joints (one slot of each took IPOPT 33 iterations
instead of 8 on paper_line, 100 segments)."""

SCREENED_ITERATIONS = 25
"""IPOPT's iteration limit on a screened solve; past it every row is held."""

SLOT_ROUNDS = 6
"""Solves with rows left out before every row is held (the full reduced NLP)."""

CERTIFIED_ACTIVE = 1e-9
"""Slack (in the rows' scale) within which a row counts as active at a certified start."""

CERTIFIED_STATIONARITY = 1e-9
"""Largest ‖∇f + Aᵀy‖∞ (relative to ‖∇f‖∞, at least 1) of a certified start (the
distance to the KKT point is bounded by :data:`CERTIFIED_STEP`; at 1e-12 rounding in
the multipliers' least squares, 4e-12 with a multiplier of 312, refused optima)."""

CERTIFIED_STEP = 1e-9
"""Largest coordinate [m/s, rad, 1] of the Newton step that a certified start predicts to
the KKT point it certifies (IPOPT's answers there are 1e-11 from the start)."""


def _slacks(built: WeldNLP, inputs: NLPInputs, x: np.ndarray) -> dict[str, np.ndarray]:
    """Each block's slack to its nearer bound at x, in the rows' scale (< 0: violated)."""
    values = built.numeric.rows(x, inputs.p)
    slacks = {}
    for (name, (lower, upper, scale)), value in zip(inputs.bounds.items(), values, strict=True):
        value = np.asarray(value)
        with np.errstate(invalid="ignore"):
            slack = np.minimum(upper - value, value - lower) / scale
        slacks[name] = np.where(np.isnan(slack), -np.inf, slack)
    return slacks


def _solve_fixed(built: WeldNLP, inputs: NLPInputs) -> tuple[np.ndarray, str]:
    """(x, status) of the ``fixed`` kind, where the seam fixes every knot (square in q).

    ``track``: nothing is free; the rows are checked against their bounds at the
    requested speed (μ, which no result keeps, is not solved for).
    ``min_time``: the velocity and knot-rate rows are s times their values at s = 1,
    the acceleration rows s² times theirs, the position rows do not depend on s; the
    speeds they allow form one interval, and on it the objective (−s plus the
    1e-6-weighted effort terms, convex in s) has its least value at the interval's
    top unless its derivative vanishes below, found by bisection.
    """
    x = np.array(inputs.x0, dtype=float)
    if not built.free_speed:
        slacks = _slacks(built, inputs, x)
        held = [name for name in slacks if name not in ("margin", "chain")]
        feasible = all(np.all(slacks[name] >= 0) for name in held)
        return x, "Solve_Succeeded" if feasible else "Infeasible_Problem_Detected"
    unit = np.ones(built.segments)  # the speed of every segment (chained equal)
    low, high = _speed_interval(built, inputs, x)
    if not low <= high:
        return x, "Infeasible_Problem_Detected"
    if not np.isfinite(high):
        return x, "Diverging_Iterates"

    def slope(speed: float) -> float:
        return float(np.sum(built.numeric.objective(speed * unit, inputs.p)[1]))

    if slope(high) > 0:  # the objective rises towards the top: its least value is inside
        below, above = low, high
        for _ in range(200):
            middle = 0.5 * (below + above)
            below, above = (middle, above) if slope(middle) < 0 else (below, middle)
        high = below
    return high * unit, "Solve_Succeeded"


def _speed_interval(built: WeldNLP, inputs: NLPInputs, x: np.ndarray) -> tuple[float, float]:
    """The speeds [m/s] the rows allow at the redundancy of x (``min_time``); low > high
    when none (the position or torch-angle rows violated, or a rate the box excludes).

    At a fixed redundancy the velocity and knot-rate rows are s times their values
    at s = 1, the acceleration rows s² times theirs; the others do not depend on s.
    """
    unit = built.variables.pack(
        **{
            name: (built.variables.unpack(x, name) if name == "redundancy" else 1.0)
            for name in built.variables.blocks
        }
    )
    values = dict(zip(inputs.bounds, built.numeric.rows(unit, inputs.p), strict=True))
    low, high = float(inputs.lbx[-1]), float(inputs.ubx[-1])
    for name in ("position", "angle_rate"):
        if name in values:
            lower, upper, _ = inputs.bounds[name]
            value = np.asarray(values[name])
            if not np.all((value >= lower) & (value <= upper)):
                return np.inf, 0.0
    for name, power in (("velocity", 1), ("knot_rates", 1), ("acceleration", 2)):
        value = np.asarray(values[name]).ravel()
        lower, upper = (bound.ravel() for bound in inputs.bounds[name][:2])
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = lower / value, upper / value
        rising, falling = value > 0, value < 0
        flat = ~(rising | falling)
        if np.any(flat & ((lower > 0) | (upper < 0))):
            return np.inf, 0.0
        floor = np.concatenate([a[rising], b[falling]])
        ceiling = np.concatenate([b[rising], a[falling]])
        floor = floor[floor > 0] ** (1 / power)
        ceiling = np.where(ceiling > 0, ceiling, 0.0) ** (1 / power)
        low = max(low, float(floor.max(initial=0.0)))
        high = min(high, float(ceiling.min(initial=np.inf)))
    return low, high


@functools.lru_cache(maxsize=32)
def _lagrangian_hessian(built: WeldNLP, blocks: tuple[str, ...]) -> NumericFunction:
    """``(x, p, y) -> H``: the Hessian of f + yᵀg over x, g the rows of ``blocks`` (in
    :data:`_BLOCKS` order, vectorised column by column), full and sparse. MX, not
    expanded: on paper_line at 100 segments 16 / 29 ms to build (track / min_time) against
    the SX form's 107 / 161 ms, for 0.9 / 1.8 ms an evaluation against 0.5 / 1.2 ms."""
    g = ca.vertcat(*(ca.vec(built.blocks[name]) for name in blocks))
    y = ca.MX.sym("y", g.numel())
    hessian, _ = ca.hessian(built.f + ca.dot(y, g), built.x)
    function = ca.Function("lagrangian_hessian", [built.x, built.p, y], [hessian])
    return NumericFunction(function)


def _flat_bounds(inputs: NLPInputs) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, scale) of every row, each block vectorised column by column."""
    return tuple(  # type: ignore[return-value]
        np.concatenate([bound[i].ravel(order="F") for bound in inputs.bounds.values()])
        for i in range(3)
    )


def _certified_start(built: WeldNLP, inputs: NLPInputs) -> bool:
    """Whether the start x0 is already a strict local minimum of the reduced NLP, every
    row held (:func:`mwr_opt.kkt.kkt_certificate`, within :data:`CERTIFIED_STEP`).

    On paper_line it is (θ1 = 0 is where the seam's mirror symmetry puts the optimum,
    and the start's speed or μ is the closed form's at that redundancy): IPOPT took 7
    to 9 iterations to return it, within 1e-11.
    """
    x, p = inputs.x0, inputs.p
    values = np.concatenate([block.ravel(order="F") for block in built.numeric.rows(x, p)])
    lower, upper, scale = _flat_bounds(inputs)
    with np.errstate(invalid="ignore"):
        near = (np.minimum(upper - values, values - lower) / scale <= CERTIFIED_ACTIVE) | (
            lower == upper
        )
    sizes = [inputs.bounds[name][0].size for name in built.blocks]
    ends = np.cumsum(sizes)
    blocks = tuple(
        name
        for name, start, end in zip(built.blocks, ends - sizes, ends, strict=True)
        if near[start:end].any()
    )
    keep = np.concatenate(
        [np.full(size, name in blocks) for name, size in zip(built.blocks, sizes, strict=True)]
    )
    gradient = built.numeric.gradient(x, p)[0].ravel()
    (jacobian,) = built.numeric.jacobian(x, p)

    def hessian(multipliers: np.ndarray) -> Any:  # built only where the first order holds
        return _lagrangian_hessian(built, blocks)(x, p, multipliers[keep])[0]

    certificate = kkt_certificate(
        x,
        gradient,
        jacobian,
        values,
        lower,
        upper,
        scale,
        inputs.lbx,
        inputs.ubx,
        hessian,
        active=CERTIFIED_ACTIVE,
        stationarity=CERTIFIED_STATIONARITY,
        step=CERTIFIED_STEP,
    )
    return certificate is not None


def _near(slack: np.ndarray) -> int:
    """The most rows of one column within :data:`SCREEN_SLACK` of their bounds."""
    return int(np.max(np.sum(slack < SCREEN_SLACK, axis=0), initial=0))


def _select(slack: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """(one-hot weights (count·rows, columns), chosen row (count, columns)): per column
    the ``count`` rows of least slack."""
    rows, columns = slack.shape
    chosen = np.argsort(slack, axis=0, kind="stable")[:count]
    weights = np.zeros((count, rows, columns))
    for i in range(count):
        weights[i, chosen[i], np.arange(columns)] = 1.0
    return weights.reshape(count * rows, columns), chosen


def _solve_slots(built: WeldNLP, inputs: NLPInputs) -> tuple[np.ndarray, str, bool, int]:
    """(x, status, success, iterations) of IPOPT on the reduced NLP, rows screened.

    Most rows are far from their bounds (the position limits, the velocity and
    acceleration limits at a slow ``track`` weld). A block starts in the solver
    with one slot per column, holding the column's row of least slack at the
    start, or none if all its rows keep :data:`SCREEN_SLACK`. After each solve
    every row is evaluated: if one left out is violated, the block gains a slot
    (none → one; one → two where the held row is active too) or the slots take
    the rows of least slack at the new point, and IPOPT solves again from there.
    An answer is returned only when no row is violated: a KKT point of the full
    reduced NLP (the rows left out are inactive, their multipliers zero). After
    :data:`SLOT_ROUNDS` solves, or when a screened solve fails, every row is held.
    """
    x = np.array(inputs.x0, dtype=float)
    if _certified_start(built, inputs):
        return x, "Solve_Succeeded", True, 0
    counts = {}
    slacks = _slacks(built, inputs, x)
    for name, slack in slacks.items():
        rows = slack.shape[0]
        full = name in FULL_BLOCKS or rows == 1
        counts[name] = rows if full else _near(slack)
    iterations = 0
    for round_ in range(SLOT_ROUNDS + 1):
        if round_ == SLOT_ROUNDS:
            counts = {name: slack.shape[0] for name, slack in slacks.items()}
        slots = tuple(counts.items())
        solver = _slot_solver(built, slots)
        selections, lbg, ubg = [], [], []
        held = {name: np.zeros(slack.shape, dtype=bool) for name, slack in slacks.items()}
        for name, count in slots:
            lower, upper, _ = inputs.bounds[name]
            if count == 0:
                continue
            if count >= lower.shape[0]:
                held[name][:] = True
                lbg.append(lower.ravel(order="F"))
                ubg.append(upper.ravel(order="F"))
                continue
            weights, chosen = _select(slacks[name], count)
            held[name][chosen, np.arange(lower.shape[1])] = True
            selections.append(weights.ravel(order="F"))
            columns = np.arange(lower.shape[1])
            lbg.append(lower[chosen, columns].ravel(order="F"))
            ubg.append(upper[chosen, columns].ravel(order="F"))
        result = solver(
            x0=x,
            p=np.concatenate([inputs.p, *selections]),
            lbx=inputs.lbx,
            ubx=inputs.ubx,
            lbg=np.concatenate(lbg),
            ubg=np.concatenate(ubg),
        )
        stats = solver.stats()
        status, success = str(stats["return_status"]), bool(stats["success"])
        iterations += int(stats["iter_count"])
        full = all(count >= inputs.bounds[name][0].shape[0] for name, count in slots)
        if status in ("User_Requested_Stop", "NonIpopt_Exception_Thrown") or (not success and full):
            return x, status, success, iterations
        if not success:  # a screened solve failed: hold every row
            counts = {name: inputs.bounds[name][0].shape[0] for name in counts}
            continue
        x = np.asarray(result["x"]).ravel()
        slacks = after = _slacks(built, inputs, x)
        # the rows IPOPT held are its to keep (within its bound relaxation)
        violated = {name: (after[name] < -VIOLATION) & ~held[name] for name in after}
        if full or not any(v.any() for v in violated.values()):
            return x, status, True, iterations
        for name, mask in violated.items():
            if not mask.any() or counts[name] >= mask.shape[0]:
                continue
            least = np.sort(after[name], axis=0)[max(counts[name], 1) - 1]
            grow = counts[name] == 0 or bool(np.any(least[mask.any(axis=0)] < ACTIVE))
            counts[name] = max(counts[name] + int(grow), _near(after[name]))
    return x, status, False, iterations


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
        NLPError: IPOPT did not converge, or the fixed knots allow no weld (the
        raw status is kept).
    """
    objective = problem.planner.objective if objective is None else objective
    arc, knots = nlp_knots(problem, path, guess_arc, guess_q)
    segments = len(arc) - 1
    orientation = orientation_of(problem, path, arc, knots)
    kind = kind_of(orientation)
    built = build_weld_nlp(
        problem.geometry,
        segments,
        kind,
        objective == "min_time",
        MAX_ITERATIONS,
        path.orientation,
    )
    inputs = nlp_inputs(problem, path, speed, built, arc, knots, orientation)
    started = time.perf_counter()
    if kind == "fixed":
        x, status = _solve_fixed(built, inputs)
        iterations, success = 0, status == "Solve_Succeeded"
    else:
        x, status, success, iterations = _solve_slots(built, inputs)
    solve_time = time.perf_counter() - started
    # IPOPT took the Ctrl-C, or CasADi caught it as an exception inside IPOPT (the weld NLP
    # calls no Python code, so a KeyboardInterrupt is the only exception there can be)
    if status in ("User_Requested_Stop", "NonIpopt_Exception_Thrown"):
        raise KeyboardInterrupt
    if not success and kind != "fixed" and status != "Infeasible_Problem_Detected":
        # near cos θ1 = 0 the closed-form IK's vehicle, y = w_y − tan θ1·w_x, turns a
        # rad of θ1 into metres: IPOPT may stall on the reduced NLP where it solves
        # the full one (the same problem, its knots as variables)
        from mwr_opt import nlp_full

        return nlp_full.solve_weld_nlp(
            problem, path, speed, guess_arc, guess_q, objective, TOLERANCE, MAX_ITERATIONS
        )
    if not success:
        hint = ""
        if status == "Maximum_Iterations_Exceeded":
            hint = (
                f": the iteration limit mwr_opt.nlp.MAX_ITERATIONS = {MAX_ITERATIONS} was "
                "reached (raise it, or use fewer planner.nlp_segments)"
            )
        solver = "the closed form" if kind == "fixed" else "IPOPT"
        raise NLPError(
            f"the weld NLP ({objective}, {segments} segments) did not converge: {solver} "
            f"returned {status!r} after {iterations} iterations{hint}",
            status,
            problem,
        )
    knots_out, rates = built.numeric.configuration(x, inputs.p)
    q, qd = np.asarray(knots_out).T, np.asarray(rates).T
    nlp_speed = float(built.variables.unpack(x, "speed")[0, 0]) if built.free_speed else speed
    lo, hi = problem.limits.velocity_min, problem.limits.velocity_max
    margin, binding, side = segment_margins(qd, nlp_speed, lo, hi)
    angles = None
    if kind == "angles":
        start_angles = built.parameters.unpack(inputs.p, "start_angles")
        angles = np.hstack([start_angles, built.variables.unpack(x, "redundancy")])
    return NLPResult(
        status=status,
        success=True,
        iterations=iterations,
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


def nlp_knots(
    problem: Problem, path: SeamPath, guess_arc: np.ndarray, guess_q: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(arc (K+1,) [m], knots (K+1, 6)): the NLP's knots, at samples of the guess path.

    ``planner.nlp_segments`` segments, at least :data:`SEGMENTS_PER_WAVELENGTH` per
    period of a weave, at most one per guess sample.
    """
    samples = len(guess_arc)
    wanted = problem.planner.nlp_segments
    if path.feature_length is not None:  # a woven seam: SEGMENTS_PER_WAVELENGTH per period
        periods = (guess_arc[-1] - guess_arc[0]) / path.feature_length
        wanted = max(wanted, math.ceil(SEGMENTS_PER_WAVELENGTH * periods))
    segments = max(1, min(wanted, samples - 1))
    index = np.unique(np.round(np.linspace(0, samples - 1, segments + 1)).astype(int))
    return guess_arc[index], guess_q[index]
