"""`FrankaArm`: one Franka (Panda / FR3) over libfranka, as a plant that advances by itself::

    arm = FrankaArm("127.0.0.2")              # connects, builds the model, checks it against O_T_EE
    controller = Controller(arm.robot)
    arm.start()                               # libfranka's torque control
    for _ in range(1000):
        arm.step()                            # blocks until the robot's next state (about 1 ms)
        q, qd = arm.read()
        arm.write(controller.compute(q, qd, x_ref).tau_applied)   # the TOTAL joint torque
    arm.finish()                              # ramp to zero added torque, then motion_finished
    arm.close()

The protocol is the one of a stepped plant: `read()` returns the last state, `step()` waits for the
next one and returns the robot time that passed (libfranka's `Duration`: the clock of the run,
never the wall clock), `write(tau)` sends the total joint torque through `TorqueCommand` (the
bound B, the robot's gravity removed, the rate limit). libfranka's cycle is strict: each state read
(`step`) is answered by one command (`write`) before the next read.

Ending a motion: `finish()` ramps the command to zero added torque at the rate limit (so the last
command respects the robot's rate too), then sends zero torque with `motion_finished`; the robot's
own controller takes over. After a lost connection nothing more can be read: `abort()` sends zero
torque with `motion_finished` once, and failures of that send are ignored.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ... import validate
from ...errors import ModelError, RobotInterfaceError
from ...model.robot import Robot
from .command import PERIOD, TorqueCommand
from .library import Realtime, check_address, connect, interface_error, pylibfranka
from .model import FLANGE, POSE_TOLERANCE, EndEffectorLoad, column_major, franka_robot, pose_error

FRANKA_DOF = 7
RAMP_LIMIT = 10_000
"""The most cycles a ramp to zero may take (10 s at 1 kHz; a ramp at the rate limit takes B / r)."""


class FrankaArm:
    """A Franka over libfranka: reads q, dq and O_T_EE each cycle, sends torques (module docstring).

    Args:
        address: The robot's IP address or host name ("127.0.0.2" for a simulated one).
        robot: The arm's model with the end effector as its first task frame; None: `urdf` with
            the robot's F_T_EE added (`model.franka_robot`).
        urdf: The arm's URDF file when `robot` is None; None: franky-sim's FR3.
        flange: The URDF link of libfranka's flange frame F (when `robot` is None).
        name: The robot's name in messages (when `robot` is None).
        base_placement: Where the robot's base sits in the world (when `robot` is None).
        task_axes: The world axes of the end effector that form X (when `robot` is None).
        torque_limit: B [N m] on the total joint torque; None: the URDF's effort limits.
        command_limit: L [N m], the largest command the robot accepts; None: the effort limits.
        max_rate: [N m/s] The torque-rate limit per joint (the robot's 1000 N m/s).
        realtime: "ignore" (no realtime kernel needed) or "enforce" (libfranka's default on a real robot).
        pose_tolerance: [m, rad] The largest difference between the model's end-effector pose and
            the robot's O_T_EE at the state read on connecting.
        model_load: Add the end-effector load the robot reports (m_ee, F_x_Cee, I_ee: the hand) to
            the model (when `robot` is None); the URDF alone lacks it.
        armature: The rotor inertia per joint [kg m^2] to add to the model (when `robot` is None),
            e.g. `model.FRANKY_SIM_ARMATURE`; None: the URDF's (none).
        locked_joints: URDF joints to lock (when `robot` is None), e.g. a hand's fingers.

    Attributes:
        address: The robot's address.
        robot: The model (task frame: the end effector).
        command: The `TorqueCommand` (the last total, gravity and command sent).
        state: The last libfranka `RobotState` read.
        flange_to_ee: The robot's F_T_EE (4x4).
        pose_error: (position [m], rotation [rad]) of the model's end effector against O_T_EE on connecting.
        time: [s] Robot time since the motion started; `elapsed`: between the last two states.

    Raises:
        ConfigurationError: A bad address or option.
        RobotInterfaceError: pylibfranka is missing, or the robot cannot be reached (one line).
        ModelError: The model does not fit the robot (joints, or its end-effector pose).
    """

    def __init__(self, address: str, robot: Robot | None = None, *, urdf: str | Path | None = None, flange: str = FLANGE,
                 name: str = "fr3", base_placement: Any = None, task_axes: str = "xyz",
                 torque_limit: ArrayLike | None = None, command_limit: ArrayLike | None = None,
                 max_rate: ArrayLike = 1000.0, realtime: Realtime = "ignore",
                 pose_tolerance: float = POSE_TOLERANCE, model_load: bool = False,
                 armature: ArrayLike | None = None, locked_joints: Sequence[str] = ()) -> None:
        self.address = check_address(address)
        tolerance = validate.positive(pose_tolerance, "pose_tolerance", hint="[m and rad], e.g. 0.005")
        self._library = pylibfranka()
        self._robot, self._scheduling = connect(self.address, realtime)
        self._control: Any = None
        self._failed = False
        try:
            self.state: Any = self._call(self._robot.read_once, "reading the first state")
            self.flange_to_ee = column_major(self.state.F_T_EE, "F_T_EE")
            self.robot = robot if robot is not None else franka_robot(
                self.flange_to_ee, urdf=urdf, flange=flange, name=name, base_placement=base_placement,
                task_axes=task_axes, load=EndEffectorLoad.from_state(self.state) if model_load else None,
                armature=armature, locked_joints=locked_joints)
            self._check_model(tolerance)
            self.command = TorqueCommand(self.robot, torque_limit=torque_limit, command_limit=command_limit,
                                         max_rate=max_rate)
        except BaseException:
            self.close()
            raise
        self.time = 0.0  # [s] robot time since the motion started
        self.elapsed = 0.0  # [s] robot time between the last two states read
        self._q = np.array(self.state.q, dtype=float)
        self._dq = np.array(self.state.dq, dtype=float)

    def _check_model(self, tolerance: float) -> None:
        q = np.array(self.state.q, dtype=float)
        if self.robot.dof != q.size:
            raise ModelError(f"robot at {self.address} has {q.size} joints and the model '{self.robot.name}' "
                             f"{self.robot.dof}; give the arm's URDF", robot=self.robot.name, value=self.robot.dof)
        position, rotation = pose_error(self.robot, q, column_major(self.state.O_T_EE, "O_T_EE"))
        self.pose_error = (position, rotation)
        if not (position <= tolerance and rotation <= tolerance):
            raise ModelError(
                f"robot at {self.address}: the model's end effector '{self.robot.task_frames[0]}' is {position:.3g} m "
                f"and {rotation:.3g} rad from the robot's O_T_EE (tolerance {tolerance:g}); give the arm's URDF and "
                "flange link, or a model whose first task frame is the robot's end effector (F_T_EE)",
                robot=self.robot.name, joint=self.robot.task_frames[0], value=[position, rotation])

    # ------------------------------------------------------------------ state
    @property
    def active(self) -> bool:
        """True between `start()` and the end of the motion."""
        return self._control is not None

    @property
    def failed(self) -> bool:
        """True once a library call failed (a lost connection, an aborted motion): nothing more is read."""
        return self._failed

    @property
    def dof(self) -> int:
        """The number of joints (7)."""
        return self.robot.dof

    @property
    def pose(self) -> np.ndarray:
        """O_T_EE of the last state: the end-effector pose in the robot's base frame (4x4)."""
        return column_major(self.state.O_T_EE, "O_T_EE")

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """(q [rad], dq [rad/s]) of the last state read (copies)."""
        return self._q.copy(), self._dq.copy()

    # ------------------------------------------------------------------ motion
    def start(self) -> None:
        """Start libfranka's torque control from zero added torque (the robot holds its gravity).

        Raises:
            RobotInterfaceError: A motion is running, the connection is lost, or the robot refuses.
        """
        if self._control is not None or self._failed:
            raise RobotInterfaceError(f"robot at {self.address}: "
                                      + ("a motion is running; finish() it first" if self._control is not None
                                         else "the connection failed; connect again with a new FrankaArm"),
                                      key="address", value=self.address, address=self.address)
        self._control = self._call(self._robot.start_torque_control, "starting torque control")
        self.command.reset()
        self.time = self.elapsed = 0.0

    def step(self) -> float:
        """Wait for the robot's next state (libfranka's readOnce, about 1 ms) and take it.

        Returns:
            The robot time since the previous state [s] (0 for the first state of a motion).

        Raises:
            RobotInterfaceError: No motion is running, the connection was lost, or the robot
                aborted the motion (one line with the address and the time).
        """
        control = self._running()
        state, duration = self._call(control.readOnce, f"at t = {self.time:.3f} s")
        self.state = state
        self.elapsed = float(duration.to_sec())
        self.time += self.elapsed
        self._q[:] = state.q
        self._dq[:] = state.dq
        return self.elapsed

    @property
    def skipped(self) -> int:
        """The robot periods between the last two states that got no command of ours."""
        return max(0, round(self.elapsed / PERIOD) - 1)

    def write(self, tau: ArrayLike) -> np.ndarray:
        """Send the total joint torque `tau` [N m] (`TorqueCommand`: within B, minus G, rate limited
        from the command the robot reports it applied last).

        Returns:
            The torque sent (`command.sent`, overwritten by the next call) [N m].

        Raises:
            StateError: A wrong size or a non-finite entry (nothing is sent).
            RobotInterfaceError: No motion is running or the connection was lost.
        """
        control = self._running()
        sent = self.command.command(np.asarray(tau, dtype=float), self._q, self._applied())
        self._send(control, sent, finished=False)
        return sent

    def _applied(self) -> np.ndarray:
        """The command the robot applied last, as its state reports it (tau_J_d) [N m]."""
        return np.asarray(self.state.tau_J_d, dtype=float)

    @property
    def applied_torque(self) -> np.ndarray:
        """[N m] The total joint torque the robot applied over the last period, as its last state
        reports it: the command it applied (tau_J_d) plus the gravity that command was sent without
        (the robot adds its own)."""
        return self._applied() + self.command.gravity

    def finish(self) -> int:
        """End the motion: ramp to zero added torque at the rate limit, then zero with motion_finished
        (`finish_motions` for this arm alone).

        Returns:
            The number of ramp cycles sent before the final command.

        Raises:
            RobotInterfaceError: The connection failed during the ramp (zero torque with
                motion_finished was then attempted once).
        """
        return finish_motions([self])

    def ramp(self) -> None:
        """Answer the last state with the next command of the ramp to zero added torque."""
        self._send(self._running(), self.command.ramp_to_zero(self._applied()), finished=False)

    def abort(self) -> None:
        """Send zero torque with motion_finished once, without reading; failures are ignored."""
        control, self._control = self._control, None
        self.command.sent[:] = 0.0
        if control is None:
            return
        try:
            self._send(control, self.command.sent, finished=True)
        except (RobotInterfaceError, KeyboardInterrupt):
            self._failed = True

    def close(self) -> None:
        """End a running motion (`finish`), release the connection and set the connecting thread's
        scheduling back (`scheduling.py`); safe to call twice."""
        try:
            if self._control is not None:
                self.finish()
        finally:
            self._control = None
            self._robot = None
            self._scheduling.restore()

    def __enter__(self) -> FrankaArm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ library calls
    def _running(self) -> Any:
        if self._control is None:
            raise RobotInterfaceError(f"robot at {self.address}: no motion is running; call start() first"
                                      + (" (a library call failed)" if self._failed else ""),
                                      key="address", value=self.address, address=self.address)
        return self._control

    def _send(self, control: Any, torque: np.ndarray, *, finished: bool) -> None:
        command = self._library.Torques(torque.tolist())
        if finished:
            command.motion_finished = True
        self._call(control.writeOnce, f"at t = {self.time:.3f} s", command)

    def _call(self, function: Any, during: str, *args: Any) -> Any:
        """function(*args); a library failure marks the connection lost and becomes one line."""
        try:
            return function(*args)
        except (RuntimeError, self._library.FrankaException) as exc:
            self._failed = True
            raise interface_error(self.address, exc, during) from exc

    def __repr__(self) -> str:
        state = "failed" if self._failed else ("moving" if self._control is not None else "idle")
        return f"FrankaArm('{self.address}', robot='{self.robot.name}', {state})"


def finish_motions(arms: Sequence[FrankaArm]) -> int:
    """End the running motions of several arms together (one thread, interleaved like the loop).

    Every arm still connected ramps to zero added torque at its rate limit, all in the same
    cycles (an arm left without commands while another ramps would be a lost packet for its
    robot); then each is sent zero torque with `motion_finished`. An arm whose connection failed
    is sent that final command at once. A Ctrl-C during the ramp ends it there.

    Returns:
        The number of ramp cycles.

    Raises:
        RobotInterfaceError: The first failure during the ramp, after every motion was ended.
    """
    running = [arm for arm in arms if arm.active]
    for arm in running:
        if arm.failed:
            arm.abort()
    ramping = [arm for arm in running if arm.active]
    cycles, error = 0, None
    try:
        while cycles < RAMP_LIMIT and any(np.any(arm.command.sent != 0.0) for arm in ramping):
            for arm in ramping:
                arm.step()
            for arm in ramping:
                arm.ramp()
            cycles += 1
        for arm in ramping:
            arm.step()
    except KeyboardInterrupt:
        pass
    except RobotInterfaceError as exc:
        error = exc
    for arm in ramping:
        arm.abort()
    if error is not None:
        raise error
    return cycles
