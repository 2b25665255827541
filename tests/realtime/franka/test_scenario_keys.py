"""The keys of a scenario on Frankas (plant = "franka"), checked like every other key without any robot: each
refusal one line naming the file, the key and the fix; the keys of a simulation refused on Frankas and the
Frankas' keys refused in a simulation; the team built on given models and measured starts (adaptation
reaches the controllers)."""

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from robot_containment.errors import ScenarioError
from robot_containment.realtime.franka import EE_FRAME, franka_robot
from robot_containment.realtime.franka.command import PERIOD
from robot_containment.scenario.loading import load_scenario, parse_scenario, shipped_scenarios
from robot_containment.scenario.running import run_scenario

pytest.importorskip("franky_sim", reason="the [franka] extra is not installed (the default model is its FR3)")

SHIPPED = tomllib.loads(shipped_scenarios()["franka-team"].read_text())
PAPER = tomllib.loads(shipped_scenarios()["paper-sim"].read_text())
PATH = Path("team.toml")


def refusal(data):
    with pytest.raises(ScenarioError) as refused:
        parse_scenario(data, PATH)
    text = str(refused.value)
    assert "\n" not in text and text.startswith(f"{PATH}: "), text
    return text.removeprefix(f"{PATH}: ")


def changed(base, where, key, value):
    data = copy.deepcopy(base)
    table = data
    for part in where:
        table = table[part]
    if value is None:
        del table[key]
    else:
        table[key] = value
    return data


def test_the_shipped_scenario_loads_with_the_robots_cycle_and_its_addresses():
    scenario = load_scenario("franka-team")
    assert scenario.plant == "franka" and scenario.dt == PERIOD and scenario.control_period == PERIOD
    assert scenario.duration == 6.0 and scenario.late_after == 0.02
    assert [(r.name, r.address, r.task_frame, r.task_axes, r.q0) for r in scenario.robots] == [
        ("L1", "127.0.0.2", (EE_FRAME,), "xyz", ()), ("L2", "127.0.0.3", (EE_FRAME,), "xyz", ()),
        ("F", "127.0.0.4", (EE_FRAME,), "xyz", ())]
    assert all(r.model_load and r.armature == (0.195,) * 4 + (0.074,) * 3 for r in scenario.robots)
    assert load_scenario(Path(__file__).parents[3] / "examples" / "franka" / "franka-team.toml").robots == scenario.robots


@pytest.mark.parametrize(("where", "key", "value", "expected"), [
    (("leaders", 0), "adress", "127.0.0.2", "leaders[0].adress: unknown key; allowed keys are ["),
    (("leaders", 0), "address", "127.0.0", "leaders[0].address: '127.0.0' is not an IPv4 address; give the robot's "
                                           "address, e.g. \"172.16.0.2\""),
    (("leaders", 0), "address", "robot.local", "leaders[0].address: 'robot.local' is not an IPv4 address"),
    (("leaders", 0), "address", 127, "leaders[0].address: 127 is not an IPv4 address"),
    (("leaders", 0), "address", None, "leaders[0].address: missing; with plant = \"franka\" every robot needs the "
                                      "IPv4 address of its Franka"),
    (("leaders", 1), "address", "127.0.0.2", "leaders[1].address: '127.0.0.2' is already the address of leaders[0]; "
                                             "give each robot the address of its own Franka"),
    (("follower",), "q0", [0.0] * 7, "follower.q0: plant = \"franka\": a Franka starts where it stands"),
    (("follower",), "plant", {"coulomb_friction": 1.0}, "follower.plant: plant = \"franka\": a Franka's masses and "
                                                        "friction are its own, not a simulated plant's; remove"),
    (("follower",), "example_robot_data", "panda", "follower.example_robot_data: plant = \"franka\": a Franka's model "
                                                   "is its URDF"),
    (("follower",), "task_frame", "link8", "follower.task_frame: plant = \"franka\": a Franka's task frame is its end "
                                           "effector"),
    (("defaults",), "realtime", "always", "defaults.realtime: 'always' is unknown; use one of ['ignore', 'enforce']"),
    (("defaults",), "address", "127.0.0.9", "defaults.address: unknown key"),
    (("defaults",), "armature", -1.0, "defaults.armature: "),
    ((), "dt", 0.001, "dt: plant = \"franka\": a Franka runs on its own 1 ms cycle and nothing is integrated; remove dt"),
    ((), "integrator", "rk4", "integrator: plant = \"franka\": a Franka is not integrated"),
    ((), "sensor_noise", {"q": 0.01}, "sensor_noise: plant = \"franka\": a Franka's states are measured"),
    ((), "control_delay", 1, "control_delay: plant = \"franka\": "),
    ((), "control_period", 0.0015, "control_period: 0.0015 s must be a whole number of the robots' 1 ms cycles"),
    ((), "duration", 2.0005, "duration: 2.0005 s is not a whole number of the robots' 1 ms cycles"),
    ((), "late_after", 0.0, "late_after: "),
    ((), "late_after", 0.0005, "late_after: 0.0005 s is not longer than the robots' 0.001 s cycle, so every cycle would "
                               "be late; give e.g. 0.02"),
    (("leaders", 0), "address", "0.0.0.0", "leaders[0].address: 0.0.0.0 names no one robot (it is a wildcard, "
                                           "multicast or broadcast address)"),
    ((), "plant", "franky", "plant: 'franky' is unknown; use one of ['pinocchio', 'mujoco', 'franka']"),
])
def test_a_bad_key_on_frankas_is_refused_at_its_key_with_the_fix(where, key, value, expected):
    assert refusal(changed(SHIPPED, where, key, value)).startswith(expected)


