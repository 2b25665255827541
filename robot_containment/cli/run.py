"""`robot-containment run SCENARIO`: simulate a scenario and write its results folder, optionally live in a viewer
(a scenario on Frankas, `plant = "franka"`, runs on the robots instead: `franka_run.py`)."""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from pathlib import Path
from typing import Any

from ..errors import AccuracyError, AccuracyWarning, ConfigurationError, OutputError
from ..results import ResultsFolder, check_name_part, check_output_file, prepare_results_folder
from ..scenario.loading import Scenario, load_scenario
from ..scenario.running import RunOutcome, run_scenario
from ..scenario.specs import FRANKA
from ..sim.kinds import integrator_options
from ..sim.result import Result
from ..team.graph import Team
from . import franka_run
from .check import pose_lines
from .console import Progress, group_warnings, one_line, print_summary
from .exits import EXIT_OK, interrupted_code
from .memory import check_log_fits
from .outputs import is_recording, result_writers, write_folder

TIMING_FLAGS = {"duration": "--duration", "dt": "--dt", "control_period": "--control-period"}


def _member_keys(scenario: Scenario, team: Team) -> list[str]:
    """Where each member's name comes from in the scenario file (leaders[i].name, followers[j].name, ...)."""
    keys = {spec.name: spec.key for spec in getattr(scenario, "robots", [])}
    return [f"{keys.get(m.name, 'robot')}.name" for m in team.members]


def _viewer_options(scenario: Scenario) -> dict[str, Any]:
    """The scenario's `[viewer]` table: ContainmentViewer's keyword arguments (`load_scenario` checked it)."""
    return scenario.viewer.options()


def run(args: argparse.Namespace) -> int:
    """Run the scenario of parsed `run` arguments and write its results.

    Returns:
        EXIT_OK, or 128 + the signal when interrupted (the results folder as it was, or complete).

    Raises:
        RobotContainmentError: A bad input, output place or run (the caller prints it, exit 2).
    """
    scenario = load_scenario(args.scenario)
    if scenario.plant == FRANKA:
        duration = franka_run.check_flags(args, scenario)
        with prepare_results_folder(_out(args, scenario)) as folder:
            return franka_run.run(args, scenario, folder, duration)
    duration = args.duration if args.duration is not None else scenario.duration
    dt = args.dt if args.dt is not None else scenario.dt
    integrator = args.integrator or scenario.integrator
    _check_integrator(args, scenario, integrator)
    period = args.control_period if args.control_period is not None else scenario.control_period
    with prepare_results_folder(_out(args, scenario)) as folder:  # holds the writer lock of `out` until the command ends
        return _run_into(args, scenario, folder, duration, dt, integrator, period)


def _check_integrator(args: argparse.Namespace, scenario: Scenario, integrator: str) -> None:
    """The integrator against the plant kind (`integrator_options`), before anything is built: the
    file's pair is checked when it loads, so a refusal here comes from --integrator or --plant."""
    try:
        integrator_options(args.plant or scenario.plant, integrator)
    except ConfigurationError as exc:
        given = " ".join(f"{flag} {value}" for flag, value in (("--plant", args.plant), ("--integrator", args.integrator))
                         if value)
        also = "" if args.integrator else f" (the scenario's integrator {integrator!r}: give --integrator with it)"
        raise ConfigurationError(f"{one_line(exc)}; on the command line: {given}{also}", key=exc.key,
                                 value=exc.value) from None


def _out(args: argparse.Namespace, scenario: Scenario) -> str:
    """The results folder: --out, or runs/<scenario name>/."""
    if args.out is not None:
        return str(args.out)
    check_name_part(scenario.name, key=f"{scenario.path}: name", what="the scenario name",
                    example="'my-run'; or give --out DIR")
    return os.path.join("runs", scenario.name)


