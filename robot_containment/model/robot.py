"""`Robot`: a Pinocchio model prepared for task-space control (docs/specification.rst, "Conventions").

A robot is a Pinocchio model of an arm (from a URDF file, a URDF string or an
`example_robot_data` name, see `loading.py`), one or more *task frames* and a *task-space
selection* of world coordinates of those frames' positions (the `TaskMap`). The robot owns a
copy of the model (the caller's is never changed), with the base placement applied, and the
Pinocchio data the controller's algorithms fill. All rigid-body terms come from Pinocchio.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import ModelError, StateError
from .inertia import mass_matrix
from .loading import load_model, shipped_urdf_dir
from .model_checks import check_task_frames, rigid_transform_problem, validate_model
from .task_map import TaskMap

RIGID_TOLERANCE = 1e-9  # on R^T R - I and det R - 1 of a base placement


def as_se3(placement: Any, robot: str = "robot") -> pin.SE3:
    """A base placement as `pin.SE3` from an SE3, a 4x4 homogeneous matrix, or a dict {xyz, rpy}.

    Raises:
        ModelError: The placement is not understood or is not a rigid transform.
    """
    if placement is None:
        return pin.SE3.Identity()
    if isinstance(placement, pin.SE3):
        matrix = placement.homogeneous
    elif isinstance(placement, dict):
        unknown = set(placement) - {"xyz", "rpy"}
        if unknown:
            raise ModelError(f"robot '{robot}': base placement keys {sorted(unknown)} are unknown; use 'xyz' [m] and "
                             "'rpy' [rad]", robot=robot, value=placement)
        try:
            xyz = np.asarray(placement.get("xyz", (0.0, 0.0, 0.0)), dtype=float)
            rpy = np.asarray(placement.get("rpy", (0.0, 0.0, 0.0)), dtype=float)
        except (TypeError, ValueError):
            xyz = rpy = np.zeros(0)
        if xyz.shape != (3,) or rpy.shape != (3,) or not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(rpy))):
            raise ModelError(f"robot '{robot}': base placement {placement} needs 'xyz' [m] and 'rpy' [rad] of 3 "
                             "finite numbers each", robot=robot, value=placement)
        return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)
    else:
        try:
            matrix = np.asarray(placement, dtype=float)
        except (TypeError, ValueError):
            matrix = np.zeros(0)
        if matrix.shape != (4, 4):
            raise ModelError(
                f"robot '{robot}': base placement of shape {matrix.shape} is not understood; give a pinocchio.SE3, "
                "a 4x4 homogeneous matrix or a dict {'xyz': [...], 'rpy': [...]}", robot=robot, value=placement)
    problem = rigid_transform_problem(matrix, RIGID_TOLERANCE)
    if problem is not None:
        raise ModelError(
            f"robot '{robot}': the base placement {problem}, so it is not a rigid transform (a rotation with "
            "orthonormal columns and determinant 1, then a translation); give e.g. {'xyz': [...], 'rpy': [...]}",
            robot=robot, value=np.array(matrix).tolist())
    return pin.SE3(matrix[:3, :3].copy(), matrix[:3, 3].copy())


class Robot:
    """A Pinocchio arm with task frame(s) and a task-space selection.

    Build it with `Robot.load` (file path, URDF string or example_robot_data name), or from a
    `pinocchio.Model` (copied; the caller's model is not changed).

    Args:
        model: A fixed-base model with revolute or prismatic joints only.
        task_frame: The task frame, or a list of them.
        task_axes: World axes of the frames' positions that form X ("xz", "xy", "xyz", ...).
        name: The robot's name (default: the model's).
        visual_model: Visual geometry for the viewer (copied), or None.
        base_placement: Where the base sits in the world (SE3, 4x4 or {xyz, rpy}).

    Raises:
        ModelError: The model has no movable joint or a joint the controller cannot handle, or the
            base placement is not rigid.
        TaskFrameError: The task frame or axes do not fit the model.

    `update(q, qd)` evaluates every rigid-body term for one state (each Pinocchio algorithm once);
    `X`, `J`, `Jdot`, `M`, `C`, `G` then describe that state.
    """

    def __init__(
        self,
        model: pin.Model,
        task_frame: str | Sequence[str],
        task_axes: str = "xyz",
        *,
        name: str | None = None,
        visual_model: pin.GeometryModel | None = None,
        base_placement: Any = None,
        _validated: bool = False,  # `load` passes True: load_model has just run validate_model on this model
    ) -> None:
        if not isinstance(model, pin.Model):
            raise ModelError(f"Robot needs a pinocchio.Model, got {type(model).__name__}; use Robot.load(...) for files",
                             value=type(model).__name__)
        self.name = str(name or model.name)
        check_task_frames(task_frame, self.name)
        if not _validated:
            validate_model(model, self.name, name=self.name)
        self.base_placement = as_se3(base_placement, self.name)
        self.model = pin.Model(model)
        self.visual_model = visual_model.copy() if visual_model is not None else None
        self._apply_base_placement()
        self.task = TaskMap(self.model, task_frame, task_axes, robot=self.name)
        self.data = self.model.createData()
        self._evaluator = self.task.evaluator(self.data)
        self._kinematics = self.task.evaluator(self.model.createData())
        self._gravity_data = self.model.createData()
        self.source: str | None = None  # what `Robot.load` read (a path, URDF text or a name), for other simulators
        self.locked_configuration: dict[str, float] = {}
        self.locked_joints: tuple[str, ...] = ()  # the joints `Robot.load` locked (their frames stay in the model)

    def copy(self) -> Robot:
        """An independent robot of the same arm: its own Pinocchio model (parameters included) and
        data, the same frames, axes, base placement, geometry and source. What a controller that
        changes its model's parameters (the adaptive law) works on, leaving this robot as loaded."""
        twin = Robot(self.model, list(self.task_frames), self.task_axes, name=self.name,
                     visual_model=self.visual_model, _validated=True)  # the model is already placed
        twin.base_placement = self.base_placement
        twin.source, twin.locked_joints = self.source, self.locked_joints
        twin.locked_configuration = dict(self.locked_configuration)
        return twin

    # ---------------------------------------------------------------- loading
    @classmethod
    def load(
        cls,
        source: str | Path,
        task_frame: str | Sequence[str],
        task_axes: str = "xyz",
        *,
        joints: Sequence[str] | None = None,
        locked_joints: Sequence[str] = (),
        locked_configuration: Mapping[str, float] | None = None,
        package_dirs: Sequence[str | Path] = (),
        load_geometry: bool = True,
        name: str | None = None,
        base_placement: Any = None,
    ) -> Robot:
        """Load from a URDF path, a URDF string (starts with '<') or an example_robot_data name.

        Args:
            source: The URDF file, the URDF text, or an example_robot_data robot name.
            task_frame: The task frame (or several).
            task_axes: World axes of the frames' positions that form X ("xz", "xyz", ...).
            joints: Keep only these joints; every other one (a floating base included) is
                locked at `locked_configuration` or the neutral configuration.
            locked_joints: Joints to lock (when `joints` is not given).
            locked_configuration: Positions of locked joints by name [rad or m].
            package_dirs: Folders to resolve `package://` meshes in.
            load_geometry: Also load the visual model, its meshes included (only the viewer needs
                it). False loads no geometry, visual or collision, and reads no mesh file: faster,
                and a mesh that does not resolve does not matter.
            name: The robot's name in messages and logs.
            base_placement: Where the base sits in the world (SE3, 4x4 or {xyz, rpy}).

        Returns:
            The `Robot`.

        Raises:
            ModelError: The model cannot be loaded or controlled (the message says why).
            TaskFrameError: The task frame or axes do not fit the model.
        """
        loaded = load_model(source, joints=joints, locked_joints=locked_joints, locked_configuration=locked_configuration,
                            package_dirs=package_dirs, load_geometry=load_geometry, name=name)
        robot = cls(loaded.model, task_frame, task_axes, name=loaded.name, visual_model=loaded.visual_model,
                    base_placement=base_placement, _validated=True)
        robot.source = str(source)
        robot.locked_configuration = dict(locked_configuration or {})
        robot.locked_joints = tuple(loaded.locked_joints)
        return robot

    @classmethod
    def from_urdf(cls, path: str | Path, task_frame: str | Sequence[str], task_axes: str = "xyz", **kwargs: Any) -> Robot:
        """`load` for a URDF file; meshes resolve against `package_dirs`, ROS_PACKAGE_PATH and the file's folder."""
        path = Path(path)
        if not path.is_file():
            shipped = shipped_urdf_dir() / path.name
            hint = f" A shipped model of that name exists: {shipped}." if shipped.is_file() else ""
            raise ModelError(f"URDF file '{path}' does not exist; check the path.{hint}", value=str(path))
        return cls.load(path, task_frame, task_axes, **kwargs)

    @classmethod
    def from_urdf_string(cls, xml: str, task_frame: str | Sequence[str], task_axes: str = "xyz", **kwargs: Any) -> Robot:
        """`load` for URDF text; relative mesh paths resolve against the working folder."""
        if not xml.lstrip().startswith("<"):
            raise ModelError("from_urdf_string: the text does not start with '<'; give the URDF's XML text")
        return cls.load(xml, task_frame, task_axes, **kwargs)

    @classmethod
    def from_example_robot_data(cls, robot_name: str, task_frame: str | Sequence[str], task_axes: str = "xyz",
                                **kwargs: Any) -> Robot:
        """`load` for a model shipped by example_robot_data (e.g. 'panda', 'ur5'); meshes are local files."""
        return cls.load(robot_name, task_frame, task_axes, **kwargs)

    # ----------------------------------------------------------- set-up
    def _apply_base_placement(self) -> None:
        base = self.base_placement
        if base.isIdentity():
            return
        for j in range(1, self.model.njoints):
            if self.model.parents[j] == 0:
                self.model.jointPlacements[j] = base * self.model.jointPlacements[j]
        for i, frame in enumerate(self.model.frames):
            if frame.parentJoint == 0:
                frame.placement = base * frame.placement
                self.model.frames[i] = frame
        if self.visual_model is not None:
            for i, obj in enumerate(self.visual_model.geometryObjects):
                if obj.parentJoint == 0:
                    obj.placement = base * obj.placement
                    self.visual_model.geometryObjects[i] = obj

    def check_state(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Raise `StateError` if q (or qd) has the wrong size, is complex, or has a non-finite entry."""
        for label, vec, size in (("q", q, self.model.nq), ("qd", qd, self.model.nv)):
            if vec is None:
                continue
            if np.iscomplexobj(vec):
                raise StateError(f"robot '{self.name}': {label} is complex; give real joint values", robot=self.name,
                                 key=label, value=vec)
            arr = np.asarray(vec)
            if arr.shape != (size,):
                raise StateError(
                    f"robot '{self.name}': {label} has shape {arr.shape}, expected ({size},) (joints {self.joint_names})",
                    robot=self.name, key=label, value=arr.shape,
                )
            if not np.all(np.isfinite(arr.astype(float))):
                raise StateError(f"robot '{self.name}': {label} has non-finite entries: {arr}", robot=self.name,
                                 key=label, value=arr)

    # ------------------------------------------------------------ properties
    @property
    def dof(self) -> int:
        """Number of joints (nv)."""
        return int(self.model.nv)

    @property
    def task_dim(self) -> int:
        """Task-space dimension epsilon."""
        return int(self.task.dim)

    @property
    def task_frames(self) -> tuple[str, ...]:
        """Names of the task frames."""
        return self.task.frames

    @property
    def frame_ids(self) -> tuple[int, ...]:
        """Pinocchio frame ids of the task frames."""
        return self.task.frame_ids

    @property
    def task_axes(self) -> str:
        """World axes of the task ("xz", "xyz", ...)."""
        return self.task.axes

    @property
    def joint_names(self) -> list[str]:
        """The joints, in the order of q."""
        return list(self.model.names)[1:]

    @property
    def lower_limits(self) -> np.ndarray:
        """Joint position lower limits [rad or m] from the URDF (-inf when unbounded)."""
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @property
    def upper_limits(self) -> np.ndarray:
        """Joint position upper limits [rad or m] from the URDF (+inf when unbounded)."""
        return np.array(self.model.upperPositionLimit, dtype=float)

    @property
    def bounded(self) -> np.ndarray:
        """True for joints with finite position limits."""
        return np.isfinite(self.lower_limits) & np.isfinite(self.upper_limits)

    @property
    def effort_limits(self) -> np.ndarray:
        """Joint effort limits [N m or N] from the URDF."""
        return np.array(self.model.effortLimit, dtype=float)

    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration."""
        return np.array(pin.neutral(self.model))

    def reference_configuration(self) -> np.ndarray:
        """A configuration to size default gains at: neutral, moved into the joint limits."""
        return np.clip(self.neutral(), self.lower_limits, self.upper_limits)

    # --------------------------------------------------------------- compute
    def update(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Evaluate every rigid-body term at (q, qd): crba, gravity and computeCoriolisMatrix (last,
        so that the joint Jacobians, their rate and the placements in `data` are those of (q, qd)),
        then the task map. `X`, `J`, `Jdot`, `M`, `C`, `G` then describe this state."""
        q = np.ascontiguousarray(q, dtype=float)
        qd = np.ascontiguousarray(qd, dtype=float)
        pin.crba(self.model, self.data, q)
        pin.computeGeneralizedGravity(self.model, self.data, q)
        pin.computeCoriolisMatrix(self.model, self.data, q, qd)
        self._evaluator.read()

    @property
    def X(self) -> np.ndarray:
        """Task position [m] at the last `update`."""
        return self._evaluator.X.copy()

    @property
    def J(self) -> np.ndarray:
        """Task Jacobian at the last `update`."""
        return self._evaluator.J.copy()

    @property
    def Jdot(self) -> np.ndarray:
        """Time derivative of `J` along qd at the last `update`."""
        return self._evaluator.Jdot.copy()

    @property
    def M(self) -> np.ndarray:
        """Joint-space inertia matrix (CRBA fills the upper triangle; this is symmetric)."""
        upper = np.triu(self.data.M)
        return upper + np.triu(upper, 1).T

    @property
    def C(self) -> np.ndarray:
        """Coriolis matrix in Christoffel form (Mdot - 2C skew-symmetric)."""
        return np.array(self.data.C)

    @property
    def G(self) -> np.ndarray:
        """Generalized gravity torque [N m]."""
        return np.array(self.data.g)

    def task_position(self, q: np.ndarray) -> np.ndarray:
        """X = h(q) [m] (eq. 3) for a configuration, without touching the `update` buffers."""
        return self._kinematics.at(self.model, q)[0].copy()

    def task_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J(q) for a configuration, without touching the `update` buffers."""
        return self._kinematics.at(self.model, q)[1].copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) (symmetric), without touching the `update` buffers."""
        return mass_matrix(self.model, self._gravity_data, np.ascontiguousarray(q, dtype=float))

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N m], without touching the `update` buffers."""
        return np.array(pin.computeGeneralizedGravity(self.model, self._gravity_data, np.ascontiguousarray(q, dtype=float)))

    def __repr__(self) -> str:
        return (f"Robot('{self.name}', dof={self.dof}, task_frames={list(self.task_frames)}, "
                f"task_axes='{self.task_axes}')")


def paper_robot(name: str, **kwargs: Any) -> Robot:
    """One of the paper's arms from the shipped `urdf/<name>.urdf` (task frame `tip`)."""
    from ..model.paper_arms import PAPER_ARMS

    spec = {s.name: s for s in PAPER_ARMS}.get(name)
    if spec is None:
        raise ModelError(f"'{name}' is not a paper arm; choose one of {[s.name for s in PAPER_ARMS]}")
    axes = "xz" if spec.plane == "vertical" else "xy"
    return Robot.from_urdf(shipped_urdf_dir() / f"{name}.urdf", "tip", axes, **kwargs)

