"""ControlLoop on a fake clock: absolute deadlines, the watchdog on injected late cycles, skipped
deadlines, Ctrl-C and exceptions sending zero torque, controller and team targets, shaping."""

import math
import warnings

import numpy as np
import pinocchio as pin
import pytest
from helpers import paper_start_guards

from robot_containment.control.controller import Controller
from robot_containment.control.references import Harmonic
from robot_containment.control.shaping import TorqueRateLimiter
from robot_containment.control.subtasks import JointCombinationCost
from robot_containment.errors import ConfigurationError, StateError
from robot_containment.model.robot import paper_robot
from robot_containment.realtime import ControlLoop
from robot_containment.sim.loop import simulate
from robot_containment.team.graph import Leader, Team

RATE = 1000.0
T = 1.0 / RATE


class FakeClock:
    """Time advances only when the loop sleeps or a test function spends time."""

    def __init__(self, start=100.0):
        self.now = start
        self.sleeps = []
        self.interrupt_at_sleep = None

    def clock(self):
        return self.now

    def sleep(self, seconds):
        self.sleeps.append(seconds)
        if self.interrupt_at_sleep is not None and len(self.sleeps) == self.interrupt_at_sleep:
            raise KeyboardInterrupt
        self.now += seconds


class StubTeam:
    """Two robots (2 and 3 joints); torque of robot i at cycle t: (i + 1) * (1 + 1000 t) * ones;
    compute time per call from `costs` (fraction of T)."""

    def __init__(self, clock, costs=None, fail_at=None):
        self.clock, self.costs, self.fail_at = clock, costs or {}, fail_at
        self.members = [type("M", (), {"robot": type("R", (), {"dof": n})()})() for n in (2, 3)]
        self.calls = 0

    def compute_torques(self, t, states):
        k = self.calls
        self.calls += 1
        self.clock.now += self.costs.get(k, 0.1) * T
        if self.fail_at == k:
            raise RuntimeError("controller failed")
        return [(i + 1) * (1.0 + 1000.0 * t) * np.ones(len(qd)) for i, (_, qd) in enumerate(states)]


class StubRobots:
    """read_state / send_torque of two robots; records what was sent."""

    def __init__(self, interrupt_at=None):
        self.sent, self.reads, self.interrupt_at = [], 0, interrupt_at

    def read_state(self):
        self.reads += 1
        if self.interrupt_at == self.reads:
            raise KeyboardInterrupt
        return [(np.zeros(2), np.zeros(2)), (np.zeros(3), np.zeros(3))]

    def send_torque(self, torques):
        self.sent.append([np.array(t) for t in torques])


class SteppedArm:
    """A paper arm stepped inside `read_state` (one RK4 step on ABA over the time since the last
    read, the torque sent held over it); `reads` and `sent` keep what passed."""

    def __init__(self, robot, clock, x0):
        self.model, self.data, self.clock = robot.model, robot.model.createData(), clock
        self.x, self.tau, self.t = np.array(x0, dtype=float), np.zeros(robot.dof), None
        self.reads, self.sent = [], []

    def _f(self, x, tau):
        n = self.model.nv
        return np.concatenate([x[n:], pin.aba(self.model, self.data, x[:n], x[n:], tau)])

    def read_state(self):
        now, n = self.clock.clock(), self.model.nv
        if self.t is not None:
            h, x, tau = now - self.t, self.x, self.tau
            k1 = self._f(x, tau)
            k2 = self._f(x + h / 2 * k1, tau)
            k3 = self._f(x + h / 2 * k2, tau)
            k4 = self._f(x + h * k3, tau)
            self.x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.t = now
        self.reads.append(self.x.copy())
        return self.x[:n].copy(), self.x[n:].copy()

    def send_torque(self, tau):
        self.tau = tau
        self.sent.append(tau)


