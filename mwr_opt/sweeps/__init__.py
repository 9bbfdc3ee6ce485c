"""Parameter sweeps: plan, or only check, a problem at every point of a grid or a random sample.

A sweep sets entries of a problem at key paths (:func:`mwr_opt.problem.with_values`,
e.g. ``"limits.velocity[3]"``) to values from a grid (every combination) or a
random sample, and evaluates every point, by Eq. 4 along the reference path
(``feasibility_only``) or by a full plan. Each point gives one row
(:data:`RESULT_COLUMNS` after the parameters); a point that fails gives a row
with ``ok = False`` and the message, it never stops the sweep. Points run on
local processes (default, all cores), serially, or on a Dask cluster; with an
output file every finished row goes at once to a journal ``OUT.jsonl``, so an
interrupt or a crash loses no finished point and ``resume`` runs only the
missing ones.

Modules:

- :mod:`~mwr_opt.sweeps.parameters`: ``--set`` expressions, parameters, the points;
- :mod:`~mwr_opt.sweeps.evaluate`: one point's result row;
- :mod:`~mwr_opt.sweeps.columns`: the columns of the rows;
- :mod:`~mwr_opt.sweeps.executors`: where the points run (serial, processes, Dask),
  timeouts and dead workers;
- :mod:`~mwr_opt.sweeps.journal`: the journal and the results file;
- :mod:`~mwr_opt.sweeps.run`: :func:`sweep`;
- :mod:`~mwr_opt.sweeps.errors`: the errors.
"""

from __future__ import annotations

from mwr_opt.sweeps.columns import RESULT_COLUMNS
from mwr_opt.sweeps.errors import FORMS as FORMS
from mwr_opt.sweeps.errors import SweepError, SweepInterrupted, SweepIOError
from mwr_opt.sweeps.evaluate import PointSettings, evaluate_point
from mwr_opt.sweeps.executors import EXECUTORS, TIMEOUT_STATUS, WORKER_DIED_STATUS
from mwr_opt.sweeps.journal import JOURNAL_FORMAT as JOURNAL_FORMAT
from mwr_opt.sweeps.journal import JOURNAL_SUFFIX as JOURNAL_SUFFIX
from mwr_opt.sweeps.journal import RESULT_SUFFIXES as RESULT_SUFFIXES
from mwr_opt.sweeps.journal import journal_path, read_journal, results_frame
from mwr_opt.sweeps.parameters import MAX_POINTS as MAX_POINTS
from mwr_opt.sweeps.parameters import MODES, Parameter, Point, make_points, parse_assignment
from mwr_opt.sweeps.run import sweep

__all__ = [
    "EXECUTORS",
    "MODES",
    "RESULT_COLUMNS",
    "TIMEOUT_STATUS",
    "WORKER_DIED_STATUS",
    "Parameter",
    "Point",
    "PointSettings",
    "SweepError",
    "SweepIOError",
    "SweepInterrupted",
    "evaluate_point",
    "journal_path",
    "make_points",
    "parse_assignment",
    "read_journal",
    "results_frame",
    "sweep",
]
