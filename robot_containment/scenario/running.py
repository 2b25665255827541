"""Run a scenario end to end: build its team, simulate, summarise (no files, no viewer).

Example::

    scenario = load_scenario("paper-sim")
    outcome = run_scenario(scenario, duration=2.0)
    outcome.summary["storage_function"], outcome.result.t

The command (`cli.py`) and the studies (`study/`) both call `run_scenario`; writing files and
showing a viewer are theirs.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..analysis.summary import summarize_with_containment
from ..errors import AccuracyError
from ..sim.loop import Result, simulate
from ..team.graph import Team
from .loading import Scenario


@dataclass
class RunOutcome:
    """What `run_scenario` returns.

    Attributes:
        result: The logged signals (`Result`).
        summary: The `summary.json` content.
        team: The team that ran (its controllers hold the final state).
        warnings: Every warning issued while building, running and summarising, in order.
        wall_time_s: Wall time of the simulation alone [s].
        containment: Per follower, `analysis.summary.containment` of the run: the summary's
            containment numbers and "hull_distance", the distance to the leaders' hull at every
            logged step [m].
    """

    result: Result
    summary: dict[str, Any]
    team: Team
    warnings: list[warnings.WarningMessage] = field(default_factory=list)
    wall_time_s: float = 0.0
    containment: dict[str, dict[str, Any]] = field(default_factory=dict)


def run_scenario(
    scenario: Scenario,
    *,
    duration: float | None = None,
    dt: float | None = None,
    integrator: str | None = None,
    control_period: float | None = None,
    log_every: int = 1,
    plant: str | None = None,
    strict: bool = False,
    progress: Callable[[int, int], None] | None = None,
    on_step: Callable[[int, float, Result], None] | None = None,
    team: Team | None = None,
) -> RunOutcome:
    """Build the scenario's team (unless `team` is given), simulate it and summarise the run.

    Args:
        scenario: A loaded scenario (`load_scenario`, `parse_scenario`).
        duration: [s] Overrides the scenario's duration.
        dt: [s] Overrides the integration step.
        integrator: Overrides the integrator (`sim.kinds.integrator_options`: "rk4", "heun" or
            "euler" for a pinocchio plant, MuJoCo's "rk4", "euler", "implicit", "implicitfast").
        control_period: [s] Overrides the control period (sample-and-hold control).
        log_every: Log every N-th step (and the last).
        plant: Overrides the scenario's plant ("pinocchio" or "mujoco").
        strict: Raise `AccuracyError` when the storage-function balance flags the run as
            inaccurate (the outcome is attached to the error as `error.data["outcome"]`).
        progress: Called as progress(k, N) about every 1 % of the steps.
        on_step: Called as on_step(k, t_k, result) at every step (e.g. a live viewer).
        team: A team already built from this scenario (e.g. to show it in a viewer first); without
            one, the team is built without visual meshes (`Scenario.build_team(geometry=False)`).

    Returns:
        The `RunOutcome`.

    Raises:
        RobotContainmentError: Any of the package's errors (bad scenario content, divergence, ...).
        AccuracyError: With `strict`, an inaccurate run.
    """
    overrides: dict[str, Any] = {k: v for k, v in (("duration", duration), ("dt", dt), ("control_period", control_period))
                                 if v is not None}
    effective = dataclasses.replace(scenario, **overrides)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # built with the effective step and period: default gains and the sampled check use them; without
        # meshes (no viewer runs here)
        team = team if team is not None else effective.build_team(geometry=False)
        kind, method = plant or scenario.plant, integrator or scenario.integrator
        result = simulate(
            team,
            effective.duration,
            effective.dt,
            method,
            effective.control_period,
            log_every=log_every,
            sensor_noise=None if scenario.sensor_noise is None else scenario.sensor_noise.options(),
            control_delay=scenario.control_delay,
            plant=kind,
            plants=effective.build_plants(team, effective.dt, kind, method),
            progress=progress,
            on_step=on_step,
        )
        wall = result.wall_time_s  # measured by simulate around the integration loop
        summary, per_follower = summarize_with_containment(result, team, scenario.name, wall)
    outcome = RunOutcome(result, summary, team, list(caught), wall, per_follower)
    if strict and not summary["accuracy"]["ok"]:
        raise AccuracyError(f"{scenario.name}: " + next(f["message"] for f in summary["flags"] if f["kind"] == "accuracy"),
                            value=summary["accuracy"]["relative"], outcome=outcome)
    return outcome
