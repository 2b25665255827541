"""A scenario on Franka arms (`plant = "franka"`): connect its robots, run its team over libfranka, report it::

    scenario = load_scenario("franka-team")            # robot-containment franka-sim --robots 3 first
    run = run_scenario(scenario)
    run.outcome.summary["containment"]["hull_distance_final"], run.log.summary()

Each robot of the scenario is a `FrankaArm` at its `address`, its model the arm's URDF with the
end effector the robot reports (the robot table's `urdf`, `flange`, `model_load`, `armature`,
`base_placement`, `task_axes`, `locked_joints`, `torque_limit`). The team is built by the
scenario's own rules on those models, each robot starting at the state it reports; a
`TeamRecording` evaluates it at every robot cycle inside one `FrankaLoop` (the arms interleaved
in one thread, on the robots' clock) for the scenario's duration of robot time. The outcome is a
`RunOutcome` like a simulated run's (`scenario.running`): the `Result` of the measured states,
its summary (the followers' distance to the leaders' hull among it) with the loop's timing
under "franka", and the loop's `FrankaLog`.

Ending early: Ctrl-C, a late cycle, a lost connection or an exception of the team end the motions
cleanly (`FrankaLoop`); the run is then reported up to the last cycle answered, with the reason
in `FrankaRun.error` (None for Ctrl-C and a late cycle: `log.stop_reason` says which), so that
what was measured is written whole. A failure before the first cycle (no robot at an address, a
model that does not fit the robot) raises: one line naming the address or the file's key.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ...analysis.summary import summarize_with_containment
from ...errors import RobotContainmentError, RobotInterfaceError
from ...scenario.building import resolve_urdf, robot_key
from ...scenario.context import Context
from ...scenario.running import RunOutcome
from ...scenario.specs import FRANKA
from .arm import FrankaArm
from .command import PERIOD
from .log import FrankaLog
from .loop import FrankaLoop
from .recording import TeamRecording

if TYPE_CHECKING:
    from ...scenario.building import Started
    from ...scenario.loading import Scenario
    from ...scenario.specs import RobotSpec
    from ...team.graph import Team


@dataclass
class FrankaRun:
    """What `run_scenario` returns.

    Attributes:
        outcome: The run as a simulated one reports it (`RunOutcome`); None when no cycle ran.
        log: The loop's `FrankaLog` (what libfranka sent and received).
        error: Why the run ended before its duration (a lost connection, an exception), after
            the motions ended; None when it completed, was interrupted (Ctrl-C) or had a late cycle.
    """

    outcome: RunOutcome | None
    log: FrankaLog
    error: BaseException | None = None

    @property
    def interrupted(self) -> bool:
        """True when Ctrl-C ended the run."""
        return self.log.stop_reason == "KeyboardInterrupt"


def connect_arms(scenario: Scenario) -> list[FrankaArm]:
    """A `FrankaArm` per robot of the scenario, in team order (every one closed again if one fails).

    Raises:
        RobotInterfaceError: A robot cannot be reached (one line naming its address and the fix).
        ScenarioError: A model option the arm refuses (the URDF, the flange, ...), at its key.
    """
    ctx = Context(scenario.path)
    if scenario.plant != FRANKA:
        raise ctx.error("plant", f"{scenario.plant!r} robots are simulated; a run on Frankas needs plant = \"{FRANKA}\"")
    arms: list[FrankaArm] = []
    try:
        for spec in scenario.robots:
            arms.append(_arm(ctx, spec, scenario.path))
    except BaseException:
        for arm in arms:
            arm.close()
        raise
    return arms


def _arm(ctx: Context, spec: RobotSpec, path: Path) -> FrankaArm:
    assert spec.address is not None  # the schema requires it with plant = "franka"
    urdf = None if spec.urdf is None else resolve_urdf(ctx, spec.urdf, spec.where("urdf"), path)
    try:
        return FrankaArm(spec.address, urdf=urdf, flange=spec.flange, name=spec.name,
                         base_placement=None if spec.base_placement is None else spec.base_placement.build(),
                         task_axes=spec.task_axes, torque_limit=spec.torque_limit, realtime=spec.realtime,  # type: ignore[arg-type]  # REALTIME's values
                         model_load=spec.model_load, armature=spec.armature, locked_joints=spec.locked_joints)
    except RobotInterfaceError:
        raise
    except RobotContainmentError as exc:
        key = robot_key(spec, exc.key) if exc.key and exc.key != "address" else spec.where(
            "urdf" if spec.urdf is not None else "address")
        raise ctx.located(exc, key) from exc


def started(arms: list[FrankaArm]) -> Started:
    """{name: (model, q, qd)} of the arms at the state each read last: a team's start (`Scenario.build_team`)."""
    return {arm.robot.name: (arm.robot, *arm.read()) for arm in arms}


