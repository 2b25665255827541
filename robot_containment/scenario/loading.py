"""Scenario files (TOML): robots, gains, sub-tasks, desired paths, weights, timing.

One format for every scenario; `scenarios/*.toml` ship `paper-sim` and `paper-experiment`.
Every error names the file, the key and the fix. See `scenarios/paper-sim.toml` for the format.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from ..control.controller import Controller, SingularityPolicy
from ..errors import RobotContainmentError, ScenarioError
from ..control.nonlinearity import Atan
from ..control.references import Circle, Constant, Harmonic, MinimumJerk, Reference
from ..team.weights import BlendedWeights, ConstantWeights, Weights
from ..model.loading import shipped_urdf_dir
from ..model.robot import Robot
from ..control.subtasks import (
    JointCombinationCost,
    JointLimitBarrierCost,
    JointLimitCost,
    ManipulabilityCost,
    NoSubTask,
    SubTask,
    SubTaskSum,
)
from ..team.graph import Follower, Leader, Team

TOP_KEYS = {"name", "description", "duration", "dt", "integrator", "control_period", "leader_acceleration",
            "defaults", "leaders", "follower", "viewer"}
CONTROL_KEYS = {"torque_limit", "phi", "lam", "sigma", "nonlinearity", "subtask", "singularity"}
ROBOT_KEYS = CONTROL_KEYS | {"name", "urdf", "example_robot_data", "task_frame", "task_axes", "base_placement",
                             "locked_joints", "package_dirs", "q0", "qd0", "reference", "weights"}
ANGLE = re.compile(r"^\s*([+-]?)\s*(\d+(?:\.\d*)?)?\s*\*?\s*pi\s*(?:/\s*(\d+(?:\.\d*)?))?\s*$")


def shipped_scenarios() -> dict[str, Path]:
    """Names and paths of the scenario files shipped with the package."""
    folder = Path(str(files("robot_containment.scenario") / "files"))
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


class _Context:
    """Where we are in the file, for error messages."""

    def __init__(self, path: Path):
        self.path = path

    def error(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.path}: {key}: {message}")

    def table(self, value, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table (e.g. {key} = {{ type = \"...\" }}), got {value!r}")
        return value

    def check_keys(self, table: dict, allowed: set[str], key: str) -> None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise self.error(f"{key}.{unknown[0]}" if key else unknown[0], f"unknown key; allowed keys are {sorted(allowed)}")

    def number(self, value, key: str, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(key, f"expected a number, got {value!r}")
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value}")
        return float(value)

    def angle(self, value, key: str) -> float:
        if isinstance(value, str):
            m = ANGLE.match(value)
            if m:
                sign = -1.0 if m.group(1) == "-" else 1.0
                factor = float(m.group(2)) if m.group(2) else 1.0
                divisor = float(m.group(3)) if m.group(3) else 1.0
                return sign * factor * math.pi / divisor
            try:
                return float(value)
            except ValueError:
                raise self.error(key, f"'{value}' is not an angle; write a number or a form like 'pi/7', '-2pi/5'") from None
        return self.number(value, key)

    def vector(self, value, key: str, size: int | None = None, angles: bool = False) -> np.ndarray:
        if not isinstance(value, list):
            raise self.error(key, f"expected a list of numbers, got {value!r}")
        if size is not None and len(value) != size:
            raise self.error(key, f"expected {size} entries, got {len(value)}")
        convert = self.angle if angles else self.number
        return np.array([convert(v, f"{key}[{i}]") for i, v in enumerate(value)])

    def gain(self, value, key: str):
        return self.number(value, key, positive=True) if not isinstance(value, list) else self.vector(value, key)


@dataclass
class Scenario:
    """A parsed, validated scenario; `build_team()` makes the robots and controllers."""

    name: str
    path: Path
    description: str
    duration: float  # [s]
    dt: float  # [s]
    integrator: str
    control_period: float | None  # [s]
    leader_acceleration: str
    leaders: list[dict]
    follower: dict | None
    viewer: dict = field(default_factory=dict)

    def build_team(self) -> Team:
        ctx = _Context(self.path)
        leaders = [_build_member(ctx, spec, f"leaders[{i}]", Leader) for i, spec in enumerate(self.leaders)]
        follower = _build_member(ctx, self.follower, "follower", Follower) if self.follower else None
        try:
            return Team(leaders, follower, leader_acceleration=self.leader_acceleration)
        except RobotContainmentError as exc:
            raise ctx.error("leaders/follower", str(exc)) from exc


def load_scenario(source: str | Path) -> Scenario:
    """Read a scenario: a shipped name ('paper-sim') or a path to a TOML file."""
    shipped = shipped_scenarios()
    path = shipped.get(str(source), Path(source))
    if not path.is_file():
        raise ScenarioError(f"scenario '{source}' is neither a shipped scenario {sorted(shipped)} nor a file")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from exc
    return parse_scenario(data, path)


def parse_scenario(data: dict[str, Any], path: Path) -> Scenario:
    """Validate the top level and merge `defaults` into every robot table."""
    ctx = _Context(path)
    ctx.check_keys(data, TOP_KEYS, "")
    for key in ("duration", "leaders"):
        if key not in data:
            raise ctx.error(key, "missing; every scenario needs 'duration' [s] and at least one [[leaders]] table")
    defaults = ctx.table(data.get("defaults", {}), "defaults")
    ctx.check_keys(defaults, CONTROL_KEYS, "defaults")
    leaders = data["leaders"]
    if not isinstance(leaders, list) or not leaders:
        raise ctx.error("leaders", "expected one or more [[leaders]] tables")
    merged = []
    for i, spec in enumerate(leaders):
        spec = ctx.table(spec, f"leaders[{i}]")
        ctx.check_keys(spec, ROBOT_KEYS - {"weights"}, f"leaders[{i}]")
        if "reference" not in spec:
            raise ctx.error(f"leaders[{i}].reference", "missing; give the leader's desired path, e.g. { type = \"circle\", ... }")
        merged.append({**defaults, **spec})
    follower = None
    if "follower" in data:
        spec = ctx.table(data["follower"], "follower")
        ctx.check_keys(spec, ROBOT_KEYS - {"reference"}, "follower")
        if "weights" not in spec:
            raise ctx.error("follower.weights", f"missing; give {len(leaders)} weights (nonnegative, summing to 1)")
        follower = {**defaults, **spec}
    integrator = data.get("integrator", "rk4")
    if integrator not in ("rk4", "euler"):
        raise ctx.error("integrator", f"'{integrator}' is unknown; use 'rk4' or 'euler'")
    acceleration = data.get("leader_acceleration", "model")
    if acceleration not in ("model", "omit"):
        raise ctx.error("leader_acceleration", f"'{acceleration}' is unknown; use 'model' or 'omit'")
    period = data.get("control_period")
    return Scenario(
        name=str(data.get("name", path.stem)),
        path=path,
        description=str(data.get("description", "")),
        duration=ctx.number(data["duration"], "duration", positive=True),
        dt=ctx.number(data.get("dt", 1e-3), "dt", positive=True),
        integrator=integrator,
        control_period=None if period is None else ctx.number(period, "control_period", positive=True),
        leader_acceleration=acceleration,
        leaders=merged,
        follower=follower,
        viewer=ctx.table(data.get("viewer", {}), "viewer"),
    )


def _resolve_urdf(ctx: _Context, value, key: str) -> Path:
    if not isinstance(value, str):
        raise ctx.error(key, f"expected a path string, got {value!r}")
    for candidate in (Path(value), ctx.path.parent / value, shipped_urdf_dir() / value):
        if candidate.is_file():
            return candidate
    raise ctx.error(key, f"URDF '{value}' not found (looked in the working folder, next to the scenario and in the shipped urdf/); fix the path")


def _build_robot(ctx: _Context, spec: dict, key: str) -> Robot:
    for required in ("name", "task_frame", "task_axes", "q0"):
        if required not in spec:
            raise ctx.error(f"{key}.{required}", "missing")
    sources = [k for k in ("urdf", "example_robot_data") if k in spec]
    if len(sources) != 1:
        raise ctx.error(key, "give exactly one of 'urdf' (a file) or 'example_robot_data' (a robot name)")
    placement = None
    if "base_placement" in spec:
        table = ctx.table(spec["base_placement"], f"{key}.base_placement")
        ctx.check_keys(table, {"xyz", "rpy"}, f"{key}.base_placement")
        placement = {
            "xyz": ctx.vector(table.get("xyz", [0.0, 0.0, 0.0]), f"{key}.base_placement.xyz", 3),
            "rpy": ctx.vector(table.get("rpy", [0.0, 0.0, 0.0]), f"{key}.base_placement.rpy", 3, angles=True),
        }
    options = dict(
        base_placement=placement,
        locked_joints=spec.get("locked_joints", ()),
        name=spec["name"],
    )
    try:
        if "urdf" in spec:
            path = _resolve_urdf(ctx, spec["urdf"], f"{key}.urdf")
            return Robot.from_urdf(path, spec["task_frame"], spec["task_axes"], package_dirs=spec.get("package_dirs", ()), **options)
        return Robot.from_example_robot_data(spec["example_robot_data"], spec["task_frame"], spec["task_axes"], **options)
    except ScenarioError:
        raise
    except RobotContainmentError as exc:
        raise ctx.error(key, str(exc)) from exc


def _subtask(ctx: _Context, value, key: str, robot: Robot) -> SubTask:
    if isinstance(value, list):
        tasks = [_subtask(ctx, v, f"{key}[{i}]", robot) for i, v in enumerate(value)]
        weights = [ctx.number(ctx.table(v, f"{key}[{i}]").get("weight", 1.0), f"{key}[{i}].weight") for i, v in enumerate(value)]
        return SubTaskSum(tasks, weights)
    table = ctx.table(value, key)
    kind = table.get("type")
    options = {k: v for k, v in table.items() if k not in ("type", "weight")}
    gain = ctx.number(options.pop("gain", 1.0), f"{key}.gain")
    builders = {
        "none": lambda: NoSubTask(robot.dof),
        "joint_combination": lambda: JointCombinationCost(
            robot.dof, scale=ctx.number(options.pop("scale", 0.005), f"{key}.scale"),
            coefficients=ctx.vector(options.pop("coefficients", [1, -2, 1]), f"{key}.coefficients"), gain=gain),
        "joint_limits": lambda: JointLimitCost.from_robot(robot, gain),
        "joint_limit_barrier": lambda: JointLimitBarrierCost.from_robot(
            robot, gain, ctx.number(options.pop("margin", 0.02), f"{key}.margin")),
        "manipulability": lambda: ManipulabilityCost(robot, gain),
    }
    if kind not in builders:
        raise ctx.error(f"{key}.type", f"'{kind}' is unknown; use one of {sorted(builders)}")
    task = builders[kind]()
    if options:
        raise ctx.error(f"{key}.{sorted(options)[0]}", f"unknown option for sub-task '{kind}'")
    return task


def _reference(ctx: _Context, value, key: str) -> Reference:
    table = dict(ctx.table(value, key))
    kind = table.pop("type", None)
    allowed = {
        "constant": {"point"},
        "ellipse": {"center", "semi_axes", "rate"},
        "harmonic": {"offset", "amplitude", "rate", "phase"},
        "circle": {"center", "radius", "rate", "phase"},
        "minimum_jerk": {"waypoints", "times"},
    }
    if kind not in allowed:
        raise ctx.error(f"{key}.type", f"'{kind}' is unknown; use one of {sorted(allowed)}")
    ctx.check_keys(table, allowed[kind], key)
    need = {"constant": {"point"}, "ellipse": {"center", "semi_axes"}, "harmonic": {"offset", "amplitude"},
            "circle": {"center", "radius"}, "minimum_jerk": {"waypoints", "times"}}[kind]
    missing = sorted(need - set(table))
    if missing:
        raise ctx.error(f"{key}.{missing[0]}", f"missing for a '{kind}' reference")
    vec = lambda k, **kw: ctx.vector(table[k], f"{key}.{k}", **kw)  # noqa: E731
    rate = ctx.number(table.get("rate", 1.0), f"{key}.rate")
    if kind == "constant":
        return Constant(vec("point"))
    if kind == "ellipse":
        return Harmonic.ellipse(vec("center"), vec("semi_axes"), rate)
    if kind == "harmonic":
        phase = table.get("phase", 0.0)
        phase = vec("phase", angles=True) if isinstance(phase, list) else ctx.angle(phase, f"{key}.phase")
        return Harmonic(vec("offset"), vec("amplitude"), rate, phase)
    if kind == "circle":
        return Circle(vec("center", size=2), ctx.number(table["radius"], f"{key}.radius", positive=True), rate,
                      ctx.angle(table.get("phase", 0.0), f"{key}.phase"))
    points = [ctx.vector(p, f"{key}.waypoints[{i}]") for i, p in enumerate(table["waypoints"])]
    return MinimumJerk(points, vec("times"))


def _weights(ctx: _Context, value, key: str) -> Weights:
    if isinstance(value, list):
        return ConstantWeights(ctx.vector(value, key))
    table = dict(ctx.table(value, key))
    kind = table.pop("type", None)
    if kind != "blend":
        raise ctx.error(f"{key}.type", f"'{kind}' is unknown; give a list of weights or {{ type = \"blend\", start, end, t0, t1 }}")
    ctx.check_keys(table, {"start", "end", "t0", "t1"}, key)
    return BlendedWeights(ctx.vector(table["start"], f"{key}.start"), ctx.vector(table["end"], f"{key}.end"),
                          ctx.number(table["t0"], f"{key}.t0"), ctx.number(table["t1"], f"{key}.t1"))


def _build_member(ctx: _Context, spec: dict, key: str, cls):
    robot = _build_robot(ctx, spec, key)
    try:
        nonlinearity = Atan(1.0)
        if "nonlinearity" in spec:
            table = dict(ctx.table(spec["nonlinearity"], f"{key}.nonlinearity"))
            if table.pop("type", "atan") != "atan":
                raise ctx.error(f"{key}.nonlinearity.type", "only 'atan' can be given in a file; use CustomNonlinearity from Python")
            ctx.check_keys(table, {"b"}, f"{key}.nonlinearity")
            nonlinearity = Atan(ctx.number(table.get("b", 1.0), f"{key}.nonlinearity.b"))
        singularity = None
        if "singularity" in spec:
            table = ctx.table(spec["singularity"], f"{key}.singularity")
            ctx.check_keys(table, {"threshold", "max_damping"}, f"{key}.singularity")
            singularity = SingularityPolicy(**{k: ctx.number(v, f"{key}.singularity.{k}") for k, v in table.items()})
        limit = spec.get("torque_limit")
        controller = Controller(
            robot,
            phi=ctx.gain(spec.get("phi", 1.0), f"{key}.phi"),
            lam=ctx.gain(spec.get("lam", 1.0), f"{key}.lam"),
            sigma=ctx.gain(spec.get("sigma", 1.0), f"{key}.sigma"),
            torque_limit=None if limit is None else ctx.gain(limit, f"{key}.torque_limit"),
            nonlinearity=nonlinearity,
            subtask=_subtask(ctx, spec["subtask"], f"{key}.subtask", robot) if "subtask" in spec else None,
            singularity=singularity,
        )
        q0 = ctx.vector(spec["q0"], f"{key}.q0", robot.model.nq, angles=True)
        qd0 = ctx.vector(spec["qd0"], f"{key}.qd0", robot.dof) if "qd0" in spec else None
        if cls is Leader:
            return Leader(spec["name"], controller, q0, qd0, reference=_reference(ctx, spec["reference"], f"{key}.reference"))
        return Follower(spec["name"], controller, q0, qd0, weights=_weights(ctx, spec["weights"], f"{key}.weights"))
    except ScenarioError:
        raise
    except RobotContainmentError as exc:
        raise ctx.error(key, str(exc)) from exc
