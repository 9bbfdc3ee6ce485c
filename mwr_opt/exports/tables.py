"""The servo samples as a table: CSV (``.csv``) and Parquet (``.parquet``) files.

One row per exported sample (every servo sample, or the knots of a rate), the columns in
this order, units in the names (joint names :data:`mwr_opt.coordinates.JOINT_NAMES`, as in
the URDF of ``mwr-opt urdf``):

=============================== =========================================================
column                          value
=============================== =========================================================
``t[s]``                        time from the start of the motion [s]
``y[m]``, ``theta1[rad]``, …    joint positions q
``y_vel[m/s]``, …               joint velocities q̇ [m/s, rad/s]
``y_acc[m/s^2]``, …             joint accelerations q̈ [m/s², rad/s²]
``phase``                       the phase name (:data:`mwr_opt.solution.PHASES`)
``arc_on``                      whether the arc burns (dwell, weld: true)
``seam``                        the index of the seam in a weld job (0 for one seam)
``tcp_x[m]`` … ``tcp_z[m]``     the TCP (torch tip) in world coordinates, contract FK [m]
``torch_x[1]`` … ``torch_z[1]`` the torch direction, a unit vector (wrist → tip)
=============================== =========================================================

CSV: a header row, then numbers in Python's shortest round-trip form (a float64 read back
is the float64 written), ``arc_on`` as ``True``/``False``. Parquet: the same columns
(``phase`` dictionary-encoded), each field's ``unit`` in its field metadata, and the
schema metadata key ``mwr_opt`` holding a JSON object: the units, joint names, the
solution's provenance, the servo rate and the exported rate, and the decimation error.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mwr_opt.coordinates import JOINT_NAMES, JOINT_UNITS
from mwr_opt.files import replacing
from mwr_opt.problem import Geometry
from mwr_opt.robot import contract_points
from mwr_opt.solution import ARC_ON, PHASES, ServoSamples

__all__ = ["COLUMN_UNITS", "sample_columns", "write_csv", "write_parquet"]

_AXES = ("x", "y", "z")

COLUMN_UNITS: dict[str, str] = {
    "t[s]": "s",
    **{f"{name}[{unit}]": unit for name, unit in zip(JOINT_NAMES, JOINT_UNITS, strict=True)},
    **{
        f"{name}_vel[{unit}/s]": f"{unit}/s"
        for name, unit in zip(JOINT_NAMES, JOINT_UNITS, strict=True)
    },
    **{
        f"{name}_acc[{unit}/s^2]": f"{unit}/s^2"
        for name, unit in zip(JOINT_NAMES, JOINT_UNITS, strict=True)
    },
    "phase": "",
    "arc_on": "",
    "seam": "",
    **{f"tcp_{axis}[m]": "m" for axis in _AXES},
    **{f"torch_{axis}[1]": "1" for axis in _AXES},
}
"""The columns in order and the unit of each ("" for a name, flag or index; "1": dimensionless)."""


def sample_columns(
    servo: ServoSamples, geometry: Geometry, rows: np.ndarray
) -> dict[str, np.ndarray]:
    """The table's columns (:data:`COLUMN_UNITS` order) at the servo samples ``rows`` (R,)."""
    t = servo.t[rows]
    q, qd, qdd = servo.q[rows], servo.qd[rows], servo.qdd[rows]
    phase = servo.phases()[rows]
    seam = np.zeros(len(rows), dtype=np.int64) if servo.seam is None else servo.seam[rows]
    points = contract_points(geometry, q)
    values: list[np.ndarray] = [
        t - servo.t[0],
        *q.T,
        *qd.T,
        *qdd.T,
        np.array(PHASES, dtype=object)[phase],
        np.isin(phase, sorted(ARC_ON)),
        seam.astype(np.int64),
        *points["tcp"].T,
        *points["t"].T,
    ]
    return dict(zip(COLUMN_UNITS, values, strict=True))


def write_csv(path: Path, columns: dict[str, np.ndarray]) -> None:
    """Write ``columns`` to ``path`` as CSV, atomically."""
    import pandas as pd

    frame = pd.DataFrame(columns)
    with replacing(path) as temporary:
        frame.to_csv(temporary, index=False, lineterminator="\n")


def write_parquet(path: Path, columns: dict[str, np.ndarray], metadata: dict[str, Any]) -> None:
    """Write ``columns`` to ``path`` as Parquet, atomically, with units and ``metadata``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    fields, arrays = [], []
    for name, values in columns.items():
        array = (
            pa.array(values.astype(str)).dictionary_encode()
            if name == "phase"
            else pa.array(values)
        )
        unit = COLUMN_UNITS[name]
        fields.append(pa.field(name, array.type, metadata={"unit": unit} if unit else None))
        arrays.append(array)
    schema = pa.schema(fields, metadata={"mwr_opt": json.dumps(metadata, allow_nan=False)})
    table = pa.Table.from_arrays(arrays, schema=schema)
    with replacing(path) as temporary:
        pq.write_table(table, temporary, compression="zstd")
