"""Task-space position and containment control of redundant arms with bounded torques.

Zakerimanesh, Torabi, Hashemzadeh, Tavakoli: "Task-Space Position and Containment Control of
Redundant Manipulators with Bounded Inputs", with the corrections of SPEC.md.
"""

from .control.controller import Controller, ControlStep, SingularityError, SingularityPolicy, SingularityWarning
from .control.nonlinearity import Atan, CustomNonlinearity, Nonlinearity
from .control.references import CallableReference, Circle, Constant, Harmonic, MinimumJerk, Reference
from .control.saturation import Saturation
from .control.subtasks import (
    CallableSubTask,
    JointCombinationCost,
    JointLimitBarrierCost,
    JointLimitCost,
    ManipulabilityCost,
    NoSubTask,
    SubTask,
    SubTaskSum,
)
from .errors import (
    ConfigurationError,
    MeshNotFoundError,
    ModelError,
    RobotContainmentError,
    ScenarioError,
    StateError,
    TaskFrameError,
)
from .model.robot import Robot, paper_robot
from .team.graph import Follower, Leader, Team
from .team.weights import BlendedWeights, CallableWeights, ConstantWeights

__all__ = [
    "Atan", "BlendedWeights", "CallableReference", "CallableSubTask", "CallableWeights", "Circle",
    "ConfigurationError", "Constant", "ConstantWeights", "ControlStep", "Controller", "CustomNonlinearity",
    "Follower", "Harmonic", "JointCombinationCost", "JointLimitBarrierCost", "JointLimitCost", "Leader",
    "ManipulabilityCost", "MeshNotFoundError", "MinimumJerk", "ModelError", "NoSubTask", "Nonlinearity",
    "Reference", "Robot", "RobotContainmentError", "Saturation", "ScenarioError", "SingularityError",
    "SingularityPolicy", "SingularityWarning", "StateError", "SubTask", "SubTaskSum", "TaskFrameError",
    "Team", "paper_robot",
]
__version__ = "0.1.0"
