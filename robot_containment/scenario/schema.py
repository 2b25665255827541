"""The scenario format: a TOML table read into a checked `ScenarioSpec`, before anything is built.

A scenario is a TOML table (see `scenario/files/paper-sim.toml`; every key is listed, with its
type, default, units and meaning, by `scenario_keys()`):

    name, description, duration [s], dt [s], integrator ("rk4" | "heun" | "euler"; a mujoco plant:
    MuJoCo's "rk4" | "euler" | "implicit" | "implicitfast"),
    control_period [s], leader_acceleration ("model" | "omit" | "estimated"), acceleration_cutoff [Hz],
    sensor_noise = { q = <rad>, qd = <rad/s>, seed = <int> }, control_delay = <periods>,
    plant ("pinocchio" | "mujoco" | "franka": robots over libfranka, `franka_keys.py`, with late_after [s]),
    extends = "<scenario>" (see loading.py),
    [defaults]        robot keys merged into every robot (controller and plant settings, load_geometry)
    [[leaders]]       robot keys + reference
    [[followers]]     robot keys + neighbours = { L1 = 0.3, F2 = 0.7 } (or a list and weights)
    [follower]        one follower with weights over the leaders in order (the paper's form)
    [viewer]          side_by_side [m], focus, locked_bodies, camera {target, distance, direction, fill}

Robot keys: name, urdf | example_robot_data, task_frame, task_axes, base_placement {xyz, rpy},
joints, locked_joints, locked_configuration {joint = value}, package_dirs, load_geometry, q0, qd0,
torque_limit, phi, lam, sigma, nonlinearity {type = "atan", b}, subtask, singularity {threshold,
max_damping}, limit_guard (bool or {margin, max_margin, gain}), shaping {rate_limit [N m/s],
cutoff_hz [Hz]}, plant {mass_scale, inertia_scale, length_scale, joint_offset, viscous_friction,
coulomb_friction}, adaptation; on Frankas: address, realtime, flange, model_load, armature.

Every error is a `ScenarioError` whose message is one line "<file>: <key>: <what is wrong and the
fix>", the key a dotted path such as `followers[1].neighbours.F2` (a value inherited from
[defaults] is named `defaults.<key>`). The values are checked here with the package's rules (the
run's timing of `sim/options.py`, the graph's of `team/rules.py`, the constructors' own), so
that the problem reads as it does from Python; what needs the robots' models (lengths per joint,
joint limits, frames) is checked by the constructors when `building.py` builds them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import validate
from ..errors import ConfigurationError
from ..realtime.franka.command import PERIOD
from ..sim.kinds import integrator_options, plant_class
from ..sim.options import check_noise, check_sampled, run_timing
from ..sim.plant import SteppedPlant
from ..team import rules
from ..team.weights import WEIGHT_TOLERANCE
from ..viz import options as viewer_options
from . import franka_keys
from .context import Context, join, show
from .keys import KeyDoc, key_docs, key_names, read_keys
from .robots import read_robot
from .specs import (
    CONTROL_KEYS,
    DEFAULTS_KEYS,
    FOLLOWER_KEYS,
    LEADER_KEYS,
    MODEL_KEYS,
    AdaptationSpec,
    CameraSpec,
    GuardSpec,
    NoiseSpec,
    NonlinearitySpec,
    PlacementSpec,
    PlantSpec,
    RobotSpec,
    ScenarioSpec,
    ShapingSpec,
    SingularitySpec,
    ViewerSpec,
)
from .task_specs import REFERENCES, SUBTASKS, BlendSpec, WeightsSpec, build_weights

TABLE_KEYS = ("defaults", "leaders", "follower", "followers")  # the robot tables (the others are spec fields)
TOP_KEYS = set(key_names(ScenarioSpec)) | set(TABLE_KEYS)
TIMING_KEYS = ("duration", "dt", "control_period", "control_delay")  # checked together by `run_timing`
__all__ = ["CONTROL_KEYS", "FOLLOWER_KEYS", "LEADER_KEYS", "MODEL_KEYS", "ROBOT_TABLES", "TOP_KEYS", "parse_spec",
           "scenario_keys"]


# ------------------------------------------------------------------ the graph
def _weights(ctx: Context, value: Any, key: str, follower: str, over: tuple[str, ...]) -> WeightsSpec:
    """Weights over the neighbours `over`: a list (a_z >= 0, sum 1) or { type = "blend", start, end, t0, t1 }."""
    if isinstance(value, list):
        ctx.at(key, rules.check_weight_count, follower, len(value), over)
        return tuple(ctx.checked(validate.convex_weights, value, key, WEIGHT_TOLERANCE).tolist())
    table = ctx.table(value, key)
    if table.get("type") != "blend":
        raise ctx.error(f"{key}.type", f"{show(table.get('type'))} is unknown; give a list of weights or "
                                       "{ type = \"blend\", start, end, t0, t1 }", table.get("type"))
    ctx.check_keys(table, {"type", *key_names(BlendSpec)}, key)
    for needed in key_names(BlendSpec):
        if needed not in table:
            raise ctx.error(f"{key}.{needed}", "missing for blended weights")
    blend = BlendSpec(**read_keys(ctx, BlendSpec, table, key))
    for end in ("start", "end"):
        ctx.at(join(key, end), rules.check_weight_count, follower, len(getattr(blend, end)), over)
    ctx.under(key, blend.build)  # the blend's own rules (convex ends, t1 after t0, a step it can take)
    return blend


def read_edges(ctx: Context, robot: dict[str, Any], table: dict[str, Any], names: list[str],
               leaders: list[str]) -> tuple[tuple[str, ...] | None, WeightsSpec]:
    """A follower's neighbours and weights: known robots, not itself, no repeats (`team.rules`),
    convex weights, one per neighbour (None: the leaders in order, the [follower] form)."""
    key, follower = robot["key"], robot["name"]

    def where(name: str) -> str:
        return join("defaults", name) if name in robot["inherited"] else join(key, name)

    value = table.get("neighbours")
    if value is None:
        return None, _weights(ctx, table["weights"], where("weights"), follower, tuple(leaders))
    if isinstance(value, dict):
        if not value:
            raise ctx.error(where("neighbours"), "empty; give the robots it follows with their weights, e.g. "
                                                 "neighbours = { L1 = 0.5, L2 = 0.5 }")
        listed = tuple(value)
    elif isinstance(value, list) and value:
        for i, name in enumerate(value):
            if not isinstance(name, str):
                raise ctx.error(f"{where('neighbours')}[{i}]", f"expected a robot name (a string), got {show(name)}", name)
        listed = tuple(value)
    else:
        raise ctx.error(where("neighbours"), f"expected {{ name = weight, ... }} or a list of robot names with weights, "
                                             f"got {show(value)}", value)
    try:
        rules.check_neighbours(follower, listed, names, robots_are="this scenario")
    except ConfigurationError as exc:
        index = exc.data.get("index")
        at = where("neighbours") if index is None else (join(where("neighbours"), listed[index]) if isinstance(value, dict)
                                                        else f"{where('neighbours')}[{index}]")
        raise ctx.located(exc, at) from None
    if isinstance(value, dict):
        if "weights" in table:
            raise ctx.error(where("weights"), "the weights are already in neighbours = { name = weight }; remove one")
        for n in listed:
            ctx.number(value[n], join(where("neighbours"), n), non_negative=True)
        weights = ctx.checked(validate.convex_weights, [value[n] for n in listed], where("neighbours"), WEIGHT_TOLERANCE)
        return listed, tuple(weights.tolist())
    if "weights" not in table:
        raise ctx.error(where("weights"), f"missing; give {len(listed)} weights for the neighbours {list(listed)}")
    return listed, _weights(ctx, table["weights"], where("weights"), follower, listed)


def _check_graph(ctx: Context, robots: list[RobotSpec]) -> None:
    """The team's rules on the whole graph: one task dimension, every follower led (`team.rules`)."""
    followers = [r for r in robots if r.role == "follower"]
    if not followers:
        return
    try:
        rules.check_task_dimensions([(r.name, r.task_dim, r.task_axes) for r in robots])
    except ConfigurationError as exc:
        culprit = next(r for r in robots if r.name == exc.robot)
        raise ctx.located(exc, culprit.where("task_axes")) from None
    leaders = [r.name for r in robots if r.role == "leader"]
    neighbours = {f.name: f.neighbours if f.neighbours is not None else tuple(leaders) for f in followers}
    try:
        rules.check_reachability(leaders, neighbours, {f.name: build_weights(f.weights).sample(0.0)[0]
                                                       for f in followers if f.weights is not None})
    except ConfigurationError as exc:
        culprit = next(r for r in robots if r.name == exc.robot)
        raise ctx.located(exc, culprit.where("neighbours" if culprit.neighbours is not None else "weights")) from None


