"""`robot-containment check`: a verdict per robot for every shipped scenario and example, and for a
team of arms that no other test names (PR2's right arm at a pose it cannot hold, iCub's and G1's
left arms); `run` prints the verdict of a robot that is not fine in one line before it runs."""

import re

import pytest
from helpers import REPO, one_arm

from robot_containment import cli
from robot_containment.analysis.pose import PROBLEMS, check_pose
from robot_containment.scenario.loading import load_scenario, shipped_scenarios
from robot_containment.sim.integrators import INTEGRATORS
from robot_containment.sim.plant import PinocchioPlant

VERDICT = re.compile(r"^(?P<name>\S+) \((?P<role>leader|follower)\): (?P<verdict>.+)$")
SCENARIOS = [s for s in sorted(str(p) for p in shipped_scenarios().values()) + sorted(str(p) for p in (REPO / "examples").glob(
    "*.toml")) if load_scenario(s).plant != "franka"]  # those on Frankas need their robots: tests/realtime/franka

TEAM = """
name = "three-humanoid-arms"
duration = 1.0

[[leaders]]
name = "pr2_right"
example_robot_data = "pr2"
joints = ["r_shoulder_pan_joint", "r_shoulder_lift_joint", "r_upper_arm_roll_joint", "r_elbow_flex_joint",
          "r_forearm_roll_joint", "r_wrist_flex_joint", "r_wrist_roll_joint"]
task_frame = "r_gripper_tool_frame"
task_axes = "xyz"
q0 = [0.0, 0.6, 0.0, -1.2, 0.0, -0.6, 0.0]
reference = { type = "constant", point = "start" }

[[leaders]]
name = "icub_left"
example_robot_data = "icub"
joints = ["l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow", "l_wrist_prosup", "l_wrist_pitch",
          "l_wrist_yaw"]
task_frame = "l_hand"
task_axes = "xyz"
q0 = [-0.5, 0.5, 0.2, 1.0, 0.0, 0.0, 0.0]
reference = { type = "constant", point = "start" }

[follower]
name = "g1_left"
example_robot_data = "g1"
joints = ["left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint", "left_elbow_joint",
          "left_wrist_roll_joint", "left_wrist_pitch_joint", "left_wrist_yaw_joint"]
task_frame = "left_rubber_hand"
task_axes = "xyz"
q0 = [0.0, 0.3, 0.0, 1.0, 0.0, 0.0, 0.0]
weights = [0.5, 0.5]
"""


def _verdicts(out: str) -> dict[str, str]:
    return {m["name"]: m["verdict"] for m in map(VERDICT.match, out.splitlines()) if m}


def _is_verdict(text: str) -> bool:
    return text == "fine" or all(any(part.startswith(p + ":") for p in PROBLEMS) for part in text.split("; "))


@pytest.mark.slow
@pytest.mark.parametrize("source", SCENARIOS, ids=lambda s: s.rsplit("/", 1)[-1])
def test_check_prints_a_verdict_per_robot_of_every_shipped_scenario(source, capsys):
    assert cli.main(["check", source]) == 0
    out = capsys.readouterr().out
    team = load_scenario(source).build_team()
    verdicts = _verdicts(out)
    assert list(verdicts) == [m.name for m in team.members], out
    for member in team.members:
        assert _is_verdict(verdicts[member.name]), verdicts[member.name]
        assert verdicts[member.name] == check_pose(member.controller, member.q0).verdict
    assert out.count("bound (10) at this pose") == len(team.members)


@pytest.mark.slow
def test_check_names_the_joint_of_an_arm_nobody_named_that_cannot_hold(tmp_path, capsys):
    path = tmp_path / "team.toml"
    path.write_text(TEAM)
    assert cli.main(["check", str(path)]) == 0
    verdicts = _verdicts(capsys.readouterr().out)
    assert set(verdicts) == {"pr2_right", "icub_left", "g1_left"}
    assert re.fullmatch(r"cannot hold: joint r_shoulder_lift_joint needs 4\d\.\d > 30 N m", verdicts["pr2_right"])
    assert all(_is_verdict(v) for v in verdicts.values())
    # run says the same in one line per robot that is not fine, before the run
    assert cli.main(["run", str(path), "--duration", "0.01", "--no-plots", "--out", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err.splitlines()
    checks = [line for line in err if line.startswith("check: ")]
    assert f"check: pr2_right: {verdicts['pr2_right']}" in checks
    assert len(checks) == sum(v != "fine" for v in verdicts.values())


def test_check_of_a_missing_scenario_is_one_line(capsys):
    assert cli.main(["check", "no-such-scenario"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")


def _one_arm(viscous: float) -> str:
    return one_arm("duration = 0.05", f"plant = {{ viscous_friction = {viscous!r} }}")


def test_check_says_what_the_run_refuses_of_a_plant_that_the_step_cannot_integrate(tmp_path, capsys):
    """The plant's friction against the step is one rule (`sim.plant.check_plant_step`): `check`
    prints the refusal the run then exits with, under the robot's verdict, and exits as the run
    would (2); "plant: fine" just inside the bound (RK4's
    2.785 over lambda_max(M^-1 diag(b)) at q0, `PinocchioPlant.damping_rates`). Before, `check`
    said "fine" of an arm whose run was refused."""
    robot = load_scenario(_write(tmp_path / "unit.toml", _one_arm(1.0))).build_team().members[0].robot
    unit = PinocchioPlant(robot.model, name="L", viscous_friction=1.0).damping_rates([0.4, -0.3, 0.8])[0][0]
    bound = INTEGRATORS["rk4"]().damping_limit / 1e-3 / unit
    inside, outside = _write(tmp_path / "inside.toml", _one_arm(0.9 * bound)), _write(tmp_path / "out.toml", _one_arm(1.1 * bound))
    assert cli.main(["check", inside]) == 0
    assert "  plant: fine (pinocchio, rk4 at dt = 0.001 s)" in capsys.readouterr().out.splitlines()
    assert cli.main(["check", outside]) == 2  # the run's exit
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert captured.err.strip().splitlines() == [f"error: {captured.out.split('plant: refused: ')[1].splitlines()[0]}"]
    refused = [line for line in lines if line.startswith("  plant: ")]
    assert len(refused) == 1 and refused[0].startswith("  plant: refused: robot 'L': the plant's viscous friction")
    assert lines.index(refused[0]) == lines.index("L (leader): fine") + 1  # under the verdict, not below the pose's lines
    assert cli.main(["run", outside, "--no-plots", "--out", str(tmp_path / "r")]) == 2
    assert refused[0].removeprefix("  plant: refused: ") in capsys.readouterr().err


def _write(path, text: str) -> str:
    path.write_text(text)
    return str(path)
