"""A jerk-limited path motion's servo samples from its tables: numpy, and the same in C.

A motion (:class:`~mwr_opt.servo_store.PathMotion`) is a table of constant-jerk
phases of the path coordinate σ(t), sampled every servo period, and the path's
cubic spline q(σ). A sample is σ, σ̇, σ̈ from its phase (:func:`constant_jerk`),
σ clipped onto the path and σ̇ ≥ 0, then q, q', q'' from the spline and q̇, q̈ by
the chain rule (:func:`chain_rule`). :func:`evaluate_numpy` does that with numpy
and scipy in passes over whole arrays (about a dozen temporaries of (B, 18) per
block); the kernel does it in C in one pass, sample by sample, from the same
formulas: CasADi generates the C of :func:`constant_jerk` and :func:`chain_rule`,
the spline's polynomials are summed in scipy's order (``PPoly``: from the lowest
power up, the powers of σ − knot by repeated products), and a small C driver finds
each sample's phase and spline interval as numpy's ``searchsorted`` and scipy's
interval search do and clips as numpy does. Compiled without fused multiply-adds,
it gives numpy's numbers; it is checked against numpy before use.

:func:`evaluate` uses the kernel where it is compiled and numpy otherwise. The
library holds no problem data (the tables are its inputs), so one library serves
every motion; it is built once with the system's C compiler into the user's cache
directory (:func:`mwr_opt.compiled.cached_library`) and is absent where there is
no compiler or the cache directory cannot be written.
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from scipy.interpolate import PPoly

if TYPE_CHECKING:
    import casadi as ca

__all__ = [
    "Extremes",
    "MotionTables",
    "ServoKernel",
    "chain_rule",
    "constant_jerk",
    "evaluate",
    "evaluate_numpy",
    "evaluate_phases",
    "kernel",
    "stacked_spline",
]

COLUMNS = 18
"""Columns of a motion's stacked spline: q, q', q'' of the six coordinates."""

TOLERANCE = 1e-12
"""Largest difference (absolute and relative) the load check allows against numpy."""

Samples = tuple[np.ndarray, ...]
"""t, σ, σ̇, σ̈ (B,) and q, q̇, q̈ (B, 6) of B samples [s, m, m/s, m/s², m, rad, /s, /s²]."""


class MotionTables(Protocol):
    """What a motion's samples are evaluated from (see :class:`~mwr_opt.servo_store.PathMotion`):
    period and duration [s], phases (P, 5), knots (N,) and the stacked spline
    (:func:`stacked_spline`)."""

    @property
    def period(self) -> float: ...
    @property
    def duration(self) -> float: ...
    @property
    def phases(self) -> np.ndarray: ...
    @property
    def knots(self) -> np.ndarray: ...
    @property
    def stacked(self) -> PPoly: ...


def constant_jerk(dt: Any, jerk: Any, p0: Any, v0: Any, a0: Any) -> tuple[Any, Any, Any]:
    """σ [m], σ̇ [m/s], σ̈ [m/s²] ``dt`` [s] into a phase of constant ``jerk`` [m/s³] that
    starts at (p0, v0, a0); numpy arrays or CasADi expressions (the cube as two products,
    which both evaluate alike)."""
    square = dt * dt
    position = p0 + v0 * dt + a0 * square / 2 + jerk * (dt * square) / 6
    velocity = v0 + a0 * dt + jerk * square / 2
    acceleration = a0 + jerk * dt
    return position, velocity, acceleration


def chain_rule(first: Any, second: Any, speed: Any, acceleration: Any) -> tuple[Any, Any]:
    """q̇ = q'(σ)·σ̇ and q̈ = q''(σ)·σ̇² + q'(σ)·σ̈ from the path's derivatives ``first``,
    ``second`` and σ's ``speed`` [m/s] and ``acceleration`` [m/s²] (numpy arrays that
    broadcast, or CasADi expressions)."""
    return first * speed, second * (speed * speed) + first * acceleration


def evaluate_phases(phases: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, ...]:
    """σ, σ̇, σ̈, σ⃛ (S,) at ``times`` (S,) [s] of a table of constant-jerk phases.

    phases: (P, 5) each phase's start time [s] (increasing), jerk [m/s³] and the
    state at its start: σ [m], σ̇ [m/s], σ̈ [m/s²]. A time before the first start
    is evaluated on the first phase.
    """
    starts = phases[:, 0]
    index = np.clip(np.searchsorted(starts, times, side="right") - 1, 0, len(starts) - 1)
    if len(index) and index.min() == index.max():  # one phase (a block of a cruise): scalars
        jerk, p0, v0, a0 = phases[index[0], 1:5]
        dt = times - starts[index[0]]
    else:
        jerk, p0, v0, a0 = (phases[:, i][index] for i in range(1, 5))
        dt = times - starts[index]
    position, velocity, acceleration = constant_jerk(dt, jerk, p0, v0, a0)
    return position, velocity, acceleration, np.broadcast_to(jerk, dt.shape)


def stacked_spline(coefficients: np.ndarray, knots: np.ndarray) -> PPoly:
    """q(σ), q'(σ) and q''(σ) side by side (18 columns) of the cubic spline with
    ``coefficients`` (4, N−1, 6) (highest power first) and ``knots`` (N,): one call
    evaluates all three.

    The derivatives are the spline's own (``PPoly.derivative``), their polynomials
    padded with leading zero coefficients: scipy sums a polynomial's terms from the
    lowest power up, so the padding adds zeros to the values each derivative's own
    evaluation gives.
    """
    path = PPoly.construct_fast(coefficients, knots)
    first = path.derivative()
    second = first.derivative()
    zero = np.zeros((1, *path.c.shape[1:]))
    table = np.concatenate(
        [path.c, np.vstack([zero, first.c]), np.vstack([zero, zero, second.c])], axis=2
    )
    return PPoly.construct_fast(np.ascontiguousarray(table), knots)


def evaluate_numpy(motion: MotionTables, samples: np.ndarray, joints: bool = True) -> Samples:
    """The samples numbered ``samples`` (B,) (integers; t = k·period, σ held after the
    duration) with numpy and scipy: :func:`evaluate_phases`, one call of the stacked
    spline, :func:`chain_rule`. Without ``joints``, q, q̇ and q̈ are empty (B, 0)."""
    times = np.asarray(samples, dtype=np.int64) * motion.period
    path, speed, path_acceleration, _ = evaluate_phases(
        motion.phases, np.minimum(times, motion.duration)
    )
    path = np.clip(path, motion.knots[0], motion.knots[-1])
    speed = np.maximum(speed, 0.0)
    if not joints:
        empty = np.empty((len(times), 0))
        return times, path, speed, path_acceleration, empty, empty, empty
    values = motion.stacked(path)
    first = values[:, 6:12]
    qd, qdd = chain_rule(first, values[:, 12:], speed[:, None], path_acceleration[:, None])
    return times, path, speed, path_acceleration, np.ascontiguousarray(values[:, :6]), qd, qdd


def evaluate(
    motion: MotionTables,
    samples: np.ndarray,
    joints: bool = True,
    extremes: Extremes | None = None,
) -> Samples:
    """The samples numbered ``samples`` (B,) (integers) as :func:`evaluate_numpy` gives
    them, by the compiled kernel where there is one; their rates taken into ``extremes``
    where given (:meth:`Extremes.add`)."""
    _check_extremes(extremes, joints)
    compiled = kernel()
    if compiled is not None:
        return compiled.evaluate(motion, samples, joints, extremes)
    evaluated = evaluate_numpy(motion, samples, joints)
    if extremes is not None:
        extremes.add(evaluated[5], evaluated[6])
    return evaluated


def _check_extremes(extremes: Extremes | None, joints: bool) -> None:
    if extremes is not None and not joints:
        raise ValueError("the rates' extremes need the joints evaluated (joints=True)")


@dataclass(eq=False)
class Extremes:
    """The largest and smallest q̇, q̈ and step of q̈ of each joint over the samples taken in.

    values: (2, 3, 6) the largest (``high``) then the smallest (``low``), rows q̇
    [m/s, rad/s], q̈ [m/s², rad/s²] and the step q̈_k − q̈_(k−1) between consecutive
    samples (across blocks too), −inf and +inf before any; previous: (6,) the last q̈;
    taken: (1,) how many samples were taken in. Samples are taken in order, block by
    block (:meth:`add`, or the kernel in place, which gives the same numbers).
    """

    values: np.ndarray = field(
        default_factory=lambda: np.stack([np.full((3, 6), -np.inf), np.full((3, 6), np.inf)])
    )
    previous: np.ndarray = field(default_factory=lambda: np.zeros(6))
    taken: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))

    @property
    def high(self) -> np.ndarray:
        """(3, 6) the largest q̇, q̈ and step of q̈ of each joint."""
        return self.values[0]

    @property
    def low(self) -> np.ndarray:
        """(3, 6) the smallest q̇, q̈ and step of q̈ of each joint."""
        return self.values[1]

    def add(self, qd: np.ndarray, qdd: np.ndarray) -> None:
        """Take in the next samples' q̇, q̈ (B, 6)."""
        if not len(qdd):
            return
        if self.taken[0]:
            steps = np.diff(qdd, axis=0, prepend=self.previous[None])
        else:
            steps = np.diff(qdd, axis=0)
        for row, rates in enumerate((qd, qdd, steps)):
            if len(rates):
                self.high[row] = np.maximum(self.high[row], _column_reduce(np.maximum, rates))
                self.low[row] = np.minimum(self.low[row], _column_reduce(np.minimum, rates))
        self.previous[:] = qdd[-1]
        self.taken[0] += len(qdd)


