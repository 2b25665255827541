"""A run's `integrator` names how its plants are stepped (`sim.kinds.integrator_options`): the
package's integrators a Pinocchio plant, MuJoCo's own a MuJoCo plant that the run builds, from
`simulate`, a scenario (with or without a `plant` table) and the command line alike; a name that
does not step the kind is refused where it is given. Before, a MuJoCo run took MuJoCo's RK4
whatever the integrator said, and its header printed the name it ignored."""

import numpy as np
import pytest
from helpers import one_arm, paper_controller

from robot_containment import cli
from robot_containment.control import Harmonic
from robot_containment.errors import ConfigurationError, ScenarioError
from robot_containment.model.robot import paper_robot
from robot_containment.scenario.loading import load_scenario
from robot_containment.scenario.running import run_scenario
from robot_containment.sim.integrators import INTEGRATORS
from robot_containment.sim.loop import simulate
from robot_containment.sim.mujoco_plant import MujocoPlant
from robot_containment.team.graph import Leader, Team

pytest.importorskip("mujoco")

Q0 = np.array([0.4, -0.3, 0.8])


def _team() -> Team:
    robot = paper_robot("sim_leader_2")
    return Team([Leader("L", paper_controller(robot, torque_limit=20.0), Q0,
                        reference=Harmonic.ellipse([-0.5, 0.6], [0.15, 0.1]))])


def _by_hand(integrator: str, **friction: float) -> np.ndarray:
    team = _team()
    plant = MujocoPlant.for_robot(team.members[0].robot, 1e-3, integrator=integrator, **friction)
    return simulate(team, 0.3, 1e-3, control_period=1e-3, plants={"L": plant}).robots[0].q


@pytest.mark.parametrize("integrator", ["euler", "implicit", "implicitfast"])
def test_a_mujoco_run_steps_its_plants_with_mujocos_integrator_of_that_name(integrator):
    """simulate(plant="mujoco", integrator=name) is, to the last bit, the run on a MujocoPlant
    built by hand with that integrator, and not MuJoCo's RK4 run (what it was before)."""
    ran = simulate(_team(), 0.3, 1e-3, integrator, control_period=1e-3, plant="mujoco").robots[0].q
    np.testing.assert_array_equal(ran, _by_hand(integrator))
    assert np.abs(ran - _by_hand("rk4")).max() > 1e-9


def test_an_integrator_instance_steps_mujoco_by_its_name():
    ran = simulate(_team(), 0.3, 1e-3, INTEGRATORS["euler"](), control_period=1e-3, plant="mujoco").robots[0].q
    np.testing.assert_array_equal(ran, _by_hand("euler"))


@pytest.mark.parametrize(("plant", "integrator", "other"), [("mujoco", "heun", "pinocchio"),
                                                            ("pinocchio", "implicitfast", "mujoco")])
def test_an_integrator_of_another_kind_is_refused_naming_both_kinds(plant, integrator, other):
    with pytest.raises(ConfigurationError, match=rf"integrator = '{integrator}' does not step a {plant} plant; use one "
                                                 rf"of .*plant = '{other}'") as error:
        simulate(_team(), 0.01, 1e-3, integrator, control_period=1e-3, plant=plant)
    assert error.value.key == "integrator" and error.value.value == integrator


def _scenario(tmp_path, integrator: str, plant: str = "mujoco", viscous: float | None = None) -> str:
    table = f"plant = {{ viscous_friction = {viscous!r} }}" if viscous is not None else ""
    path = tmp_path / f"{integrator}-{plant}.toml"
    path.write_text(one_arm(f'duration = 0.3\ncontrol_period = 0.001\nplant = "{plant}"\nintegrator = "{integrator}"',
                            f"torque_limit = 20.0\n{table}",
                            reference="{ type = \"ellipse\", center = [-0.5, 0.6], semi_axes = [0.15, 0.1] }"))
    return str(path)


def test_a_scenarios_integrator_steps_its_mujoco_plants_and_a_plant_tables_too(tmp_path, capsys):
    """The scenario key steps the plants the run builds, those of `plant` tables included: joint
    damping beyond what MuJoCo's RK4 steps at this timestep is refused with rk4 (naming the
    scenario key that would do) and runs with implicitfast; `check` says which integrator."""
    rk4 = MujocoPlant.for_robot(_team().members[0].robot, 1e-3, viscous_friction=1.0)
    beyond = 3.0 * rk4.damping_limit / 1e-3 / rk4.damping_rates(Q0)[0][0]
    with pytest.raises(ConfigurationError, match=r'MuJoCo\'s rk4 .*integrator = "implicitfast" in the scenario'):
        run_scenario(load_scenario(_scenario(tmp_path, "rk4", viscous=beyond)))
    scenario = load_scenario(_scenario(tmp_path, "implicitfast", viscous=beyond))
    ran = run_scenario(scenario).result.robots[0].q
    team = scenario.build_team()
    plant = MujocoPlant.for_robot(team.members[0].robot, 1e-3, integrator="implicitfast", viscous_friction=beyond)
    np.testing.assert_array_equal(ran, simulate(team, 0.3, 1e-3, control_period=1e-3, plants={"L": plant}).robots[0].q)
    assert cli.main(["check", _scenario(tmp_path, "implicitfast", viscous=beyond)]) == 0
    assert "  plant: fine (mujoco, implicitfast at dt = 0.001 s)" in capsys.readouterr().out.splitlines()


