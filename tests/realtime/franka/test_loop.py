"""A Controller over libfranka on a simulated FR3 (franky-sim on its own loopback address): a pose hold,
the robot's gravity against the model's, a 3 cm circle (RMS error reported), a torque jump rate-limited
on the wire, and a late cycle, Ctrl-C and an exception each ending the motion with the log kept."""

import time

import numpy as np
import pytest

pytest.importorskip("pylibfranka", reason="the [franka] extra is not installed")
pytest.importorskip("franky_sim", reason="the [franka] extra is not installed")

from robot_containment import Controller
from robot_containment.control import Constant, Harmonic
from robot_containment.errors import ModelError, RobotInterfaceError
from robot_containment.realtime import LoopTarget
from robot_containment.realtime.franka import FrankaArm, FrankaLog, FrankaLoop, franka_robot
from robot_containment.realtime.franka.model import FRANKY_SIM_ARMATURE

pytestmark = pytest.mark.slow

LATE = 0.5  # [s] of robot time: the tests that do not test lateness tolerate a busy machine
RATE = 1000.0  # [N m/s] the robot's torque-rate limit
FULL_MODEL = dict(model_load=True, armature=FRANKY_SIM_ARMATURE)  # the URDF plus what franky-sim's arm has


class Scripted(LoopTarget):
    """Holds the arm with its model's gravity (the total torque G(q): nothing added on the wire), adds
    `jump` [N m] from `jump_at` [s] on, and runs `action(cycle)` at every cycle."""

    single = True

    def __init__(self, robot, jump=None, jump_at=np.inf, action=None):
        self.robot, self.jump, self.jump_at, self.action, self.calls = robot, jump, jump_at, action, 0

    @property
    def dofs(self):
        return [self.robot.dof]

    def compute_torques(self, t, states):
        (q, _), = states
        if self.action is not None:
            self.action(self.calls)
        self.calls += 1
        tau = self.robot.gravity(q)
        return [tau + self.jump if t >= self.jump_at else tau]


def task_positions(robot, log, i=0):
    return np.array([robot.task_position(q) for q in log.q[i]])


def check_reported_pose(arm, log):
    """The robot's O_T_EE equals the model's end effector at the measured q, every cycle."""
    X = task_positions(arm.robot, log)
    reported = np.array([arm.robot.base_placement.act(pose[:3, 3]) for pose in log.pose[0]])
    assert np.max(np.linalg.norm(X - reported, axis=1)) < 1e-6


def test_a_pose_hold_keeps_the_end_effector_and_runs_on_the_robots_clock(simulated_arm, tmp_path):
    with FrankaArm(simulated_arm.addresses[0], **FULL_MODEL) as arm:
        q0, _ = arm.read()
        x0 = arm.robot.task_position(q0)
        loop = FrankaLoop(Controller(arm.robot, q_reference=q0), arm, reference=Constant(x0), late_after=LATE,
                          log_path=tmp_path / "hold.npz")
        log = loop.run(duration=0.5)
        assert not arm.active and np.all(arm.command.sent == 0.0)  # ended with zero added torque
    assert log.stop_reason == "completed"
    assert log.t[-1] < 0.5 <= log.t[-1] + 0.001 * (1 + log.skipped.max())  # robot time, not wall time
    np.testing.assert_allclose(np.diff(log.t), 0.001 * (1 + log.skipped[1:]), atol=1e-9)
    drift = np.linalg.norm(task_positions(arm.robot, log) - x0, axis=1)
    print(f"pose hold: largest drift {drift.max() * 1e3:.3f} mm over {log.t[-1]:.3f} s, {log.summary()}")
    assert drift.max() < 1e-3
    check_reported_pose(arm, log)
    saved = FrankaLog.load(tmp_path / "hold.npz")
    np.testing.assert_array_equal(saved.q[0], log.q[0])
    assert saved.stop_reason == "completed" and saved.addresses == log.addresses


def test_the_robot_adds_the_gravity_the_model_takes_off(simulated_arm):
    """franky-sim applies tau_J = tau_J_d + its gravity (the FR3 URDF plus the hand): the model with the
    hand's load must predict exactly that gravity; without the load it misses the hand's."""
    with FrankaArm(simulated_arm.addresses[0], **FULL_MODEL) as arm:
        q0, _ = arm.read()
        log = FrankaLoop(Scripted(arm.robot), arm, late_after=LATE).run(duration=0.2)
        bare = franka_robot(arm.flange_to_ee)
    robot_gravity = log.tau_J[0] - log.tau_J_d[0]
    model_gravity = np.array([arm.robot.gravity(q) for q in log.q[0]])
    np.testing.assert_allclose(robot_gravity[1:], model_gravity[1:], rtol=0, atol=1e-3)
    hand = np.array([bare.gravity(q) for q in log.q[0]]) - model_gravity
    assert np.max(np.abs(hand)) > 0.5  # [N m] what the URDF alone would miss
    np.testing.assert_allclose(log.gravity[0], model_gravity, rtol=0, atol=1e-12)  # what was taken off


