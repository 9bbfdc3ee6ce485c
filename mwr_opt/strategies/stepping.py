"""The paper's step procedure (Sect. 3.3, steps 2–5) as one compiled CasADi loop.

One step from (q, t) with step time h along a seam path p(s) welded at speed v
(s = v·t), with the TCP velocity u = p'(s)·v at the step's start and the
target point p⁺ = p(v·(t + h)) after it (both from the path, per step):

    q̇ = linear_rates(q, u)                  (3) rates from the screw model
    q_e = q + h·q̇                          (3) angles after the step
    e = |tcp(q_e) − p⁺|                     (5) FK tracking error
    q' = IK(p⁺) if e > threshold else q_e   (5) D-H correction

The IK keeps θ1, φ = θ2+θ3+θ4 and θ5 (the torch orientation) and solves the
vehicle and the planar arm in closed form (:func:`mwr_opt.kinematics.arm_position_ik`).
``screw`` is the same loop with the correction switched off. The step is a
CasADi ``Function`` built once per geometry and unrolled over chunks of steps
with ``mapaccum``, so Python runs once per chunk, not once per step.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from mwr_opt.compiled import compiled_loop
from mwr_opt.kinematics import arm_position_ik, torch_angles
from mwr_opt.ops import SYMBOLIC_OPS
from mwr_opt.path import SeamPath
from mwr_opt.problem import Geometry, Limits, Problem
from mwr_opt.robot import contract_points
from mwr_opt.screw import path_rates_expr, tcp_position_expr
from mwr_opt.singularity import SINGULAR_TOLERANCE
from mwr_opt.solution import Corrections, PlanStatus
from mwr_opt.strategies.common import (
    MAX_STEPS,
    SLIVER,
    check_step_count,
    finite_or_zero,
    first_violation,
    step_of,
    too_much_work,
)
from mwr_opt.strategies.results import PlanOptions, StrategyResult, TrackedPath

__all__ = ["plan_hybrid", "plan_screw", "track_steps"]

Theta1Rate = Callable[[np.ndarray, float], np.ndarray]
"""Maps step start times (M,) [s] and the step h [s] to θ1 rates (M,) [rad/s]."""

CHUNK = 1024
"""Steps per compiled call; progress is reported once per chunk."""


_INPUTS = (
    "x", "h", "v", "a", "ddot", "dddot", "target", "direction", "along", "threshold",
    "angle_threshold", "correct", "omega1",
)  # fmt: skip
_INFO_ROWS = 15


@functools.lru_cache(maxsize=32)
def step_function(geometry: Geometry, orientation: str = "hold") -> ca.Function:
    """``step(x=[q; t], h, v, a, ddot, dddot, target, direction, along, threshold,
    angle_threshold, correct, omega1) -> (x', [q̇; q̈; error; used_ik; angle_error])``.

    v, a: the TCP velocity [m/s] and acceleration [m/s²] along the path at the step's
    start; ddot, dddot: the torch direction's rate [1/s] and its rate [1/s²] there;
    target, direction: the seam point [m] and torch direction after the step, along:
    the TCP velocity the path asks for there [m/s] (the lag's direction).
    q̇ = path_rates(q, v, ddot, omega1) (:func:`mwr_opt.screw.path_rates_expr`;
    omega1 carries the NLP's use of the vertical torch's J1/J5 redundancy, zero
    for the paper's strategies) and q̈ = (∂q̇/∂q)·q̇ + path_rates(q, a, dddot, 0),
    the exact acceleration along that flow, are those of the state x before the
    step; error is the TCP's distance to the target after the screw step, before
    any correction, angle_error (orientation "seam") the torch's angle from the
    direction there and from d at the TCP's own place along the seam (the target
    moved by its lag along the path), the larger. The correction (error > threshold,
    or angle_error > angle_threshold) keeps θ5 and the elbow; "hold" keeps θ1 and φ
    (the held orientation), "seam" turns them onto the direction
    (:func:`mwr_opt.kinematics.torch_angles`).
    """
    state = ca.SX.sym("x", 7)
    q, t = state[:6], state[6]
    h = ca.SX.sym("h")
    v, a, ddot, dddot, target, direction, along = (
        ca.SX.sym(name, 3) for name in ("v", "a", "ddot", "dddot", "target", "direction", "along")
    )
    threshold, angle_threshold = ca.SX.sym("threshold"), ca.SX.sym("angle_threshold")
    correct, omega1 = ca.SX.sym("correct"), ca.SX.sym("omega1")
    rates = path_rates_expr(geometry, orientation, q, v, ddot, omega1)
    acceleration = ca.mtimes(ca.jacobian(rates, q), rates) + path_rates_expr(
        geometry, orientation, q, a, dddot, 0.0
    )
    q_euler = q + h * rates
    error = ca.norm_2(tcp_position_expr(geometry, q_euler) - target)
    phi_euler = q_euler[2] + q_euler[3] + q_euler[4]
    if orientation == "hold":
        angle_error = ca.SX(0.0)
        theta1, phi = q_euler[1], phi_euler
    else:
        axis = -ca.vertcat(
            ca.sin(phi_euler) * ca.cos(q_euler[1]),
            ca.sin(phi_euler) * ca.sin(q_euler[1]),
            ca.cos(phi_euler),
        )
        # the torch against d at the step's end and at the TCP's own place along the seam
        # (the target moved by the TCP's lag along the path, to first order in d')
        lag = ca.dot(tcp_position_expr(geometry, q_euler) - target, along) / ca.dot(along, along)
        near = direction + ddot * lag
        angle_error = ca.fmax(
            ca.atan2(ca.norm_2(ca.cross(axis, direction)), ca.dot(axis, direction)),
            ca.atan2(ca.norm_2(ca.cross(axis, near)), ca.dot(axis, near)),
        )
        theta1, phi = torch_angles(SYMBOLIC_OPS, direction, q_euler[1], phi_euler)
    corrected = arm_position_ik(
        SYMBOLIC_OPS, geometry, theta1, phi, q_euler[5], target, ca.sign(q_euler[3])
    )
    inputs = [state, h, v, a, ddot, dddot, target, direction, along, threshold]
    inputs += [angle_threshold, correct, omega1]
    off = ca.logic_or(error > threshold, angle_error > angle_threshold)
    use_ik = ca.logic_and(correct > 0, off)
    q_next = ca.if_else(use_ik, ca.vertcat(*corrected), q_euler)
    return ca.Function(
        f"mwr_step_{orientation}",
        inputs,
        # dense outputs: the buffer interface sees nonzeros only, and ω1 = ω5 = 0 are structural
        [
            ca.densify(ca.vertcat(q_next, t + h)),
            ca.densify(ca.vertcat(rates, acceleration, error, use_ik, angle_error)),
        ],
        list(_INPUTS),
        ["x_next", "info"],
        {"cse": True},
    )


class _ChunkRunner:
    """``steps`` steps at once: the compiled C loop (:mod:`mwr_opt.compiled`) where it
    builds, else the CasADi ``mapaccum`` of the step through its zero-copy buffer interface.

    Inputs and outputs live in numpy arrays owned by the runner; CasADi's
    column-major (rows × steps) layout is a row-major (steps × rows) array, which is
    also the C loop's layout. ``compiled``: whether the C loop runs the steps.
    """

    def __init__(self, geometry: Geometry, orientation: str, steps: int) -> None:
        step = step_function(geometry, orientation)
        self.steps = steps
        self.x = np.zeros(7)
        self.h = np.zeros(steps)
        self.v, self.a, self.ddot, self.dddot, self.target, self.direction, self.along = (
            np.zeros((steps, 3)) for _ in range(7)
        )
        self.threshold, self.angle_threshold, self.correct, self.omega1 = (
            np.zeros(steps) for _ in range(4)
        )
        self.states = np.zeros((steps, 7))
        self.info = np.zeros((steps, _INFO_ROWS))
        self.path_time_s = 0.0  # spent evaluating the seam path for the steps [s]
        inputs = [getattr(self, name) for name in _INPUTS]
        loop = compiled_loop(step)  # the same steps in C where a compiler is present
        self.compiled = loop is not None
        self._evaluate: Callable[[], object]
        if loop is not None:
            self._evaluate = loop.bind(steps, self.x, inputs[1:], self.states, self.info)
            return
        function = step.mapaccum("mwr_steps", steps)
        self._function = function  # the buffer refers to it: keep it alive
        self._buffer, self._evaluate = function.buffer()
        # CasADi's stubs do not know the one-argument (memoryview) overloads
        buffer: Any = self._buffer
        for i, array in enumerate(inputs):
            buffer.set_arg(i, memoryview(array))
        buffer.set_res(0, memoryview(self.states))  # type: ignore[arg-type]
        buffer.set_res(1, memoryview(self.info))  # type: ignore[arg-type]

    def run(
        self,
        x: np.ndarray,
        h: float,
        path: SeamPath,
        speed: float,
        thresholds: tuple[float, float],
        correct: bool,
        theta1_rate: Theta1Rate | None = None,
    ) -> dict[str, np.ndarray]:
        """Steps from state x = [q; t] along ``path`` at ``speed`` [m/s]; per-step arrays.

        thresholds: (position [m], angle [rad]) errors that trigger the correction.
        The arrays are copies, one row per step. theta1_rate: the mean θ1 rate over
        each step (h = 0: at the time), see :data:`Theta1Rate`.
        """
        self.x[:] = x
        times = x[6] + h * np.arange(self.steps)
        self.omega1[:] = 0.0 if theta1_rate is None else theta1_rate(times, h)
        self.h[:] = h
        # the step's start and end times as the loop accumulates them, t ← t + h
        clock = np.add.accumulate(np.concatenate([[x[6]], np.full(self.steps, h)]))
        arc = speed * clock  # the steps' start (arc[:-1]) and end (arc[1:]) places
        begun = time.perf_counter()
        sampled = path.samples(arc)
        self.v[:] = sampled.tangent[:-1] * speed
        self.a[:] = sampled.curvature[:-1] * speed**2
        self.target[:] = sampled.position[1:]
        if path.orientation == "seam":  # ("hold": the step reads no direction)
            self.ddot[:] = sampled.direction_rate[:-1] * speed
            if self.steps >= 2:  # d'' from the steps' own d'
                self.dddot[:] = np.gradient(sampled.direction_rate, arc, axis=0)[:-1] * speed**2
            else:
                self.dddot[:] = path.direction_acceleration(arc[:-1]) * speed**2
            self.direction[:] = sampled.direction[1:]
            self.along[:] = sampled.tangent[1:] * speed
        self.path_time_s += time.perf_counter() - begun
        self.threshold[:], self.angle_threshold[:] = thresholds
        self.correct[:] = float(correct)
        self._evaluate()
        info = self.info.copy()
        return {
            "x_next": self.states.copy(),
            "qd": info[:, :6],
            "qdd": info[:, 6:12],
            "error": info[:, 12],
            "used_ik": info[:, 13] > 0.5,
            "angle_error": info[:, 14],
            "h": np.full(self.steps, h),
        }


@functools.lru_cache(maxsize=64)
def _runner(geometry: Geometry, orientation: str, steps: int) -> _ChunkRunner:
    return _ChunkRunner(geometry, orientation, steps)


def _chunk_within_limits(
    limits: Limits, chunk: dict[str, np.ndarray], check_velocity: bool
) -> bool:
    """Fast check that a chunk stays finite, regular and inside the position (and velocity) limits.

    Regular: |cos θ1| and |sin θ3| at least ``SINGULAR_TOLERANCE``; without that
    check a loop that does not check the velocities would crawl on towards a
    singularity in ever smaller steps.
    """
    q, qd = chunk["x_next"][:, :6], chunk["qd"]
    with np.errstate(invalid="ignore"):
        inside = np.all((q >= limits.position_min) & (q <= limits.position_max))
        inside &= np.all(np.abs(np.cos(q[:, 1])) >= SINGULAR_TOLERANCE)
        inside &= np.all(np.abs(np.sin(q[:, 3])) >= SINGULAR_TOLERANCE)
        if check_velocity:
            inside &= np.all((qd >= limits.velocity_min) & (qd <= limits.velocity_max))
        else:
            inside &= np.all(np.isfinite(qd))
    return bool(inside)


def _chunk_plan(remaining: float, step: float) -> tuple[int, float]:
    """(number of steps, step time) for the next chunk; a last short step ends the seam."""
    full = math.floor(remaining / step * (1 + 1e-12))
    if full and 0.0 < remaining - full * step < SLIVER * step:  # the last full step takes it
        return (1, remaining) if full == 1 else (min(CHUNK, full - 1), step)
    return (min(CHUNK, full), step) if full else (1, remaining)


def plan_screw(problem: Problem, path: SeamPath, options: PlanOptions) -> StrategyResult:
    """The paper's ``screw`` strategy: screw steps, no correction (it drifts by design)."""
    return _stepping_result(problem, path, options, correct=False)


def plan_hybrid(problem: Problem, path: SeamPath, options: PlanOptions) -> StrategyResult:
    """The paper's ``hybrid`` strategy: screw steps, the IK correction at the threshold."""
    return _stepping_result(problem, path, options, correct=True)


def _stepping_result(
    problem: Problem, path: SeamPath, options: PlanOptions, correct: bool
) -> StrategyResult:
    speed = problem.seam.speed
    tracked = track_steps(
        problem,
        path,
        speed,
        step_of(problem, path, speed),
        correct=correct,
        progress=options.progress,
    )
    return StrategyResult(
        samples=tracked,
        arc=speed * tracked.t,
        ik_calls=tracked.ik_calls,
        phase_times_s={
            "seam path": tracked.path_time_s,
            "stepping": tracked.loop_time_s - tracked.path_time_s,
        },
    )


def track_steps(
    problem: Problem,
    path: SeamPath,
    speed: float,
    step: float,
    *,
    correct: bool,
    check_velocity: bool = True,
    theta1_rate: Theta1Rate | None = None,
    progress: Callable[[float], None] | None = None,
) -> TrackedPath:
    """Screw steps along ``path`` at ``speed`` [m/s] every ``step`` [s], corrected if ``correct``.

    Stops at the first sample that is unreachable, singular or outside a
    position limit, or (with ``check_velocity``) a velocity limit; the samples
    before it are kept and the status says what happened. theta1_rate: the
    optimal pipeline's use of the vertical torch's redundancy (see
    :func:`step_function`); progress: called with the planned fraction of the
    seam after each chunk.
    """
    started = time.perf_counter()
    geometry, settings, limits = problem.geometry, problem.planner, problem.limits
    check_step_count(problem, path, speed, step)
    duration = path.length / speed
    thresholds = (
        (settings.error_threshold, settings.angle_threshold) if correct else (math.inf, math.inf)
    )
    orientation = path.orientation
    assert problem.start_q is not None  # plan() has found the start
    x = np.append(problem.start_q, 0.0)
    chunks: list[dict[str, np.ndarray]] = []
    taken = 0

    path_time = 0.0

    def run(runner: _ChunkRunner, state: np.ndarray, h: float) -> dict[str, np.ndarray]:
        nonlocal path_time
        before = runner.path_time_s
        chunk = runner.run(state, h, path, speed, thresholds, correct, theta1_rate)
        path_time += runner.path_time_s - before
        return chunk

    while duration - x[6] > 1e-9 * step:  # (a sliver was taken by the step before)
        steps, h = _chunk_plan(duration - x[6], step)
        chunk = run(_runner(geometry, orientation, steps), x, h)
        # step (2): no θ2/θ3 increment may exceed max_step_angle. Steps before the
        # first one that would are kept; from there, one nominal step is split.
        with np.errstate(invalid="ignore"):
            angles = h * np.abs(chunk["qd"][:, 2:4]).max(axis=1)
        too_large = angles > settings.max_step_angle
        if too_large.any():
            first = int(np.argmax(too_large))
            if first > 0:
                chunk = {name: value[:first] for name, value in chunk.items()}
            elif math.isfinite(angles[0]):
                # near a singularity one step may need very many pieces: run at most
                # CHUNK of them per pass (the rest of the step is planned next pass)
                pieces = math.ceil(angles[0] / settings.max_step_angle)
                chunk = run(_runner(geometry, orientation, min(pieces, CHUNK)), x, h / pieces)
            else:  # infinite rates (an exactly singular state): keep the step, stop below
                chunk = {name: value[:1] for name, value in chunk.items()}
        chunks.append(chunk)
        taken += len(chunk["h"])
        if taken > MAX_STEPS:  # split steps near a singular set, or a tiny max_step_angle
            raise too_much_work(
                problem,
                "planner.max_step_angle",
                taken,
                MAX_STEPS,
                f"steps (each θ2/θ3 change at most planner.max_step_angle; reached at "
                f"{path.where(speed * float(chunk['x_next'][-1, 6]))})",
            )
        x = chunk["x_next"][-1]
        if progress is not None:
            progress(min(1.0, x[6] / duration))
        if not _chunk_within_limits(limits, chunk, check_velocity):
            break

    states = np.vstack([np.append(problem.start_q, 0.0)[None, :], *(c["x_next"] for c in chunks)])
    final = _runner(geometry, orientation, 1).run(
        x, 0.0, path, speed, (math.inf, math.inf), False, theta1_rate
    )
    qd = np.vstack([*(c["qd"] for c in chunks), final["qd"]])
    qdd = np.vstack([*(c["qdd"] for c in chunks), final["qdd"]])
    used = np.concatenate([[False], *(c["used_ik"] for c in chunks)])
    error_before = np.concatenate([[0.0], *(c["error"] for c in chunks)])
    step_sizes = np.concatenate([[0.0], *(c["h"] for c in chunks)])
    t, q = states[:, 6], states[:, :6]

    violation = first_violation(limits, path, speed, t, q, qd if check_velocity else None)
    count = len(t) if violation is None else max(1, violation.sample)
    return TrackedPath(
        t=t[:count],
        q=q[:count],
        qd=finite_or_zero(qd[:count]),
        qdd=finite_or_zero(qdd[:count]),
        ik_used=used[:count],
        corrections=_corrections(geometry, q[:count], qd, step_sizes, used[:count], error_before),
        status=PlanStatus.COMPLETE if violation is None else violation.status,
        message="" if violation is None else violation.message,
        loop_time_s=time.perf_counter() - started,
        path_time_s=path_time,
    )


def _corrections(
    geometry: Geometry,
    q: np.ndarray,
    qd: np.ndarray,
    step_sizes: np.ndarray,
    used: np.ndarray,
    error_before: np.ndarray,
) -> Corrections:
    """The samples where the IK replaced the screw step, their errors and jumps."""
    samples = np.flatnonzero(used)
    if samples.size == 0:
        return Corrections.none()
    # the screw step the correction replaced, recomputed with the loop's own arithmetic
    q_euler = q[samples - 1] + step_sizes[samples, None] * qd[samples - 1]
    # one FK call for both (row by row, the same numbers as two calls)
    corrected, drifted = np.split(
        contract_points(geometry, np.vstack([q[samples], q_euler]))["tcp"], 2
    )
    return Corrections(
        sample=samples.astype(np.int64),
        error_before=error_before[samples],
        jump=np.linalg.norm(corrected - drifted, axis=1),
        q_jump=q[samples] - q_euler,
    )
