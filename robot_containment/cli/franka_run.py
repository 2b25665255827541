"""`robot-containment run SCENARIO` for a scenario on Frankas (`plant = "franka"`): the robots, not a simulation.

    robot-containment franka-sim --robots 3          # in another terminal: three simulated FR3s
    robot-containment run franka-team                # drives them over libfranka

The robots are connected, the team is built on their measured start states and driven over
libfranka for the scenario's duration of robot time (`realtime.franka.team_run`); the results
folder then holds what they measured, through the same writer as a simulated run:
trajectory.npz, summary.json (with the loop's timing under "franka"), figures/, manifest.json,
and libfranka's log franka-log.npz. Ctrl-C, a lost connection or a late cycle (the loop fell
behind the robots) ends the motions cleanly and the run so far is written whole, with a
"stopped" flag (exit 130, or 2 with the one-line reason); nothing is written when no cycle ran.
The flags of a simulation (--dt, --integrator, --plant, --control-period, --log-every, --strict,
--viz, --html) are refused: the robot's cycle, the scenario's period and the robots themselves
take their place.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from .. import validate
from ..errors import OutputError, RobotContainmentError, RobotInterfaceError
from ..realtime.franka.command import PERIOD
from ..realtime.franka.log import FrankaLog
from ..results import ResultsFolder, Writer
from ..scenario.loading import Scenario
from ..sim.options import whole_ratio
from .console import group_warnings, one_line, print_summary
from .exits import EXIT_OK, interrupted_code
from .outputs import result_writers, write_folder

LOG_FILE = "franka-log.npz"
"""libfranka's log of the run in its results folder (`FrankaLog.load` reads it)."""
SIMULATION_FLAGS = {"dt": "--dt", "integrator": "--integrator", "plant": "--plant", "control_period": "--control-period",
                    "strict": "--strict", "viz": "--viz", "html": "--html", "zmq_url": "--zmq-url"}
LEADER_ERROR_FROM = 1.0  # [s] the leaders' RMS error is taken from here on (after the start's transient)


def check_flags(args: argparse.Namespace, scenario: Scenario) -> float:
    """The run's duration [s] of robot time; refuses the flags of a simulation (module docstring).

    Raises:
        ConfigurationError: A flag that a run on Frankas has no use for, or a --duration that is
            not a whole number of robot cycles longer than the control period.
    """
    for name, flag in SIMULATION_FLAGS.items():
        if getattr(args, name, None) not in (None, False):
            raise validate.invalid(flag, f"{scenario.path} drives Frankas (plant = \"franka\"): the robots run on their "
                                         "own 1 ms cycle at the scenario's control_period and are not simulated; remove "
                                         f"{flag}", getattr(args, name))
    if args.log_every != 1:
        raise validate.invalid("--log-every", "a run on Frankas keeps every robot cycle (its log is what the robots "
                                              "measured); remove --log-every", args.log_every)
    if args.duration is None:
        return scenario.duration
    cycles = whole_ratio(args.duration, PERIOD, floor=1.0)
    assert scenario.control_period is not None  # set by the schema with plant = "franka"
    if cycles is None or cycles * PERIOD <= scenario.control_period * (1 + 1e-9):
        raise validate.invalid("--duration", f"{args.duration:g} s must be a whole number of the robots' 1 ms cycles, "
                                             f"longer than the control period ({scenario.control_period:g} s); e.g. "
                                             "--duration 2", args.duration)
    return float(args.duration)