def _run_into(args: argparse.Namespace, scenario: Scenario, folder: ResultsFolder, duration: float, dt: float,
              integrator: str, period: float | None) -> int:
    """The run once its results folder is checked and locked."""
    html = check_output_file(args.html, flag="--html", is_ours=is_recording, inside=folder.path) if args.html else None
    viewer_options = _viewer_options(scenario) if (args.viz or args.html) else {}
    with warnings.catch_warnings(record=True) as building:
        warnings.simplefilter("always")
        team = scenario.build_team(geometry=bool(args.viz or args.html))  # only a viewer needs the meshes
    for key, member in zip(_member_keys(scenario, team), team.members):
        check_name_part(member.name, key=f"{scenario.path}: {key}", robot=member.name, what="the robot name")
    scenario.timing(args.duration, args.dt, args.control_period, names=TIMING_FLAGS)  # before the log's size
    check_log_fits(team, duration, dt, args.log_every)
    for line in folder.recovered:
        print(f"note: {line}", file=sys.stderr)
    for line in pose_lines(team):
        print(line, file=sys.stderr)
    followers, kind = len(team.followers), args.plant or scenario.plant
    print(f"{scenario.name}: {len(team.leaders)} leader{'s' * (len(team.leaders) != 1)}, "
          f"{followers or 'no'} follower{'s' * (followers != 1)}, "
          f"{duration:g} s at dt = {dt:g} s ({integrator}{f', control every {period:g} s' if period else ''}"
          f"{f', log every {args.log_every} steps' if args.log_every > 1 else ''}"
          f"{f', {kind} plant' if kind != 'pinocchio' else ''})")
    progress = Progress(label=scenario.name)
    viewer = _start_viewer(args, team, viewer_options, duration) if args.viz else None
    try:
        on_step = None
        if viewer is not None:
            from ..viz.team_viewer import make_display_callback

            on_step = make_display_callback(viewer, dt, args.viz_fps)
        metadata = {"scenario": scenario.name, "scenario_file": str(scenario.path),
                    "command": ["robot-containment", *(sys.argv[1:] if args.argv is None else args.argv)]}
        try:
            outcome = run_scenario(scenario, duration=duration, dt=dt, integrator=integrator, control_period=period,
                                   log_every=args.log_every, plant=args.plant, strict=args.strict, progress=progress,
                                   on_step=on_step, team=team)
        except KeyboardInterrupt:
            progress.finish()
            print(f"\ninterrupted: nothing was written; {folder.given} is as it was", file=sys.stderr)
            return interrupted_code()
        except ConfigurationError as exc:
            if exc.key != "control_period" or period is not None:
                raise
            raise ConfigurationError(f"{one_line(exc)}; on the command line: --control-period {dt:g} (or control_period "
                                     "in the scenario file)", key="--control-period", value=exc.value) from exc
        except AccuracyError as exc:  # --strict: the results do not replace those in --out
            progress.finish()
            kept_outcome = exc.data.get("outcome")
            if not isinstance(kept_outcome, RunOutcome):
                raise
            outcome = kept_outcome
            for line in group_warnings(list(building) + [w for w in outcome.warnings
                                                          if not issubclass(w.category, AccuracyWarning)]):
                print(line, file=sys.stderr)
            kept = folder.write_elsewhere(result_writers(outcome, plots=not args.no_plots, title=scenario.name),
                                          metadata, "--strict")
            raise AccuracyError(f"{one_line(exc)}; with --strict {folder.given} is left as it was and this run's "
                                f"results are in {kept.path}", value=exc.value, kept=str(kept.path)) from exc
        finally:
            progress.finish()
        for line in group_warnings(list(building) + list(outcome.warnings)):
            print(line, file=sys.stderr)
        writers = result_writers(outcome, plots=not args.no_plots, title=scenario.name)
        written = write_folder(folder, writers, metadata)
        if written is None:
            return interrupted_code()
        print_summary(outcome.summary, written.path)
        if written.kept_elsewhere:
            raise OutputError(f"could not write the results to {folder.given} ({written.reason}); they are complete "
                              f"in {written.path}", key="--out", value=folder.given, kept=str(written.path))
        try:
            if viewer is not None and args.viz_rate > 0:
                print(f"replaying in the viewer at {args.viz_rate:g}x real time: {viewer.url}")
                viewer.play(outcome.result, rate=args.viz_rate, fps=args.viz_fps)
            if html is not None:
                _write_html(args, team, viewer_options, duration, outcome.result, html)
        except KeyboardInterrupt:
            print(f"\ninterrupted; the run's results are complete in {written.path}", file=sys.stderr)
            return interrupted_code()
    finally:
        if viewer is not None:
            viewer.close()
    return EXIT_OK


def _start_viewer(args: argparse.Namespace, team: Team, viewer_options: dict[str, Any], duration: float) -> Any:
    """The live viewer, or None with a clear message when it cannot start (the run goes on)."""
    from ..errors import ViewerError
    from ..viz.team_viewer import ContainmentViewer

    try:
        viewer = ContainmentViewer(team, zmq_url=args.zmq_url, duration=duration, **viewer_options)
    except ViewerError as exc:
        print(f"viewer unavailable, running without it: {one_line(exc)}", file=sys.stderr)
        return None
    print(f"viewer: open {viewer.url} in a browser")
    viewer.display([m.q0 for m in team.members], 0.0)
    return viewer


def _write_html(args: argparse.Namespace, team: Team, viewer_options: dict[str, Any], duration: float,
                result: Result, html: Path) -> None:
    """Record the run as one HTML file (checked writable before the run).

    Raises:
        OutputError: The file could not be written after all.
    """
    from ..errors import ViewerError
    from ..viz.team_viewer import ContainmentViewer

    try:
        with ContainmentViewer(team, duration=duration, **viewer_options) as rec:
            size = rec.write_html(result, html, fps=args.html_fps)
        print(f"recorded the run as {args.html} ({size / 1e6:.1f} MB, {args.html_fps:g} frames/s)")
    except ViewerError as exc:
        print(f"cannot record {args.html}: {one_line(exc)}", file=sys.stderr)
    except OSError as exc:
        raise OutputError(f"--html {args.html}: cannot write it ({exc.strerror or exc}); the other results are "
                          f"complete; choose another path", key="--html", value=args.html) from exc
