"""MuJoCo as a plant: the same URDF as the robot, simulated by MuJoCo (issue 14).

The controllers keep their Pinocchio models; the plant is MuJoCo's model of the same arm::

    robot = paper_robot("exp_follower")
    plant = MujocoPlant(shipped_urdf_dir() / "exp_follower.urdf", robot=robot, timestep=1e-3)
    plant.reset(q0)
    for each control period:
        plant.set_torque(controller.compute(plant.q, plant.qd, x, xd, xdd).tau_applied)
        plant.step(n)                          # torque held over the n steps (sample-and-hold)

Building the MuJoCo model (before MuJoCo compiles it, by rewriting the URDF text):

- visual and collision geometry is removed: the plant models the rigid-body dynamics and the
  joint limits, not contacts (meshes need not resolve; no self-collision);
- joints that are not joints of our model (locked with `locked_joints=` / `joints=` when the
  robot was loaded) become fixed joints at their locked position (`locked_configuration`, by
  name; default 0, Pinocchio's neutral), so MuJoCo fuses the bodies as Pinocchio's reduced model
  does;
- the URDF's `<dynamics damping friction>` are dropped unless `urdf_damping=True` (Pinocchio's
  ABA has neither; MuJoCo would add joint damping and frictionloss);
- links welded to the world (the root link and those fixed to it) lose their `<inertial>`: they
  do not move, and MuJoCo rejects inertias that are not physically valid, which some URDFs ship;
- the base placement (pin.SE3, 4x4 or {xyz, rpy}, default the robot's) places the URDF's root
  link in the world; gravity is MuJoCo's default (0, 0, -9.81) m/s^2, Pinocchio's too.

MuJoCo's joint limits (from the URDF's `<limit lower upper>`) stay active: they act through
MuJoCo's soft constraints (solref, solimp), so a joint pushed past its limit stops there within
that softness. Vectors (q, qd, tau) are in the joint order of our Pinocchio model, mapped by
joint name.

`mass_matrix`, `gravity` and `forward_dynamics` evaluate MuJoCo at a given state on scratch
data (the simulation state is not touched), for checks against Pinocchio.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import ConfigurationError, DivergenceError, ModelError, StateError
from ..model.loading import example_robot, load_model, shipped_urdf_dir
from ..model.robot import Robot, as_se3
from .plant import Plant

MOVABLE = ("revolute", "continuous", "prismatic")
INTEGRATORS = ("rk4", "euler", "implicit", "implicitfast")


def _import_mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - mujoco is a dependency
        raise ModelError("the MuJoCo plant needs the 'mujoco' package: pip install mujoco") from exc
    return mujoco


def _urdf_text(source: str | Path) -> tuple[str, str]:
    """The URDF text and a label for messages, from a file, the text itself or an
    example_robot_data name.

    Raises:
        ModelError: The file does not exist or the name is unknown.
    """
    text = str(source)
    if text.lstrip().startswith("<"):
        return text, "<URDF string>"
    path = Path(text)
    if path.is_file():
        return path.read_text(), str(path)
    if path.suffix.lower() in (".urdf", ".xml") or "/" in text or "\\" in text:
        shipped = shipped_urdf_dir() / path.name
        hint = f" A shipped model of that name exists: {shipped}." if shipped.is_file() else ""
        raise ModelError(f"URDF file '{path}' does not exist; check the path.{hint}", value=text)
    urdf = example_robot(text).urdf_path
    if urdf is None:
        raise ModelError(f"example_robot_data's '{text}' is an SDF model; the MuJoCo plant needs a URDF", value=text)
    return urdf.read_text(), str(urdf)


def _locked_origin(joint: ET.Element, value: float, kind: str) -> None:
    """Fold the joint's motion at `value` [rad or m] into its `<origin>` (the joint becomes fixed)."""
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in origin.get("rpy", "0 0 0").split()])
    axis_el = joint.find("axis")
    axis = np.array([float(v) for v in axis_el.get("xyz", "1 0 0").split()]) if axis_el is not None else np.array([1.0, 0, 0])
    axis = axis / np.linalg.norm(axis)
    placement = pin.SE3(pin.rpy.rpyToMatrix(rpy), xyz)
    if kind == "prismatic":
        motion = pin.SE3(np.eye(3), axis * value)
    else:
        motion = pin.SE3(pin.AngleAxis(value, axis).toRotationMatrix(), np.zeros(3))
    placement = placement * motion
    origin.set("xyz", " ".join(repr(float(v)) for v in placement.translation))
    origin.set("rpy", " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(placement.rotation)))


def rewrite_urdf(
    xml: str,
    kept_joints: Sequence[str],
    locked_configuration: Mapping[str, float] | None = None,
    *,
    urdf_damping: bool = False,
    label: str = "<URDF string>",
) -> str:
    """The URDF text MuJoCo compiles for the plant (module docstring): no geometry, the movable
    joints not in `kept_joints` fixed at their `locked_configuration` (default 0), and no
    `<dynamics>` unless `urdf_damping`.

    Args:
        xml: The URDF text.
        kept_joints: The joints of our model (they stay movable).
        locked_configuration: Positions of the locked joints by name [rad or m].
        urdf_damping: Keep the URDF's joint damping and friction.
        label: Where the text came from, for messages.

    Returns:
        The rewritten URDF text.

    Raises:
        ModelError: Malformed XML, a kept joint missing or not revolute/prismatic/continuous, or
            a locked position for a joint that is not locked.
    """
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise ModelError(f"{label} is not well-formed XML ({exc}); fix the URDF", value=label) from exc
    joints = {str(j.get("name")): j for j in root.iter("joint") if j.get("name") is not None and j.get("type") is not None}
    kept = list(kept_joints)
    for name in kept:
        if name not in joints:
            raise ModelError(f"{label}: joint '{name}' of the robot is not in this URDF; build the plant from the "
                             f"robot's own URDF (joints here: {sorted(joints)})", joint=name)
        if joints[name].get("type") not in MOVABLE:
            raise ModelError(f"{label}: joint '{name}' is of type {joints[name].get('type')}; the plant handles "
                             f"{MOVABLE} joints", joint=name)
    locked_configuration = dict(locked_configuration or {})
    for name in locked_configuration:
        if name in kept or name not in joints:
            raise ModelError(f"{label}: locked_configuration names '{name}', which is not a locked joint; locked "
                             f"joints are {sorted(set(joints) - set(kept))}", joint=name)
    for link in root.iter("link"):
        for child in list(link):
            if child.tag in ("visual", "collision"):
                link.remove(child)
    for name, joint in joints.items():
        kind = joint.get("type")
        if not urdf_damping:
            for dynamics in joint.findall("dynamics"):
                joint.remove(dynamics)
        if name in kept or kind == "fixed":
            continue
        if kind in MOVABLE:
            _locked_origin(joint, float(locked_configuration.get(name, 0.0)), kind)
        joint.set("type", "fixed")
        for child in list(joint):
            if child.tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
                joint.remove(child)
    _drop_static_inertia(root)
    return ET.tostring(root, encoding="unicode")


def _drop_static_inertia(root: ET.Element) -> None:
    """Remove `<inertial>` from the links welded to the world (the root link and every link reached
    from it through fixed joints only): they do not move, so they do not enter M, C or G, and
    MuJoCo would reject their inertia if it is not physically valid (some URDFs ship such values
    on static parts, which Pinocchio accepts)."""
    children: dict[str | None, list[str]] = {}
    has_parent = set()
    for joint in root.iter("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None or joint.get("type") != "fixed":
            if child is not None:
                has_parent.add(child.get("link"))
            continue
        children.setdefault(str(parent.get("link")), []).append(str(child.get("link")))
        has_parent.add(child.get("link"))
    links = {link.get("name"): link for link in root.iter("link")}
    static = [name for name in links if name not in has_parent]  # the root link(s)
    seen = set()
    while static:
        name = static.pop()
        if name in seen:
            continue
        seen.add(name)
        static += children.get(name, [])
        link = links.get(name)
        if link is not None:
            for inertial in link.findall("inertial"):
                link.remove(inertial)


class MujocoPlant(Plant):
    """A MuJoCo simulation of one arm, in our model's joint order (module docstring).

    Args:
        source: The URDF file, its text, or an example_robot_data name (its URDF file).
        robot: Our `Robot` of the same URDF: its joint names, base placement and model (for the
            check) are used. Without it, `joints` / `locked_joints` select the joints as in
            `Robot.load`, in the order Pinocchio gives them.
        joints: Keep only these joints (without `robot`).
        locked_joints: Lock these joints (without `robot`, when `joints` is None).
        locked_configuration: Positions [rad or m] of the locked joints by name; default 0.
        base_placement: Where the URDF's root link sits (pin.SE3, 4x4, {xyz, rpy}); default:
            the robot's, else identity.
        timestep: MuJoCo's step [s] (default 1 ms).
        integrator: "rk4" (default), "euler", "implicit" or "implicitfast" (MuJoCo's).
        urdf_damping: Keep the URDF's joint damping and friction (default: drop them, as
            Pinocchio's ABA has none).
        check: With `robot`, compare MuJoCo's M and G with Pinocchio's at a generic
            configuration (relative 1e-8) and raise if they differ (a wrong locked position or
            a different URDF).

    Raises:
        ModelError: The URDF cannot be built or does not match the robot (the message says why).
        ConfigurationError: A bad timestep or integrator.
    """

    def __init__(
        self,
        source: str | Path,
        *,
        robot: Robot | None = None,
        joints: Sequence[str] | None = None,
        locked_joints: Sequence[str] = (),
        locked_configuration: Mapping[str, float] | None = None,
        base_placement: Any = None,
        timestep: float = 1e-3,
        integrator: str = "rk4",
        urdf_damping: bool = False,
        check: bool = True,
    ) -> None:
        mujoco = _import_mujoco()
        self._mj = mujoco
        if not (isinstance(timestep, (int, float)) and 0.0 < timestep < math.inf):
            raise ConfigurationError(f"timestep = {timestep!r} must be a positive, finite number [s]",
                                     key="timestep", value=timestep)
        if integrator not in INTEGRATORS:
            raise ConfigurationError(f"integrator = {integrator!r}; use one of {INTEGRATORS} (MuJoCo's)",
                                     key="integrator", value=integrator)
        xml, label = _urdf_text(source)
        if robot is not None:
            if joints is not None or locked_joints:
                raise ConfigurationError("give either robot= or joints= / locked_joints=, not both: the robot's "
                                         "joints are the plant's", key="joints")
            names, reference_model = robot.joint_names, robot.model
            placement = robot.base_placement if base_placement is None else as_se3(base_placement)
        else:
            loaded = load_model(xml, joints=joints, locked_joints=locked_joints,
                                locked_configuration=locked_configuration, load_geometry=False)
            names, reference_model = [n for n in loaded.model.names][1:], None
            placement = as_se3(base_placement)
        self.name = robot.name if robot is not None else Path(label).stem
        self.joint_names = list(names)
        self.source, self.integrator = label, integrator
        self.base_placement = placement
        self.urdf = rewrite_urdf(xml, names, locked_configuration, urdf_damping=urdf_damping, label=label)
        self.model = self._compile(self.urdf, placement, timestep, integrator, label)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        self._qadr = np.array([self.model.jnt_qposadr[j] for j in ids], dtype=np.int64)
        self._vadr = np.array([self.model.jnt_dofadr[j] for j in ids], dtype=np.int64)
        if self.model.nq != len(names) or self.model.nv != len(names):
            raise ModelError(f"{label}: MuJoCo's model has nq={self.model.nq}, nv={self.model.nv} for the "
                             f"{len(names)} joints {names}; lock the other joints", value=label)
        self._full_m = np.zeros((self.model.nv, self.model.nv))
        self._tau = np.zeros(self.dof)
        self._warnings = self._warning_count()
        mujoco.mj_forward(self.model, self.data)
        if robot is not None and check:
            self._check_against(reference_model, label)

    # ---------------------------------------------------------------- building
    def _compile(self, urdf: str, placement: pin.SE3, timestep: float, integrator: str, label: str) -> Any:
        mujoco = self._mj
        try:
            spec = mujoco.MjSpec.from_string(urdf)
        except Exception as exc:  # MuJoCo raises ValueError with its parser's message
            raise ModelError(f"{label}: MuJoCo cannot read the URDF: {exc}", value=label) from exc
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        spec.option.timestep = float(timestep)
        spec.option.integrator = {
            "rk4": mujoco.mjtIntegrator.mjINT_RK4, "euler": mujoco.mjtIntegrator.mjINT_EULER,
            "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
        }[integrator]
        spec.option.gravity = [0.0, 0.0, -9.81]
        if not placement.isIdentity():
            body = spec.worldbody.first_body()
            while body is not None:
                moved = placement * pin.SE3(_quat_to_matrix(body.quat), np.asarray(body.pos, dtype=float))
                body.pos = moved.translation
                body.quat = _matrix_to_quat(moved.rotation)
                body = spec.worldbody.next_body(body)
        try:
            return spec.compile()
        except Exception as exc:
            raise ModelError(
                f"{label}: MuJoCo cannot compile the plant model: {exc}. MuJoCo needs a positive mass and a "
                "physically valid inertia (positive eigenvalues, triangle inequality) for every moving link, "
                "which Pinocchio does not check: fix the named link's <inertial> in the URDF",
                value=label) from exc

    def _check_against(self, model: pin.Model, label: str) -> None:
        data = model.createData()
        q = np.clip(0.3 * np.arange(1, self.dof + 1) / self.dof - 0.1, model.lowerPositionLimit,
                    model.upperPositionLimit)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        G = pin.computeGeneralizedGravity(model, data, q)
        scale = max(1.0, float(np.abs(M).max()))
        dM = float(np.abs(self.mass_matrix(q) - M).max())
        dG = float(np.abs(self.gravity(q) - G).max())
        if dM > 1e-8 * scale or dG > 1e-8 * max(1.0, float(np.abs(G).max())):
            raise ModelError(
                f"{label}: MuJoCo's model differs from robot '{self.name}' (max |dM| = {dM:.3g}, max |dG| = {dG:.3g} "
                f"at q = {np.round(q, 3)}): build the plant from the robot's own URDF, give the locked joints' "
                "positions with locked_configuration=..., and the same base placement", value=label)

    # ----------------------------------------------------------------- state
    @property
    def dof(self) -> int:
        """The number of joints."""
        return len(self.joint_names)

    @property
    def timestep(self) -> float:
        """MuJoCo's step [s]."""
        return float(self.model.opt.timestep)

    @property
    def q(self) -> np.ndarray:
        """Joint positions [rad or m] in our joint order (a copy)."""
        return self.data.qpos[self._qadr]

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities [rad/s or m/s] in our joint order (a copy)."""
        return self.data.qvel[self._vadr]

    @property
    def time(self) -> float:
        """Simulated time since `reset` [s]."""
        return float(self.data.time)

    @property
    def torque(self) -> np.ndarray:
        """The torque held in qfrc_applied [N m] (a copy)."""
        return self._tau.copy()

    @property
    def lower_limits(self) -> np.ndarray:
        """MuJoCo's lower joint limits [rad or m] (-inf where a joint is not limited)."""
        return self._limits(0)

    @property
    def upper_limits(self) -> np.ndarray:
        """MuJoCo's upper joint limits [rad or m] (+inf where a joint is not limited)."""
        return self._limits(1)

    def _limits(self, column: int) -> np.ndarray:
        mujoco = self._mj
        out = np.full(self.dof, np.inf if column else -np.inf)
        for i, name in enumerate(self.joint_names):
            j = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if self.model.jnt_limited[j]:
                out[i] = self.model.jnt_range[j, column]
        return out

    def _vector(self, value: ArrayLike, label: str) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        if arr.shape != (self.dof,):
            raise StateError(f"plant '{self.name}': {label} has shape {arr.shape}, expected ({self.dof},) "
                             f"(joints {self.joint_names})", robot=self.name, key=label, value=arr)
        if not np.all(np.isfinite(arr)):
            raise StateError(f"plant '{self.name}': {label} has non-finite entries: {arr}", robot=self.name,
                             key=label, value=arr)
        return arr

    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Start over at time 0 from (q [rad], qd [rad/s], default 0) with zero torque.

        Raises:
            StateError: A wrong size or non-finite entries.
        """
        q = self._vector(q, "q")
        qd = np.zeros(self.dof) if qd is None else self._vector(qd, "qd")
        mujoco = self._mj
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qadr] = q
        self.data.qvel[self._vadr] = qd
        self._tau[:] = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._warnings = self._warning_count()

    def set_torque(self, tau: ArrayLike) -> None:
        """Apply the joint torques `tau` [N m] (qfrc_applied), held until changed.

        Raises:
            StateError: A wrong size or non-finite entries.
        """
        self._tau[:] = self._vector(tau, "tau")
        self.data.qfrc_applied[self._vadr] = self._tau

    def step(self, n: int = 1) -> None:
        """Advance `n` MuJoCo steps (n * timestep seconds) with the held torque.

        Raises:
            ConfigurationError: n is not a positive integer.
            DivergenceError: MuJoCo reported a bad (non-finite or huge) state and reset itself.
        """
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ConfigurationError(f"step(n = {n!r}): n must be a positive integer", key="n", value=n)
        mj_step, model, data = self._mj.mj_step, self.model, self.data
        for _ in range(int(n)):
            mj_step(model, data)
        if self._warning_count() != self._warnings:
            self._warnings = self._warning_count()
            raise DivergenceError(
                f"plant '{self.name}': MuJoCo found a non-finite or too large state near t = {self.time:.4f} s and "
                "reset its data; the torques or the timestep are too large for this arm", robot=self.name)

    def _warning_count(self) -> int:
        w = self._mj.mjtWarning
        return sum(int(self.data.warning[k].number) for k in (w.mjWARN_BADQACC, w.mjWARN_BADQVEL, w.mjWARN_BADQPOS))

    # ---------------------------------------------------------------- checks
    def _at(self, q: ArrayLike, qd: ArrayLike | None, tau: ArrayLike | None) -> Any:
        data = self._scratch
        data.qpos[:] = 0.0
        data.qvel[:] = 0.0
        data.qfrc_applied[:] = 0.0
        data.qpos[self._qadr] = self._vector(q, "q")
        if qd is not None:
            data.qvel[self._vadr] = self._vector(qd, "qd")
        if tau is not None:
            data.qfrc_applied[self._vadr] = self._vector(tau, "tau")
        self._mj.mj_forward(self.model, data)
        return data

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """MuJoCo's joint-space inertia matrix M(q) (mj_fullM) in our joint order [kg m^2]."""
        data = self._at(q, None, None)
        self._mj.mj_fullM(self.model, data, self._full_m)
        return self._full_m[np.ix_(self._vadr, self._vadr)].copy()

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """MuJoCo's gravity torque G(q) (qfrc_bias at zero velocity) in our joint order [N m]."""
        return self._at(q, None, None).qfrc_bias[self._vadr].copy()

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, *, constraints: bool = False) -> np.ndarray:
        """qdd [rad/s^2] for the state (q, qd) and the torque tau [N m].

        Args:
            q, qd, tau: The state and the applied torque, in our joint order.
            constraints: Include MuJoCo's constraint forces (joint limits); default False: the
                rigid-body acceleration M^-1 (tau - C qd - G) (qacc_smooth), comparable to ABA.

        Returns:
            The joint accelerations in our joint order.
        """
        data = self._at(q, qd, tau)
        return (data.qacc if constraints else data.qacc_smooth)[self._vadr].copy()

    def __repr__(self) -> str:
        return (f"MujocoPlant('{self.name}', dof={self.dof}, timestep={self.timestep:g} s, "
                f"integrator={self.integrator!r})")


def _quat_to_matrix(quat: Sequence[float] | np.ndarray) -> np.ndarray:
    w, x, y, z = (float(v) for v in quat)
    return pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()


def _matrix_to_quat(rotation: np.ndarray) -> list[float]:
    quat = pin.Quaternion(rotation)
    return [quat.w, quat.x, quat.y, quat.z]