@pytest.mark.parametrize(("where", "key", "value", "expected"), [
    (("follower",), "address", "127.0.0.2", "follower.address: only a Franka has address; write plant = \"franka\" "
                                            "at the top level to drive Frankas, or remove it"),
    (("defaults",), "model_load", True, "defaults.model_load: only a Franka has model_load"),
    ((), "late_after", 0.5, "late_after: only a run on Frankas has late_after"),
    (("follower",), "plant", "franka", "follower.plant: plant = \"franka\" is written at the top level of the "
                                       "scenario"),
])
def test_the_keys_of_frankas_are_refused_in_a_simulation(where, key, value, expected):
    assert refusal(changed(PAPER, where, key, value)).startswith(expected)


def test_a_scenario_on_frankas_is_not_simulated_and_builds_only_on_measured_starts():
    scenario = load_scenario("franka-team")
    message = "plant: plant = \"franka\": the robots are built from the connected arms"
    with pytest.raises(ScenarioError, match=message):
        run_scenario(scenario)
    with pytest.raises(ScenarioError, match="only the robots of a scenario with plant"):
        load_scenario("paper-sim").build_team(started={})


def test_the_team_starts_at_the_measured_states_and_adaptation_reaches_the_controllers():
    data = changed(SHIPPED, ("defaults",), "adaptation", {"friction": "coulomb"})
    data["defaults"]["torque_limit"] = 60.0
    scenario = parse_scenario(data, PATH)
    q = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    started = {}
    for i, spec in enumerate(scenario.robots):
        robot = franka_robot(np.eye(4), name=spec.name, base_placement=spec.base_placement.build())
        started[spec.name] = (robot, q + 0.01 * i, np.zeros(7))
    team = scenario.build_team(started=started)
    assert [m.name for m in team.members] == ["L1", "L2", "F"]
    for member in team.members:
        np.testing.assert_array_equal(member.q0, started[member.name][1])
        np.testing.assert_array_equal(member.controller.q_reference, member.q0)  # the posture held: the start
        np.testing.assert_array_equal(member.controller.torque_limit, np.full(7, 60.0))
        assert member.controller.adaptation is not None and member.controller.adaptation.friction == "coulomb"
    leader = team.leaders[0]
    center = leader.robot.task_position(leader.q0)
    np.testing.assert_allclose(leader.reference.sample(0.0)[0] - center, [0.0, 0.02, 0.0], atol=1e-12)