_FOLD = 64
"""Rows folded side by side by :func:`_column_reduce` (a wide last axis reduces fast)."""


def _column_reduce(ufunc: np.ufunc, values: np.ndarray) -> np.ndarray:
    """``ufunc.reduce(values, axis=0)`` (6,) of (B, 6) ≥ 1 rows, with ``_FOLD`` rows side by
    side (numpy reduces a short last axis slowly); exact for maximum and minimum."""
    whole = len(values) - len(values) % _FOLD
    parts = values[whole:]
    if whole:
        folded = ufunc.reduce(values[:whole].reshape(-1, _FOLD * values.shape[1]), axis=0)
        parts = np.vstack([folded.reshape(_FOLD, values.shape[1]), parts])
    return ufunc.reduce(parts, axis=0)


_DRIVER = """
static void mwr_extend(double *high, double *low, double value) {{
  /* numpy's maximum and minimum, NaN propagating */
  if (value > *high || value != value) *high = value;
  if (value < *low || value != value) *low = value;
}}

static long long mwr_last_at_or_below(const double *x, long long n, long long stride,
                                      double value, long long hint) {{
  /* The last i in [0, n) with x[i*stride] <= value, else 0: numpy's
     searchsorted(x, value, side="right") - 1 clipped into [0, n - 1]. */
  long long low = 0, high = n, middle;
  if (hint >= 0 && hint < n && x[hint * stride] <= value &&
      (hint == n - 1 || value < x[(hint + 1) * stride]))
    return hint;
  while (low < high) {{
    middle = low + (high - low) / 2;
    if (x[middle * stride] <= value) low = middle + 1; else high = middle;
  }}
  return low > 0 ? low - 1 : 0;
}}

int mwr_servo(long long count, const long long *samples, double period, double duration,
              const double *phases, long long n_phases, const double *knots,
              long long n_knots, const double *table, double *t, double *arc,
              double *speed, double *acceleration, double *q, double *qd, double *qdd,
              double *extremes, double *previous, long long *taken) {{
  const casadi_real *arg[{sz_arg}];
  casadi_real *res[{sz_res}];
  casadi_int iw[{sz_iw} + 1];
  casadi_real w[{sz_w} + 1];
  long long b, j, phase = 0, cell = 0, cells = n_knots - 1;
  double time, held, dt, raw[3], s, v, local;
  for (j = 0; j < {sz_arg}; ++j) arg[j] = 0;
  for (j = 0; j < {sz_res}; ++j) res[j] = 0;
  for (b = 0; b < count; ++b) {{
    time = (double)samples[b] * period;
    held = (time != time || time <= duration) ? time : duration; /* numpy's minimum */
    phase = mwr_last_at_or_below(phases, n_phases, 5, held, phase);
    dt = held - phases[5 * phase];
    arg[0] = &dt;
    for (j = 0; j < 4; ++j) arg[1 + j] = phases + 5 * phase + 1 + j;
    res[0] = raw; res[1] = raw + 1; res[2] = raw + 2;
    if (mwr_servo_phase(arg, res, iw, w, 0)) return 1;
    /* numpy's clip and maximum, NaN propagating */
    s = (raw[0] != raw[0] || raw[0] > knots[0]) ? raw[0] : knots[0];
    s = (s != s || s < knots[n_knots - 1]) ? s : knots[n_knots - 1];
    v = (raw[1] != raw[1] || raw[1] >= 0.0) ? raw[1] : 0.0;
    if (t) t[b] = time;
    if (arc) arc[b] = s;
    if (speed) speed[b] = v;
    if (acceleration) acceleration[b] = raw[2];
    if (q || qd || qdd) {{
      cell = mwr_last_at_or_below(knots, n_knots, 1, s, cell);
      if (cell > n_knots - 2) cell = n_knots - 2;        /* the last knot: closed interval */
      local = s - knots[cell];
      arg[0] = &local; arg[1] = &v; arg[2] = raw + 2;
      for (j = 0; j < 4; ++j) arg[3 + j] = table + (j * cells + cell) * {columns};
      res[0] = q ? q + 6 * b : 0;
      res[1] = qd ? qd + 6 * b : 0;
      res[2] = qdd ? qdd + 6 * b : 0;
      if (mwr_servo_joints(arg, res, iw, w, 0)) return 1;
      if (extremes) {{ /* high (3, 6) then low (3, 6): rows qd, qdd, the step of qdd */
        for (j = 0; j < 6; ++j) {{
          mwr_extend(extremes + j, extremes + 18 + j, qd[6 * b + j]);
          mwr_extend(extremes + 6 + j, extremes + 24 + j, qdd[6 * b + j]);
          if (*taken)
            mwr_extend(extremes + 12 + j, extremes + 30 + j, qdd[6 * b + j] - previous[j]);
          previous[j] = qdd[6 * b + j];
        }}
        ++*taken;
      }}
    }}
  }}
  return 0;
}}
"""


