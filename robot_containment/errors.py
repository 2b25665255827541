"""Exceptions raised by robot_containment. Every message names the bad input and the fix."""


class RobotContainmentError(Exception):
    """Base class of every error this package raises on purpose."""


class ModelError(RobotContainmentError):
    """A robot model cannot be loaded or cannot be controlled (bad URDF, joint type, ...)."""


class MeshNotFoundError(ModelError):
    """A mesh referenced by a URDF cannot be resolved to a file on disk."""


class TaskFrameError(ModelError):
    """The task frame or the task-space selection does not fit the model."""


class StateError(RobotContainmentError, ValueError):
    """A state, reference or torque has the wrong size or non-finite entries."""


class ConfigurationError(RobotContainmentError, ValueError):
    """A gain, bound, weight or option is invalid."""


class ScenarioError(RobotContainmentError):
    """A scenario file is invalid; the message names the file, the key and the fix."""
