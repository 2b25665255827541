"""From a checked `ScenarioSpec` to a `Team` (robots, controllers, references, weights) and the
plants it runs on.

`schema.py` has checked every value that does not need a model. This module only constructs:
it finds the files (the URDF, package_dirs), loads the models and hands the specs' values to
the package's constructors, whose own rules check what needs the model (the lengths of per-joint
lists, q0 inside the joint limits, the frames). A refusal of the package (a model the loader
refuses, a gain the controller refuses, a start outside the limits) is re-raised as a
`ScenarioError` with the file and the scenario key in front: the key of the argument the error
names (e.g. `follower.locked_joints`, `follower.q0[1]`), else the model's source
(`follower.urdf`) or the robot's table.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..control.controller import Controller
from ..control.shaping import CommandShaper, LowPassFilter, ShapingChain, TorqueRateLimiter
from ..control.subtasks import SubTask, SubTaskSum
from ..errors import MeshNotFoundError, RobotContainmentError, ScenarioError, TaskFrameError
from ..model.loading import shipped_urdf_dir
from ..model.meshes import WITHOUT_MESHES
from ..model.robot import Robot
from ..sim.kinds import integrator_options, make_plant
from ..sim.perturbation import perturbed_model
from ..sim.plant import Plant
from ..team.graph import Follower, Leader, LeaderAcceleration, Member, Team, start_state
from .context import Context, argument, join, show
from .specs import FOLLOWER_KEYS, FRANKA, LEADER_KEYS, RobotSpec, ScenarioSpec
from .task_specs import build_weights

ROBOT_KEYS = LEADER_KEYS | FOLLOWER_KEYS
ARGUMENTS = {"phi_gain": "phi", "q_reference": "q0"}  # the constructors' arguments named otherwise in a file


Started = Mapping[str, tuple[Robot, np.ndarray, np.ndarray]]
"""{robot name: (its model, q [rad], qd [rad/s])} of robots that stand somewhere already (Frankas)."""


def build_team(spec: ScenarioSpec, path: Path, *, geometry: bool = True, started: Started | None = None) -> Team:
    """The `Team` of a checked scenario.

    Args:
        spec: The checked scenario (`parse_spec`).
        path: The file, for messages and relative URDF paths.
        geometry: Load the robots' visual meshes (where their `load_geometry` key does not say
            false); False loads none (a run without a viewer needs none, and a missing mesh does
            not matter then).
        started: The models and measured start states of the robots of a scenario on Frankas
            (`realtime.franka.scenario`), which needs them: its robots start where they stand.

    Returns:
        The team, leaders first.

    Raises:
        ScenarioError: A model, a controller or the team refuses a value; the message names the
            file and the key.
    """
    ctx = Context(path)
    if (spec.plant == FRANKA) != (started is not None):
        raise ctx.error("plant", f"plant = \"{FRANKA}\": the robots are built from the connected arms; run the scenario "
                                 "with robot-containment run (realtime.franka.team_run.run_scenario)" if started is None else
                        f"only the robots of a scenario with plant = \"{FRANKA}\" start from measured states")
    period = spec.control_period if spec.control_period is not None else spec.dt
    members = [_build_member(ctx, robot, path, period, geometry) if started is None else
               _member(ctx, robot, *started[robot.name], period) for robot in spec.robots]
    for robot_spec, member in zip(spec.robots, members):
        _plant(ctx, robot_spec, member.robot, spec.dt, "pinocchio", {})  # the plant table's per-joint rules, now
    try:
        return Team([m for m in members if isinstance(m, Leader)], [m for m in members if isinstance(m, Follower)],
                    leader_acceleration=cast(LeaderAcceleration, spec.leader_acceleration),
                    acceleration_cutoff=spec.acceleration_cutoff)
    except RobotContainmentError as exc:
        culprit = next((r for r in spec.robots if r.name == exc.robot), None)
        if culprit is None:
            raise ctx.located(exc, next((r.key for r in spec.robots if r.role == "follower"), "leaders")) from exc
        raise ctx.located(exc, robot_key(culprit, exc.key)) from exc


def robot_key(spec: RobotSpec, key: str | None) -> str:
    """The file key of a constructor's argument `key` ("sigma", "q0[1]", "phi_gain") for robot `spec`."""
    if not key:
        return spec.key
    head, rest = argument(key)
    head = ARGUMENTS.get(head, head)
    return spec.where(head) + rest if head in ROBOT_KEYS else spec.key


