"""Task-space position and containment control of redundant arms with bounded torques.

Zakerimanesh, Torabi, Hashemzadeh, Tavakoli: "Task-Space Position and Containment Control of
Redundant Manipulators with Bounded Inputs", with the corrections of SPEC.md.
"""

from .control.controller import Controller, ControlStep, JointLimitGuard, SingularityPolicy
from .control.gains import Gains
from .control.nonlinearity import Atan, CustomNonlinearity, Nonlinearity
from .control.references import CallableReference, Circle, Constant, Harmonic, MinimumJerk, Reference
from .control.saturation import Saturation
from .control.subtasks import (
    CallableSubTask,
    JointCombinationCost,
    JointLimitBarrierCost,
    JointLimitCost,
    JointPostureCost,
    ManipulabilityCost,
    NoSubTask,
    OrientationCost,
    SubTask,
    SubTaskSum,
)
from .errors import (
    AccuracyError,
    AccuracyWarning,
    ConfigurationError,
    DiscreteTimeWarning,
    DivergenceError,
    GraphError,
    GravityBoundWarning,
    JointLimitWarning,
    MeshNotFoundError,
    ModelError,
    OutputError,
    RobotContainmentError,
    RobotContainmentWarning,
    ScenarioError,
    SingularityError,
    SingularityWarning,
    StateError,
    StudyError,
    TaskFrameError,
    ViewerError,
)
from .model.robot import Robot, paper_robot
from .scenario.loading import load_scenario
from .scenario.running import run_scenario
from .sim.loop import Result, simulate
from .sim.plant import PinocchioPlant
from .team.graph import Follower, Leader, Team
from .team.weights import BlendedWeights, CallableWeights, ConstantWeights

__all__ = [
    "AccuracyError", "AccuracyWarning", "Atan", "BlendedWeights", "CallableReference", "CallableSubTask",
    "CallableWeights", "Circle", "ConfigurationError", "Constant", "ConstantWeights", "ControlStep", "Controller",
    "CustomNonlinearity", "DiscreteTimeWarning", "DivergenceError", "Follower", "Gains", "GraphError",
    "GravityBoundWarning", "Harmonic", "JointCombinationCost", "JointLimitBarrierCost", "JointLimitCost",
    "JointLimitGuard", "JointLimitWarning", "JointPostureCost", "Leader", "ManipulabilityCost", "MeshNotFoundError",
    "MinimumJerk", "ModelError", "NoSubTask", "Nonlinearity", "OrientationCost", "OutputError", "PinocchioPlant",
    "Reference", "Result", "Robot", "RobotContainmentError", "RobotContainmentWarning", "Saturation", "ScenarioError",
    "SingularityError", "SingularityPolicy", "SingularityWarning", "StateError", "StudyError",
    "SubTask", "SubTaskSum", "TaskFrameError", "Team", "ViewerError", "load_scenario", "paper_robot", "run_scenario",
    "simulate",
]
__version__ = "0.2.0"