# ------------------------------------------------------------------ the top level
def _robot_tables(ctx: Context, data: dict[str, Any]) -> list[tuple[str, str, Any]]:
    """(key, role, table) of every robot table, leaders first."""
    leaders = data["leaders"]
    if not isinstance(leaders, list) or not leaders:
        raise ctx.error("leaders", f"expected one or more [[leaders]] tables, got {show(leaders)}", leaders)
    found = [(f"leaders[{i}]", "leader", t) for i, t in enumerate(leaders)]
    if "follower" in data and "followers" in data:
        raise ctx.error("follower", "give either one [follower] (weights over the leaders) or [[followers]] tables")
    if isinstance(data.get("follower"), list):
        raise ctx.error("follower", "[[follower]] is an array of tables; write [follower] for the paper's one follower "
                                    "(weights over the leaders) or [[followers]] for several (with neighbours)")
    if "follower" in data:
        found.append(("follower", "follower", data["follower"]))
    if "followers" in data:
        if not isinstance(data["followers"], list) or not data["followers"]:
            raise ctx.error("followers", f"expected one or more [[followers]] tables, got {show(data['followers'])}",
                            data["followers"])
        found += [(f"followers[{i}]", "follower", t) for i, t in enumerate(data["followers"])]
    return found


def _robots(ctx: Context, data: dict[str, Any]) -> list[RobotSpec]:
    """The robot tables merged with [defaults], checked, leaders first (Frankas: `franka_keys`)."""
    defaults = ctx.table(data.get("defaults", {}), "defaults")
    ctx.check_keys(defaults, DEFAULTS_KEYS, "defaults")
    tables = []
    for key, role, spec in _robot_tables(ctx, data):
        table = ctx.table(spec, key)
        ctx.check_keys(table, LEADER_KEYS if role == "leader" else FOLLOWER_KEYS, key)
        if key == "follower" and "neighbours" not in table and "weights" not in table:
            raise ctx.error(f"{key}.weights", f"missing; give {len(data['leaders'])} weights (non-negative, summing to 1)")
        if key.startswith("followers") and "neighbours" not in table:
            raise ctx.error(f"{key}.neighbours", "missing; give the robots it follows with their weights, e.g. "
                                                 "neighbours = { L1 = 0.5, F2 = 0.5 }")
        tables.append((key, role, {**defaults, **table}, frozenset(set(defaults) - set(table))))
    franka = franka_keys.is_franka(data)
    values = [read_robot(ctx, table, key, role, inherited, franka) for key, role, table, inherited in tables]
    names = [v["name"] for v in values]
    repeated = rules.repeated_name(names)
    if repeated is not None:
        first, second = values[repeated[0]], values[repeated[1]]
        raise ctx.error(f"{second['key']}.name", f"'{second['name']}' is already the name of {first['key']}; names must "
                                                 "be unique (they name result files and arrays)", second["name"])
    leaders = [v["name"] for v in values if v["role"] == "leader"]
    for robot, (_, role, table, _) in zip(values, tables):
        if role == "follower":
            robot["neighbours"], robot["weights"] = read_edges(ctx, robot, table, names, leaders)
    robots = [RobotSpec(**v) for v in values]
    _check_graph(ctx, robots)
    if franka:
        franka_keys.check_addresses(ctx, robots)
    return robots


