"""`Robot`: a Pinocchio model prepared for task-space control (SPEC section 1).

A robot is a Pinocchio model of an arm (from a URDF file, a URDF string or an
`example_robot_data` name), one or more *task frames* and a *task-space selection* of
world-frame coordinates of those frames' positions. For a state (q, qd) it gives the task
position X, the task Jacobian J and its time derivative Jdot (rows of the frames' linear
LOCAL_WORLD_ALIGNED Jacobians), M (CRBA), the Christoffel Coriolis matrix C, G, and the
forward dynamics (ABA). All rigid-body terms come from Pinocchio.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError, StateError, TaskFrameError
from .loading import load_model, shipped_urdf_dir

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}
# The algorithms of the hot path, looked up once.
_crba, _gravity, _coriolis, _aba = pin.crba, pin.computeGeneralizedGravity, pin.computeCoriolisMatrix, pin.aba
_frame_jacobian, _frame_jacobian_rate = pin.getFrameJacobian, pin.getFrameJacobianTimeVariation
_LWA = pin.LOCAL_WORLD_ALIGNED
CONTROLLABLE_JOINTS = {
    "JointModelRX": "revolute",
    "JointModelRY": "revolute",
    "JointModelRZ": "revolute",
    "JointModelRevoluteUnaligned": "revolute",
    "JointModelPX": "prismatic",
    "JointModelPY": "prismatic",
    "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
}


def as_se3(placement) -> pin.SE3:
    """A base placement as `pin.SE3` from an SE3, a 4x4 matrix, or a dict {xyz, rpy}."""
    if placement is None:
        return pin.SE3.Identity()
    if isinstance(placement, pin.SE3):
        return placement.copy()
    if isinstance(placement, dict):
        unknown = set(placement) - {"xyz", "rpy"}
        if unknown:
            raise ModelError(f"base placement keys {sorted(unknown)} are unknown; use 'xyz' [m] and 'rpy' [rad]")
        try:
            xyz = np.asarray(placement.get("xyz", (0.0, 0.0, 0.0)), dtype=float)
            rpy = np.asarray(placement.get("rpy", (0.0, 0.0, 0.0)), dtype=float)
        except (TypeError, ValueError):
            xyz = rpy = np.zeros(0)
        if xyz.shape != (3,) or rpy.shape != (3,) or not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(rpy))):
            raise ModelError(f"base placement {placement} needs 'xyz' [m] and 'rpy' [rad] of 3 finite numbers each")
        return pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)
    matrix = np.asarray(placement, dtype=float)
    if matrix.shape != (4, 4):
        raise ModelError(
            f"base placement of shape {matrix.shape} is not understood; give a pinocchio.SE3, "
            "a 4x4 homogeneous matrix or a dict {'xyz': [...], 'rpy': [...]}"
        )
    return pin.SE3(matrix)


class Robot:
    """A Pinocchio arm with task frame(s) and a task-space selection.

    Build it with `Robot.load` (file path, URDF string or example_robot_data name),
    `Robot.from_urdf`, `Robot.from_urdf_string` or `Robot.from_example_robot_data`.

    `update(q, qd)` evaluates every rigid-body term for one state, each Pinocchio algorithm
    once; the properties `X`, `J`, `Jdot`, `M`, `C`, `G` then describe that state.
    """

    def __init__(
        self,
        model: pin.Model,
        task_frame: str | Sequence[str],
        task_axes: str = "xyz",
        *,
        name: str | None = None,
        visual_model: pin.GeometryModel | None = None,
        base_placement=None,
    ) -> None:
        self.name = name or model.name
        self._check_joints(model)
        self.base_placement = as_se3(base_placement)
        self.model = model
        self.visual_model = visual_model
        self._apply_base_placement()
        frames = [task_frame] if isinstance(task_frame, str) else list(task_frame)
        if not frames:
            raise TaskFrameError(f"robot '{self.name}': give at least one task frame")
        self.task_frames = tuple(frames)
        self.frame_ids = tuple(self._frame_id(f) for f in frames)
        self.task_axes = self._check_axes(task_axes)
        self.axis_rows = np.array([AXIS_INDEX[a] for a in self.task_axes], dtype=np.int64)  # within one frame
        self.rows = np.concatenate([6 * k + self.axis_rows for k in range(len(frames))])  # in the stacked 6-row blocks
        self._single_frame = self.frame_ids[0] if len(frames) == 1 else None
        self.data = model.createData()
        self.plant_data = model.createData()
        n = model.nv
        self._J6 = np.zeros((6 * len(frames), n))
        self._dJ6 = np.zeros((6 * len(frames), n))
        self._X = np.zeros(self.task_dim)
        # Views on Pinocchio's own buffers: they are refreshed in place by each algorithm.
        self._M_upper = self.data.M
        self._C = self.data.C
        self._G = self.data.g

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
        base_placement=None,
    ) -> "Robot":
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
            load_geometry: Also load the visual model (for the viewer).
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
        return cls(loaded.model, task_frame, task_axes, name=loaded.name, visual_model=loaded.visual_model,
                   base_placement=base_placement)

    @classmethod
    def from_urdf(cls, path: str | Path, task_frame: str | Sequence[str], task_axes: str = "xyz", **kwargs) -> "Robot":
        """`load` for a URDF file; meshes resolve against `package_dirs`, ROS_PACKAGE_PATH and the file's folder."""
        if not Path(path).is_file():
            return cls.load(str(Path(path)) if str(path).lower().endswith((".urdf", ".xml")) else f"{path}.urdf",
                            task_frame, task_axes, **kwargs)
        return cls.load(Path(path), task_frame, task_axes, **kwargs)

    @classmethod
    def from_urdf_string(cls, xml: str, task_frame: str | Sequence[str], task_axes: str = "xyz", **kwargs) -> "Robot":
        """`load` for URDF text; relative mesh paths resolve against the working folder."""
        if not xml.lstrip().startswith("<"):
            raise ModelError("from_urdf_string: the text does not start with '<'; give the URDF's XML text")
        return cls.load(xml, task_frame, task_axes, **kwargs)

    @classmethod
    def from_example_robot_data(cls, robot_name: str, task_frame: str | Sequence[str], task_axes: str = "xyz",
                                **kwargs) -> "Robot":
        """`load` for a model shipped by example_robot_data (e.g. 'panda', 'ur5'); meshes are local files."""
        return cls.load(robot_name, task_frame, task_axes, **kwargs)

    # ----------------------------------------------------------- validation
    def _check_joints(self, model: pin.Model) -> None:
        for j in range(1, model.njoints):
            kind = model.joints[j].shortname()
            if kind not in CONTROLLABLE_JOINTS:
                hint = (
                    "a floating base cannot be controlled by this fixed-base law; fix the base"
                    if "FreeFlyer" in kind
                    else "use 'revolute' or 'prismatic' joints, or lock the joint with locked_joints=[...] "
                    "(URDF 'continuous' joints are loaded as unbounded revolute joints from URDF files "
                    "and strings, but a model built elsewhere keeps Pinocchio's two-coordinate joint)"
                )
                raise ModelError(
                    f"robot '{self.name}': joint '{model.names[j]}' is of type {kind}, which the "
                    f"controller cannot handle; {hint}"
                )

    def _frame_id(self, frame: str) -> int:
        if not self.model.existFrame(frame):
            names = [f.name for f in self.model.frames]
            raise TaskFrameError(
                f"robot '{self.name}': task frame '{frame}' does not exist; available frames: {names}"
            )
        return self.model.getFrameId(frame)

    def _check_axes(self, task_axes: str) -> str:
        axes = task_axes.lower()
        if not axes or any(a not in AXIS_INDEX for a in axes) or len(set(axes)) != len(axes):
            raise TaskFrameError(
                f"robot '{self.name}': task_axes '{task_axes}' is not a selection of world axes; "
                "use e.g. 'xz' (vertical planar arm), 'xy' (horizontal planar arm) or 'xyz'"
            )
        q = pin.neutral(self.model)
        q = q + 0.3 * np.arange(1, self.model.nq + 1) / self.model.nq  # a generic configuration
        data = self.model.createData()
        pin.computeJointJacobians(self.model, data, q)
        pin.updateFramePlacements(self.model, data)
        for frame in self.frame_ids:
            J = pin.getFrameJacobian(self.model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:3]
            for a in axes:
                if np.abs(J[AXIS_INDEX[a]]).max() < 1e-12:
                    moving = [b for b in "xyz" if np.abs(J[AXIS_INDEX[b]]).max() >= 1e-12]
                    raise TaskFrameError(
                        f"robot '{self.name}': the task frame cannot move along world {a} "
                        f"(its Jacobian row is zero), so task_axes '{task_axes}' does not match the "
                        f"arm; it moves along {''.join(moving)}: choose task axes among those"
                    )
        total = len(axes) * len(self.frame_ids)
        if total > self.model.nv:
            raise TaskFrameError(
                f"robot '{self.name}': task dimension {total} exceeds its {self.model.nv} joints; "
                "select fewer task axes"
            )
        return axes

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

    def check_state(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Raise `StateError` if q (or qd) has the wrong size or a non-finite entry."""
        for label, vec, size in (("q", q, self.model.nq), ("qd", qd, self.model.nv)):
            if vec is None:
                continue
            arr = np.asarray(vec)
            if arr.shape != (size,):
                raise StateError(
                    f"robot '{self.name}': {label} has shape {arr.shape}, expected ({size},) "
                    f"(joints {self.joint_names})"
                )
            if not np.all(np.isfinite(arr)):
                raise StateError(f"robot '{self.name}': {label} has non-finite entries: {arr}")

    # ------------------------------------------------------------ properties
    @property
    def dof(self) -> int:
        """Number of joints (nv)."""
        return self.model.nv

    @property
    def task_dim(self) -> int:
        """Task-space dimension epsilon."""
        return len(self.task_axes) * len(self.frame_ids)

    @property
    def joint_names(self) -> list[str]:
        return [n for n in self.model.names][1:]

    @property
    def lower_limits(self) -> np.ndarray:
        """Joint position lower limits [rad] from the URDF."""
        return self.model.lowerPositionLimit.copy()

    @property
    def upper_limits(self) -> np.ndarray:
        """Joint position upper limits [rad] from the URDF."""
        return self.model.upperPositionLimit.copy()

    @property
    def effort_limits(self) -> np.ndarray:
        """Joint effort limits [N m] from the URDF."""
        return self.model.effortLimit.copy()

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    # --------------------------------------------------------------- compute
    def evaluate_terms(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Run CRBA, gravity and the Coriolis matrix at (q, qd), then read the task frames'
        Jacobians and their time variation: each Pinocchio algorithm once.

        Order matters: `computeCoriolisMatrix` runs last, so the joint Jacobians, their time
        variation and the placements in `data` are those of (q, qd) when the getters read them.
        The task position is not computed here (see `update`; the controller's kernel computes
        it from the same placements).
        """
        m, d = self.model, self.data
        _crba(m, d, q)
        _gravity(m, d, q)
        _coriolis(m, d, q, qd)
        fid = self._single_frame
        if fid is not None:
            self._J6 = _frame_jacobian(m, d, fid, _LWA)
            self._dJ6 = _frame_jacobian_rate(m, d, fid, _LWA)
            return
        for i, fid in enumerate(self.frame_ids):
            self._J6[6 * i : 6 * i + 6] = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            self._dJ6[6 * i : 6 * i + 6] = pin.getFrameJacobianTimeVariation(m, d, fid, pin.LOCAL_WORLD_ALIGNED)

    def update(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Evaluate every rigid-body term at (q, qd); then `X`, `J`, `Jdot`, `M`, `C`, `G` describe it."""
        self.evaluate_terms(q, qd)
        k = len(self.task_axes)
        for i, fid in enumerate(self.frame_ids):
            position = pin.updateFramePlacement(self.model, self.data, fid).translation
            self._X[k * i : k * i + k] = position[self.axis_rows]

    def frame_buffers(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per task frame: views on its parent joint's world rotation and translation in `data`
        (refreshed in place by Pinocchio) and the frame's constant offset in that joint."""
        buffers = []
        for fid in self.frame_ids:
            frame = self.model.frames[fid]
            placement = self.data.oMi[frame.parentJoint]
            buffers.append((placement.rotation, placement.translation, np.array(frame.placement.translation)))
        return buffers

    @property
    def X(self) -> np.ndarray:
        """Task position [m] at the last `update`."""
        return self._X.copy()

    @property
    def J(self) -> np.ndarray:
        """Task Jacobian (selected rows of the linear LOCAL_WORLD_ALIGNED frame Jacobians)."""
        return self._J6[self.rows]

    @property
    def Jdot(self) -> np.ndarray:
        """Time derivative of `J` along qd (getFrameJacobianTimeVariation)."""
        return self._dJ6[self.rows]

    @property
    def M(self) -> np.ndarray:
        """Joint-space inertia matrix (CRBA fills the upper triangle; this is symmetric)."""
        upper = np.triu(self._M_upper)
        return upper + np.triu(upper, 1).T

    @property
    def C(self) -> np.ndarray:
        """Coriolis matrix in Christoffel form (Mdot - 2C skew-symmetric)."""
        return self._C.copy()

    @property
    def G(self) -> np.ndarray:
        """Generalized gravity torque [N m]."""
        return self._G.copy()

    def task_position(self, q: np.ndarray) -> np.ndarray:
        """X = h(q) (eq. 3) for a configuration, without touching the `update` buffers."""
        d = self.model.createData()
        pin.framesForwardKinematics(self.model, d, q)
        return np.concatenate([d.oMf[f].translation[self.axis_rows] for f in self.frame_ids])

    def task_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J(q) for a configuration, without touching the `update` buffers."""
        d = self.model.createData()
        pin.computeJointJacobians(self.model, d, q)
        pin.updateFramePlacements(self.model, d)
        return np.vstack([
            pin.getFrameJacobian(self.model, d, f, pin.LOCAL_WORLD_ALIGNED)[self.axis_rows] for f in self.frame_ids
        ])

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """qdd from M qdd + C qd + G = tau (eq. 1) by Pinocchio ABA, on the plant's own data."""
        return _aba(self.model, self.plant_data, q, qd, tau)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """G(q) [N m] on the plant's data (does not touch the `update` buffers)."""
        return pin.computeGeneralizedGravity(self.model, self.plant_data, q).copy()

    def __repr__(self) -> str:
        return (
            f"Robot('{self.name}', dof={self.dof}, task_frames={list(self.task_frames)}, "
            f"task_axes='{self.task_axes}')"
        )


def paper_robot(name: str, **kwargs) -> Robot:
    """One of the paper's arms from the shipped `urdf/<name>.urdf` (task frame `tip`)."""
    from ..model.paper_arms import PAPER_ARMS

    spec = {s.name: s for s in PAPER_ARMS}.get(name)
    if spec is None:
        raise ModelError(f"'{name}' is not a paper arm; choose one of {[s.name for s in PAPER_ARMS]}")
    axes = "xz" if spec.plane == "vertical" else "xy"
    return Robot.from_urdf(shipped_urdf_dir() / f"{name}.urdf", "tip", axes, **kwargs)

