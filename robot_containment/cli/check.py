"""`robot-containment check SCENARIO`: before a run, can each arm hold its start pose?

Per robot of the scenario, at its q0 and with the controller the scenario builds
(`analysis/pose.py`): the verdict ("fine", "cannot hold: joint ... needs 43 > 30 N m", "near
singular", "at a limit", ...), then gravity against the bound B per joint, the manipulability
against the damping threshold, the nearest joint limit and the bound (10) margin, and whether the
run could step its plant's friction at the scenario's dt (`sim.plant.check_plant_step`, the check
the run makes: "plant: fine", "plant: refused: ...", "plant: warning: ..."). The robots of a
scenario on Frankas (`plant = "franka"`) are checked at the state they report (connected, read
once, released: they do not move). `run` prints
the verdict of every robot that is not fine, one line each, before it runs (`pose_lines`).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Mapping

from ..analysis.pose import check_pose
from ..errors import ConfigurationError, DiscreteTimeWarning
from ..scenario.loading import Scenario, load_scenario
from ..scenario.specs import FRANKA
from ..sim.kinds import stepper, team_plants
from ..sim.plant import check_plant_step
from ..team.graph import Team
from .exits import EXIT_OK, EXIT_USAGE


def pose_lines(team: Team, *, all_lines: bool = False, plants: Mapping[str, str] | None = None) -> list[str]:
    """The pose check of every member at its q0: the full report (`all_lines`, each member's
    line of `plants` under its verdict, if any: `plant_lines`), or one line "check: <robot>:
    <verdict>" per member that is not fine."""
    lines: list[str] = []
    for member in team.members:
        report = check_pose(member.controller, member.q0)
        if all_lines:
            plant = [f"  {plants[member.name]}"] if plants and member.name in plants else []
            lines += [f"{member.name} ({member.role}): {report.verdict}", *plant, *report.lines()[1:]]
        elif not report.fine:
            lines.append(f"check: {member.name}: {report.verdict}")
    return lines


def plant_lines(scenario: Scenario, team: Team) -> tuple[dict[str, str], list[ConfigurationError]]:
    """Per member of `team` (built from `scenario`), its plant against the scenario's step:
    "plant: fine (<kind>, <integrator> at dt = ...)", "plant: refused: <the run's error>" or
    "plant: warning: <the run's warning>" (`sim.plant.check_plant_step`); and the refusals."""
    integrator = scenario.integrator
    plants = team_plants(team, scenario.build_plants(team), scenario.plant, scenario.dt, integrator)
    lines, refused = {}, []
    for member, plant in zip(team.members, plants):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", DiscreteTimeWarning)
            try:
                check_plant_step(plant, member.name, member.robot.joint_names, member.q0, scenario.dt, integrator)
            except ConfigurationError as exc:
                lines[member.name] = f"plant: refused: {exc}"
                refused.append(exc)
                continue
        found = [str(w.message) for w in caught if issubclass(w.category, DiscreteTimeWarning)]
        lines[member.name] = (f"plant: warning: {found[0]}" if found else
                              f"plant: fine ({plant.kind}, {stepper(plant, integrator)} at dt = {scenario.dt:g} s)")
    return lines, refused


def check(args: argparse.Namespace) -> int:
    """Print the pose check of every robot of the scenario; returns EXIT_OK, or EXIT_USAGE when a
    robot's plant is refused (its run would be, with the same message).

    Raises:
        RobotContainmentError: The scenario cannot be read or built (the caller prints it, exit 2).
    """
    scenario = load_scenario(args.scenario)
    with warnings.catch_warnings():  # the report states what the construction warnings would
        warnings.simplefilter("ignore")
        if scenario.plant == FRANKA:  # read once from the robots, which do not move
            from ..realtime.franka.team_run import measured_team

            team = measured_team(scenario)
        else:
            team = scenario.build_team()
        plants, refused = ({}, []) if scenario.plant == FRANKA else plant_lines(scenario, team)  # a Franka is its own plant
    where = "the state its robot reports" if scenario.plant == FRANKA else "its q0"
    print(f"{scenario.name}: {len(team.members)} robot{'s' * (len(team.members) != 1)}, each at {where}")
    for line in pose_lines(team, all_lines=True, plants=plants):
        print(line)
    if refused:  # the run's error, as the run would print it
        print(f"error: {refused[0]}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_OK
