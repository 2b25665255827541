"""MuJoCo as a plant: the same URDF as the robot, simulated by MuJoCo (a `SteppedPlant`).

The controllers keep their Pinocchio models; the plant is MuJoCo's model of the same arm::

    robot = paper_robot("exp_follower")
    plant = MujocoPlant(shipped_urdf_dir() / "exp_follower.urdf", robot=robot, timestep=1e-3)
    plant.reset(q0)
    for each control period:
        plant.set_torque(controller.compute(plant.q, plant.qd, x, xd, xdd).tau_applied)
        plant.step(n)                          # torque held over the n steps (sample-and-hold)

MuJoCo compiles the robot's URDF rewritten by `sim/mujoco_urdf.py` (no geometry, the locked
joints fixed, no URDF friction unless asked for, no inertia on static links). The base placement
(pin.SE3, 4x4 or {xyz, rpy}, default the robot's) places the URDF's root link in the world;
gravity is (0, 0, -9.81) m/s^2, Pinocchio's default. Friction is the plant's own
(`viscous_friction` -> MuJoCo's joint damping, `coulomb_friction` -> frictionloss; see
`sim/plant.py` for how they compare with the Pinocchio plant's).

MuJoCo's joint limits (from the URDF's `<limit lower upper>`) stay active: they act through
MuJoCo's soft constraints (solref, solimp), so a joint pushed past its limit stops there within
that softness. Vectors (q, qd, tau) are in the joint order of our Pinocchio model, mapped by
joint name.

`mass_matrix`, `gravity` and `forward_dynamics` evaluate MuJoCo at a given state on scratch
data (the simulation state is not touched), for checks against Pinocchio.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from .. import validate
from ..errors import ConfigurationError, DivergenceError, ModelError, StateError
from ..model.inertia import mass_matrix
from ..model.loading import load_model
from ..model.robot import Robot, as_se3
from .integrators import RK4
from .mujoco_urdf import rewrite_urdf, urdf_text
from .plant import SteppedPlant, check_friction_step, damper_rate, friction_coefficients


def _import_mujoco() -> Any:
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - mujoco is a dependency
        raise ModelError("the MuJoCo plant needs the 'mujoco' package: pip install mujoco") from exc
    return mujoco


class MujocoPlant(SteppedPlant):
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
        urdf_damping: Keep the URDF's `<dynamics damping friction>` as MuJoCo's damping and
            frictionloss (default: drop them; the plant's friction is its own arguments).
        viscous_friction: b [N m s/rad], scalar or per joint: MuJoCo's joint damping.
        coulomb_friction: c [N m], scalar or per joint: MuJoCo's frictionloss (dry friction).
        check: With `robot`, compare MuJoCo's M and G with Pinocchio's at a generic
            configuration (relative 1e-8) and raise if they differ (a wrong locked position or
            a different URDF).

    Raises:
        ModelError: The URDF cannot be built or does not match the robot (the message says why).
        ConfigurationError: A bad timestep, integrator or friction, or friction given with
            `urdf_damping`.
    """

    kind = "mujoco"
    INTEGRATORS = ("rk4", "euler", "implicit", "implicitfast")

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
        viscous_friction: ArrayLike | None = None,
        coulomb_friction: ArrayLike | None = None,
        check: bool = True,
    ) -> None:
        mujoco = _import_mujoco()
        self._mj = mujoco
        timestep = validate.positive(timestep, "timestep", hint="MuJoCo's step [s], e.g. 0.001")
        if integrator not in self.INTEGRATORS:
            raise ConfigurationError(f"integrator = {integrator!r}; use one of {self.INTEGRATORS} (MuJoCo's)",
                                     key="integrator", value=integrator)
        xml, label = urdf_text(source)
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
        self._set_friction(viscous_friction, coulomb_friction, urdf_damping)
        self._full_m = np.zeros((self.model.nv, self.model.nv))
        self._tau = np.zeros(self.dof)
        self._warnings = self._warning_count()
        mujoco.mj_forward(self.model, self.data)
        if robot is not None and check:
            self._check_against(reference_model, label)

    @classmethod
    def for_robot(cls, robot: Robot, dt: float, *, model: pin.Model | None = None, **options: Any) -> MujocoPlant:
        """MuJoCo's model of `robot` from the robot's own source (file, text or example_robot_data
        name), joints, locked positions and base placement, at timestep dt [s] (MuJoCo's RK4 unless
        `integrator` says otherwise);
        `options`: the constructor's (friction, integrator, ...).

        Raises:
            ConfigurationError: The robot was not loaded from a URDF (no source), or a Pinocchio
                `model` is given (a perturbed plant is a `PinocchioPlant`).
        """
        if model is not None:
            raise ConfigurationError(f"robot '{robot.name}': plant perturbations (scaled masses, inertias, lengths, "
                                     "joint offsets) apply to the Pinocchio plant only; remove them to simulate in "
                                     "MuJoCo", robot=robot.name, key="model")
        if robot.source is None:
            raise ConfigurationError(f"robot '{robot.name}': a MuJoCo plant is built from the robot's URDF, and this "
                                     "robot was built from a pinocchio.Model; load it with Robot.load(...)",
                                     robot=robot.name, key="plant")
        options.setdefault("integrator", "rk4")
        return cls(robot.source, robot=robot, locked_configuration=robot.locked_configuration, timestep=dt, **options)

    # ---------------------------------------------------------------- building
    def _set_friction(self, viscous: ArrayLike | None, coulomb: ArrayLike | None, urdf_damping: bool) -> None:
        """The joints' damping and frictionloss from the arguments, or the URDF's with `urdf_damping`."""
        if urdf_damping and (viscous is not None or coulomb is not None):
            raise ConfigurationError(f"plant '{self.name}': give the friction either in the URDF (urdf_damping=True) "
                                     "or as viscous_friction / coulomb_friction, not both", robot=self.name,
                                     key="urdf_damping")
        if urdf_damping:
            self.viscous = self.model.dof_damping[self._vadr].copy()
            self.coulomb = self.model.dof_frictionloss[self._vadr].copy()
            return
        self.viscous = friction_coefficients(0.0 if viscous is None else viscous, self.dof, self.name,
                                             "viscous_friction")
        self.coulomb = friction_coefficients(0.0 if coulomb is None else coulomb, self.dof, self.name,
                                             "coulomb_friction")
        self.model.dof_damping[self._vadr] = self.viscous
        self.model.dof_frictionloss[self._vadr] = self.coulomb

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
        M = mass_matrix(model, data, q)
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

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        return self.q, self.qd

    def advance(self, dt: float) -> None:
        """Advance dt [s]: `step` dt / timestep times with the held torque.

        Raises:
            ConfigurationError: dt is not a whole number of timesteps.
            DivergenceError: See `step`.
        """
        ratio = dt / self.timestep
        n = round(ratio) if math.isfinite(ratio) else 0
        if n < 1 or abs(n * self.timestep - dt) > 1e-9 * dt:
            raise ConfigurationError(f"plant '{self.name}': a step of {dt:g} s is not a whole number of MuJoCo's "
                                     f"timestep {self.timestep:g} s; build the plant with timestep = dt",
                                     robot=self.name, key="timestep", value=dt)
        self.step(n)

    def step(self, n: int = 1) -> None:
        """Advance `n` MuJoCo steps (n * timestep seconds) with the held torque.

        Raises:
            ConfigurationError: n is not a positive integer.
            DivergenceError: MuJoCo reported a bad (non-finite or huge) state and reset itself.
        """
        n = validate.integer(n, "n", minimum=1)
        mujoco = self._mj
        mj_step, model, data = mujoco.mj_step, self.model, self.data
        heard: list[str] = []
        start, taken = self.time, 0
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(heard.append)  # MuJoCo's own handler appends to MUJOCO_LOG.TXT in the working directory
        try:
            while taken < n:
                mj_step(model, data)
                taken += 1
                if heard and self._warning_count() != self._warnings:  # diverged: MuJoCo reset its data
                    break
        finally:
            mujoco.set_mju_user_warning(previous)
        if self._warning_count() != self._warnings:
            self._warnings = self._warning_count()
            said = f" (MuJoCo: {heard[0]})" if heard else ""
            raise DivergenceError(  # MuJoCo's reset set its clock back: the time is the step's
                f"plant '{self.name}': MuJoCo found a non-finite or too large state near t = "
                f"{start + taken * self.timestep:.4f} s and reset its data{said}; the torques or the timestep are too "
                "large for this arm", robot=self.name)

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

    @property
    def damping_limit(self) -> float:
        """The largest rate x timestep of a joint damper that MuJoCo's integrator steps without
        growth: RK4's 2.785 (explicit in damping, as the package's RK4); MuJoCo's Euler, implicit
        and implicitfast integrate joint damping implicitly (no limit)."""
        return RK4().damping_limit if self.integrator == "rk4" else math.inf

    def damping_rates(self, q: ArrayLike) -> list[tuple[float, int]]:
        """At rest at q [rad], (rate [1/s], joint) of the joint damping as a damper,
        lambda_max(M^-1 diag(b)) with MuJoCo's M (armature included), then (0, 0): frictionloss is a
        constraint of the solver, not a smooth slope (`sim.plant.check_friction_step`)."""
        return [damper_rate(np.linalg.inv(self.mass_matrix(q)), self.viscous), (0.0, 0)]

    def check_step(self, name: str, joints: list[str], q0: ArrayLike) -> None:
        """Refuse joint damping that MuJoCo's RK4 cannot step at this timestep from q0 [rad]
        (`sim.plant.check_friction_step`; the run would diverge within milliseconds).

        Raises:
            ConfigurationError: Named by robot and joint, with the timestep and the integrator that would do.
        """
        check_friction_step(self, name, joints, q0, self.timestep, f"MuJoCo's {self.integrator}", self.damping_limit,
                            alternative=', or MuJoCo\'s implicitfast integrator, which integrates the damping '
                                        'implicitly (integrator = "implicitfast" in the scenario or --integrator '
                                        'implicitfast; from Python simulate(..., plant="mujoco", integrator='
                                        '"implicitfast") for the plants it builds, MujocoPlant(..., integrator='
                                        '"implicitfast") for one built by hand)',
                            step="timestep (the run's dt)")

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, *, constraints: bool = False) -> np.ndarray:
        """qdd [rad/s^2] for the state (q, qd) and the torque tau [N m].

        Args:
            q, qd, tau: The state and the applied torque, in our joint order.
            constraints: Include MuJoCo's constraint forces (joint limits, frictionloss); default
                False: M^-1 (tau - C qd - G - b qd) (qacc_smooth, with the joint damping b),
                comparable to ABA.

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
