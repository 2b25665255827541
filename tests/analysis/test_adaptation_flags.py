"""An adaptive run whose law lost its guarantee is flagged, not called fine (from a stranger's trial:
a UR3 with Adaptation(gamma=200) ended 65 mm off its circle with its estimates 15 times the
plant's, 1127 fallback pulls and its storage V_a at -15 J, and every verdict said "holds and tracks
within B"; the "cannot hold" advice blamed the start pose for the estimates' gravity). On UR3, an
arm no other test names."""

import warnings

import numpy as np
import pytest

from robot_containment import Adaptation, Controller
from robot_containment.analysis.adaptation import adaptation_flag, adaptation_note, largest_rise
from robot_containment.errors import DiscreteTimeWarning
from robot_containment.model.robot import Robot
from robot_containment.scenario.loading import load_scenario
from robot_containment.scenario.running import run_scenario
from robot_containment.study.tasks import outcome_metrics

Q0 = [0.0, -1.2, 1.5, -1.9, -1.57, 0.0]


def _ur3(tmp_path, adaptation: str, plant: str = "{ mass_scale = 1.2, viscous_friction = 0.05 }", extra: str = "") -> dict:
    path = tmp_path / "ur3.toml"
    path.write_text(f"""
name = "ur3"
duration = 2.0
control_period = 0.001

[[leaders]]
name = "a"
example_robot_data = "ur3"
task_frame = "tool0"
task_axes = "xyz"
q0 = {Q0}
adaptation = {adaptation}
plant = {plant}
reference = {{ type = "circle", center = "start", radius = 0.02, plane = "xy", rate = 1.5 }}
{extra}
""")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        outcome = run_scenario(load_scenario(path))
    return {"summary": outcome.summary, "team": outcome.team, "metrics": outcome_metrics(outcome),
            "warnings": [w.message for w in caught]}


def test_a_gain_beyond_the_sampled_loops_limit_is_warned_of_at_construction_naming_the_gain_that_would_do():
    """T omega_a^2 / omega < 1 without delay (control/adaptation/law.py): beyond it a warning names
    the robot and the largest gamma; the default (at most 0.25 of it) and a gamma just inside pass."""
    robot = Robot.load("ur3", "tool0", "xyz", load_geometry=False)

    def built(gamma: float) -> list:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            controller = Controller(robot, q_reference=np.array(Q0), adaptation=Adaptation(gamma=gamma))
            controller.compute(np.array(Q0), np.zeros(6), robot.task_position(np.array(Q0)), np.zeros(3), np.zeros(3))
        return [w.message for w in caught if isinstance(w.message, DiscreteTimeWarning) and "Adaptation" in str(w.message)]

    (far,) = built(200.0)
    assert far.robot == robot.name and far.value > 1.0 and "gamma <= " in str(far)
    largest = 200.0 / far.value
    assert built(1.0) == [] and built(0.99 * largest) == []
    (just,) = built(1.01 * largest)
    assert just.value == pytest.approx(1.01, rel=1e-9)


def test_a_run_whose_estimates_ran_away_is_flagged_and_the_pose_is_not_blamed(tmp_path):
    run = _ur3(tmp_path, "{ gamma = 200, identification = false }")
    summary = run["summary"]
    (robot,) = summary["robots"]
    entry = robot["adaptation"]
    assert entry["pulls"] > 0.01 * entry["updates"] and entry["V_a_min"] < 0.0  # what went wrong
    (flag,) = [f for f in summary["flags"] if f["kind"] == "adaptation"]
    assert flag["robot"] == "a" and "fallback pull at" in flag["message"] and "below zero" in flag["message"]
    assert "gamma" in flag["message"]
    law = run["team"].members[0].controller.adaptive
    B = run["team"].members[0].controller.torque_limit
    estimated = np.abs(run["team"].members[0].robot.gravity(np.array(Q0)))
    assert np.any(estimated >= B)  # the estimates' own gravity: what the verdict used to judge the arm by
    assert robot["verdict"]["kind"] != "cannot_hold"  # the plant's gravity, which the arm has, is within B
    assert np.all(np.abs(law.gravity(np.array(Q0), law.nominal)) < B)
    metrics = run["metrics"]  # a study's row says so too
    assert metrics["a.adaptation_failed"] is True and metrics["a.adaptation_pulls"] == entry["pulls"]
    assert metrics["a.V_a_min"] == entry["V_a_min"] and "adaptation: robot 'a'" in metrics["flags"]


def test_a_run_within_the_guarantee_is_not_flagged_and_unestimated_plant_friction_is_a_caveat_not_a_flag(tmp_path):
    run = _ur3(tmp_path, "true")
    fine = run["summary"]
    assert not [f for f in fine["flags"] if f["kind"] == "adaptation"] and run["metrics"]["a.adaptation_failed"] is False
    entry = fine["robots"][0]["adaptation"]
    assert entry["caveat"] == "" and entry["V_a_max_rise"] == 0.0 and entry["V_a_min"] > 0.0
    dry = _ur3(tmp_path, "true", plant="{ mass_scale = 0.8, coulomb_friction = 0.02 }")["summary"]
    entry = dry["robots"][0]["adaptation"]
    assert "Coulomb friction (up to 0.02 N m) that the law does not estimate" in entry["caveat"]
    assert 'friction="viscous+coulomb"' in entry["caveat"]
    assert entry["V_a_max_rise"] > 0.05 * entry["V_a0"]  # V_a rises: it is no storage of this plant
    assert not [f for f in dry["flags"] if f["kind"] == "adaptation"]
    estimated = _ur3(tmp_path, '{ friction = "viscous+coulomb" }', plant="{ mass_scale = 0.8, coulomb_friction = 0.02 }")
    assert estimated["summary"]["robots"][0]["adaptation"]["caveat"] == ""