def make_loop(costs=None, watchdog="hold", interrupt_at=None, fail_at=None, **kwargs):
    clock = FakeClock()
    robots = StubRobots(interrupt_at)
    team = StubTeam(clock, costs, fail_at)
    loop = ControlLoop(team, robots.read_state, robots.send_torque, RATE, watchdog=watchdog,
                       clock=clock.clock, sleep=clock.sleep, **kwargs)
    return loop, robots, team, clock


def test_deadlines_are_absolute_whatever_the_compute_time():
    rng = np.random.default_rng(11)
    costs = {k: float(c) for k, c in enumerate(rng.uniform(0.0, 0.45, size=200))}
    loop, robots, _, _ = make_loop(costs)
    log = loop.run(duration=0.2)
    assert log.cycles == 200 and log.stop_reason == "completed"
    np.testing.assert_allclose(log.wake, np.arange(200) * T, rtol=0, atol=1e-12)  # no drift
    np.testing.assert_allclose(log.jitter, 0.0, atol=1e-12)
    np.testing.assert_allclose(log.compute, [costs[k] * T for k in range(200)], rtol=1e-6)
    assert not log.late.any() and log.summary()["late_cycles"] == 0
    # what the robots got: the computed torques, then zero at the end
    assert len(robots.sent) == 201
    np.testing.assert_allclose(robots.sent[10][1], 2 * (1 + 1000 * 10 * T) * np.ones(3))
    assert all(np.all(t == 0) for t in robots.sent[-1])


@pytest.mark.parametrize("watchdog", ["hold", "zero"])
def test_watchdog_on_an_injected_late_cycle(watchdog):
    loop, robots, _, _ = make_loop({5: 0.7}, watchdog=watchdog, late_after=0.5)
    log = loop.run(cycles=10)
    np.testing.assert_array_equal(log.late, [k == 5 for k in range(10)])
    assert log.latency[5] == pytest.approx(0.7 * T, rel=1e-6)
    for i, n in enumerate((2, 3)):
        computed = (i + 1) * (1 + 1000 * 5 * T) * np.ones(n)
        np.testing.assert_allclose(log.tau_computed[i][5], computed)  # computed, but not sent
        expected = robots.sent[4][i] if watchdog == "hold" else np.zeros(n)
        np.testing.assert_array_equal(robots.sent[5][i], expected)
        np.testing.assert_array_equal(log.tau_sent[i][5], expected)
        # the next cycle is on time again and sends its own torque
        np.testing.assert_allclose(robots.sent[6][i], (i + 1) * (1 + 1000 * 6 * T) * np.ones(n))


def test_a_long_overrun_skips_deadlines_instead_of_bursting():
    loop, robots, _, _ = make_loop({3: 2.3}, late_after=0.5)
    log = loop.run(cycles=10)
    # cycle 3 ends at 3T + 2.3T: deadline 4 is 1.3T late (> 0.5T), deadline 5 0.3T late (still meetable)
    np.testing.assert_array_equal(log.cycle, [0, 1, 2, 3, 5, 6, 7, 8, 9])
    assert log.skipped.tolist() == [0, 0, 0, 0, 1, 0, 0, 0, 0]
    assert log.late[3]
    assert not log.late[4:].any()  # cycle 5 started 0.3T late and had its torque 0.4T late (< 0.5T)
    assert log.latency[4] == pytest.approx(0.4 * T, rel=1e-6)
    np.testing.assert_allclose(log.t, log.cycle * T)
    np.testing.assert_allclose(log.jitter[3], 0.3 * T, rtol=1e-6)  # woke 0.3T after deadline 5
    assert log.summary()["skipped_deadlines"] == 1
    assert log.deadlines == 10 and log.cycles + log.skipped_deadlines == 10
    assert log.summary()["missed_deadlines"] == 2  # late cycle 3 and skipped deadline 4
    assert len(robots.sent) == 9 + 1  # nothing is sent for a skipped deadline (then zero at the end)


