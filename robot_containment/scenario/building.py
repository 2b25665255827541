"""From a checked scenario spec to a `Team`: robots, controllers, references, weights, plants.

Every error names the file and the key (`Context.error`); errors of the package raised while
building (a model that does not load, a gain the controller refuses) are re-raised with the
robot's key in front.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..control.controller import Controller, JointLimitGuard, SingularityPolicy, default_subtask
from ..control.nonlinearity import Atan
from ..control.references import Constant, Harmonic, MinimumJerk, Reference
from ..control.subtasks import (
    JointCombinationCost,
    JointLimitBarrierCost,
    JointLimitCost,
    ManipulabilityCost,
    NoSubTask,
    OrientationCost,
    SubTask,
    SubTaskSum,
)
from ..errors import RobotContainmentError, ScenarioError
from ..model.loading import shipped_urdf_dir
from ..model.robot import Robot
from ..sim.perturbation import perturbed_model
from ..sim.plant import PinocchioPlant
from ..team.graph import Follower, Leader, Team
from ..team.weights import BlendedWeights, ConstantWeights, Weights
from .schema import Context, RobotSpec, ScenarioSpec

AXES = {"x": 0, "y": 1, "z": 2}


def build_team(spec: ScenarioSpec, path: Path) -> Team:
    """The `Team` of a checked scenario."""
    ctx = Context(path)
    period = spec.control_period if spec.control_period is not None else spec.dt
    leaders, followers = [], []
    names = [r.name for r in spec.robots]
    for robot_spec in spec.robots:
        member = _build_member(ctx, robot_spec, path, period, names, len([r for r in spec.robots if r.role == "leader"]))
        (leaders if robot_spec.role == "leader" else followers).append(member)
    try:
        return Team(leaders, followers, leader_acceleration=spec.leader_acceleration)
    except RobotContainmentError as exc:
        key = "followers" if followers else "leaders"
        if exc.robot is not None:
            key = next((r.key for r in spec.robots if r.name == exc.robot), key)
        raise ctx.error(key, str(exc), exc.value) from exc


def resolve_urdf(ctx: Context, value: str, key: str, path: Path) -> Path:
    """A URDF path: as given, next to the scenario, or in the shipped urdf/ folder."""
    for candidate in (Path(value), path.parent / value, shipped_urdf_dir() / value):
        if candidate.is_file():
            return candidate
    raise ctx.error(key, f"URDF '{value}' not found (looked in the working folder, next to the scenario and in the "
                         "shipped urdf/); fix the path", value)


def _build_robot(ctx: Context, spec: RobotSpec, path: Path) -> Robot:
    raw, key = spec.raw, spec.key
    placement = None
    if "base_placement" in raw:
        table = raw["base_placement"]
        placement = {"xyz": table.get("xyz", [0.0, 0.0, 0.0]),
                     "rpy": [ctx.angle(v, f"{key}.base_placement.rpy[{i}]") for i, v in enumerate(table.get("rpy", [0, 0, 0]))]}
    locked_configuration = {j: ctx.angle(v, f"{key}.locked_configuration.{j}")
                            for j, v in raw.get("locked_configuration", {}).items()}
    options: dict[str, Any] = dict(name=raw["name"], base_placement=placement, joints=raw.get("joints"),
                                   locked_joints=raw.get("locked_joints", ()), locked_configuration=locked_configuration,
                                   package_dirs=raw.get("package_dirs", ()))
    try:
        if "urdf" in raw:
            return Robot.from_urdf(resolve_urdf(ctx, raw["urdf"], f"{key}.urdf", path), raw["task_frame"],
                                   raw["task_axes"], **options)
        return Robot.from_example_robot_data(raw["example_robot_data"], raw["task_frame"], raw["task_axes"], **options)
    except ScenarioError:
        raise
    except RobotContainmentError as exc:
        raise ctx.error(key, str(exc), exc.value) from exc


def _build_member(ctx: Context, spec: RobotSpec, path: Path, period: float, names: list[str], leaders: int) -> Any:
    raw, key = spec.raw, spec.key
    robot = _build_robot(ctx, spec, path)
    q0 = ctx.vector(raw["q0"], f"{key}.q0", robot.dof, angles=True)
    qd0 = ctx.vector(raw["qd0"], f"{key}.qd0", robot.dof) if "qd0" in raw else None
    try:
        controller = _build_controller(ctx, raw, key, robot, period, np.array(q0))
        plant = _build_plant(ctx, raw, key, robot)
        if spec.role == "leader":
            reference = _reference(ctx, raw["reference"], f"{key}.reference", robot, np.array(q0))
            return Leader(raw["name"], controller, np.array(q0), qd0 if qd0 is None else np.array(qd0), plant,
                          reference=reference)
        neighbours, weights = _neighbours(ctx, raw, key, names, leaders)
        return Follower(raw["name"], controller, np.array(q0), qd0 if qd0 is None else np.array(qd0), plant,
                        neighbours=neighbours, weights=weights)
    except ScenarioError:
        raise
    except RobotContainmentError as exc:
        raise ctx.error(key, str(exc), exc.value) from exc


def _build_controller(ctx: Context, raw: dict[str, Any], key: str, robot: Robot, period: float,
                      q0: np.ndarray) -> Controller:
    nonlinearity = Atan(1.0)
    if "nonlinearity" in raw:
        table = dict(ctx.table(raw["nonlinearity"], f"{key}.nonlinearity"))
        if table.pop("type", "atan") != "atan":
            raise ctx.error(f"{key}.nonlinearity.type", "only 'atan' can be given in a file; use CustomNonlinearity "
                                                        "from Python")
        ctx.check_keys(table, {"b"}, f"{key}.nonlinearity")
        b = ctx.number(table.get("b", 1.0), f"{key}.nonlinearity.b")
        if not 0.0 < b <= 1.0:
            raise ctx.error(f"{key}.nonlinearity.b", f"b = {b} is outside (0, 1] (Section IV)", b)
        nonlinearity = Atan(b)
    singularity = None
    if "singularity" in raw:
        table = ctx.table(raw["singularity"], f"{key}.singularity")
        ctx.check_keys(table, {"threshold", "max_damping"}, f"{key}.singularity")
        singularity = SingularityPolicy(**{k: ctx.number(v, f"{key}.singularity.{k}", non_negative=True)
                                           for k, v in table.items()})
    guard: Any = raw.get("limit_guard")
    if isinstance(guard, dict):
        guard = JointLimitGuard(**{k: float(v) for k, v in guard.items()})
    gains = {g: raw[g] for g in ("phi", "lam", "sigma") if g in raw}
    subtask = _subtask(ctx, raw["subtask"], f"{key}.subtask", robot, q0) if "subtask" in raw else None
    return Controller(robot, **gains, torque_limit=raw.get("torque_limit"), nonlinearity=nonlinearity,
                      subtask=subtask, singularity=singularity, limit_guard=guard, control_period=period,
                      q_reference=q0)


def _build_plant(ctx: Context, raw: dict[str, Any], key: str, robot: Robot) -> PinocchioPlant | None:
    if "plant" not in raw:
        return None
    table = raw["plant"]
    model = perturbed_model(robot.model, mass_scale=table.get("mass_scale"), inertia_scale=table.get("inertia_scale"),
                            length_scale=table.get("length_scale"),
                            joint_offset=_angles(ctx, table.get("joint_offset"), f"{key}.plant.joint_offset"))
    return PinocchioPlant(model, name=robot.name, viscous_friction=table.get("viscous_friction", 0.0),
                          coulomb_friction=table.get("coulomb_friction", 0.0))


def _angles(ctx: Context, value: Any, key: str) -> Any:
    if value is None:
        return None
    return ctx.scalar_or_vector(value, key, angles=True)


def _subtask(ctx: Context, value: Any, key: str, robot: Robot, q0: np.ndarray) -> SubTask:
    if isinstance(value, list):
        if not value:
            raise ctx.error(key, "expected one or more sub-task tables")
        tasks = [_subtask(ctx, v, f"{key}[{i}]", robot, q0) for i, v in enumerate(value)]
        weights = [ctx.number(ctx.table(v, f"{key}[{i}]").get("weight", 1.0), f"{key}[{i}].weight", non_negative=True)
                   for i, v in enumerate(value)]
        return SubTaskSum(tasks, weights)
    table = ctx.table(value, key)
    kind = table.get("type")
    options = {k: v for k, v in table.items() if k not in ("type", "weight")}
    gain = ctx.number(options.pop("gain", 1.0), f"{key}.gain", non_negative=True)

    def combination() -> SubTask:
        coefficients = ctx.vector(options.pop("coefficients", [1, -2, 1]), f"{key}.coefficients")
        if len(coefficients) > robot.dof:
            raise ctx.error(f"{key}.coefficients", f"{len(coefficients)} coefficients for {robot.dof} joints; give at "
                                                   f"most {robot.dof}", coefficients)
        return JointCombinationCost(robot.dof, scale=ctx.number(options.pop("scale", 0.005), f"{key}.scale",
                                                                non_negative=True),
                                    coefficients=coefficients, gain=gain)

    def barrier() -> SubTask:
        margin = ctx.number(options.pop("margin", 0.02), f"{key}.margin", positive=True)
        if margin >= 0.5:
            raise ctx.error(f"{key}.margin", f"margin = {margin} must be below 0.5 (a fraction of the range)", margin)
        return JointLimitBarrierCost.from_robot(robot, gain, margin)

    def orientation() -> SubTask:
        frame = ctx.string(options.pop("frame", robot.task_frames[0]), f"{key}.frame")
        if not robot.model.existFrame(frame):
            raise ctx.error(f"{key}.frame", f"frame '{frame}' does not exist in robot '{robot.name}'", frame)
        target = options.pop("target", "start")
        if target == "start":
            import pinocchio as pin

            data = robot.model.createData()
            pin.framesForwardKinematics(robot.model, data, q0)
            rotation = np.array(data.oMf[robot.model.getFrameId(frame)].rotation)
        else:
            import pinocchio as pin

            rotation = pin.rpy.rpyToMatrix(np.array(ctx.vector(target, f"{key}.target", 3, angles=True)))
        return OrientationCost(robot, frame, rotation, gain)

    builders = {
        "none": lambda: NoSubTask(robot.dof),
        "default": lambda: default_subtask(robot, q0),
        "joint_combination": combination,
        "joint_limits": lambda: JointLimitCost.from_robot(robot, gain),
        "joint_limit_barrier": barrier,
        "manipulability": lambda: ManipulabilityCost(robot, gain),
        "orientation": orientation,
    }
    if kind not in builders:
        raise ctx.error(f"{key}.type", f"{kind!r} is unknown; use one of {sorted(builders)}", kind)
    task = builders[kind]()
    if options:
        raise ctx.error(f"{key}.{sorted(options)[0]}", f"unknown option for sub-task '{kind}'", sorted(options)[0])
    return task


def _point(ctx: Context, value: Any, key: str, robot: Robot, q0: np.ndarray) -> np.ndarray:
    """A task point: a list of task_dim numbers, or "start" (the task point at q0)."""
    if value == "start":
        return robot.task_position(q0)
    return np.array(ctx.vector(value, key, robot.task_dim))


def _per_axis(ctx: Context, value: Any, key: str, size: int, angles: bool = False) -> np.ndarray:
    if isinstance(value, list):
        return np.array(ctx.vector(value, key, size, angles=angles))
    return np.full(size, ctx.angle(value, key) if angles else ctx.number(value, key))


def _reference(ctx: Context, value: Any, key: str, robot: Robot, q0: np.ndarray) -> Reference:
    table = dict(ctx.table(value, key))
    kind = table.pop("type", None)
    allowed = {
        "constant": {"point"},
        "ellipse": {"center", "semi_axes", "rate"},
        "harmonic": {"offset", "amplitude", "rate", "phase"},
        "circle": {"center", "radius", "rate", "phase", "plane"},
        "minimum_jerk": {"waypoints", "times"},
    }
    need = {"constant": {"point"}, "ellipse": {"center", "semi_axes"}, "harmonic": {"offset", "amplitude"},
            "circle": {"center", "radius"}, "minimum_jerk": {"waypoints", "times"}}
    if kind not in allowed:
        raise ctx.error(f"{key}.type", f"{kind!r} is unknown; use one of {sorted(allowed)}", kind)
    ctx.check_keys(table, allowed[kind], key)
    missing = sorted(need[kind] - set(table))
    if missing:
        raise ctx.error(f"{key}.{missing[0]}", f"missing for a '{kind}' reference")
    m = robot.task_dim
    rate = ctx.number(table.get("rate", 1.0), f"{key}.rate")
    if kind == "constant":
        return Constant(_point(ctx, table["point"], f"{key}.point", robot, q0))
    if kind == "ellipse":
        if m != 2:
            raise ctx.error(key, f"an ellipse (the paper's (17)) is a 2-D path; this robot's task has {m} axes "
                                 f"('{robot.task_axes}'): use a 'circle' with a plane or a 'harmonic'", m)
        center = _point(ctx, table["center"], f"{key}.center", robot, q0)
        semi = np.array(ctx.vector(table["semi_axes"], f"{key}.semi_axes", 2, non_negative=True))
        return Harmonic.ellipse(center, semi, rate)
    if kind == "harmonic":
        offset = _point(ctx, table["offset"], f"{key}.offset", robot, q0)
        return Harmonic(offset, _per_axis(ctx, table["amplitude"], f"{key}.amplitude", m),
                        _per_axis(ctx, table.get("rate", 1.0), f"{key}.rate", m),
                        _per_axis(ctx, table.get("phase", 0.0), f"{key}.phase", m, angles=True))
    if kind == "circle":
        center = _point(ctx, table["center"], f"{key}.center", robot, q0)
        radius = ctx.number(table["radius"], f"{key}.radius", positive=True)
        phase = ctx.angle(table.get("phase", 0.0), f"{key}.phase")
        plane = table.get("plane", robot.task_axes[:2])
        if (not isinstance(plane, str) or len(plane) != 2 or len(set(plane)) != 2
                or any(a not in robot.task_axes for a in plane)):
            raise ctx.error(f"{key}.plane", f"{plane!r} must be two of the task axes '{robot.task_axes}', e.g. "
                                            f"\"{robot.task_axes[:2]}\"", plane)
        if m < 2:
            raise ctx.error(key, "a circle needs a task of at least two axes", m)
        i, j = robot.task_axes.index(plane[0]), robot.task_axes.index(plane[1])
        amplitude, phases = np.zeros(m), np.zeros(m)
        amplitude[[i, j]] = radius
        phases[i], phases[j] = phase + math.pi / 2, phase
        return Harmonic(center, amplitude, rate, phases)
    waypoints = table["waypoints"]
    if not isinstance(waypoints, list) or len(waypoints) < 2:
        raise ctx.error(f"{key}.waypoints", "expected a list of at least two points", waypoints)
    points = [np.array(ctx.vector(p, f"{key}.waypoints[{i}]", m)) for i, p in enumerate(waypoints)]
    times = ctx.vector(table["times"], f"{key}.times", len(points))
    if any(b <= a for a, b in zip(times, times[1:])):
        raise ctx.error(f"{key}.times", f"{times} must increase strictly", times)
    return MinimumJerk(points, times)


def _weights(ctx: Context, value: Any, key: str, count: int) -> Weights:
    if isinstance(value, list):
        return ConstantWeights(ctx.vector(value, key, count, non_negative=True))
    table = dict(ctx.table(value, key))
    kind = table.pop("type", None)
    if kind != "blend":
        raise ctx.error(f"{key}.type", f"{kind!r} is unknown; give a list of weights or {{ type = \"blend\", start, "
                                       "end, t0, t1 }", kind)
    ctx.check_keys(table, {"start", "end", "t0", "t1"}, key)
    for required in ("start", "end", "t0", "t1"):
        if required not in table:
            raise ctx.error(f"{key}.{required}", "missing for blended weights")
    return BlendedWeights(ctx.vector(table["start"], f"{key}.start", count, non_negative=True),
                          ctx.vector(table["end"], f"{key}.end", count, non_negative=True),
                          ctx.number(table["t0"], f"{key}.t0"), ctx.number(table["t1"], f"{key}.t1"))


def _neighbours(ctx: Context, raw: dict[str, Any], key: str, names: list[str], leaders: int) -> tuple[Any, Weights]:
    value = raw.get("neighbours")
    if value is None:
        names_of = names[:leaders]
        return tuple(names_of), _weights(ctx, raw["weights"], f"{key}.weights", len(names_of))
    if isinstance(value, dict):
        if "weights" in raw:
            raise ctx.error(f"{key}.weights", "the weights are already in neighbours = { name = weight }; remove one")
        for name in value:
            if name not in names:
                raise ctx.error(f"{key}.neighbours.{name}", f"'{name}' is not a robot of this scenario {names}", name)
        return tuple(value), _weights(ctx, [value[n] for n in value], f"{key}.neighbours", len(value))
    if not isinstance(value, list) or not value or not all(isinstance(n, str) for n in value):
        raise ctx.error(f"{key}.neighbours", "expected { name = weight, ... } or a list of robot names with weights",
                        value)
    for name in value:
        if name not in names:
            raise ctx.error(f"{key}.neighbours", f"'{name}' is not a robot of this scenario {names}", name)
    if "weights" not in raw:
        raise ctx.error(f"{key}.weights", f"missing; give {len(value)} weights for the neighbours {value}")
    return tuple(value), _weights(ctx, raw["weights"], f"{key}.weights", len(value))