def measured_team(scenario: Scenario) -> Team:
    """The scenario's team on its robots as they stand: connected, read once and released (no motion).

    Raises:
        RobotInterfaceError: A robot cannot be reached (one line naming its address and the fix).
        ScenarioError: A value the models or controllers refuse, naming the key.
    """
    arms = connect_arms(scenario)
    try:
        return scenario.build_team(started=started(arms))
    finally:
        for arm in arms:
            arm.close()


def run_scenario(scenario: Scenario, *, duration: float | None = None, late_after: float | None = None,
                 arms: list[FrankaArm] | None = None) -> FrankaRun:
    """Run a scenario with `plant = "franka"` on its robots (module docstring).

    Args:
        scenario: The loaded scenario.
        duration: [s] of robot time; None: the scenario's.
        late_after: [s] of robot time between two states after which the run ends (`FrankaLoop`);
            None: the scenario's `late_after`.
        arms: The scenario's arms, connected (`connect_arms`); None: connect them here. They are
            closed when the run ends, in every case.

    Returns:
        The `FrankaRun`.

    Raises:
        RobotInterfaceError: A robot cannot be reached or fails before the first cycle.
        ScenarioError: A value the robots' models refuse, naming the key.
    """
    cycles = math.ceil((scenario.duration if duration is None else duration) / PERIOD) + 2
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        arms = connect_arms(scenario) if arms is None else arms
        error: BaseException | None = None
        try:
            team = scenario.build_team(started=started(arms))
            assert scenario.control_period is not None  # the schema sets it with plant = "franka"
            recording = TeamRecording(team, scenario.control_period, cycles)
            loop = FrankaLoop(recording, arms, late_after=scenario.late_after if late_after is None else late_after,
                              warm_up=False)
            try:
                loop.run(duration=scenario.duration if duration is None else duration)
            except Exception as exc:  # the motions have ended and the log is complete (FrankaLoop)
                if loop.log is None or loop.log.cycles == 0:
                    raise
                error = exc
        finally:
            for arm in arms:
                arm.close()
        log = loop.log
        assert log is not None  # set by run
        if min(recording.rows, log.cycles) == 0:
            return FrankaRun(None, log, error)
        result = recording.result(log)
        summary, per_follower = summarize_with_containment(result, team, scenario.name, result.wall_time_s)
    names = [m.name for m in team.members]
    summary["franka"] = {**log.summary(), "skipped_states_per_robot": dict(zip(names, log.skipped_per_robot())),
                         "addresses": dict(zip(names, log.addresses)), "error": log.error}
    asked = scenario.duration if duration is None else duration
    if log.stop_reason != "completed":  # the results are whole, the run is not: say so with the numbers
        summary["flags"].append({"kind": "stopped", "robot": None, "message": (
            f"the run ended at t = {float(result.t[-1]):.3f} s of the {asked:g} s asked ({log.stop_reason}"
            f"{f': {log.error}' if log.error else ''})")})
    outcome = RunOutcome(result, summary, team, list(caught), result.wall_time_s, per_follower)
    return FrankaRun(outcome, log, error)