def run(args: argparse.Namespace, scenario: Scenario, folder: ResultsFolder, duration: float) -> int:
    """Run the scenario on its robots and write its results into `folder` (module docstring).

    Returns:
        EXIT_OK, or 128 + the signal when Ctrl-C ended the run (the run so far is written).

    Raises:
        RobotInterfaceError: A robot cannot be reached, or was lost during the run (then after the
            run so far is written, which the message says).
        RobotContainmentError: A bad scenario value or output place.
    """
    from ..realtime.franka.team_run import run_scenario

    for line in folder.recovered:
        print(f"note: {line}", file=sys.stderr)
    names = ", ".join(f"{r.name} at {r.address}" for r in scenario.robots)
    count = len(scenario.robots)
    print(f"{scenario.name}: {count} Franka{'s' * (count != 1)} ({names}), {duration:g} s of robot time, control every "
          f"{scenario.control_period:g} s; Ctrl-C ends the motions")
    done = run_scenario(scenario, duration=duration)
    outcome = done.outcome
    if outcome is None:
        if done.error is not None:
            raise done.error
        print(f"\nno robot cycle ran ({done.log.stop_reason}): nothing was written; {folder.given} is as it was",
              file=sys.stderr)
        return interrupted_code() if done.interrupted else EXIT_OK
    for line in group_warnings(outcome.warnings):
        print(line, file=sys.stderr)
    log = done.log
    writers: list[Writer] = [*result_writers(outcome, plots=not args.no_plots, title=scenario.name), _log_writer(log)]
    metadata = {"scenario": scenario.name, "scenario_file": str(scenario.path), "plant": "franka",
                "addresses": log.addresses, "stop_reason": log.stop_reason,
                "command": ["robot-containment", *(sys.argv[1:] if args.argv is None else args.argv)]}
    written = write_folder(folder, writers, metadata)
    if written is None:
        return interrupted_code()
    print_summary(outcome.summary, written.path)
    for line in franka_lines(outcome.summary, outcome.containment, outcome.result):
        print(line)
    if written.kept_elsewhere:
        raise OutputError(f"could not write the results to {folder.given} ({written.reason}); they are complete in "
                          f"{written.path}", key="--out", value=folder.given, kept=str(written.path))
    if done.error is not None:
        error = done.error
        if isinstance(error, RobotContainmentError):
            raise type(error)(f"{one_line(error)}; the {len(outcome.result.t)} cycles before are written whole in "
                              f"{written.path}", robot=error.robot, joint=error.joint, key=error.key,
                              value=error.value, **error.data) from error
        raise error
    if done.interrupted:
        print(f"\ninterrupted: the {len(outcome.result.t)} cycles run are written whole in {written.path}",
              file=sys.stderr)
        return interrupted_code()
    if log.stop_reason == "late":
        raise RobotInterfaceError(
            f"the loop fell behind the robots at t = {float(outcome.result.t[-1]):.3f} s: a robot state came more than "
            f"late_after = {log.late_after * PERIOD:g} s of robot time after the one before, so the motions were "
            f"ended; the {len(outcome.result.t)} cycles before are written whole in {written.path}. Give each cycle "
            "less work (fewer robots per process, the gradient law: Adaptation(identification=False)), a longer "
            "control_period, or a larger late_after in the scenario", key="late_after", value=log.late_after * PERIOD)
    return EXIT_OK


def _log_writer(log: FrankaLog) -> Writer:
    def write(folder: Any) -> None:
        log.save(folder / LOG_FILE)

    return write


def franka_lines(summary: dict[str, Any], containment: dict[str, dict[str, Any]], result: Any) -> list[str]:
    """What the robots did: the loop's rate and skipped cycles, the leaders' RMS error after
    `LEADER_ERROR_FROM`, and each follower's hull distance at the start and at the end."""
    loop = summary["franka"]
    lines = [f"  robots: {loop['cycles']} cycles over {loop['robot_time_s']:.3f} s of robot time, "
             f"{loop['cycles_per_wall_second']:.0f} per wall second, robot states without a command "
             f"{', '.join(f'{n} {name}' for name, n in loop['skipped_states_per_robot'].items())}, stop: "
             f"{loop['stop_reason']}"]
    after = result.t >= min(LEADER_ERROR_FROM, float(result.t[-1]))
    for log in result.leaders:
        rms = float(np.sqrt(np.mean(np.sum(log.e[after] ** 2, axis=1))))
        lines.append(f"  leader {log.name}: RMS error {rms * 1e3:.2f} mm from t = {result.t[after][0]:.1f} s")
    for name, c in containment.items():
        distance = c["hull_distance"]
        lines.append(f"  follower {name}: {distance[0] * 1e3:.2f} mm from the leaders' hull at the start, "
                     f"{distance[-1] * 1e3:.2f} mm at the end")
    return lines