def _functions() -> tuple[ca.Function, ca.Function]:
    """The per-sample CasADi functions: σ, σ̇, σ̈ of a phase, and q, q̇, q̈ of a spline cell.

    ``mwr_servo_phase(dt, jerk, p0, v0, a0)`` is :func:`constant_jerk`;
    ``mwr_servo_joints(s, σ̇, σ̈, c0, c1, c2, c3)`` evaluates the cell's 18 polynomials,
    coefficients c0 (the cube's) to c3 (the constant), at s = σ − knot as scipy does,
    then :func:`chain_rule`.
    """
    import casadi as ca

    dt, jerk, p0, v0, a0 = (ca.SX.sym(name) for name in ("dt", "jerk", "p0", "v0", "a0"))
    phase = ca.Function(
        "mwr_servo_phase", [dt, jerk, p0, v0, a0], list(constant_jerk(dt, jerk, p0, v0, a0))
    )
    s, speed, acceleration = ca.SX.sym("s"), ca.SX.sym("speed"), ca.SX.sym("acceleration")
    c = [ca.SX.sym(f"c{power}", COLUMNS) for power in range(4)]
    square = s * s
    # scipy's evaluate_poly1: res += c[k]·z from the constant up, z = 1, s, s·s, (s·s)·s
    # (it starts from res = 0 + c3, which differs from c3 only for c3 = −0)
    values = ((c[3] + c[2] * s) + c[1] * square) + c[0] * (square * s)
    qd, qdd = chain_rule(values[6:12], values[12:18], speed, acceleration)
    joints = ca.Function("mwr_servo_joints", [s, speed, acceleration, *c], [values[0:6], qd, qdd])
    return phase, joints