@pytest.mark.parametrize("cycles", [10, 25])
def test_the_report_counts_the_deadlines_skipped_after_the_last_cycle(cycles):
    """1 kHz with a target taking 10 ms: every run cycle ends 10 T after its deadline, so deadlines
    k+1 .. k+9 are missed (the last one 0.5 T before the torque is ready, so the next met is k+10)."""
    loop, robots, team, _ = make_loop({k: 10.0 for k in range(cycles)}, late_after=0.5)
    log = loop.run(cycles=cycles)
    run = math.ceil(cycles / 10)
    np.testing.assert_array_equal(log.cycle, np.arange(run) * 10)
    assert team.calls == run and len(robots.sent) == run + 1
    summary = log.summary()
    assert summary["deadlines"] == cycles and summary["cycles"] == run
    assert summary["late_cycles"] == run  # each torque was ready 10 T after its deadline
    assert summary["skipped_deadlines"] == cycles - run == int(log.skipped.sum()) + (cycles - 1 - log.cycle[-1])
    assert summary["missed_deadlines"] == cycles  # not one torque was sent in time


def test_the_deadlines_passed_are_counted_when_stopped_or_interrupted():
    # cycle 2 ends at 5.2 T: deadlines 3 and 4 are missed, 5 can still be met
    loop, _, _, clock = make_loop({2: 3.2})
    clock.interrupt_at_sleep = 3  # the 3rd wait: before cycle 6 (none before cycle 5, which is due)
    log = loop.run()
    assert log.stop_reason == "KeyboardInterrupt"
    assert log.cycle.tolist() == [0, 1, 2, 5] and log.deadlines == 6 and log.skipped_deadlines == 2
    loop, robots, _, _ = make_loop({2: 3.2})
    original = robots.send_torque

    def send(torques):
        original(torques)
        if len(robots.sent) == 3:  # stop in cycle 2, which overruns deadlines 3 and 4
            loop.stop()

    loop.send_torque = send
    log = loop.run()
    assert log.stop_reason == "stopped" and log.cycles == 3
    assert log.deadlines == 5 and log.skipped_deadlines == 2 and log.skipped.sum() == 0


def test_ctrl_c_inside_read_state_sends_zero_before_exiting():
    loop, robots, _, _ = make_loop(interrupt_at=8)
    log = loop.run(duration=1.0)
    assert log.stop_reason == "KeyboardInterrupt" and log.cycles == 7
    assert len(robots.sent) == 8
    assert all(np.any(t != 0) for t in robots.sent[6])
    assert [t.tolist() for t in robots.sent[-1]] == [[0.0, 0.0], [0.0, 0.0, 0.0]]
    assert loop.log is log


def test_ctrl_c_between_cycles_sends_zero_before_exiting():
    loop, robots, _, clock = make_loop()
    clock.interrupt_at_sleep = 4  # the 4th wait, before cycle 4
    log = loop.run()
    assert log.stop_reason == "KeyboardInterrupt" and log.cycles == 4
    assert len(robots.sent) == 5 and all(np.all(t == 0) for t in robots.sent[-1])


def test_an_exception_sends_zero_then_reraises_with_the_log_kept():
    loop, robots, _, _ = make_loop(fail_at=3)
    with pytest.raises(RuntimeError, match="controller failed"):
        loop.run(cycles=10)
    assert loop.log.cycles == 3 and loop.log.stop_reason == "exception: RuntimeError"
    assert len(robots.sent) == 4 and all(np.all(t == 0) for t in robots.sent[-1])


def test_non_finite_or_misshaped_torques_are_not_sent():
    class Bad(StubTeam):
        def compute_torques(self, t, states):
            out = super().compute_torques(t, states)
            if self.calls == 3:
                out[1][2] = np.nan
            return out

    clock, robots = FakeClock(), StubRobots()
    loop = ControlLoop(Bad(clock), robots.read_state, robots.send_torque, RATE, clock=clock.clock, sleep=clock.sleep)
    with pytest.raises(StateError, match="robot 1: the target returned non-finite torques"):
        loop.run(cycles=5)
    assert len(robots.sent) == 3 and all(np.all(t == 0) for t in robots.sent[-1])
    assert not any(np.isnan(t).any() for sent in robots.sent for t in sent)


