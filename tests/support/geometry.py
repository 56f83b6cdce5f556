"""Random rotations and poses for the geometry tests, and a rotation comparison."""

from __future__ import annotations

import math

import numpy as np

from sides.geometry import Pose, quat_normalize

#: Random cases per property test.
N_RANDOM = 200


def random_quat(rng: np.random.Generator) -> np.ndarray:
    return quat_normalize(rng.normal(size=4))


def random_pose(rng: np.random.Generator) -> Pose:
    return Pose(rng.uniform(-2.0, 2.0, size=3), random_quat(rng))


def random_rotvec(rng: np.random.Generator, max_angle: float = math.pi * 0.999) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return axis * rng.uniform(0.0, max_angle)


def same_rotation(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    """Whether two quaternions are the same rotation (``q`` and ``−q`` are)."""
    return abs(abs(float(np.dot(quat_normalize(a), quat_normalize(b)))) - 1.0) < tol