def _viewer(ctx: Context, value: Any) -> ViewerSpec:
    table = ctx.table(value, "viewer")
    ctx.check_keys(table, key_names(ViewerSpec), "viewer")
    options: dict[str, Any] = {k: ctx.checked(viewer_options.CHECKS[k], v, f"viewer.{k}") for k, v in table.items()
                               if k != "camera"}
    if "camera" in table:
        camera = ctx.checked(viewer_options.camera_settings, table["camera"], "viewer.camera")
        options["camera"] = CameraSpec(
            target=None if camera.target is None else tuple(camera.target.tolist()), distance=camera.distance,
            direction=camera.direction, fill=camera.fill)
    return ViewerSpec(**options)


def parse_spec(data: dict[str, Any], path: Path | str) -> ScenarioSpec:
    """Check the top level, merge `[defaults]` into every robot table and check the robots.

    Args:
        data: The scenario's TOML table (after `extends` is resolved).
        path: The file, for messages.

    Returns:
        The checked `ScenarioSpec`.

    Raises:
        ScenarioError: A key is unknown, missing or of the wrong type (the message names it).
    """
    ctx = Context(path)
    if not isinstance(data, dict):
        raise ctx.error("", "a scenario is a TOML table")
    ctx.check_keys(data, TOP_KEYS, "")
    values = read_keys(ctx, ScenarioSpec, data, "", skip=TIMING_KEYS + ("sensor_noise", "viewer"))
    if "name" not in data:
        stem = Path(str(path)).stem
        try:
            values["name"] = validate.name(stem, "name")
        except ConfigurationError:
            raise ctx.error("name", f"missing, and the file's name {show(stem)} is not a plain name; add e.g. "
                                    "name = \"my-scenario\" (letters, digits, '_', '.' or '-')", stem) from None
    for needed in ("duration", "leaders"):
        if needed not in data:
            raise ctx.error(needed, "missing; every scenario needs 'duration' [s] and at least one [[leaders]] table")
    franka_keys.check_top_keys(ctx, data)
    if franka_keys.is_franka(data):
        duration, period = franka_keys.timing(ctx, data)
        spec = ScenarioSpec(**values, duration=duration, dt=PERIOD, control_period=period)
        return dataclasses.replace(spec, robots=tuple(_robots(ctx, data)), viewer=_viewer(ctx, data.get("viewer", {})))
    timing = ctx.checked(run_timing, data["duration"], data.get("dt", 1e-3), data.get("control_period"),
                         data.get("control_delay", 0))
    spec = ScenarioSpec(**values, duration=timing.duration, dt=timing.dt, control_period=timing.control_period,
                        control_delay=timing.control_delay)
    robots = _robots(ctx, data)
    noise = ctx.checked(check_noise, data["sensor_noise"]) if "sensor_noise" in data else None
    stepped = issubclass(plant_class(spec.plant), SteppedPlant)
    ctx.checked(integrator_options, spec.plant, spec.integrator)
    ctx.checked(check_sampled, spec.control_period, sensor_noise=noise is not None, control_delay=spec.control_delay,
                shaping=any(r.shaping is not None for r in robots), estimated=spec.leader_acceleration == "estimated",
                stepped_plant=spec.plant if stepped else None)
    return dataclasses.replace(spec, robots=tuple(robots), sensor_noise=None if noise is None else NoiseSpec(**noise),
                               viewer=_viewer(ctx, data.get("viewer", {})))