def is_file(path: Path) -> bool:
    """`path.is_file()`, False for names the system refuses (too long, embedded NUL)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def resolve_urdf(ctx: Context, value: str, key: str, path: Path) -> Path:
    """A URDF path: as given, next to the scenario, or in the shipped urdf/ folder."""
    for candidate in (Path(value), path.parent / value, shipped_urdf_dir() / value):
        if is_file(candidate):
            return candidate
    raise ctx.error(key, f"URDF {show(value)} not found (looked in the working folder, next to the scenario and in the "
                         "shipped urdf/); fix the path", value)


def _package_dirs(ctx: Context, spec: RobotSpec, path: Path) -> list[str]:
    """The robot's package_dirs as existing folders: as given, or next to the scenario."""
    folders = []
    for i, folder in enumerate(spec.package_dirs):
        for candidate in (Path(folder), path.parent / folder):
            try:
                if candidate.is_dir():
                    folders.append(str(candidate))
                    break
            except (OSError, ValueError):
                continue
        else:
            raise ctx.error(f"{spec.where('package_dirs')}[{i}]", f"folder {show(folder)} not found (looked in the "
                                                                  "working folder and next to the scenario); fix the "
                                                                  "path", folder)
    return folders


def _model_error_key(spec: RobotSpec, exc: RobotContainmentError) -> str:
    """The scenario key a model-loading error is about: the option it names, else the model's source."""
    given = {"joints": spec.joints is not None, "locked_joints": bool(spec.locked_joints),
             "package_dirs": bool(spec.package_dirs), "name": True}
    if exc.key in given and given[exc.key]:
        return spec.where(exc.key)
    locked = spec.locked_positions()
    if exc.key == "locked_configuration" and locked:
        joint = exc.joint if exc.joint in locked else exc.value if isinstance(exc.value, str) and exc.value in locked else None
        return join(spec.where("locked_configuration"), joint) if joint else spec.where("locked_configuration")
    if isinstance(exc, TaskFrameError):
        return spec.where("task_frame") if exc.value in spec.task_frame else spec.where("task_axes")
    return spec.where("urdf" if spec.urdf is not None else "example_robot_data")


def _build_robot(ctx: Context, spec: RobotSpec, path: Path, geometry: bool) -> Robot:
    options: dict[str, Any] = {
        "name": spec.name, "base_placement": None if spec.base_placement is None else spec.base_placement.build(),
        "joints": None if spec.joints is None else list(spec.joints), "locked_joints": list(spec.locked_joints),
        "locked_configuration": spec.locked_positions(), "package_dirs": _package_dirs(ctx, spec, path),
        "load_geometry": geometry and spec.load_geometry}
    frames = list(spec.task_frame)
    try:
        if spec.urdf is not None:
            return Robot.from_urdf(resolve_urdf(ctx, spec.urdf, spec.where("urdf"), path), frames, spec.task_axes,
                                   **options)
        return Robot.from_example_robot_data(cast(str, spec.example_robot_data), frames, spec.task_axes, **options)
    except ScenarioError:
        raise
    except MeshNotFoundError as exc:  # the way out in this file's words
        fix = (f"or, if you do not need the viewer, write load_geometry = false in {spec.key} (a run without --viz or "
               "--html loads no mesh)")
        raise ctx.error(_model_error_key(spec, exc), str(exc).replace(WITHOUT_MESHES, fix), exc.value) from exc
    except RobotContainmentError as exc:
        raise ctx.located(exc, _model_error_key(spec, exc)) from exc


def _build_member(ctx: Context, spec: RobotSpec, path: Path, period: float, geometry: bool) -> Member:
    robot = _build_robot(ctx, spec, path, geometry)
    return _member(ctx, spec, robot, spec.q0, spec.qd0, period)


def _member(ctx: Context, spec: RobotSpec, robot: Robot, q: Any, qd: Any, period: float) -> Member:
    """The leader or follower of `spec` on the model `robot`, starting at (q, qd)."""
    try:
        q0, qd0 = start_state(robot, q, qd)  # the member's rule, before the controller uses q0
        controller = _build_controller(ctx, spec, robot, period, q0)
        if spec.role == "leader":
            assert spec.reference is not None  # the schema requires it
            reference = ctx.under(spec.reference.key, spec.reference.build, robot.task_position(q0), robot.task_axes)
            return Leader(spec.name, controller, q0, qd0, reference=reference)
        assert spec.weights is not None  # the schema requires them
        return Follower(spec.name, controller, q0, qd0, neighbours=spec.neighbours, weights=build_weights(spec.weights))
    except ScenarioError:
        raise
    except RobotContainmentError as exc:
        raise ctx.located(exc, robot_key(spec, exc.key)) from exc