def test_a_3cm_circle_with_the_default_controller(simulated_arm, record_property):
    with FrankaArm(simulated_arm.addresses[0]) as arm:
        q0, _ = arm.read()
        x0 = arm.robot.task_position(q0)
        controller = Controller(arm.robot)
        B = controller.torque_limit
        circle = Harmonic(x0, [0.03, 0.03, 0.0], 1.0, [np.pi / 2, 0.0, 0.0])  # radius 3 cm about the start, 1 rad/s
        log = FrankaLoop(controller, arm, reference=circle, late_after=LATE).run(duration=3.0)
    X = task_positions(arm.robot, log)
    error = np.linalg.norm(X - np.array([circle.sample(t)[0] for t in log.t]), axis=1)
    steady = log.t >= 1.0
    rms = float(np.sqrt(np.mean(error[steady] ** 2)))
    summary = log.summary()
    record_property("circle_rms_error_m", rms)
    print(f"3 cm circle, default Controller: RMS error {rms * 1e3:.1f} mm over [1, 3] s; {summary['cycles']} cycles, "
          f"{summary['cycles_per_wall_second']:.0f} cycles per wall second, {summary['skipped_states']} skipped states")
    assert np.isfinite(rms) and rms < 0.06
    check_reported_pose(arm, log)
    assert np.all(np.abs(log.total_torque[0]) <= B + 1e-9)  # the bound holds on the total torque
    assert np.all(np.abs(np.diff(log.tau_J_d[0], axis=0)) <= RATE * np.diff(log.robot_time[0])[:, None] + 1e-4)


def test_a_torque_jump_reaches_the_robot_at_1000_Nm_per_s(simulated_arm):
    jump = np.array([0.0, 0.0, 0.0, 0.0, 3.0, -3.0, 2.0])  # [N m] on the wrist, for 60 ms
    with FrankaArm(simulated_arm.addresses[0]) as arm:
        log = FrankaLoop(Scripted(arm.robot, jump=jump, jump_at=0.04), arm, late_after=LATE).run(duration=0.1)
    received = log.tau_J_d[0]  # the command the robot reports it received (one cycle after it was sent)
    dt = np.diff(log.robot_time[0])[:, None]
    steps = np.abs(np.diff(received, axis=0))
    assert np.all(steps <= RATE * dt + 1e-4)  # float32 on the wire
    arrived = np.flatnonzero(np.all(np.abs(received - jump) < 1e-4, axis=1))
    first = np.flatnonzero(log.t >= 0.04)[0]
    # a state in which the robot still held the command before (it had missed ours) delays the arrival by one
    missed = int(np.sum(np.all(np.diff(received[first : arrived[0] + 1], axis=0) == 0, axis=1))) if arrived.size else 0
    assert arrived.size and arrived[0] - first <= int(np.ceil(np.max(np.abs(jump)) / (RATE * 0.001))) + 1 + missed
    assert np.max(steps) > 0.9 * RATE * 0.001  # the ramp runs at the limit, not slower


def test_a_late_cycle_ends_the_motion(simulated_arm):
    with FrankaArm(simulated_arm.addresses[0]) as arm:
        target = Scripted(arm.robot, action=lambda k: time.sleep(0.3) if k == 50 else None)
        log = FrankaLoop(target, arm, late_after=0.02).run(duration=5.0)
        assert log.stop_reason == "late" and log.late[-1] and not log.late[:-1].any()
        assert log.cycles == 51  # call 0 is the warm-up, call 50 the 50th cycle; the late one after it is logged
        assert np.diff(log.t)[-1] > 0.02
        assert not arm.active
        arm.start()  # the robot ended the motion and accepts a new one
        arm.step()
        arm.write(arm.robot.gravity(arm.read()[0]))
        arm.finish()


def test_a_run_of_n_cycles_and_a_stop_from_the_target(simulated_arm):
    with FrankaArm(simulated_arm.addresses[0]) as arm:
        log = FrankaLoop(Scripted(arm.robot), arm, late_after=LATE).run(cycles=25)
        assert log.stop_reason == "completed" and log.cycles == 25
        holder = {}
        loop = FrankaLoop(Scripted(arm.robot, action=lambda k: holder["loop"].stop() if k == 10 else None), arm,
                          late_after=LATE)
        holder["loop"] = loop
        log = loop.run(duration=5.0)
        assert log.stop_reason == "stopped" and log.cycles == 10  # cycle 9 (call 10) answered, then it ended