# ------------------------------------------------------------------ the format, for a reference page
ROBOT_TABLES = "[[leaders]], [[followers]], [follower]"


def _tables() -> list[KeyDoc]:
    """The keys that are tables or arrays of tables, and `extends`."""
    return [
        KeyDoc("", "extends", "string", "not set", "", "a shipped scenario's name or a file whose keys this file "
               "overrides ([defaults] and [viewer] key by key)"),
        KeyDoc("", "defaults", "table", "empty", "", f"robot keys for every robot that does not set them: "
               f"{', '.join(sorted(DEFAULTS_KEYS))}"),
        KeyDoc("", "leaders", "array of tables", "required", "", "the leaders, each a robot table with a reference"),
        KeyDoc("", "follower", "table", "not set", "", "the paper's one follower: weights over the leaders in order"),
        KeyDoc("", "followers", "array of tables", "not set", "", "followers, each with neighbours (leaders or "
               "followers) and weights"),
    ]


def scenario_keys() -> list[KeyDoc]:
    """Every key of the scenario format with its table, type, default, units and meaning (a
    reference page is generated from this list).

    The tables: "" (the top level), "[viewer]", "[viewer].camera", "sensor_noise", the robot
    tables (`ROBOT_TABLES`; "(leaders)" and "(followers)" for the keys of one role), their small
    tables ("base_placement", "nonlinearity", "singularity", "limit_guard", "plant", "shaping",
    "adaptation", "weights (type = \"blend\")"), and one per type of "reference" and "subtask"
    ('reference (type = "circle")', 'subtask (type = "joint_limits")', ...; each takes "type").
    """
    docs = [d for d in key_docs(ScenarioSpec, "") if d.name != "robots"] + _tables()
    docs += key_docs(NoiseSpec, "sensor_noise") + key_docs(ViewerSpec, "[viewer]")
    docs += key_docs(CameraSpec, "[viewer].camera")
    for doc in key_docs(RobotSpec, ROBOT_TABLES):
        role = " (leaders)" if doc.name == "reference" else " (followers)" if doc.name in ("neighbours", "weights") else ""
        docs.append(dataclasses.replace(doc, table=ROBOT_TABLES + role))
    tables: tuple[tuple[type, str], ...] = (
        (PlacementSpec, "base_placement"), (NonlinearitySpec, "nonlinearity"), (SingularitySpec, "singularity"),
        (GuardSpec, "limit_guard"), (PlantSpec, "plant"), (ShapingSpec, "shaping"), (AdaptationSpec, "adaptation"),
        (BlendSpec, 'weights (type = "blend")'))
    for cls, table in tables:
        docs += key_docs(cls, table)
    families: tuple[tuple[str, Mapping[str, type]], ...] = (("reference", REFERENCES), ("subtask", SUBTASKS))
    for family, classes in families:
        for kind, cls in classes.items():
            table = f'{family} (type = "{kind}")'
            docs.append(KeyDoc(table, "type", f'"{kind}"', "required", "", f"selects this {family}"))
            docs += key_docs(cls, table)
    return docs
