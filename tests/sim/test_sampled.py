"""Sample-and-hold control with what real loops add (noise, delay, shaping, estimated
accelerations), the MuJoCo plant, logging options, divergence and the accuracy monitor."""

import re
import warnings

import numpy as np
import pytest
from helpers import paper_controller

from robot_containment.control.estimation import DerivativeEstimator
from robot_containment.control.references import Harmonic
from robot_containment.control.shaping import TorqueRateLimiter
from robot_containment.control.subtasks import JointCombinationCost
from robot_containment.errors import AccuracyWarning, ConfigurationError, DivergenceError
from robot_containment.model.robot import paper_robot
from robot_containment.scenario.loading import load_scenario
from robot_containment.sim.loop import simulate
from robot_containment.team.graph import Leader, Team

Q0 = np.array([np.pi / 7, np.pi / 7, -np.pi / 7])
REFERENCE = Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1])


def arm(**kwargs):
    ctrl = paper_controller(paper_robot("sim_leader_1"), torque_limit=20.0, subtask=JointCombinationCost(3), **kwargs)
    return Team([Leader("L", ctrl, Q0, reference=REFERENCE)])


def test_sensor_noise_is_seeded_reaches_the_controller_only_and_zero_noise_changes_nothing():
    clean = simulate(arm(), 0.5, 1e-3, control_period=1e-3).robots[0]
    none = simulate(arm(), 0.5, 1e-3, control_period=1e-3, sensor_noise={"q": 0.0, "qd": 0.0, "seed": 1}).robots[0]
    np.testing.assert_array_equal(clean.q, none.q)
    noisy = [simulate(arm(), 0.5, 1e-3, control_period=1e-3, sensor_noise={"q": 1e-3, "qd": 1e-2, "seed": 4}).robots[0]
             for _ in range(2)]
    np.testing.assert_array_equal(noisy[0].q, noisy[1].q)  # reproducible from the seed
    assert np.abs(noisy[0].tau_applied - clean.tau_applied).max() > 1e-3
    # the log holds the true state: X is the task map of the logged q, not of a noisy one
    robot = paper_robot("sim_leader_1")
    np.testing.assert_allclose(noisy[0].X[200], robot.task_position(noisy[0].q[200]), atol=1e-12)


def test_a_control_delay_applies_the_command_computed_delay_periods_earlier():
    ratio, delay = 2, 3
    result = simulate(arm(), 0.2, 1e-3, control_period=ratio * 1e-3, control_delay=delay).robots[0]
    oracle = paper_controller(paper_robot("sim_leader_1"), torque_limit=20.0, subtask=JointCombinationCost(3))
    for k in (10, 40, 100):  # control instants
        source = k - delay * ratio
        expected = oracle.compute(result.q[source], result.qd[source], *REFERENCE.sample(source * 1e-3)).tau_applied
        np.testing.assert_allclose(result.tau_applied[k], expected, atol=1e-12)
        np.testing.assert_array_equal(result.tau_applied[k + 1], result.tau_applied[k])  # held
    first = oracle.compute(Q0, np.zeros(3), *REFERENCE.sample(0.0)).tau_applied
    np.testing.assert_allclose(result.tau_applied[: delay * ratio], np.repeat(first[None], delay * ratio, 0), atol=1e-12)


def test_command_shaping_limits_the_rate_and_keeps_the_bound_in_closed_loop():
    limiter = TorqueRateLimiter(np.full(3, 20.0), max_rate=200.0)
    team = arm(shaping=limiter)
    result = simulate(team, 0.5, 1e-3, control_period=1e-3).robots[0]
    rate = np.abs(np.diff(result.tau_applied, axis=0)) / 1e-3
    assert rate.max() <= 200.0 * (1 + 1e-9) and np.abs(result.tau_applied).max() <= 20.0
    assert np.abs(result.tau_cmd - result.tau_applied).max() > 1.0  # it really shaped (the t = 0 step)
    with pytest.raises(ConfigurationError, match="command shaping needs sample-and-hold control"):
        simulate(arm(shaping=TorqueRateLimiter(np.full(3, 20.0), max_rate=200.0)), 0.1, 1e-3)


def test_estimated_accelerations_are_filtered_differences_of_the_leaders_task_velocity():
    """With leader_acceleration = "estimated" the follower's command at a control instant is (8) with
    Xdd_ref = sum a_z est_z, est_z the first-order filtered backward difference of leader z's task
    velocity J qd sampled at the control instants: recomputed here from the logged states."""
    scenario = load_scenario("paper-sim")
    built = scenario.build_team()
    team = Team(built.leaders, built.followers, leader_acceleration="estimated", acceleration_cutoff=30.0)
    with pytest.warns(AccuracyWarning, match="is integrated inaccurately"):  # (11) holds with the exact accelerations only
        result = simulate(team, 0.6, 1e-3, control_period=1e-3)
    robots = [m.robot for m in team.leaders]
    estimators = [DerivativeEstimator(2, 1e-3, 30.0) for _ in robots]
    a = np.array([0.3, 0.3, 0.4])
    oracle = load_scenario("paper-sim").build_team().follower.controller
    follower = result.robot("F")
    for k in range(len(result.t)):
        velocities = [robot.task_jacobian(log.q[k]) @ log.qd[k] for robot, log in zip(robots, result.leaders)]
        estimates = [est.update(v).copy() for est, v in zip(estimators, velocities)]
        if k in (0, 1, 250, 600):
            x_ref = sum(w * log.X[k] for w, log in zip(a, result.leaders))
            xd_ref = sum(w * v for w, v in zip(a, velocities))
            xdd_ref = sum(w * est for w, est in zip(a, estimates))
            np.testing.assert_allclose(follower.X_ref[k], x_ref, atol=1e-12)
            expected = oracle.compute(follower.q[k], follower.qd[k], x_ref, xd_ref, xdd_ref).tau_cmd
            np.testing.assert_allclose(follower.tau_cmd[k], expected, atol=1e-9)
    exact = simulate(scenario.build_team(), 0.01, 1e-3, control_period=1e-3).robot("F").tau_cmd[0]
    assert np.abs(follower.tau_cmd[0]).max() < np.abs(exact).max()  # the t = 0 spike is smaller