def test_stop_from_send_torque_ends_after_the_cycle():
    loop, robots, _, _ = make_loop()
    original = robots.send_torque

    def send(torques):
        original(torques)
        if len(robots.sent) == 5:
            loop.stop()

    loop.send_torque = send
    log = loop.run()
    assert log.cycles == 5 and log.stop_reason == "stopped"
    assert all(np.all(t == 0) for t in robots.sent[-1])


def test_shaping_in_the_loop_limits_the_sent_rate_and_holds_on_late_cycles():
    shapers = [TorqueRateLimiter(np.full(2, 50.0), 500.0), TorqueRateLimiter(np.full(3, 50.0), 500.0)]
    loop, robots, _, _ = make_loop({4: 0.8}, shaping=shapers)
    log = loop.run(cycles=12)
    for i in range(2):
        sent = log.tau_sent[i]
        np.testing.assert_array_equal(sent, [s[i] for s in robots.sent[:12]])
        steps = np.abs(np.diff(np.vstack([np.zeros(sent.shape[1]), sent]), axis=0))
        assert np.all(steps <= 500.0 * T * (1 + 1e-12))
        np.testing.assert_array_equal(sent[4], sent[3])  # held on the late cycle
        # after the late cycle the limiter moves 2 T worth (the time since it last sent)
        assert np.all(np.abs(sent[5] - sent[4]) <= 2 * 500.0 * T * (1 + 1e-12))


def test_configuration_errors():
    clock, robots = FakeClock(), StubRobots()
    team = StubTeam(clock)
    for kwargs, match in [({"watchdog": "brake"}, "watchdog"), ({"late_after": 0.0}, "late_after"),
                          ({"late_after": 1.5}, "late_after"), ({"late_after": True}, "late_after"),
                          ({"busy_wait_s": -1.0}, "busy_wait_s"), ({"busy_wait_s": math.nan}, "busy_wait_s")]:
        with pytest.raises(ConfigurationError, match=match):
            ControlLoop(team, robots.read_state, robots.send_torque, RATE, **kwargs)
    for rate in (0.0, -1000.0, True, math.nan, math.inf, "1000", None):
        with pytest.raises(ConfigurationError, match="rate_hz") as raised:
            ControlLoop(team, robots.read_state, robots.send_torque, rate)
        assert raised.value.key == "rate_hz"
    for cycles in (0, True, 2.5):
        with pytest.raises(ConfigurationError, match="cycles"):
            ControlLoop(team, robots.read_state, robots.send_torque, RATE).run(cycles=cycles)
    with pytest.raises(ConfigurationError, match="compute_torques"):
        ControlLoop(object(), robots.read_state, robots.send_torque, RATE)
    with pytest.raises(ConfigurationError, match="dofs="):
        ControlLoop(type("T", (), {"compute_torques": lambda self, t, s: []})(), robots.read_state,
                    robots.send_torque, RATE)
    with pytest.raises(ConfigurationError, match="one per robot"):
        ControlLoop(team, robots.read_state, robots.send_torque, RATE, shaping=[None])
    robot = paper_robot("sim_leader_1")
    with pytest.raises(ConfigurationError, match="reference="):
        ControlLoop(Controller(robot, torque_limit=20.0), robots.read_state, robots.send_torque, RATE)
    with pytest.raises(ConfigurationError, match="duration"):
        ControlLoop(team, robots.read_state, robots.send_torque, RATE).run(duration=-1.0)


