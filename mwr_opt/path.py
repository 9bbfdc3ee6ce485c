"""The seam path: the TCP's target along a seam by arc length, one object for every stage.

A :class:`SeamPath` gives, at arc lengths s ∈ [0, L] [m] (vectorised: s (N,)
gives (N, 3) and (N, 3, 3) arrays), the TCP position p(s), the unit tangent
p'(s) (the travel direction), the torch direction d(s) (the contract's t,
wrist → tip), the tool orientation R(s) where the path holds it, and the
twist per unit path speed: the TCP moves at p'(s)·ṡ and the torch turns at
ω(s)·ṡ. The weld speed is not part of the path: the stages take it beside the
path, so the geometry never changes with the speed.

Kinds: :class:`LinePath`, a straight line held at one orientation (the paper's
seam). :func:`seam_path` builds the path of a problem; the step loops, Eq. 4
along the seam, the NLP, tracking, TOPP-RA and Ruckig read only this object.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from mwr_opt import text
from mwr_opt.problem import Problem
from mwr_opt.robot import contract_points, contract_tool_rotation

__all__ = ["ORIENTATIONS", "LinePath", "SeamPath", "seam_path"]

ORIENTATIONS = ("hold", "seam")
"""How the torch is held: "hold" keeps the full tool orientation R(s); "seam" holds
the torch direction d(s) and leaves the roll about it free."""


class SeamPath(abc.ABC):
    """The TCP along a seam by arc length s ∈ [0, ``length``] [m] (see the module docstring)."""

    length: float
    """Arc length of the seam [m]."""

    orientation: str
    """One of :data:`ORIENTATIONS`."""

    @abc.abstractmethod
    def position(self, s: np.ndarray | float) -> np.ndarray:
        """TCP target p(s) [m]: (3,) for a number, (N, 3) for s (N,)."""

    @abc.abstractmethod
    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        """Unit tangent p'(s), the TCP velocity per unit path speed: (3,) or (N, 3)."""

    @abc.abstractmethod
    def direction(self, s: np.ndarray | float) -> np.ndarray:
        """Unit torch direction d(s) (wrist → tip): (3,) or (N, 3)."""

    @abc.abstractmethod
    def angular_rate(self, s: np.ndarray | float) -> np.ndarray:
        """The torch's angular velocity per unit path speed ω(s) [rad/m]: (3,) or (N, 3)."""

    @abc.abstractmethod
    def rotation(self, s: np.ndarray | float) -> np.ndarray:
        """The held tool orientation R(s) (its z axis is d(s)): (3, 3) or (N, 3, 3).

        For ``orientation = "seam"`` the roll about d is free; R(s) is then one
        orientation with that z axis, the reference for orientation errors.
        """

    def where(self, s: float) -> str:
        """The place ``s`` [m] in words, e.g. ``"s = 12.5 mm along the seam"``."""
        return f"s = {text.length(s)} along the seam"


@dataclass(frozen=True, eq=False)
class LinePath(SeamPath):
    """A straight seam from ``start`` (3,) [m] along the unit ``tangent_vector`` (3,) for
    ``length`` [m], with the tool held at ``held_rotation`` (3, 3) (the paper's seam)."""

    start: np.ndarray
    tangent_vector: np.ndarray
    length: float
    held_rotation: np.ndarray
    orientation: str = "hold"

    def position(self, s: np.ndarray | float) -> np.ndarray:
        return self.start + np.multiply.outer(np.asarray(s, dtype=float), self.tangent_vector)

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        return np.broadcast_to(self.tangent_vector, (*np.shape(s), 3))

    def direction(self, s: np.ndarray | float) -> np.ndarray:
        return np.broadcast_to(self.held_rotation[:, 2], (*np.shape(s), 3))

    def angular_rate(self, s: np.ndarray | float) -> np.ndarray:
        return np.zeros((*np.shape(s), 3))

    def rotation(self, s: np.ndarray | float) -> np.ndarray:
        return np.broadcast_to(self.held_rotation, (*np.shape(s), 3, 3))


def seam_path(problem: Problem) -> SeamPath:
    """The seam of ``problem`` as a path.

    The paper form (``seam.velocity`` with ``duration`` or ``length``): the line
    from the TCP of ``start.q`` (contract FK) along the velocity's direction,
    ``seam.length`` long, at the start's tool orientation.
    """
    seam = problem.seam
    start = contract_points(problem.geometry, problem.start_q)["tcp"]
    rotation = contract_tool_rotation(problem.start_q)
    for array in (start, rotation):
        array.setflags(write=False)
    return LinePath(start, seam.direction, seam.length, rotation)
