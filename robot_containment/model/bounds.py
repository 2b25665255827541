"""Bounds of a robot model over its workspace: gravity torque (Omega) and Jacobian entries (J_max)
of the stability condition (10), sampled at configurations within the joint limits."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .robot import Robot

SAMPLES = 512  # configurations sampled for the bounds
WIDE = np.pi  # [rad] unbounded or wide joints are sampled within +-pi


def sample_configurations(robot: Robot, count: int = SAMPLES, seed: int = 0) -> np.ndarray:
    """q = 0 (clipped into the limits) and `count` configurations uniform in the joint limits
    (wide or unbounded limits cut to +-pi), from a fixed seed."""
    rng = np.random.default_rng(seed)
    lower = np.maximum(robot.lower_limits, -WIDE)
    upper = np.minimum(robot.upper_limits, WIDE)
    upper = np.maximum(upper, lower)
    samples = rng.uniform(lower, upper, size=(count, robot.dof))
    return np.vstack([np.clip(np.zeros(robot.dof), lower, upper), samples])


def max_gravity_torque(robot: Robot, configurations: np.ndarray | None = None) -> np.ndarray:
    """Omega_i: the largest |G_i(q)| [N m] over `configurations` (default `sample_configurations`)."""
    qs = sample_configurations(robot) if configurations is None else configurations
    return np.max(np.abs([robot.gravity(q) for q in qs]), axis=0)


def max_jacobian_entry(robot: Robot, configurations: np.ndarray) -> float:
    """J_max = max |J_ji| over `configurations`."""
    return float(max(np.abs(robot.task_jacobian(q)).max() for q in configurations))