def test_the_largest_rise_is_above_the_running_minimum():
    """A storage that falls and rises again rose, though it stays below its start."""
    rise, row = largest_rise(np.array([1.0, 0.5, 0.8, 0.6]))
    assert rise == pytest.approx(0.3) and row == 2
    assert largest_rise(np.array([1.0, 0.5, 0.4])) == (0.0, 0)


def _entry(**values):
    entry = {"inside": True, "pulls": 0, "updates": 1000, "V_a0": 2.0, "V_a_final": 1.0, "V_a_min": 1.0,
             "V_a_max_rise": 0.0, "V_a_max_rise_at_s": 0.0, "caveat": ""}
    return {**entry, **values}


def test_a_rise_on_the_way_is_a_note_and_a_net_rise_or_a_fall_below_zero_a_flag():
    """The sampled loop may raise V_a on the way (a paper-sim leader's fast start at 1 ms: 12 %, none
    at 0.5 ms): a note naming when, not a failure. Ending above the start, or below zero, is one."""
    assert adaptation_flag("L", _entry(V_a_max_rise=0.24, V_a_max_rise_at_s=0.18)) is None
    note = adaptation_note("L", _entry(V_a_max_rise=0.24, V_a_max_rise_at_s=0.18))
    assert note is not None and "rose by 0.24 J (12 % of V_a(0)) up to t = 0.18 s" in note
    assert adaptation_note("L", _entry(V_a_max_rise=0.09)) is None  # within 5 %
    assert "ended above its start" in adaptation_flag("L", _entry(V_a_final=2.2, V_a_max_rise=1.2))
    assert "below zero" in adaptation_flag("L", _entry(V_a_min=-0.2, V_a_final=-0.2))
    assert adaptation_flag("L", _entry(V_a_final=3.0, V_a_min=-1.0, caveat="friction")) is None  # no storage to judge
    assert "fallback pull at 11 of 1000" in adaptation_flag("L", _entry(pulls=11))
    assert adaptation_flag("L", _entry(pulls=10)) is None
    assert "fallback pull" in adaptation_flag("L", _entry(pulls=11, caveat="friction"))  # a caveat spares V_a only
    at_rest = _entry(V_a0=0.0, V_a_min=-1e-16, V_a_final=1e-14, V_a_max_rise=1e-14)  # rounding on an arm at rest
    assert adaptation_flag("L", at_rest) is None and adaptation_note("L", at_rest) is None


@pytest.mark.parametrize(("options", "plant", "advice"), [
    ({"friction": "none"}, {"viscous_friction": 0.05, "coulomb_friction": 0.02}, 'friction="viscous+coulomb"'),
    ({"friction": "coulomb"}, {"viscous_friction": 0.05}, 'friction="viscous+coulomb"'),
    ({"friction": "none", "terms": "gravity", "rotor_inertia": False}, {"viscous_friction": 0.05},
     'terms="full", friction="viscous"'),
])
def test_the_caveat_names_the_options_that_estimate_every_missing_term(options, plant, advice):
    """Its advice keeps what the law estimates and adds what the plant has (a review found it
    repeating friction= and dropping Coulomb)."""
    from robot_containment.sim.adaptive import true_parameters
    from robot_containment.sim.plant import PinocchioPlant

    robot = Robot.load("ur3", "tool0", "xyz", load_geometry=False)
    q0 = np.array(Q0)
    controller = Controller(robot, q_reference=q0, adaptation=Adaptation(**options))
    controller.compute(q0, np.zeros(6), robot.task_position(q0), np.zeros(3), np.zeros(3))
    _, _, _, caveat = true_parameters(controller.adaptive, PinocchioPlant(robot.model, name="a", **plant))
    assert caveat.endswith(f"(Adaptation({advice}) estimates them)") and caveat.count("friction=") == 1


def test_the_gravity_of_the_urdfs_parameters_is_the_urdf_models():
    """The oracle of the adaptive 'cannot hold' verdict: Y_G(q) theta over the bodies is G(q)."""
    robot = Robot.load("ur3", "tool0", "xyz", load_geometry=False)
    q0 = np.array(Q0)
    controller = Controller(robot, q_reference=q0, adaptation=Adaptation())
    controller.compute(q0, np.zeros(6), robot.task_position(q0), np.zeros(3), np.zeros(3))
    law = controller.adaptive
    for q in np.random.default_rng(3).uniform(-2, 2, (5, 6)):
        np.testing.assert_allclose(law.gravity(q, law.nominal), robot.gravity(q), rtol=0, atol=1e-12)


def test_an_adaptive_arm_whose_plant_cannot_hold_its_pose_is_told_so_by_the_plants_gravity(tmp_path):
    """UR3's shoulder needs 30.9 N m at q0 by its URDF and 1.3 times that on a plant 30 % heavier:
    with B = 34 N m there the plant cannot hold it, whatever the estimates say."""
    run = _ur3(tmp_path, "true", plant="{ mass_scale = 1.3 }", extra="torque_limit = [20, 34, 20, 5, 5, 5]")
    verdict = run["summary"]["robots"][0]["verdict"]
    assert verdict["kind"] == "cannot_hold" and verdict["joint"] == "shoulder_lift_joint"
    assert verdict["value"] > 34.0 and "(the plant's parameters)" in verdict["message"]  # the run's largest, as it sags