def _source() -> str:
    """The C source of the per-sample functions and of the driver around them."""
    import casadi as ca

    phase, joints = _functions()
    generator = ca.CodeGenerator("mwr_servo.c", {"with_header": False})
    generator.add(phase)
    generator.add(joints)
    return generator.dump() + _DRIVER.format(
        sz_arg=max(phase.sz_arg(), joints.sz_arg()),
        sz_res=max(phase.sz_res(), joints.sz_res()),
        sz_iw=max(phase.sz_iw(), joints.sz_iw()),
        sz_w=max(phase.sz_w(), joints.sz_w()),
        columns=COLUMNS,
    )


def _pointer(array: np.ndarray | None) -> ctypes.c_void_p:
    return ctypes.c_void_p(None if array is None else array.ctypes.data)


@dataclass(frozen=True, eq=False)
class ServoKernel:
    """The compiled servo kernel (``path``: its library); :meth:`evaluate` runs it."""

    path: Path
    _function: object  # the ctypes function mwr_servo (the library stays loaded with it)

    def evaluate(
        self,
        motion: MotionTables,
        samples: np.ndarray,
        joints: bool = True,
        extremes: Extremes | None = None,
    ) -> Samples:
        """The samples numbered ``samples`` (B,) (integers) of ``motion``, as
        :func:`evaluate_numpy` gives them; their rates taken into ``extremes``
        (:meth:`Extremes.add`) where given, in the same pass."""
        _check_extremes(extremes, joints)
        samples = np.ascontiguousarray(samples, dtype=np.int64)
        if samples.ndim != 1:
            raise ValueError(f"sample numbers (B,), got an array of shape {samples.shape}")
        phases = np.ascontiguousarray(motion.phases, dtype=float)
        knots = np.ascontiguousarray(motion.knots, dtype=float)
        table = np.ascontiguousarray(motion.stacked.c, dtype=float)
        if (
            phases.ndim != 2
            or phases.shape[0] < 1
            or phases.shape[1] != 5
            or knots.ndim != 1
            or len(knots) < 2
            or table.shape != (4, len(knots) - 1, COLUMNS)
        ):
            raise ValueError(
                "the servo kernel takes phases (P ≥ 1, 5), knots (N ≥ 2,) and a stacked "
                f"spline (4, N − 1, {COLUMNS})"
            )
        if extremes is not None and not (
            extremes.values.shape == (2, 3, 6)
            and extremes.previous.shape == (6,)
            and extremes.taken.shape == (1,)
            and extremes.values.dtype == extremes.previous.dtype == np.float64
            and extremes.taken.dtype == np.int64
            and all(
                array.flags.c_contiguous and array.flags.writeable
                for array in (extremes.values, extremes.previous, extremes.taken)
            )
        ):
            raise ValueError(
                "extremes of writeable, contiguous values (2, 3, 6), previous (6,) and taken (1,)"
            )
        count = len(samples)
        t, arc, speed, acceleration = (np.empty(count) for _ in range(4))
        width = 6 if joints else 0
        q, qd, qdd = (np.empty((count, width)) for _ in range(3))
        failed = self._function(  # type: ignore[operator]
            ctypes.c_longlong(count),
            _pointer(samples),
            ctypes.c_double(motion.period),
            ctypes.c_double(motion.duration),
            _pointer(phases),
            ctypes.c_longlong(len(phases)),
            _pointer(knots),
            ctypes.c_longlong(len(knots)),
            _pointer(table),
            *(_pointer(array) for array in (t, arc, speed, acceleration)),
            *(_pointer(array if joints else None) for array in (q, qd, qdd)),
            *(
                (_pointer(None),) * 3
                if extremes is None or not joints
                else (
                    _pointer(extremes.values),
                    _pointer(extremes.previous),
                    _pointer(extremes.taken),
                )
            ),
        )
        if failed:  # pragma: no cover - the generated functions have no failing path
            raise RuntimeError(f"the compiled servo kernel {self.path} failed")
        return t, arc, speed, acceleration, q, qd, qdd


