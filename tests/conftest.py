import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

REPO = Path(__file__).resolve().parent.parent
URDF_DIR = REPO / "urdf"


@pytest.fixture
def rng():
    return np.random.default_rng(20240611)


def paper_controller(robot, **kwargs):
    """A controller with the first version's defaults (unit gains, no sub-task, no limit guard),
    so that the explicit formulas of SPEC section 2 are the oracle."""
    from robot_containment.control.controller import Controller
    from robot_containment.control.subtasks import NoSubTask

    options = dict(phi=1.0, lam=1.0, sigma=1.0, subtask=NoSubTask(robot.dof), limit_guard=False)
    options.update(kwargs)
    return Controller(robot, **options)