def test_a_scenario_refuses_an_integrator_that_does_not_step_its_plant(tmp_path):
    with pytest.raises(ScenarioError, match=r"\.toml: integrator: integrator = 'implicitfast' does not step a pinocchio "
                                            r"plant") as error:
        load_scenario(_scenario(tmp_path, "implicitfast", plant="pinocchio"))
    assert error.value.key == "integrator"


def test_the_command_names_the_flags_of_a_refused_pair_before_it_writes_anything(tmp_path, capsys):
    out = tmp_path / "r"
    assert cli.main(["run", _scenario(tmp_path, "rk4"), "--integrator", "heun", "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        "error: integrator = 'heun' does not step a mujoco plant; use one of ['rk4', 'euler', 'implicit', "
        "'implicitfast'] ('heun' steps a pinocchio plant: plant = 'pinocchio'); on the command line: --integrator heun"]
    assert not out.exists()
    assert cli.main(["run", _scenario(tmp_path, "euler"), "--duration", "0.01", "--no-plots", "--out", str(out)]) == 0
    assert "(euler, control every 0.001 s, mujoco plant)" in capsys.readouterr().out  # the scenario's plant, named


def test_a_plant_given_by_hand_keeps_its_integrator_and_a_run_that_names_another_is_refused():
    """A run does not rebuild a plant given by hand: without an integrator it steps with the
    plant's own (the Result says which), with the plant's own name it runs the same, and with
    another it is refused naming the robot and MujocoPlant(..., integrator=...) (before, the name
    was dropped without a word, and a scenario's summary said only "mujoco")."""
    team = _team()

    def given(integrator):
        return {"L": MujocoPlant.for_robot(team.members[0].robot, 1e-3, integrator=integrator)}

    alone = simulate(team, 0.3, 1e-3, control_period=1e-3, plants=given("euler"))
    assert alone.integrator == "mujoco (euler)"
    np.testing.assert_array_equal(alone.robots[0].q, _by_hand("euler"))
    np.testing.assert_array_equal(simulate(team, 0.3, 1e-3, "euler", control_period=1e-3,
                                           plants=given("euler")).robots[0].q, alone.robots[0].q)
    with pytest.raises(ConfigurationError, match=r"robot 'L': its mujoco plant, given by hand, steps with 'rk4', and "
                                                 r"integrator = 'implicitfast' does not rebuild it; .*MujocoPlant") as error:
        simulate(team, 0.01, 1e-3, "implicitfast", control_period=1e-3, plants=given("rk4"))
    assert error.value.robot == "L" and error.value.key == "integrator"


def test_the_damping_refusal_of_a_plant_built_by_hand_names_the_remedy_that_applies_to_it():
    """From a stranger's trial: the refusal advised simulate(..., integrator="implicitfast"),
    which a plant built by hand does not follow; it now names the way for each, and the one for a
    plant built by hand runs."""
    team = _team()
    rk4 = MujocoPlant.for_robot(team.members[0].robot, 1e-3, viscous_friction=1.0)
    beyond = 3.0 * rk4.damping_limit / 1e-3 / rk4.damping_rates(Q0)[0][0]
    with pytest.raises(ConfigurationError, match=r'MujocoPlant\(\.\.\., integrator="implicitfast"\) for one built by '
                                                 r'hand'):
        simulate(team, 0.01, 1e-3, control_period=1e-3,
                 plants={"L": MujocoPlant.for_robot(team.members[0].robot, 1e-3, viscous_friction=beyond)})
    followed = MujocoPlant.for_robot(team.members[0].robot, 1e-3, viscous_friction=beyond, integrator="implicitfast")
    ran = simulate(team, 0.3, 1e-3, "implicitfast", control_period=1e-3, plants={"L": followed})
    assert np.all(np.isfinite(ran.robots[0].q)) and ran.integrator == "mujoco (implicitfast)"


def test_a_plant_flag_over_a_scenarios_integrator_says_to_give_the_integrator_flag_too(tmp_path, capsys):
    assert cli.main(["run", _scenario(tmp_path, "implicitfast"), "--plant", "pinocchio", "--out", str(tmp_path / "r")]) == 2
    assert capsys.readouterr().err.strip().endswith(
        "on the command line: --plant pinocchio (the scenario's integrator 'implicitfast': give --integrator with it)")


def test_with_every_plant_given_the_kind_and_the_integrators_name_are_still_checked():
    team = _team()
    given = {"L": MujocoPlant.for_robot(team.members[0].robot, 1e-3)}
    with pytest.raises(ConfigurationError, match=r"plant = 'mujocoo' is unknown"):
        simulate(team, 0.01, 1e-3, control_period=1e-3, plant="mujocoo", plants=given)
    with pytest.raises(ConfigurationError, match=r"'heun' does not step a mujoco plant at all \(\['rk4', 'euler', "
                                                 r"'implicit', 'implicitfast'\]\)"):
        simulate(team, 0.01, 1e-3, "heun", control_period=1e-3, plants=given)