def _load(path: Path) -> ServoKernel:
    function = ctypes.CDLL(str(path)).mwr_servo
    function.restype = ctypes.c_int
    return ServoKernel(path, function)


@dataclass(frozen=True)
class _Tables:
    """A motion's tables (:class:`MotionTables`)."""

    period: float
    duration: float
    phases: np.ndarray
    knots: np.ndarray
    stacked: PPoly


def _check_motion() -> _Tables:
    """A small motion with every kind of sample: before the first phase, across phases
    and spline cells, clipped to the path's end, at the end and held after it."""
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(20261215)
    knots = np.array([0.0, 0.01, 0.03, 0.05, 0.1])
    spline = CubicSpline(knots, rng.uniform(-1.0, 1.0, (len(knots), 6)))
    phases = np.array(
        [[0.05, 2.0, 0.0, 0.0, 0.0], [0.3, 0.0, 0.009, 0.09, 0.6], [0.5, -3.0, 0.04, 0.2, 0.6]]
    )
    return _Tables(0.013, 1.1, phases, knots, stacked_spline(spline.c, knots))


def _agrees(kernel: ServoKernel) -> bool:
    """Whether the library gives numpy's samples of :func:`_check_motion`."""
    motion = _check_motion()
    samples = np.concatenate([np.arange(90), [40, 7, 0, 23]])
    return all(
        np.allclose(got, want, rtol=TOLERANCE, atol=TOLERANCE)
        for got, want in zip(
            kernel.evaluate(motion, samples), evaluate_numpy(motion, samples), strict=True
        )
    )


@functools.lru_cache(maxsize=1)
def kernel() -> ServoKernel | None:
    """The compiled servo kernel, checked against numpy; None where it cannot be built."""
    from mwr_opt.compiled import cached_library

    return cached_library("mwr_servo", _source(), _load, _agrees)
