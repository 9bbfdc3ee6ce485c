"""Controller exports of a solution's servo trajectory: the package's public names.

:func:`export_solution` writes CSV, Parquet, a ``trajectory_msgs/msg/JointTrajectory``
as YAML, or a ROS 2 bag (MCAP); :func:`decimate` judges a rate the way a joint trajectory
controller replays it. See :mod:`mwr_opt.exports.run`, :mod:`~mwr_opt.exports.decimate`,
:mod:`~mwr_opt.exports.tables` and :mod:`~mwr_opt.exports.ros`.
"""

from mwr_opt.exports.decimate import LIMIT_TOLERANCE, Decimation, decimate, knot_indices
from mwr_opt.exports.errors import ExportError, RateError
from mwr_opt.exports.ros import BAG_TOPICS
from mwr_opt.exports.run import (
    DEFAULT_RATE_HZ,
    FORMATS,
    ExportReport,
    check_export_path,
    export_solution,
)
from mwr_opt.exports.tables import COLUMN_UNITS

__all__ = [
    "BAG_TOPICS",
    "COLUMN_UNITS",
    "DEFAULT_RATE_HZ",
    "FORMATS",
    "LIMIT_TOLERANCE",
    "Decimation",
    "ExportError",
    "ExportReport",
    "RateError",
    "check_export_path",
    "decimate",
    "export_solution",
    "knot_indices",
]
