"""Shared test helpers (importable from every test folder: tests/ is on sys.path)."""

import contextlib
import textwrap
from collections.abc import Iterator
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
URDF_DIR = REPO / "urdf"


def one_error_line(err: str) -> str:
    """The single non-blank line of a command's stderr (no traceback)."""
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@contextlib.contextmanager
def paper_start_guards() -> Iterator[None]:
    """Expect the warnings of a paper arm started at (pi/7, pi/7, -pi/7) (docs/specification.rst,
    "paper-sim"): the guards of joints 2 and 3 engage there, and every controller started so says it."""
    import pytest

    from robot_containment.errors import JointLimitWarning, SingularityWarning

    with pytest.warns(SingularityWarning, match=r"conflicts with the guard's rows of joints \['joint_2', 'joint_3'\]"), \
            pytest.warns(JointLimitWarning, match="reference velocity of joint 'joint_[23]' reached its velocity guard"):
        yield


def paper_controller(robot, **kwargs):
    """A controller with unit gains, no sub-task and no limit guard, so that the explicit formulas
    of docs/specification.rst, "The law" are the oracle."""
    from robot_containment.control.controller import Controller
    from robot_containment.control.subtasks import NoSubTask

    # the law is evaluated at states, not run as a sampled loop: a short period keeps the sampled-time
    # check (made at the first state) quiet for any gains
    options = dict(phi_gain=1.0, lam=1.0, sigma=1.0, subtask=NoSubTask(robot.dof), limit_guard=False,
                   control_period=1e-6)
    options.update(kwargs)
    return Controller(robot, **options)


# A minimal user scenario (two planar leaders, one follower, the shipped URDFs) that tests edit line by line.
BASE = """
name = "t"
duration = 1.0
[[leaders]]
name = "L1"
urdf = "sim_leader_1.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = [0.1, 0.2, 0.3]
torque_limit = 20.0
reference = { type = "constant", point = [0.5, 0.5] }
[[leaders]]
name = "L2"
urdf = "sim_leader_2.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = [0.1, 0.2, 0.3]
torque_limit = 20.0
reference = { type = "constant", point = [0.6, 0.5] }
[follower]
name = "F"
urdf = "sim_follower.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = [0.1, 0.2, 0.3]
torque_limit = 20.0
weights = [0.5, 0.5]
"""


def one_arm(top: str, robot: str = "", reference: str = '{ type = "constant", point = "start" }') -> str:
    """A scenario "one-arm" of one leader L, sim_leader_2 at q0 = [0.4, -0.3, 0.8]: the lines `top`
    (its duration, run keys) before it, `robot` (more keys) in its table."""
    return f"""
name = "one-arm"
{top}

[[leaders]]
name = "L"
urdf = "sim_leader_2.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = [0.4, -0.3, 0.8]
reference = {reference}
{robot}
"""


def write(folder: Path, text: str, name: str = "s.toml") -> Path:
    """Write the scenario `text` (dedented) to `folder/name`, next to an empty `meshes/` folder."""
    (folder / "meshes").mkdir(exist_ok=True)
    path = folder / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path