def test_estimated_accelerations_need_a_control_period():
    built = load_scenario("paper-sim").build_team()
    team = Team(built.leaders, built.followers, leader_acceleration="estimated")
    with pytest.raises(ConfigurationError, match="leader_acceleration = 'estimated' needs sample-and-hold control"):
        simulate(team, 0.1, 1e-3)


@pytest.mark.slow
def test_mujoco_plant_agrees_with_the_pinocchio_plant_on_paper_sim():
    """paper-sim on MuJoCo at a 1 ms control period agrees with the Pinocchio plant at the
    same control period: task points within 1e-6 m over 20 s."""
    scenario = load_scenario("paper-sim")
    ours = simulate(scenario.build_team(), 20.0, 1e-3, control_period=1e-3)
    theirs = simulate(scenario.build_team(), 20.0, 1e-3, control_period=1e-3, plant="mujoco")
    assert theirs.integrator == "mujoco (rk4)" and not theirs.balance_exact
    for a, b in zip(ours.robots, theirs.robots):
        assert np.abs(a.X - b.X).max() < 1e-6, a.name


@pytest.mark.slow
def test_mujoco_plant_keeps_the_experiment_follower_within_its_limits():
    result = simulate(load_scenario("paper-experiment").build_team(), 20.0, 1e-3, control_period=1e-3, plant="mujoco")
    f = result.robot("F")
    excess = np.maximum(np.maximum(f.lower_limit - f.q.min(axis=0), f.q.max(axis=0) - f.upper_limit), 0.0)
    assert excess.max() < 1e-3, excess
    assert np.linalg.norm(f.e[-1]) < 2e-3


def test_log_every_keeps_every_nth_row_and_the_last():
    full = simulate(arm(), 0.105, 1e-3)
    sparse = simulate(arm(), 0.105, 1e-3, log_every=10)
    np.testing.assert_allclose(sparse.t, np.r_[np.arange(0, 106, 10), 105] * 1e-3)
    rows = np.r_[np.arange(0, 106, 10), 105]
    np.testing.assert_array_equal(sparse.robots[0].q, full.robots[0].q[rows])
    np.testing.assert_array_equal(sparse.V, full.V[rows])


def test_a_log_that_does_not_fit_in_memory_is_refused_before_the_run(monkeypatch):
    import robot_containment.sim.memory as memory

    monkeypatch.setattr(memory, "available_memory", lambda: 10 * 2**20)  # 10 MiB
    with pytest.raises(ConfigurationError, match=r"^log_every: a 100 s run at dt = 0.001 s keeps 100,001 samples: about "
                                                 r".* MB of memory, more than 50% of the 10.5 MB available; keep every "
                                                 r"N-th sample with log_every=(\d+) \(about") as info:
        simulate(arm(), 100.0, 1e-3)
    assert info.value.key == "log_every"
    every = int(re.search(r"log_every=(\d+)", str(info.value)).group(1))
    assert memory.log_bytes(arm(), memory.logged_rows(100_000, every)) <= memory.MEMORY_FRACTION * 10 * 2**20


def test_divergence_names_a_robot_and_suggests_a_smaller_step():
    """A step too large for the leaders: the message names a diverging leader, not the follower."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(DivergenceError, match=r"robot 'L[123]'.* reduce the step dt \(now 0.05 s\)") as info:
            simulate(load_scenario("paper-sim").build_team(), 5.0, 0.05)
    assert info.value.robot in ("L1", "L2", "L3")


def test_the_accuracy_monitor_warns_when_the_balance_breaks_and_not_when_it_holds():
    with pytest.warns(AccuracyWarning, match=r"balance residual reached .* rerun with dt <= ") as record:
        simulate(arm(sigma=0.5), 1.0, 1e-2)  # 1.8 % of V(0): RK4 at the edge of its stability
    assert record.pop(AccuracyWarning).message.data["suggested_dt"] < 1e-2
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)
        simulate(arm(sigma=0.5), 1.0, 1e-3)  # 9e-7 of V(0)


@pytest.mark.parametrize("period, fragment", [
    (1.5e-3, r"0\.0015 s is not a whole multiple of dt = 0\.001 s; use e\.g\. control_period = 0\.002"),
    (1e307, r"1e\+307 is beyond the range of these numbers"),
])
def test_a_control_period_that_is_no_whole_multiple_of_dt_is_refused_in_one_line(period, fragment):
    """Also a period whose ratio to dt would overflow: one line, no OverflowError."""
    with pytest.raises(ConfigurationError, match=rf"^control_period: {fragment}") as info:
        simulate(arm(), 0.01, 1e-3, control_period=period)
    assert info.value.key == "control_period"
