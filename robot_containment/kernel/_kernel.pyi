"""Type stub of the compiled kernel (the C files of this folder; checked by `python -m mypy.stubtest`).

Every array argument is a float64 buffer; the kernel checks format, contiguity and length and
raises TypeError, ValueError or KeyError (named) otherwise. See `binding.py` for the specs.
"""

from typing import Any, final

import numpy as np

STATUS_DAMPED: int
STATUS_NONFINITE: int
STATUS_SINGULAR: int
STATUS_LIMIT: int
STATUS_CALLBACK: int
STATUS_SPEED: int
MODE_CONTINUOUS: int
MODE_CONTROL: int
MODE_HOLD: int
ACCELERATION_MODEL: int
ACCELERATION_OMIT: int
ACCELERATION_ESTIMATED: int
MAX_FRAMES: int
MAX_TASK: int
MAX_MEMBERS: int
MAX_NEIGHBOURS: int
MAX_STAGES: int
CUT_WIDTH: int
CUTS_PER_BODY: int
DIVERGED: float
CYCLE_MIN_STEP: float

def layout(dof: int, task_dim: int, frames: int, /) -> dict[str, Any]:
    """{"fields": {name: (offset, size)}, "out_size": int, "work_size": int, "logs": {name: size}}, size -1 for a scalar."""

def parameter_check(bodies: int, joints: int, tolerance: float, theta: np.ndarray, maps: np.ndarray,
                    spheres: np.ndarray, masses: np.ndarray, upper: np.ndarray, found: np.ndarray, /) -> int:
    """The number of the parameter set's constraints theta violates (0: theta is in it), each written
    into `found` (see estimates.c)."""

def parameter_cuts(bodies: int, joints: int, tolerance: float, near_null: float, theta: np.ndarray, maps: np.ndarray,
                   spheres: np.ndarray, masses: np.ndarray, upper: np.ndarray, cuts: np.ndarray, /) -> int:
    """The number of halfspaces written into `cuts`, one per constraint theta violates (see estimates.c)."""

def cut_projection(gain: np.ndarray, cuts: np.ndarray, y: np.ndarray, x: np.ndarray, lam: np.ndarray, /) -> bool:
    """The gain-metric projection of y onto the cuts (rows of CUT_WIDTH) into `x`, its multipliers
    into `lam`; whether the active set converged (see projection.c)."""

def parameter_projection(bodies: int, joints: int, tolerance: float, near_null: float, active: float, rounds: int,
                         y: np.ndarray, maps: np.ndarray, spheres: np.ndarray, masses: np.ndarray, upper: np.ndarray,
                         x: np.ndarray, gain: np.ndarray, kept: np.ndarray, count: int, /) -> int:
    """The projection of y onto the parameter set by cutting planes into `x`, from and into the
    `count` cuts of `kept`: the cuts kept when x is in the set, else -1 (see projection.c)."""

def least_squares_step(gain: np.ndarray, theta: np.ndarray, row: np.ndarray, target: float, noise: float, /) -> None:
    """One recursive least-squares step of row . theta = target, on gain and theta in place."""

@final
class TaskMapKernel:
    """The task map over one Pinocchio data's live buffers (see binding.py)."""

    def __init__(self, spec: dict[str, Any], dof: int, /) -> None: ...
    def evaluate(self, qd: np.ndarray, X: np.ndarray, J: np.ndarray, Jdot: np.ndarray, /) -> None:
        """X (m,), J and Jdot (m, n) row-major, from the bound data."""

@final
class Law:
    """The control law of one robot over Pinocchio's live buffers (see binding.py)."""

    def __init__(self, spec: dict[str, Any], /) -> None: ...
    def bind(self, q: object, qd: object, x_ref: object, xd_ref: object, xdd_ref: object, /) -> int:
        """0, or the 1-based index of the first argument that is not a float64 vector of its size."""
    def evaluate(self) -> int:
        """The status bits of the law at the bound inputs."""

@final
class Stepper:
    """The fixed-step integrator of a team's closed loop (see binding.py)."""

    def __init__(self, spec: dict[str, Any], /) -> None: ...
    def stage(self, s: int, t: float, /) -> None: ...
    def laws(self, block: int, mode: int, /) -> int: ...
    def cycle(self, block: int, first: bool, /) -> tuple[float, int, int]: ...
    def derivative(self, s: int, /) -> None: ...
    def advance(self) -> int: ...
    def log(self, row: int, held: object, /) -> None: ...
