"""Expand a study into points (grid x draws) and check every point in the client, before any task runs.

A point is a flat mapping of dotted scenario keys to values plus its kind, sample index and seed.
Its `key` is a hash of the package version, the scenario's table (with `extends` resolved, so that
editing a base scenario changes it), the study's overrides and the point's parameters: a stored
result is reused only for exactly the same computation.

Random draws are reproducible point by point: point i of a study with seed s draws from the seed
sequence (s, i), and each (key, robot) from its own child generator, so adding samples or keys does
not change the draws already made.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import __version__
from ..errors import RobotContainmentError, StudyError
from .distributions import Distribution
from .keys import render, split_key
from .spec import Study

FULL_BUILD_LIMIT = 200  # points up to which the client builds every point's team (about 10 ms each)


@dataclass(frozen=True)
class RobotInfo:
    """One robot of the study's scenario, as the client sees it.

    Attributes:
        name: The robot's name.
        prefix: Its table in the scenario data: "leaders[i]", "follower" or "followers[i]".
        role: "leader" or "follower".
        links: Number of moving links (bodies after a joint), for per-link draws.
        joints: Number of joints (velocity dimension), for per-joint draws.
        gains: The nominal controller's gains, "phi" (the diagonal of Phi), "lam", "sigma": what a
            grid over those keys varies around (the scenario's, or the defaults sized for the arm).
    """

    name: str
    prefix: str
    role: str
    links: int
    joints: int
    gains: dict[str, tuple[float, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class Point:
    """One run of a study.

    Attributes:
        index: Position in the study (0-based, stable for a given study file).
        kind: "nominal", "grid", "draw" or "grid+draw".
        sample: The draw's index, or None.
        seed: The draw's seed (from the study seed and the sample index), or None.
        params: Dotted scenario key -> value, in application order.
        key: Hash of the package version, scenario table, overrides and params.
    """

    index: int
    kind: str
    sample: int | None
    seed: int | None
    params: dict[str, Any]
    key: str


# --------------------------------------------------------------------------- applying keys
def apply_key(data: dict[str, Any], key: str, value: Any, *, label: str | None = None) -> None:
    """Set `value` at the dotted `key` of raw scenario data, creating missing tables.

    A key names the value the run uses: a path into a robot's table that the robot inherits from
    `[defaults]` (`follower.adaptation.gamma` with `adaptation` set in [defaults] only) starts from
    a copy of the inherited table, so its other keys stay (`scenario_data` applies the `defaults.`
    keys first, so that the copy has them); a path through `true` where a table of options is
    taken (`adaptation = true`, `limit_guard = true`: the defaults) starts from the empty table,
    as does one into a table that [defaults] sets to false.

    Args:
        data: Raw scenario TOML data (changed in place).
        key: A dotted key (`follower.sigma`, `leaders[1].q0`).
        value: The new value (replaces what was there).
        label: How the study file names this key (for messages), default `key`.

    Raises:
        StudyError: An index out of range, or a path through a value that is not a table or list.
    """
    label = label or key
    path = split_key(key)
    node: Any = data
    robot_depth = 1 if path[0] == "follower" else 2 if path[0] in ("leaders", "followers") else -1
    for depth, part in enumerate(path):
        if depth == robot_depth and isinstance(node, dict) and part not in node and len(path) > depth + 1:
            inherited = data.get("defaults", {}).get(part) if isinstance(data.get("defaults"), dict) else None
            node[part] = copy.deepcopy(inherited) if isinstance(inherited, dict) else {}  # false: a table of its own
        if isinstance(node, dict) and node.get(part) is True and len(path) > depth + 1:
            node[part] = {}
        last = depth == len(path) - 1
        where = render(path[:depth]) or "the scenario's top level"
        if isinstance(part, int):
            if not isinstance(node, list):
                raise StudyError(f"{label}: '{where}' is not a list in the scenario, so [{part}] does not exist; fix the key",
                                 key=label, value=value)
            if not 0 <= part < len(node):
                raise StudyError(f"{label}: '{where}' has {len(node)} entries in the scenario, so [{part}] does not exist; "
                                 f"use an index below {len(node)}", key=label, value=value)
            if last:
                node[part] = copy.deepcopy(value)
            else:
                node = node[part]
            continue
        if not isinstance(node, dict):
            raise StudyError(f"{label}: '{where}' is a {type(node).__name__} in the scenario, not a table, so it has no "
                             f"key '{part}'; fix the key", key=label, value=value)
        if last:
            node[part] = copy.deepcopy(value)
        else:
            if part not in node:
                node[part] = [] if isinstance(path[depth + 1], int) else {}
            node = node[part]


def scenario_data(table: dict[str, Any], overrides: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
    """The raw scenario data of one point: the scenario table, then the overrides, then the params
    (the `defaults.` keys of both before the others, each in that order).

    Args:
        table: The scenario's table (`Study.scenario_table`: `extends` resolved); not changed.
        overrides: The study's common overrides.
        params: The point's parameters.

    Returns:
        The raw TOML data, ready for `parse_scenario`.

    Raises:
        StudyError: A key cannot be applied (see `apply_key`).
    """
    data = copy.deepcopy(table)
    keys = [(key, value, f"overrides.{key}") for key, value in overrides.items()]
    keys += [(key, value, key) for key, value in params.items()]
    for first in (True, False):  # the defaults first: a robot's key may start from a table it inherits (`apply_key`)
        for key, value, label in keys:
            if (split_key(key)[0] == "defaults") == first:
                apply_key(data, key, value, label=label)
    return data


def point_key(study: Study, params: dict[str, Any]) -> str:
    """The hash that names a point's result: package version, scenario table, overrides, params.

    Args:
        study: The study.
        params: The point's parameters.

    Returns:
        20 hexadecimal digits.
    """
    blob = json.dumps({"package": __version__, "scenario": study.scenario_table,
                       "overrides": list(study.overrides.items()), "params": list(params.items())},
                      separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


# --------------------------------------------------------------------------- robots
def robot_layout(study: Study) -> list[RobotInfo]:
    """Build the nominal team once (with the overrides) to learn each robot's links and joints.

    Args:
        study: The study.

    Returns:
        One `RobotInfo` per robot, leaders first.

    Raises:
        StudyError: The scenario with the overrides does not load or build (names the key).
    """
    from ..scenario.loading import parse_scenario

    data = scenario_data(study.scenario_table, study.overrides, {})
    try:
        scenario = parse_scenario(copy.deepcopy(data), study.scenario_path)
        team = scenario.build_team()
    except RobotContainmentError as exc:
        key = getattr(exc, "key", None)
        raise StudyError(f"{study.path}: the scenario '{study.scenario_source}' with the study's [overrides] is refused: {exc}",
                         key=f"overrides.{key}" if key in study.overrides else "overrides") from exc
    prefixes = [f"leaders[{i}]" for i in range(len(team.leaders))]
    prefixes += ["follower"] if "follower" in data else [f"followers[{i}]" for i in range(len(team.followers))]
    roles = ["leader"] * len(team.leaders) + ["follower"] * len(team.followers)
    return [RobotInfo(m.name, p, r, int(m.robot.model.njoints - 1), int(m.robot.dof), _gains(m.controller))
            for m, p, r in zip(team.members, prefixes, roles)]


def _gains(controller: Any) -> dict[str, tuple[float, ...]]:
    """The gains of a built controller by scenario key (`RobotInfo.gains`), rounded for display."""
    values = {key: np.asarray(value) for key, value in
              (("phi", controller.phi_gain), ("lam", controller.lam), ("sigma", controller.sigma))}
    values = {key: np.diag(value) if value.ndim == 2 else value for key, value in values.items()}
    return {key: tuple(float(f"{v:.4g}") for v in np.ravel(value)) for key, value in values.items()}


def nominal_gain_lines(study: Study, robots: list[RobotInfo]) -> list[str]:
    """One line per grid key that is a robot's gain: the values the grid takes and the nominal
    controller's (what it varies around)."""
    lines = []
    for key, values in study.grid.items():
        table, _, leaf = key.rpartition(".")
        for robot in robots:
            if leaf in robot.gains and table in (robot.prefix, "defaults"):
                shown = ", ".join(f"{v:g}" for v in robot.gains[leaf])
                lines.append(f"grid {key} = {list(values)}; {robot.name}'s nominal {leaf}: [{shown}]")
    return lines


# --------------------------------------------------------------------------- expansion
def point_seed(seed: int, sample: int) -> int:
    """The seed of draw `sample` of a study with seed `seed` (a 32-bit integer).

    Args:
        seed: The study's seed.
        sample: The draw's index.

    Returns:
        The point's seed.
    """
    return int(np.random.SeedSequence([seed, sample]).generate_state(1)[0])


def _size(study: Study, dist: Distribution, robot: RobotInfo | None, key: str) -> int | None:
    if dist.per in ("point", "robot"):
        return None
    if robot is None:
        raise StudyError(f"{study.path}: {dist.key}.per: '{dist.per}' needs a robot, but '{key}' does not start with "
                         "'leaders[i].', 'follower.' or 'followers[i].'; use per = \"point\" or a robot's key",
                         key=f"{dist.key}.per", value=dist.per)
    return robot.links if dist.per == "link" else robot.joints


def draw(study: Study, robots: list[RobotInfo], sample: int) -> tuple[int, dict[str, Any]]:
    """The parameters of one random point.

    Args:
        study: A study with `[draws]`.
        robots: From `robot_layout`.
        sample: The draw's index.

    Returns:
        (the point's seed, {dotted key: value}).
    """
    assert study.draws is not None
    draws = study.draws
    seed = point_seed(draws.seed, sample)
    chosen = [r for r in robots if draws.robots is None or r.name in draws.robots]
    params: dict[str, Any] = {}
    for robot in chosen:
        for name, dist in draws.plant.items():
            key = f"{robot.prefix}.plant.{name}"
            rng = np.random.default_rng([seed, zlib.crc32(key.encode())])
            params[key] = dist.sample(rng, _size(study, dist, robot, key))
    by_prefix = {r.prefix: r for r in robots}
    for key, dist in draws.keys.items():
        head = key.split(".")[0]
        rng = np.random.default_rng([seed, zlib.crc32(key.encode())])
        params[key] = dist.sample(rng, _size(study, dist, by_prefix.get(head), key))
    return seed, params


def expand(study: Study, robots: list[RobotInfo]) -> list[Point]:
    """Every point of the study, in a stable order (grid in file order, last key fastest; then draws).

    Args:
        study: The study.
        robots: From `robot_layout`.

    Returns:
        The points; identical parameter sets are kept once (the first).

    Raises:
        StudyError: `draws.robots` names a robot the scenario does not have.
    """
    if study.draws is not None and study.draws.robots is not None:
        names = [r.name for r in robots]
        for name in study.draws.robots:
            if name not in names:
                raise StudyError(f"{study.path}: draws.robots: '{name}' is not a robot of the scenario {names}",
                                 key="draws.robots", value=name)
    grid_points = [dict(zip(study.grid, values)) for values in itertools.product(*study.grid.values())] if study.grid else []
    draw_points = [(s, *draw(study, robots, s)) for s in range(study.draws.samples)] if study.draws else []
    raw: list[tuple[str, int | None, int | None, dict[str, Any]]] = []
    if study.combine == "separate" or not grid_points or not draw_points:
        raw += [("grid", None, None, g) for g in grid_points]
        raw += [("draw", s, seed, p) for s, seed, p in draw_points]
    else:
        raw += [("grid+draw", s, seed, {**g, **p}) for g in grid_points for s, seed, p in draw_points]
    if not raw:
        raw = [("nominal", None, None, {})]
    points: list[Point] = []
    seen: set[str] = set()
    for kind, sample, seed, params in raw:
        key = point_key(study, params)
        if key in seen:
            continue
        seen.add(key)
        points.append(Point(len(points), kind, sample, seed, params, key))
    return points


# --------------------------------------------------------------------------- validation
def validate_points(study: Study, points: list[Point], robots: list[RobotInfo],
                    progress: Callable[[int, int], None] | None = None) -> None:
    """Check every point against the scenario format in the client, before any task is submitted.

    Each grid key and each drawn key is first tried alone (so that a refusal names the study key),
    then every point is parsed, and the teams of up to `FULL_BUILD_LIMIT` points are built
    (beyond that: one point per grid value and the first draw). A point whose parameters (in the
    same order) were already built by the checks of one key is not checked again. Every point runs
    the robots of `robots` under their names (the table's columns are named after them).

    Args:
        study: The study.
        points: From `expand`.
        robots: From `robot_layout`.
        progress: Called as progress(k, n) after each of the n checks.

    Raises:
        StudyError: Names the study key (``grid.follower.sigma``, ``draws.plant.mass_scale``, ...) and the fix.
    """
    from ..scenario.loading import parse_scenario

    base = scenario_data(study.scenario_table, study.overrides, {})
    path = study.scenario_path
    names = [r.name for r in robots]
    built: set[str] = set()  # the parameter sets whose team was built (repr of their ordered items)
    first = next((p for p in points if p.sample is not None), None) if study.draws is not None else None
    drawn = [(k, v) for k, v in first.params.items() if k not in study.grid] if first is not None else []
    total = sum(len(v) for v in study.grid.values()) + len(drawn) + len(points)
    done = 0

    def check(params: dict[str, Any], label: str, build: bool) -> None:
        nonlocal done
        data = copy.deepcopy(base)
        try:
            for key, value in params.items():
                apply_key(data, key, value, label=label if len(params) == 1 else f"{label}: {key}")
        except StudyError as exc:
            raise StudyError(f"{study.path}: {exc}", key=exc.key, value=exc.value) from exc
        try:
            scenario = parse_scenario(data, path)
            if build:
                scenario.build_team()
        except RobotContainmentError as exc:
            raise StudyError(f"{study.path}: {label}: the scenario refuses {_shown(params)}: {exc}; fix the study key "
                             "or its value", key=label, value=params) from exc
        ran = [robot.name for robot in scenario.robots]
        if ran != names:
            raise StudyError(f"{study.path}: {label}: {_shown(params)} runs the robots {ran}, the study's scenario "
                             f"{names}; a study compares the same robots in every point (their names label the "
                             "table's columns): vary their parameters, not which robots run", key=label, value=params)
        if build:
            built.add(repr(list(params.items())))
        done += 1
        if progress is not None:
            progress(done, total)

    for key, values in study.grid.items():
        _check_defaults_key(study, base, key)
        for value in values:
            check({key: value}, f"grid.{key}", build=True)
    for key, value in drawn:
        check({key: value}, _draw_label(study, key), build=True)
    build_all = len(points) <= FULL_BUILD_LIMIT
    for point in points:
        if repr(list(point.params.items())) not in built:
            check(point.params, f"point {point.index} ({point.kind})", build=build_all)
        else:
            done += 1
            if progress is not None:
                progress(done, total)


def _shown(params: dict[str, Any]) -> str:
    """A point's parameters for a message (JSON, cut at 300 characters)."""
    shown = json.dumps(params, default=str)
    return shown if len(shown) <= 300 else shown[:300] + "..."


def _draw_label(study: Study, key: str) -> str:
    assert study.draws is not None
    if key in study.draws.keys:
        return f"draws.keys.{key}"
    name = key.split(".plant.", 1)[-1]
    return f"draws.plant.{name}"


def _check_defaults_key(study: Study, base: dict[str, Any], key: str) -> None:
    """Refuse a grid over `defaults.X` when every robot sets X itself (the grid would change nothing)."""
    path = split_key(key)
    if len(path) < 2 or path[0] != "defaults" or not isinstance(path[1], str):
        return
    tables = [t for t in [*base.get("leaders", []), *base.get("followers", [])] if isinstance(t, dict)]
    if isinstance(base.get("follower"), dict):
        tables.append(base["follower"])
    if tables and all(path[1] in t for t in tables):
        raise StudyError(f"{study.path}: grid.{key}: every robot of the scenario sets '{path[1]}' itself, so "
                         f"'defaults.{path[1]}' changes nothing; grid over 'follower.{path[1]}' or 'leaders[i].{path[1]}'",
                         key=f"grid.{key}")
