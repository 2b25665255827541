"""Run metrics (SPEC section 6): hull distance, storage function balance, bound (10), summary."""

from __future__ import annotations

import itertools

import numpy as np

from .robot import Robot


def sample_configurations(robot: Robot, count: int = 512, seed: int = 0) -> np.ndarray:
    """q = 0 and `count` configurations uniform in the joint limits (wide limits cut to +-pi)."""
    rng = np.random.default_rng(seed)
    lower = np.maximum(robot.lower_limits, -np.pi)
    upper = np.minimum(robot.upper_limits, np.pi)
    samples = rng.uniform(lower, upper, size=(count, robot.dof))
    return np.vstack([np.clip(np.zeros(robot.dof), lower, upper), samples])


def max_gravity_torque(robot: Robot, configurations: np.ndarray | None = None) -> np.ndarray:
    """Omega_i: the largest |G_i(q)| [N m] over `configurations` (default `sample_configurations`)."""
    qs = sample_configurations(robot) if configurations is None else configurations
    return np.max(np.abs([robot.gravity(q) for q in qs]), axis=0)
