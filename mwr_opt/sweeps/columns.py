"""The columns of a sweep's result rows and of its results file.

Each point gives one row: ``point_id``, ``index``, the swept parameters, then
:data:`RESULT_COLUMNS`.
"""

from __future__ import annotations

RESULT_COLUMNS = (
    "ok",
    "feasible",
    "status",
    "requested_speed_m_s",
    "fastest_speed_m_s",
    "weld_speed_m_s",
    "duration_s",
    "nlp_speed_m_s",
    "retimed_duration_s",
    "max_error_m",
    "ik_calls",
    "binding_joint",
    "binding_side",
    "binding_s_m",
    "binding_place",
    "solve_time_s",
    "error_type",
    "message",
)
"""The columns of a result row after ``point_id``, ``index`` and the parameters.

ok: the point was evaluated (False: it failed, see error_type and message);
feasible: the requested weld speed can be held (missing when not ok); status:
"feasible", "infeasible" (the limits cannot hold the speed; for a weld job also
a process that cannot be welded as asked, or a jerk-limited weld the acceleration
and jerk limits cannot follow), the status of a plan that stopped early (e.g.
"position_limit") or "error";
requested_speed_m_s: the seam speed [m/s] (a weld job: of the seam with the least
speed margin, which binding_place names, "seam 2"); fastest_speed_m_s: the fastest
constant weld speed [m/s]: Eq. 4 along the reference path (θ1 fixed) for
``feasibility_only``, ``track`` plans and the paper's strategies, the weld
speed of ``min_time`` plans, the fastest speed an InfeasibleError names;
weld_speed_m_s: the fastest speed along the seam of the executed trajectory
[m/s] (full plans only; for ``optimal`` the servo trajectory's: its ramps may
keep a short seam below the speed the limits allow); duration_s: the executed
trajectory's duration [s] (full plans; ``optimal``: the servo trajectory's);
nlp_speed_m_s, retimed_duration_s: the intermediate stages of ``optimal``, the
NLP's constant speed [m/s] and TOPP-RA's duration [s]; max_error_m: the
largest TCP distance to the seam [m] of the executed trajectory (feasibility
only: of the reference path at the requested speed); ik_calls: IK corrections;
binding_joint, binding_side ("min"/"max"), binding_s_m: the velocity limit
that stops a faster weld and where along the seam [m] (``optimal`` plans: the
NLP segment with the smallest speed margin, its middle), binding_place: that
place in words with the seam's piece ("blend 1 of the polyline, s = 390 mm");
solve_time_s: wall
time of the point [s]; error_type: the exception's class name when not ok;
message: the error, or why the point is infeasible.

Eq. 4 with θ1 fixed is what ``feasibility_only`` decides on; a ``track`` NLP
that turns θ1 (a vertical torch's redundancy) can hold a speed above it, so a
full plan may be feasible where ``feasibility_only`` says infeasible.
"""

_FLOAT_COLUMNS = (
    "requested_speed_m_s",
    "fastest_speed_m_s",
    "weld_speed_m_s",
    "duration_s",
    "nlp_speed_m_s",
    "retimed_duration_s",
    "max_error_m",
    "binding_s_m",
    "solve_time_s",
)
_TEXT_COLUMNS = (
    "point_id",
    "status",
    "binding_joint",
    "binding_side",
    "binding_place",
    "error_type",
    "message",
)
