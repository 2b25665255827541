"""The scenario format: every key, its type and its check, applied before anything is built.

A scenario is a TOML table (see `scenario/files/paper-sim.toml`):

    name, description, duration [s], dt [s], integrator ("rk4" | "heun" | "euler"),
    control_period [s], leader_acceleration ("model" | "omit"),
    sensor_noise = { q = <rad>, qd = <rad/s>, seed = <int> }, control_delay = <periods>,
    [defaults]        robot keys merged into every robot (controller and plant settings)
    [[leaders]]       robot keys + reference
    [[followers]]     robot keys + neighbours = { L1 = 0.3, F2 = 0.7 } (or a list and weights)
    [follower]        one follower with weights over the leaders in order (the paper's form)
    [viewer]          side_by_side [m]

Robot keys: name, urdf | example_robot_data, task_frame, task_axes, base_placement {xyz, rpy},
joints, locked_joints, locked_configuration {joint = value}, package_dirs, q0, qd0, torque_limit,
phi, lam, sigma, nonlinearity {type = "atan", b}, subtask, singularity {threshold, max_damping},
limit_guard (bool or {margin, max_margin, gain}), plant {mass_scale, inertia_scale,
length_scale, joint_offset, viscous_friction, coulomb_friction}.

Every error is a `ScenarioError` whose message starts with "<file>: <key>: " and says how to fix it.
Angles may be written as numbers or strings such as "pi/7", "-2pi/5", "3*pi/4".
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import ScenarioError

TOP_KEYS = {"name", "description", "duration", "dt", "integrator", "control_period", "leader_acceleration",
            "sensor_noise", "control_delay", "defaults", "leaders", "follower", "followers", "viewer"}
CONTROL_KEYS = {"torque_limit", "phi", "lam", "sigma", "nonlinearity", "subtask", "singularity", "limit_guard", "plant"}
MODEL_KEYS = {"name", "urdf", "example_robot_data", "task_frame", "task_axes", "base_placement", "joints",
              "locked_joints", "locked_configuration", "package_dirs", "q0", "qd0"}
LEADER_KEYS = MODEL_KEYS | CONTROL_KEYS | {"reference"}
FOLLOWER_KEYS = MODEL_KEYS | CONTROL_KEYS | {"neighbours", "weights"}
PLANT_KEYS = {"mass_scale", "inertia_scale", "length_scale", "joint_offset", "viscous_friction", "coulomb_friction"}
INTEGRATORS = ("rk4", "heun", "euler")
ACCELERATIONS = ("model", "omit")
ANGLE = re.compile(r"^\s*([+-]?)\s*(\d+(?:\.\d*)?)?\s*\*?\s*pi\s*(?:/\s*(\d+(?:\.\d*)?))?\s*$")
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class Context:
    """Where we are in the file, for error messages; the checks of every value type."""

    def __init__(self, path: Path | str) -> None:
        self.path = path

    def error(self, key: str, message: str, value: Any = None) -> ScenarioError:
        return ScenarioError(f"{self.path}: {key}: {message}", path=self.path, key=key, value=value)

    def table(self, value: Any, key: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table (e.g. {key} = {{ type = \"...\" }}), got {value!r}", value)
        return value

    def check_keys(self, table: dict[str, Any], allowed: set[str], key: str) -> None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            where = f"{key}.{unknown[0]}" if key else unknown[0]
            raise self.error(where, f"unknown key; allowed keys are {sorted(allowed)}", unknown[0])

    def number(self, value: Any, key: str, *, positive: bool = False, non_negative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(key, f"expected a finite number, got {value!r}", value)
        if positive and value <= 0:
            raise self.error(key, f"must be > 0, got {value}", value)
        if non_negative and value < 0:
            raise self.error(key, f"must be >= 0, got {value}", value)
        return float(value)

    def integer(self, value: Any, key: str, minimum: int = 0) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.error(key, f"expected a whole number >= {minimum}, got {value!r}", value)
        return int(value)

    def string(self, value: Any, key: str) -> str:
        if not isinstance(value, str):
            raise self.error(key, f"expected a string, got {value!r}", value)
        return value

    def choice(self, value: Any, key: str, choices: tuple[str, ...]) -> str:
        if value not in choices:
            raise self.error(key, f"{value!r} is unknown; use one of {list(choices)}", value)
        return str(value)

    def boolean(self, value: Any, key: str) -> bool:
        if not isinstance(value, bool):
            raise self.error(key, f"expected true or false, got {value!r}", value)
        return value

    def name(self, value: Any, key: str) -> str:
        if not isinstance(value, str) or not NAME.match(value) or value in (".", ".."):
            raise self.error(key, f"{value!r} is not a plain name; use letters, digits, '_', '.' or '-' (it names "
                                  "result files and arrays)", value)
        return value

    def angle(self, value: Any, key: str) -> float:
        if isinstance(value, str):
            m = ANGLE.match(value)
            if m:
                sign = -1.0 if m.group(1) == "-" else 1.0
                factor = float(m.group(2)) if m.group(2) else 1.0
                divisor = float(m.group(3)) if m.group(3) else 1.0
                if divisor == 0.0:
                    raise self.error(key, f"'{value}' divides by zero; write e.g. 'pi/4'", value)
                return sign * factor * math.pi / divisor
            try:
                number = float(value)
            except ValueError:
                raise self.error(key, f"'{value}' is not an angle; write a number or a form like 'pi/7', '-2pi/5'",
                                 value) from None
            if not math.isfinite(number):
                raise self.error(key, f"'{value}' is not a finite angle", value)
            return number
        return self.number(value, key)

    def vector(self, value: Any, key: str, size: int | None = None, *, angles: bool = False,
               positive: bool = False, non_negative: bool = False) -> list[float]:
        if not isinstance(value, list):
            raise self.error(key, f"expected a list of numbers, got {value!r}", value)
        if size is not None and len(value) != size:
            raise self.error(key, f"expected {size} entries, got {len(value)}", value)
        if not value:
            raise self.error(key, "expected a non-empty list of numbers", value)
        if angles:
            return [self.angle(v, f"{key}[{i}]") for i, v in enumerate(value)]
        return [self.number(v, f"{key}[{i}]", positive=positive, non_negative=non_negative) for i, v in enumerate(value)]

    def scalar_or_vector(self, value: Any, key: str, *, positive: bool = False, non_negative: bool = False,
                         angles: bool = False) -> float | list[float]:
        if isinstance(value, list):
            return self.vector(value, key, positive=positive, non_negative=non_negative, angles=angles)
        if angles:
            return self.angle(value, key)
        return self.number(value, key, positive=positive, non_negative=non_negative)

    def names(self, value: Any, key: str) -> list[str]:
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise self.error(key, f"expected a list of joint names (strings), got {value!r}", value)
        return list(value)


@dataclass
class RobotSpec:
    """A robot table of the scenario, checked and merged with `[defaults]`.

    Attributes:
        key: Where it is in the file ("leaders[0]", "followers[1]", "follower").
        role: "leader" or "follower".
        raw: The merged table (values checked by `check_robot`).
    """

    key: str
    role: str
    raw: dict[str, Any]

    @property
    def name(self) -> str:
        return str(self.raw["name"])


@dataclass
class ScenarioSpec:
    """The checked top level of a scenario."""

    name: str
    description: str
    duration: float
    dt: float
    integrator: str
    control_period: float | None
    leader_acceleration: str
    sensor_noise: dict[str, float] | None
    control_delay: int
    robots: list[RobotSpec]
    viewer: dict[str, Any] = field(default_factory=dict)


def check_robot(ctx: Context, spec: dict[str, Any], key: str, role: str) -> None:
    """Check the types of a merged robot table's keys (content that needs the model, such as
    the length of q0, is checked when the robot is built)."""
    for required in ("name", "task_frame", "task_axes", "q0"):
        if required not in spec:
            raise ctx.error(f"{key}.{required}", "missing; every robot needs name, urdf or example_robot_data, "
                                                 "task_frame, task_axes and q0")
    ctx.name(spec["name"], f"{key}.name")
    sources = [k for k in ("urdf", "example_robot_data") if k in spec]
    if len(sources) != 1:
        raise ctx.error(key, "give exactly one of 'urdf' (a file) or 'example_robot_data' (a robot name)")
    ctx.string(spec[sources[0]], f"{key}.{sources[0]}")
    frame = spec["task_frame"]
    if not (isinstance(frame, str) or (isinstance(frame, list) and frame and all(isinstance(f, str) for f in frame))):
        raise ctx.error(f"{key}.task_frame", f"expected a frame name or a list of them, got {frame!r}", frame)
    axes = spec["task_axes"]
    if not isinstance(axes, str) or not axes or any(a not in "xyz" for a in axes.lower()) or len(set(axes)) != len(axes):
        raise ctx.error(f"{key}.task_axes", f"{axes!r} is not a selection of world axes; write e.g. \"xz\", \"xy\" "
                                            "or \"xyz\"", axes)
    if "base_placement" in spec:
        table = ctx.table(spec["base_placement"], f"{key}.base_placement")
        ctx.check_keys(table, {"xyz", "rpy"}, f"{key}.base_placement")
        if "xyz" in table:
            ctx.vector(table["xyz"], f"{key}.base_placement.xyz", 3)
        if "rpy" in table:
            ctx.vector(table["rpy"], f"{key}.base_placement.rpy", 3, angles=True)
    for names in ("joints", "locked_joints"):
        if names in spec:
            ctx.names(spec[names], f"{key}.{names}")
    if "joints" in spec and "locked_joints" in spec:
        raise ctx.error(f"{key}.joints", "give either joints (to keep) or locked_joints (to lock), not both")
    if "locked_configuration" in spec:
        table = ctx.table(spec["locked_configuration"], f"{key}.locked_configuration")
        for joint, value in table.items():
            ctx.angle(value, f"{key}.locked_configuration.{joint}")
    if "package_dirs" in spec:
        dirs = spec["package_dirs"]
        if not isinstance(dirs, list) or not all(isinstance(d, str) for d in dirs):
            raise ctx.error(f"{key}.package_dirs", f"expected a list of folder paths (strings), got {dirs!r}", dirs)
    ctx.vector(spec["q0"], f"{key}.q0", angles=True)
    if "qd0" in spec:
        ctx.vector(spec["qd0"], f"{key}.qd0")
    for gain in ("phi", "lam", "sigma", "torque_limit"):
        if gain in spec:
            ctx.scalar_or_vector(spec[gain], f"{key}.{gain}", positive=True)
    if "limit_guard" in spec:
        guard = spec["limit_guard"]
        if not isinstance(guard, bool):
            table = ctx.table(guard, f"{key}.limit_guard")
            ctx.check_keys(table, {"margin", "max_margin", "gain"}, f"{key}.limit_guard")
            for k, v in table.items():
                ctx.number(v, f"{key}.limit_guard.{k}", positive=True)
    if "plant" in spec:
        table = ctx.table(spec["plant"], f"{key}.plant")
        ctx.check_keys(table, PLANT_KEYS, f"{key}.plant")
        for k, v in table.items():
            if k == "joint_offset":
                ctx.scalar_or_vector(v, f"{key}.plant.{k}", angles=True)
            elif k.endswith("_friction"):
                ctx.scalar_or_vector(v, f"{key}.plant.{k}", non_negative=True)
            else:
                ctx.scalar_or_vector(v, f"{key}.plant.{k}", positive=True)
    if role == "leader" and "reference" not in spec:
        raise ctx.error(f"{key}.reference", "missing; give the leader's desired path, e.g. "
                                            "{ type = \"circle\", center = \"start\", radius = 0.03 }")


def parse_spec(data: dict[str, Any], path: Path | str) -> ScenarioSpec:
    """Check the top level, merge `[defaults]` into every robot table and check the robots.

    Raises:
        ScenarioError: A key is unknown, missing or of the wrong type (the message names it).
    """
    ctx = Context(path)
    if not isinstance(data, dict):
        raise ctx.error("", "a scenario is a TOML table")
    ctx.check_keys(data, TOP_KEYS, "")
    for key in ("duration", "leaders"):
        if key not in data:
            raise ctx.error(key, "missing; every scenario needs 'duration' [s] and at least one [[leaders]] table")
    defaults = ctx.table(data.get("defaults", {}), "defaults")
    ctx.check_keys(defaults, CONTROL_KEYS, "defaults")
    leaders = data["leaders"]
    if not isinstance(leaders, list) or not leaders:
        raise ctx.error("leaders", "expected one or more [[leaders]] tables")
    robots: list[RobotSpec] = []
    for i, spec in enumerate(leaders):
        key = f"leaders[{i}]"
        table = ctx.table(spec, key)
        ctx.check_keys(table, LEADER_KEYS, key)
        robots.append(RobotSpec(key, "leader", {**defaults, **table}))
    if "follower" in data and "followers" in data:
        raise ctx.error("follower", "give either one [follower] (weights over the leaders) or [[followers]] tables")
    follower_tables: list[tuple[str, Any]] = []
    if "follower" in data:
        follower_tables.append(("follower", data["follower"]))
    if "followers" in data:
        if not isinstance(data["followers"], list) or not data["followers"]:
            raise ctx.error("followers", "expected one or more [[followers]] tables")
        follower_tables += [(f"followers[{i}]", f) for i, f in enumerate(data["followers"])]
    for key, spec in follower_tables:
        table = ctx.table(spec, key)
        ctx.check_keys(table, FOLLOWER_KEYS, key)
        if key == "follower" and "neighbours" not in table and "weights" not in table:
            raise ctx.error(f"{key}.weights", f"missing; give {len(leaders)} weights (non-negative, summing to 1)")
        if key != "follower" and "neighbours" not in table:
            raise ctx.error(f"{key}.neighbours", "missing; give the robots it follows with their weights, e.g. "
                                                 "neighbours = { L1 = 0.5, F2 = 0.5 }")
        robots.append(RobotSpec(key, "follower", {**defaults, **table}))
    for robot in robots:
        check_robot(ctx, robot.raw, robot.key, robot.role)
    names = [r.name for r in robots]
    for robot in robots:
        if names.count(robot.name) > 1:
            raise ctx.error(f"{robot.key}.name", f"'{robot.name}' is used by two robots; names must be unique",
                            robot.name)
    integrator = ctx.choice(data.get("integrator", "rk4"), "integrator", INTEGRATORS)
    acceleration = ctx.choice(data.get("leader_acceleration", "model"), "leader_acceleration", ACCELERATIONS)
    period = data.get("control_period")
    period = None if period is None else ctx.number(period, "control_period", positive=True)
    noise = None
    if "sensor_noise" in data:
        table = ctx.table(data["sensor_noise"], "sensor_noise")
        ctx.check_keys(table, {"q", "qd", "seed"}, "sensor_noise")
        noise = {"q": ctx.number(table.get("q", 0.0), "sensor_noise.q", non_negative=True),
                 "qd": ctx.number(table.get("qd", 0.0), "sensor_noise.qd", non_negative=True),
                 "seed": float(ctx.integer(table.get("seed", 0), "sensor_noise.seed"))}
    delay = ctx.integer(data.get("control_delay", 0), "control_delay")
    if (noise is not None or delay) and period is None:
        raise ctx.error("sensor_noise" if noise is not None else "control_delay",
                        "needs sample-and-hold control: set control_period [s] (e.g. the step dt)")
    viewer = ctx.table(data.get("viewer", {}), "viewer")
    ctx.check_keys(viewer, {"side_by_side"}, "viewer")
    if "side_by_side" in viewer:
        ctx.number(viewer["side_by_side"], "viewer.side_by_side", non_negative=True)
    name = data.get("name", Path(str(path)).stem)
    return ScenarioSpec(
        name=ctx.name(name, "name"),
        description=ctx.string(data.get("description", ""), "description"),
        duration=ctx.number(data["duration"], "duration", positive=True),
        dt=ctx.number(data.get("dt", 1e-3), "dt", positive=True),
        integrator=integrator,
        control_period=period,
        leader_acceleration=acceleration,
        sensor_noise=noise,
        control_delay=delay,
        robots=robots,
        viewer=viewer,
    )