def test_ctrl_c_ends_the_motion_and_returns_the_log(simulated_arm, tmp_path):
    def interrupt(k):
        if k == 31:
            raise KeyboardInterrupt

    with FrankaArm(simulated_arm.addresses[0]) as arm:
        loop = FrankaLoop(Scripted(arm.robot, action=interrupt), arm, late_after=LATE, log_path=tmp_path / "log.npz")
        log = loop.run(duration=5.0)
        assert not arm.active
    assert log.stop_reason == "KeyboardInterrupt" and log.cycles == 30
    assert FrankaLog.load(tmp_path / "log.npz").cycles == 30


def test_an_exception_ends_the_motion_and_is_raised_with_the_log_kept(simulated_arm, tmp_path):
    def fail(k):
        if k == 21:
            raise ValueError("a bug in the user's code")

    with FrankaArm(simulated_arm.addresses[0]) as arm:
        loop = FrankaLoop(Scripted(arm.robot, action=fail), arm, late_after=LATE, log_path=tmp_path / "log.npz")
        with pytest.raises(ValueError, match="a bug"):
            loop.run(duration=5.0)
        assert not arm.active
    assert loop.log.stop_reason == "exception: ValueError" and loop.log.cycles == 20
    assert FrankaLog.load(tmp_path / "log.npz").cycles == 20


def test_every_socket_of_the_server_is_on_the_robots_address(simulated_arm):
    import psutil

    address = simulated_arm.addresses[0]
    with FrankaArm(address) as arm:
        arm.start()
        arm.step()
        arm.write(arm.robot.gravity(arm.read()[0]))
        sockets = psutil.Process(simulated_arm.process.pid).net_connections(kind="inet")
        arm.finish()
    assert {s.type.name for s in sockets} >= {"SOCK_STREAM", "SOCK_DGRAM"}
    assert {s.laddr.ip for s in sockets} == {address}


def test_a_model_whose_end_effector_is_not_the_robots_is_refused(simulated_arm):
    flange_only = franka_robot(np.eye(4))  # the flange, not the hand's centre point 10 cm further
    with pytest.raises(ModelError, match=r"franka_ee' is 0.103 m .* from the robot's O_T_EE"):
        FrankaArm(simulated_arm.addresses[0], robot=flange_only)


def test_connection_errors_are_one_line_naming_the_address_and_the_fix():
    with pytest.raises(RobotInterfaceError) as refused:
        FrankaArm("127.0.0.250")
    text = str(refused.value)
    assert "\n" not in text and text.startswith("robot at 127.0.0.250: nothing accepts") and "franka-sim" in text
    with pytest.raises(RobotInterfaceError, match=r"robot at no-such-robot.invalid: the address does not resolve"):
        FrankaArm("no-such-robot.invalid")


def test_an_adaptive_controllers_energy_balance_does_the_work_of_the_torque_the_robot_applied(simulated_arm):
    """Over libfranka the torque the robot applies is not the one computed: the command is rate
    limited from the robot's own hold, and the robot adds its own gravity. The adaptive law's energy
    balance starts with the motion and, each period, does the work (q_k - q_k-1)^T u of the torque
    the robot reports it applied (`FrankaArm.applied_torque`: its tau_J_d plus the gravity taken off
    the command): its filtered sum B is recomputed here from the log to 1e-9 (the computed torques
    would give one 0.003-1 % off over these 0.4 s, so the test fails when the loop does not pass
    them on; the guard below asks for 1e-6, a thousand times the tolerance, since how long the rate
    limit acts depends on the robot's hand-over). The circle runs at 6 rad/s so that the rate limit
    acts while the arm moves."""
    from robot_containment import Adaptation
    from robot_containment.control.adaptation.law import ENERGY_FILTER

    with FrankaArm(simulated_arm.addresses[0], **FULL_MODEL) as arm:
        q0, _ = arm.read()
        controller = Controller(arm.robot, adaptation=Adaptation(friction="viscous+coulomb"))
        circle = Harmonic(arm.robot.task_position(q0), [0.03, 0.03, 0.0], 6.0, [np.pi / 2, 0.0, 0.0])
        log = FrankaLoop(controller, arm, reference=circle, late_after=LATE).run(cycles=400)
    assert log.cycles == 400
    decay = np.exp(-ENERGY_FILTER * controller.control_period)
    q = log.q[0]

    def filtered(torques):
        B = 0.0
        for k in range(1, len(q)):
            B = decay * B + float((q[k] - q[k - 1]) @ torques(k))
        return B

    applied = filtered(lambda k: log.tau_J_d[0][k] + log.gravity[0][k - 1])
    computed = filtered(lambda k: log.tau_computed[0][k - 1])
    law = controller.adaptive
    assert law._B == pytest.approx(applied, rel=1e-9, abs=1e-12)
    assert abs(computed - applied) > 1e-6 * abs(applied), (computed, applied)  # the 1e-9 above can fail
