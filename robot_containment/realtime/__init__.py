"""Running the controllers on a real (or simulated real-time) loop: `ControlLoop` and its log."""

from .control_loop import (
    ControllerTarget,
    ControlLoop,
    LoopLog,
    LoopTarget,
    TeamTarget,
    as_loop_target,
)

__all__ = ["ControlLoop", "ControllerTarget", "LoopLog", "LoopTarget", "TeamTarget", "as_loop_target"]
