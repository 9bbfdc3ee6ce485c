"""Solution files: size, save and load time, peak memory while saving, before and after.

Three plans: the paper problem (``problems/paper_line.toml``), the two-seam job
(``problems/jobs/two_seams.toml``) and the 2 m seam of issue 13
(``long_seam_y`` with ``seam.length = 2`` and the vehicle's position limits at
±5 m), all ``optimal``. Each is written as

- ``npz v2`` (before): the format-2 layout, the servo samples as float64 arrays in
  an uncompressed archive (``np.savez``), as the writer of format 2 wrote it (its
  header built from the whole solution as Python lists, the arrays then dropped);
- ``json v2`` (before): ``json.dumps`` of the whole solution at once;
- ``npz v3`` (after): ``Solution.save`` (deflated members, the servo samples in
  their exact compact form; read back bit for bit, checked here);
- ``json v3`` (after): ``Solution.save``, refused above ``MAX_JSON_BYTES``.

Save and load times are the best of ``--repeat`` runs; the peak is tracemalloc's
while saving (numpy's buffers included), in a separate run (tracing slows the
JSON encoder), against the arrays' own bytes (the Solution's samples and the
servo t, q, q̇, q̈). A second table gives the deflate level's effect on the job's
NPZ (the part that stays raw: free moves and dwells).

Usage: ``python benchmarks/files.py [--markdown] [--repeat N] [--no-json-before]``
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from tables import format_table  # benchmarks/tables.py: the scripts run from this folder

REPO = Path(__file__).resolve().parents[1]
LONG_SEAM = {"seam.length": 2.0, "limits.position_max[0]": 5.0, "limits.position_min[0]": -5.0}

HEADER = (
    "plan",
    "format",
    "servo samples",
    "file [MB]",
    "save [s]",
    "load [s]",
    "save peak [MB]",
    "peak / arrays",
)
LEVELS_HEADER = ("deflate level", "job file [MB]", "save [s]", "load [s]")


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of this script."""
    parser = argparse.ArgumentParser(description="Solution file sizes and times, v2 and v3.")
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs (best is shown)")
    parser.add_argument(
        "--no-json-before", action="store_true", help="skip the slow one-shot JSON of format 2"
    )
    return parser


def _plans() -> dict[str, Any]:
    from mwr_opt.problem import load_problem, with_values
    from mwr_opt.strategies import plan

    long_seam = with_values(load_problem(REPO / "problems" / "long_seam_y.toml"), LONG_SEAM)
    return {
        "paper_line": plan(load_problem(REPO / "problems" / "paper_line.toml"), "optimal"),
        "two_seams (job)": plan(load_problem(REPO / "problems" / "jobs" / "two_seams.toml")),
        "long_seam_y 2 m": plan(long_seam, "optimal"),
    }


def _v2_npz(solution: Any, path: Path) -> None:
    """The format-2 writer as it was: the header from the whole solution as lists (the
    arrays then dropped from it), every array a member, np.savez (stored)."""
    import numpy as np

    from mwr_opt import solution_files

    header = solution_files.solution_to_dict(solution)
    header["format_version"] = 2
    arrays = {}
    for name in solution_files.SAMPLE_ARRAYS:
        header.pop(name)
        arrays[name] = getattr(solution, name)
    for part, specs in solution_files._PART_ARRAYS.items():
        if header.get(part) is not None:
            for key in specs:
                if header[part].pop(key) is not None:
                    arrays[f"{part}.{key}"] = getattr(getattr(solution, part), key)
    with open(path, "wb") as handle:
        np.savez(handle, header=np.array(json.dumps(header, allow_nan=False)), **arrays)


def _v2_json(solution: Any, path: Path) -> None:
    from mwr_opt import solution_files

    data = solution_files.solution_to_dict(solution)
    data["format_version"] = 2
    path.write_text(json.dumps(data, allow_nan=False), encoding="utf-8")


def _array_bytes(solution: Any) -> int:
    from mwr_opt.solution import SAMPLE_ARRAYS

    total = sum(getattr(solution, name).nbytes for name in SAMPLE_ARRAYS)
    if solution.servo is not None:
        total += sum(getattr(solution.servo, key).nbytes for key in ("t", "q", "qd", "qdd"))
    return total


def _best(run: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        started = time.perf_counter()
        run()
        times.append(time.perf_counter() - started)
    return min(times)


def _peak(run: Callable[[], object]) -> int:
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def measure(
    name: str, solution: Any, folder: Path, repeat: int, json_before: bool
) -> list[list[str]]:
    """The rows of one plan: each format's size, save, load and save peak."""
    import numpy as np

    from mwr_opt.solution import load_solution
    from mwr_opt.solution_files import JSONTooLargeError

    writers: dict[str, tuple[str, Callable[[Any, Path], object]]] = {
        "npz v2 (before)": (".npz", _v2_npz),
        "npz v3 (after)": (".npz", lambda s, p: s.save(p)),
        "json v3 (after)": (".json", lambda s, p: s.save(p)),
    }
    if json_before:
        writers["json v2 (before)"] = (".json", _v2_json)
    arrays = _array_bytes(solution)
    samples = 0 if solution.servo is None else solution.servo.samples
    rows = []
    for label, (suffix, write) in writers.items():
        path = folder / f"{len(rows)}{suffix}"

        def save(write: Callable[[Any, Path], object] = write, path: Path = path) -> None:
            write(solution, path)

        try:
            save_s = _best(save, repeat)
        except JSONTooLargeError as error:
            rows.append([name, label, f"{samples}", f"refused (> {error.limit / 1e6:g} MB)"])
            rows[-1] += ["", "", "", ""]
            continue
        peak = _peak(save)
        load_s = _best(lambda path=path: load_solution(path), repeat)
        loaded = load_solution(path)
        if loaded.servo is not None and solution.servo is not None:
            same = all(
                np.array_equal(getattr(loaded.servo, key), getattr(solution.servo, key))
                for key in ("t", "q", "qd", "qdd")
            )
            if not same:
                raise SystemExit(f"{name}, {label}: the servo samples did not read back exactly")
        rows.append(
            [
                name,
                label,
                f"{samples}",
                f"{path.stat().st_size / 1e6:.3f}",
                f"{save_s:.3f}",
                f"{load_s:.3f}",
                f"{peak / 1e6:.1f}",
                f"{peak / arrays:.2f}",
            ]
        )
    return rows


def levels(solution: Any, folder: Path, repeat: int) -> list[list[str]]:
    """The job's NPZ at deflate levels 0 (no compression), 1, 6 (the default) and 9."""
    from mwr_opt import solution_files
    from mwr_opt.solution import load_solution

    default = solution_files.COMPRESSION_LEVEL
    rows = []
    try:
        for level in (0, 1, 6, 9):
            solution_files.COMPRESSION_LEVEL = level
            path = folder / f"level{level}.npz"
            save_s = _best(lambda path=path: solution.save(path), repeat)
            load_s = _best(lambda path=path: load_solution(path), repeat)
            size = path.stat().st_size / 1e6
            rows.append([f"{level}", f"{size:.3f}", f"{save_s:.3f}", f"{load_s:.3f}"])
    finally:
        solution_files.COMPRESSION_LEVEL = default
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    plans = _plans()
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for name, solution in plans.items():
            rows += measure(name, solution, Path(folder), args.repeat, not args.no_json_before)
        level_rows = levels(plans["two_seams (job)"], Path(folder), args.repeat)
    print(format_table(HEADER, rows, 2, args.markdown))
    print()
    print(format_table(LEVELS_HEADER, level_rows, 0, args.markdown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