def _subtask(ctx: Context, spec: RobotSpec, robot: Robot, q0: np.ndarray) -> SubTask | None:
    """The robot's sub-task (a `SubTaskSum` of a list), each built under its own key."""
    if spec.subtask is None:
        return None
    if isinstance(spec.subtask, tuple):
        tasks = [ctx.under(t.key, t.build, robot, q0) for t in spec.subtask]
        return ctx.under(spec.where("subtask"), SubTaskSum, tasks, [t.weight for t in spec.subtask])
    return ctx.under(spec.subtask.key, spec.subtask.build, robot, q0)


def _build_controller(ctx: Context, spec: RobotSpec, robot: Robot, period: float, q0: np.ndarray) -> Controller:
    given: tuple[tuple[str, Any], ...] = (("phi_gain", spec.phi), ("lam", spec.lam), ("sigma", spec.sigma))
    gains = {keyword: value for keyword, value in given if value is not None}
    guard = spec.limit_guard if isinstance(spec.limit_guard, (bool, type(None))) else spec.limit_guard.build()
    controller = Controller(robot, **gains, torque_limit=spec.torque_limit,
                            nonlinearity=None if spec.nonlinearity is None else spec.nonlinearity.build(),
                            subtask=_subtask(ctx, spec, robot, q0),
                            singularity=None if spec.singularity is None else spec.singularity.build(),
                            limit_guard=guard, control_period=period, q_reference=q0,
                            adaptation=None if spec.adaptation is None else spec.adaptation.build())
    if spec.shaping is not None:
        controller.shaping = ctx.under(spec.where("shaping"), _shaper, spec, controller, rename={"max_rate": "rate_limit"})
    return controller


def _shaper(spec: RobotSpec, controller: Controller) -> CommandShaper:
    """The command shaper of a `shaping = { rate_limit, cutoff_hz }` table (rate limit first)."""
    assert spec.shaping is not None
    shapers: list[CommandShaper] = []
    if spec.shaping.rate_limit is not None:
        shapers.append(TorqueRateLimiter(controller.torque_limit, spec.shaping.rate_limit))
    if spec.shaping.cutoff_hz is not None:
        shapers.append(LowPassFilter(controller.torque_limit, spec.shaping.cutoff_hz))
    return shapers[0] if len(shapers) == 1 else ShapingChain(shapers)


def build_plants(spec: ScenarioSpec, path: Path, team: Team, dt: float, kind: str, integrator: str) -> dict[str, Plant]:
    """The plants of the robots with a `plant` table, by name, of kind `kind` at step dt [s]
    stepped by `integrator` (`integrator_options`): the robot's model perturbed by the table's
    scales and offsets (Remark 1), with its friction.
    The other robots run on the kind's plant of their own model (`simulate(plant=kind)`).
    (`build_team` builds the Pinocchio plants of these tables once, so that their per-joint
    values are checked with the team.)

    Raises:
        ScenarioError: A plant refuses a value (perturbations need the Pinocchio plant), naming
            the key.
    """
    ctx = Context(path)
    robots = {m.name: m.robot for m in team.members}
    stepping = ctx.checked(integrator_options, kind, integrator)
    plants = {r.name: _plant(ctx, r, robots[r.name], dt, kind, stepping) for r in spec.robots if r.name in robots}
    return {name: plant for name, plant in plants.items() if plant is not None}


def _plant(ctx: Context, spec: RobotSpec, robot: Robot, dt: float, kind: str,
           stepping: Mapping[str, str]) -> Plant | None:
    """The plant of kind `kind` of a robot with a `plant` table (with the options `stepping`), else None."""
    table = spec.plant
    if table is None:
        return None
    where = spec.where("plant")
    options: dict[str, Any] = {**table.friction(), **stepping}
    perturbations = table.perturbations()
    if perturbations:
        options["model"] = ctx.under(where, perturbed_model, robot.model, **perturbations)
    rename = {"model": next(iter(perturbations))} if perturbations else {}
    return ctx.under(where, make_plant, kind, robot, dt, rename=rename, **options)
