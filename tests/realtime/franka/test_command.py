"""TorqueCommand without a robot: the bound B on the total torque, the robot's gravity removed, the
rate limit on what is sent, and the ramp to zero (the rules of command.py's docstring as invariants)."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot_containment.errors import ConfigurationError, StateError
from robot_containment.model.robot import Robot
from robot_containment.realtime.franka.command import MAX_TORQUE_RATE, PERIOD, TorqueCommand

STEP = MAX_TORQUE_RATE * PERIOD  # [N m] the largest change of a command per cycle


@pytest.fixture(scope="module")
def panda():
    return Robot.load("panda", "panda_link8", "xyz", locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
                      load_geometry=False)


def test_without_a_binding_rate_the_command_is_the_clipped_total_minus_gravity(panda, rng):
    command = TorqueCommand(panda)
    q = panda.reference_configuration()
    B = panda.effort_limits
    command.reset()
    tau = panda.gravity(q) + rng.uniform(-0.3, 0.3, panda.dof)  # within one rate step of the gravity-only start
    sent = command.command(tau, q).copy()
    np.testing.assert_allclose(sent, tau - panda.gravity(q), rtol=0, atol=1e-12)
    big = np.where(np.arange(panda.dof) % 2 == 0, 10.0, -10.0) * B  # far beyond B: clipped before G is removed
    for _ in range(1000):  # long enough for the rate limiter to arrive
        sent = command.command(big, q)
    u, L, g = np.clip(big, -B, B), command.command_limit, panda.gravity(q)
    np.testing.assert_allclose(command.total, u, rtol=0, atol=0)
    np.testing.assert_allclose(sent, np.clip(u - g, -L, L), rtol=0, atol=1e-9)  # the robot refuses more than L
    within = np.abs(u - g) <= L
    assert np.any(within) and np.any(~within)  # both cases occur on the Panda at this pose
    np.testing.assert_allclose((sent + g)[within], u[within], rtol=0, atol=1e-9)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(0.1, 3.0), speed=st.floats(0.0, 2.0))
def test_the_rate_holds_always_and_the_total_stays_within_B_while_gravity_changes_slowly(panda, seed, scale, speed):
    """The lemma of command.py: |w_k - w_{k-1}| <= r T always, and |w_k + G(q_k)| <= B whenever
    |G(q_k) - G(q_{k-1})| <= r T (per joint) and |G| <= B."""
    rng = np.random.default_rng(seed)
    command = TorqueCommand(panda)
    B = command.torque_limit
    q = panda.reference_configuration()
    previous = np.zeros(panda.dof)
    command.reset()
    for _ in range(300):
        q_next = np.clip(q + speed * PERIOD * rng.uniform(-1, 1, panda.dof), panda.lower_limits, panda.upper_limits)
        g0, g1 = panda.gravity(q), panda.gravity(q_next)
        q = q_next
        tau = scale * B * rng.uniform(-1, 1, panda.dof)
        if rng.random() < 0.2:
            tau = 3 * B * np.sign(rng.uniform(-1, 1, panda.dof))  # saturating jumps
        sent = command.command(tau, q)
        assert np.all(np.abs(sent - previous) <= STEP * (1 + 1e-12))
        if np.all(np.abs(g1 - g0) <= STEP) and np.all(np.abs(g1) <= B):
            assert np.all(np.abs(sent + g1) <= B * (1 + 1e-12) + 1e-12)
        previous = sent.copy()


def test_where_gravity_exceeds_B_the_total_is_B_and_the_robot_is_sent_B_minus_G(panda):
    q = panda.reference_configuration()
    g = panda.gravity(q)
    weak = np.maximum(0.5 * np.abs(g), 0.05)  # B below |G| on the joints that carry weight
    command = TorqueCommand(panda, torque_limit=weak)
    for _ in range(2000):
        sent = command.command(2 * g, q)  # a law that asks for more than G to hold the arm
    heavy = np.abs(g) > weak
    assert np.any(heavy)
    np.testing.assert_allclose((sent + g)[heavy], np.sign(g[heavy]) * weak[heavy], rtol=0, atol=1e-9)
    assert np.all(np.sign(sent[heavy]) == -np.sign(g[heavy]))  # the robot's own compensation is partly taken back


def test_the_ramp_to_zero_takes_the_fewest_cycles_the_rate_allows(panda):
    command = TorqueCommand(panda)
    q = panda.reference_configuration()
    target = panda.gravity(q) + np.linspace(-6.0, 6.0, panda.dof)
    for _ in range(10):
        sent = command.command(target, q)
    start = sent.copy()
    cycles, previous = 0, start
    while np.any(command.sent != 0.0):
        sent = command.ramp_to_zero()
        assert np.all(np.abs(sent - previous) <= STEP * (1 + 1e-12))
        previous, cycles = sent.copy(), cycles + 1
    assert cycles == int(np.ceil(np.max(np.abs(start)) / STEP - 1e-9))


def test_a_wrong_torque_is_refused_and_leaves_the_limiter_unchanged(panda):
    command = TorqueCommand(panda)
    q = panda.reference_configuration()
    command.command(panda.gravity(q) + 0.5, q)
    before = command.sent.copy()
    with pytest.raises(StateError, match="give 7 finite values"):
        command.command(np.full(panda.dof, np.nan), q)
    with pytest.raises(StateError, match="shape"):
        command.command(np.zeros(3), q)
    np.testing.assert_array_equal(command.limiter.output, before)


def test_bounds_and_rates_are_checked(panda):
    with pytest.raises(ConfigurationError, match="torque_limit"):
        TorqueCommand(panda, torque_limit=[1.0, 2.0])
    with pytest.raises(ConfigurationError, match="max_rate"):
        TorqueCommand(panda, max_rate=-1.0)
    with pytest.raises(ConfigurationError, match="torque_limit"):
        TorqueCommand(panda, command_limit=0.0)


def test_a_bound_above_a_joints_effort_limit_is_refused_naming_the_joint(panda):
    """From a stranger's trial: torque_limit = 200 on an FR3 (87 / 12 N m) passed `check` as fine,
    while the robot never applies more than its effort limits."""
    effort = panda.effort_limits
    TorqueCommand(panda, torque_limit=effort)  # the limits themselves are allowed
    with pytest.raises(ConfigurationError, match=rf"torque_limit 200 N m on joint '{panda.joint_names[0]}' is above its "
                                                 rf"effort limit {effort[0]:g} N m") as error:
        TorqueCommand(panda, torque_limit=200.0)
    assert error.value.joint == panda.joint_names[0] and error.value.key == "torque_limit"
    bound = effort.copy()
    bound[-1] *= 1.01
    with pytest.raises(ConfigurationError, match=panda.joint_names[-1]):
        TorqueCommand(panda, torque_limit=bound)


def test_the_step_is_taken_from_the_command_the_robot_applied(panda, rng):
    """As libfranka's limitRate: w = a + clip(w* - a, -rT, rT) with a the robot's last applied command
    (tau_J_d), not the last one sent, so a late or overtaken command does not let the robot's torque jump."""
    command = TorqueCommand(panda)
    q = panda.reference_configuration()
    g = panda.gravity(q)
    for _ in range(5):
        command.command(g + 3.0, q)  # sent: 5 steps of 1 N m towards +3 (capped at 3)
    applied = command.sent - 2.0 * STEP  # the robot still applies an older command
    target = g + rng.uniform(-5.0, 5.0, panda.dof)
    sent = command.command(target, q, applied)
    np.testing.assert_allclose(sent, applied + np.clip(target - g - applied, -STEP, STEP), rtol=0, atol=1e-12)
    zero = command.ramp_to_zero(np.full(panda.dof, 0.5 * STEP))
    np.testing.assert_allclose(zero, 0.0, atol=0)  # half a step from zero: there at once