def test_controller_target_sends_its_applied_torque_on_a_sampled_plant():
    """A paper arm stepped inside read_state (RK4 on ABA, torque held over the period): each sent
    torque equals an independent Controller's tau_applied for the state read and the reference at k T."""
    robot = paper_robot("sim_leader_1")
    reference = Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1])
    make = lambda: Controller(paper_robot("sim_leader_1"), torque_limit=20.0, subtask=JointCombinationCost(3))
    ctrl, oracle = make(), make()
    clock = FakeClock()
    arm = SteppedArm(robot, clock, [np.pi / 7, np.pi / 7, -np.pi / 7, 0.0, 0.0, 0.0])
    reads, sent = arm.reads, arm.sent
    with paper_start_guards():
        loop = ControlLoop(ctrl, arm.read_state, arm.send_torque, 500.0, reference=reference, clock=clock.clock,
                           sleep=clock.sleep)
        log = loop.run(duration=2.0)
        assert log.cycles == 1000 and len(sent) == 1001
        for k in (0, 1, 10, 500, 999):
            x = reads[k]
            expected = oracle.compute(x[:3], x[3:], *reference.sample(k / 500.0)).tau_applied
            np.testing.assert_allclose(sent[k], expected, rtol=1e-12, atol=1e-12)
            np.testing.assert_array_equal(log.q[0][k], x[:3])
        # the same closed loop as the package's sample-and-hold simulation with a 2 ms period
        team = Team([Leader("L", make(), np.array([np.pi / 7, np.pi / 7, -np.pi / 7]), reference=reference)])
        result = simulate(team, 2.0, 2e-3, control_period=2e-3)
        np.testing.assert_allclose(log.q[0], result.robots[0].q[:1000], rtol=0, atol=1e-10)
        np.testing.assert_allclose(log.tau_sent[0], result.robots[0].tau_applied[:1000], rtol=0, atol=1e-9)


def test_an_adaptive_controllers_energy_balance_hears_the_torque_the_loop_sent():
    """The loop's rate limiter changes the torque sent from the one computed (for the first tens of
    milliseconds, while the command ramps up from zero), and the adaptive law's energy balance must
    do the work of the torque sent (`AdaptiveLaw.held`): the loop's closed loop is then the package's
    sample-and-hold simulation with the same limiter, whose engine updates the estimates with the
    shaped torque. Told the computed torque instead, the estimates, and with them the motion, go
    elsewhere (checked: joints up to 1.2 rad apart within the second)."""
    from robot_containment.control.adaptation import Adaptation

    robot = paper_robot("sim_leader_1")
    reference = Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1])
    q0 = np.array([np.pi / 7, np.pi / 7, -np.pi / 7])

    def make(**options):
        return Controller(paper_robot("sim_leader_1"), torque_limit=20.0, subtask=JointCombinationCost(3),
                          adaptation=Adaptation(), control_period=2e-3, **options)

    limiter = lambda: TorqueRateLimiter(np.full(3, 20.0), 200.0)
    ctrl = make()
    clock = FakeClock()
    arm = SteppedArm(robot, clock, np.concatenate([q0, np.zeros(3)]))

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the paper arm's start guards (`paper_start_guards`), not checked here
        loop = ControlLoop(ctrl, arm.read_state, arm.send_torque, 500.0, reference=reference, shaping=limiter(),
                           clock=clock.clock, sleep=clock.sleep)
        log = loop.run(duration=1.0)
        team = Team([Leader("L", make(shaping=limiter()), q0, reference=reference)])
        result = simulate(team, 1.0, 2e-3, control_period=2e-3)
    simulated = result.robots[0]
    assert np.max(np.abs(log.tau_sent[0][:20] - log.tau_computed[0][:20])) > 1.0  # the limiter acts
    np.testing.assert_allclose(log.q[0], simulated.q[:500], rtol=0, atol=1e-10)
    np.testing.assert_allclose(ctrl.parameters.theta, simulated.adaptation.theta[499], rtol=0, atol=1e-10)
