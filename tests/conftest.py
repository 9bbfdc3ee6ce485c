"""Shared fixtures: the bundled problems and the paper geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mwr_opt.problem import Geometry

REPO = Path(__file__).resolve().parents[1]
PROBLEM_FILES = sorted((REPO / "problems").glob("*.toml"))

PAPER_GEOMETRY = Geometry(a1=0.20, a2=0.40, a3=0.35, d5=0.20)
OFFSET_GEOMETRY = Geometry(a1=0.25, a2=0.45, a3=0.30, d5=0.15, base_offset=(0.12, -0.07, 0.31))


@pytest.fixture(params=[PAPER_GEOMETRY, OFFSET_GEOMETRY], ids=["paper", "offset"])
def geometry(request: pytest.FixtureRequest) -> Geometry:
    """The paper's assumed geometry and one with other lengths and a base offset."""
    return request.param


def random_configurations(rng: np.random.Generator, count: int) -> np.ndarray:
    """(count, 6) configurations: y in [-2, 2] m, angles in [-π, π]."""
    q = rng.uniform(-np.pi, np.pi, size=(count, 6))
    q[:, 0] = rng.uniform(-2.0, 2.0, size=count)
    return q


def regular_configurations(
    rng: np.random.Generator, count: int, margin: float = 0.05
) -> np.ndarray:
    """Random configurations with |cos θ1| and |sin θ3| at least ``margin``."""
    q = random_configurations(rng, 4 * count)
    keep = (np.abs(np.cos(q[:, 1])) >= margin) & (np.abs(np.sin(q[:, 3])) >= margin)
    return q[keep][:count]
