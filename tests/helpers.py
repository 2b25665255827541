"""Shared test helpers (importable from every test folder: tests/ is on sys.path)."""

from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
URDF_DIR = REPO / "urdf"


def paper_controller(robot, **kwargs):
    """A controller with the first version's defaults (unit gains, no sub-task, no limit guard),
    so that the explicit formulas of SPEC section 2 are the oracle."""
    from robot_containment.control.controller import Controller
    from robot_containment.control.subtasks import NoSubTask

    options = dict(phi=1.0, lam=1.0, sigma=1.0, subtask=NoSubTask(robot.dof), limit_guard=False)
    options.update(kwargs)
    return Controller(robot, **options)
