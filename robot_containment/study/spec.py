"""Study files (TOML): a scenario, common overrides, a grid and random draws, the metrics to keep.

A study file names a scenario (a shipped name such as ``paper-sim`` or a path, relative to the
study file) and says which scenario keys vary from point to point::

    name = "follower-gains"
    scenario = "paper-sim"
    combine = "separate"            # "product" (every grid point x every draw) or "separate"
    metrics = ["F.*", "L1.error_final"]   # columns kept in the table (default: all; see tasks.py)

    [overrides]                     # applied to every point (dotted scenario keys)
    duration = 10.0                 # [s]
    "follower.lam" = 2.0

    [grid]                          # the product of every list below
    "follower.sigma" = [0.5, 1.0, 2.0]
    "follower.phi" = [0.5, 1.0, 2.0]

    [draws]                         # `samples` random plants against the nominal controller model
    samples = 64
    seed = 1
    robots = ["L1", "L2", "L3", "F"]    # whose plant is perturbed (default: every robot)
    [draws.plant]                   # keys of each robot's `plant` table
    mass_scale = { distribution = "uniform", center = 1.0, spread = 0.2, per = "link" }
    viscous_friction = { distribution = "uniform", low = 0.0, high = 0.05, per = "joint" }  # [N m s/rad]
    [draws.keys]                    # any other scenario key, drawn once per point
    "sensor_noise.seed" = { distribution = "seed" }

Keys are dotted paths into the scenario's TOML data: ``dt``, ``defaults.phi``, ``follower.sigma``,
``leaders[1].q0``. In ``[overrides]`` a table value merges key by key (TOML turns
``follower.plant = { mass_scale = 1.1 }`` into the leaf ``follower.plant.mass_scale``); a grid value
replaces what is at its key. Every key is checked against the scenario format before any point
runs (see `points.validate_points`).
"""

from __future__ import annotations

import abc
import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import StudyError
from ..scenario.schema import NAME

STUDY_KEYS = {"name", "description", "scenario", "combine", "overrides", "grid", "draws", "metrics"}
DRAW_KEYS = {"samples", "seed", "robots", "plant", "keys"}
COMBINE_MODES = ("product", "separate")
PER_CHOICES = ("point", "robot", "link", "joint")
MAX_POINTS = 100_000

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_-]*)((?:\[\d+\])*)$")
_INDEX = re.compile(r"\[(\d+)\]")


# --------------------------------------------------------------------------- dotted keys
def split_key(key: str) -> list[str | int]:
    """Split a dotted scenario key into its path: ``"leaders[1].q0"`` -> ``["leaders", 1, "q0"]``.

    Args:
        key: The dotted key.

    Returns:
        Table keys (str) and list indices (int), outermost first.

    Raises:
        StudyError: The key is not of the form ``name(.name|[index])*``.
    """
    if not isinstance(key, str) or not key:
        raise StudyError(f"study key {key!r} is not a dotted key such as 'follower.sigma' or 'leaders[1].q0'", key=str(key))
    path: list[str | int] = []
    for segment in key.split("."):
        match = _SEGMENT.match(segment)
        if not match:
            raise StudyError(
                f"study key '{key}': segment '{segment}' is not a name optionally followed by [index]; "
                "write keys like 'follower.sigma' or 'leaders[1].q0'", key=key)
        path.append(match.group(1))
        path.extend(int(i) for i in _INDEX.findall(match.group(2)))
    return path


def flatten(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested TOML tables into dotted keys, in file order.

    Args:
        table: A (possibly nested) TOML table.
        prefix: Key of `table` itself ("" at the top).

    Returns:
        ``{dotted key: leaf value}``; a leaf is anything that is not a table.
    """
    out: dict[str, Any] = {}
    for name, value in table.items():
        key = f"{prefix}.{name}" if prefix else str(name)
        if isinstance(value, dict) and value:
            out.update(flatten(value, key))
        else:
            out[key] = value
    return out


# --------------------------------------------------------------------------- distributions
class Distribution(abc.ABC):
    """A random quantity of a study's draws.

    Attributes:
        key: Where it appears in the study file (for messages).
        per: "point" or "robot" (one number), "link" (one per moving link), "joint" (one per joint).
    """

    kind: str = ""
    fields: frozenset[str] = frozenset()

    def __init__(self, key: str, per: str) -> None:
        self.key = key
        self.per = per

    @abc.abstractmethod
    def sample(self, rng: np.random.Generator, size: int | None) -> Any:
        """Draw one value (size None) or a list of `size` values.

        Args:
            rng: The generator of this (point, key, robot).
            size: None for a scalar, else the list length.

        Returns:
            A Python number or a list of Python numbers (JSON-ready, exact).
        """

    @abc.abstractmethod
    def describe(self) -> str:
        """A one-line human description, e.g. 'uniform [0.8, 1.2] per link'."""

    def _suffix(self) -> str:
        return "" if self.per in ("point", "robot") else f" per {self.per}"


def _as_list(values: np.ndarray, size: int | None) -> Any:
    items = [v.item() for v in np.atleast_1d(values)]
    return items[0] if size is None else items


class Uniform(Distribution):
    """Uniform on [low, high], given as `low`/`high` or as `center` +- `spread` (spread >= 0)."""

    kind = "uniform"
    fields = frozenset({"low", "high", "center", "spread"})

    def __init__(self, key: str, per: str, low: float, high: float) -> None:
        super().__init__(key, per)
        self.low, self.high = low, high

    def sample(self, rng: np.random.Generator, size: int | None) -> Any:
        return _as_list(rng.uniform(self.low, self.high, size=1 if size is None else size), size)

    def describe(self) -> str:
        return f"uniform [{self.low:g}, {self.high:g}]{self._suffix()}"


class Normal(Distribution):
    """Normal with `mean` and standard deviation `std` (>= 0)."""

    kind = "normal"
    fields = frozenset({"mean", "std"})

    def __init__(self, key: str, per: str, mean: float, std: float) -> None:
        super().__init__(key, per)
        self.mean, self.std = mean, std

    def sample(self, rng: np.random.Generator, size: int | None) -> Any:
        return _as_list(rng.normal(self.mean, self.std, size=1 if size is None else size), size)

    def describe(self) -> str:
        return f"normal (mean {self.mean:g}, std {self.std:g}){self._suffix()}"


class Choice(Distribution):
    """One of `values`, each equally likely (e.g. a control delay of 0, 1 or 2 periods)."""

    kind = "choice"
    fields = frozenset({"values"})

    def __init__(self, key: str, per: str, values: list[Any]) -> None:
        super().__init__(key, per)
        self.values = list(values)

    def sample(self, rng: np.random.Generator, size: int | None) -> Any:
        picks = rng.integers(0, len(self.values), size=1 if size is None else size)
        chosen = [self.values[int(i)] for i in picks]
        return chosen[0] if size is None else chosen

    def describe(self) -> str:
        return f"one of {self.values}{self._suffix()}"


class Seed(Distribution):
    """A fresh integer seed in [0, 2**31) per point (e.g. for `sensor_noise.seed`)."""

    kind = "seed"
    fields = frozenset()

    def sample(self, rng: np.random.Generator, size: int | None) -> Any:
        return _as_list(rng.integers(0, 2**31, size=1 if size is None else size), size)

    def describe(self) -> str:
        return "a fresh seed per point"


DISTRIBUTIONS: dict[str, type[Distribution]] = {c.kind: c for c in (Uniform, Normal, Choice, Seed)}


# --------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class Draws:
    """The `[draws]` table.

    Attributes:
        samples: Number of random points.
        seed: The study's seed; point i uses the seed sequence (seed, i).
        robots: Names of the robots whose `plant` is perturbed (None: every robot).
        plant: Keys of each robot's `plant` table -> distribution.
        keys: Other scenario keys -> distribution.
    """

    samples: int
    seed: int
    robots: tuple[str, ...] | None
    plant: dict[str, Distribution]
    keys: dict[str, Distribution]


@dataclass(frozen=True)
class Study:
    """A parsed study file.

    Attributes:
        name: The study's name (default: the file's stem).
        description: Free text.
        path: The study file (None for text without a file).
        scenario_source: The `scenario` value as written.
        scenario_path: The scenario file that was read.
        scenario_table: Its TOML table with `extends` resolved (see `scenario.loading.read_scenario_table`):
            what each task rebuilds the team from, and what a point's key hashes.
        combine: "product" or "separate" (grid points and draws as two sets).
        overrides: Dotted key -> value, applied to every point.
        grid: Dotted key -> list of values (the product is taken, last key fastest).
        draws: The random draws, or None.
        metrics: Patterns of the metric columns to keep (None: every metric).
        text: The study file's text.
    """

    name: str
    description: str
    path: Path | None
    scenario_source: str
    scenario_path: Path
    scenario_table: dict[str, Any]
    combine: str
    overrides: dict[str, Any]
    grid: dict[str, list[Any]]
    draws: Draws | None
    metrics: tuple[str, ...] | None
    text: str = field(default="", repr=False)


def shipped_studies() -> dict[str, Path]:
    """Names and paths of the study files shipped with the package.

    Returns:
        ``{name: path}``, sorted by name.
    """
    folder = Path(str(files("robot_containment.study") / "files"))
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


def load_study(source: str | Path) -> Study:
    """Read and validate a study file: a shipped name ('paper-sim-robustness') or a path.

    Args:
        source: The shipped name or the path.

    Returns:
        The `Study` (its keys are not yet checked against the scenario: `points.validate_points`).

    Raises:
        StudyError: The file is missing, not TOML, or invalid (the message names the key).
    """
    shipped = shipped_studies()
    path = shipped.get(str(source), Path(source))
    if not path.is_file():
        raise StudyError(f"study '{source}' is neither a shipped study {sorted(shipped)} nor a file; give a path to a .toml file",
                         value=str(source))
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{path}: not valid TOML: {exc}", value=str(path)) from exc
    return parse_study(data, path, text)


def _error(path: Path | None, key: str, message: str, value: Any = None) -> StudyError:
    where = f"{path}: " if path is not None else ""
    return StudyError(f"{where}{key}: {message}", key=key, value=value, path=path)


def _number(path: Path | None, value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _error(path, key, f"expected a finite number, got {value!r}", value)
    return float(value)


def _integer(path: Path | None, value: Any, key: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _error(path, key, f"expected an integer >= {minimum}, got {value!r}", value)
    return value


def parse_distribution(path: Path | None, value: Any, key: str, default_per: str) -> Distribution:
    """Validate one distribution table, e.g. ``{ distribution = "uniform", low = 0, high = 0.05 }``.

    Args:
        path: The study file, for messages.
        value: The raw table.
        key: Its key in the study file.
        default_per: `per` when the table does not say.

    Returns:
        The `Distribution`.

    Raises:
        StudyError: Unknown distribution or field, a negative spread or std, low > high, ...
    """
    if not isinstance(value, dict):
        raise _error(path, key, "expected a distribution table such as "
                     f"{{ distribution = \"uniform\", low = 0.8, high = 1.2 }}, got {value!r}", value)
    kind = value.get("distribution")
    if kind not in DISTRIBUTIONS:
        raise _error(path, f"{key}.distribution", f"{kind!r} is unknown; use one of {sorted(DISTRIBUTIONS)}", kind)
    cls = DISTRIBUTIONS[kind]
    unknown = sorted(set(value) - cls.fields - {"distribution", "per"})
    if unknown:
        raise _error(path, f"{key}.{unknown[0]}",
                     f"unknown field for a '{kind}' distribution; allowed: {sorted(cls.fields | {'per'})}")
    per = value.get("per", default_per)
    if per not in PER_CHOICES:
        raise _error(path, f"{key}.per", f"{per!r} is unknown; use one of {list(PER_CHOICES)}", per)
    if cls is Uniform:
        given = set(value) & cls.fields
        if given == {"low", "high"}:
            low, high = _number(path, value["low"], f"{key}.low"), _number(path, value["high"], f"{key}.high")
            if low > high:
                raise _error(path, f"{key}.low", f"low = {low:g} is above high = {high:g}; swap them", low)
        elif given == {"center", "spread"}:
            center, spread = _number(path, value["center"], f"{key}.center"), _number(path, value["spread"], f"{key}.spread")
            if spread < 0:
                raise _error(path, f"{key}.spread",
                             f"spread = {spread:g} is negative; give the half-width (>= 0) of the interval", spread)
            low, high = center - spread, center + spread
        else:
            raise _error(path, key, "a 'uniform' distribution needs either low and high, or center and spread")
        return Uniform(key, per, low, high)
    if cls is Normal:
        for name in ("mean", "std"):
            if name not in value:
                raise _error(path, f"{key}.{name}", "missing for a 'normal' distribution")
        std = _number(path, value["std"], f"{key}.std")
        if std < 0:
            raise _error(path, f"{key}.std", f"std = {std:g} is negative; give a standard deviation >= 0", std)
        return Normal(key, per, _number(path, value["mean"], f"{key}.mean"), std)
    if cls is Choice:
        values = value.get("values")
        if not isinstance(values, list) or not values:
            raise _error(path, f"{key}.values", f"expected a non-empty list of values, got {values!r}", values)
        return Choice(key, per, values)
    if per not in ("point", "robot"):
        raise _error(path, f"{key}.per", "a 'seed' is one integer per point; remove 'per'", per)
    return Seed(key, per)


def parse_study(data: dict[str, Any], path: Path | None, text: str = "") -> Study:
    """Validate a study file's TOML data and read its scenario's table.

    Args:
        data: The parsed TOML.
        path: The study file (scenario paths are relative to its folder); None for the working folder.
        text: The study file's text (kept for the output folder's record).

    Returns:
        The `Study`.

    Raises:
        StudyError: The first invalid key, named, with the fix (an unreadable scenario, or one whose
            `extends` cannot be resolved, under the key ``scenario``).
    """
    unknown = sorted(set(data) - STUDY_KEYS)
    if unknown:
        raise _error(path, unknown[0], f"unknown key; allowed keys are {sorted(STUDY_KEYS)}", unknown[0])
    if "scenario" not in data:
        raise _error(path, "scenario", "missing; give a shipped scenario name (e.g. \"paper-sim\") or a path to a scenario file")
    source = data["scenario"]
    if not isinstance(source, str):
        raise _error(path, "scenario", f"expected a string, got {source!r}", source)
    scenario_path = _resolve_scenario(path, source)
    scenario_table = _read_scenario(path, source, scenario_path)
    combine = data.get("combine", "product")
    if combine not in COMBINE_MODES:
        raise _error(path, "combine", f"{combine!r} is unknown; use one of {list(COMBINE_MODES)}", combine)

    overrides_table = data.get("overrides", {})
    if not isinstance(overrides_table, dict):
        raise _error(path, "overrides", f"expected a table of scenario keys, got {overrides_table!r}")
    overrides = flatten(overrides_table)
    for key in overrides:
        split_key(key)
        _not_misplaced(path, "overrides", key)

    grid_table = data.get("grid", {})
    if not isinstance(grid_table, dict):
        raise _error(path, "grid", f"expected a table of scenario keys -> lists of values, got {grid_table!r}")
    grid: dict[str, list[Any]] = {}
    for key, values in flatten(grid_table).items():
        split_key(key)
        _not_misplaced(path, "grid", key)
        if not isinstance(values, list) or not values:
            raise _error(path, f"grid.{key}", f"expected a non-empty list of values, got {values!r}", values)
        grid[key] = values
    overlap = sorted(set(grid) & set(overrides))
    if overlap:
        raise _error(path, f"grid.{overlap[0]}", "is also in [overrides]; keep it in one of the two")

    draws = _parse_draws(path, data["draws"]) if "draws" in data else None

    metrics = data.get("metrics")
    if metrics is not None:
        if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) and m for m in metrics):
            raise _error(path, "metrics",
                         f"expected a list of metric names or patterns (e.g. [\"F.*\"]), got {metrics!r}", metrics)
        metrics = tuple(metrics)

    count = _count(grid, draws, combine)
    if count > MAX_POINTS:
        raise _error(path, "grid", f"the study has {count} points (more than {MAX_POINTS}); split it into several studies", count)
    name = data.get("name", path.stem if path is not None else "study")
    if not isinstance(name, str) or not NAME.match(name):
        raise _error(path, "name", f"{name!r} must be letters, digits, '.', '_' or '-' (it names the output folder)", name)
    return Study(
        name=name,
        description=str(data.get("description", "")),
        path=path,
        scenario_source=source,
        scenario_path=scenario_path,
        scenario_table=scenario_table,
        combine=combine,
        overrides=overrides,
        grid=grid,
        draws=draws,
        metrics=metrics,
        text=text,
    )


def _not_misplaced(path: Path | None, table: str, key: str) -> None:
    """Refuse a study key that TOML put into [overrides] or [grid] because it came after the header."""
    head = key.split(".")[0].split("[")[0]
    if head in STUDY_KEYS - {"name", "description"}:
        raise _error(path, f"{table}.{key}", f"'{head}' is a key of the study file, not of the scenario: move it above "
                     "the first [table] of the file (TOML puts keys after a [header] into that table)", key)


def _count(grid: dict[str, list[Any]], draws: Draws | None, combine: str) -> int:
    grid_points = math.prod(len(v) for v in grid.values()) if grid else 0
    samples = draws.samples if draws is not None else 0
    if combine == "separate":
        return max(grid_points + samples, 1)
    return max(grid_points, 1) * max(samples, 1)


def _resolve_scenario(path: Path | None, source: str) -> Path:
    """The scenario file of `source`: a shipped name, else a path relative to the study file's folder,
    else one relative to the working folder (the scenario loader's `_locate` for the last two)."""
    from ..errors import ScenarioError
    from ..scenario.building import is_file
    from ..scenario.loading import _locate, shipped_scenarios

    shipped = shipped_scenarios()
    if source in shipped:
        return shipped[source]
    if path is not None and not Path(source).is_absolute() and is_file(path.parent / source):
        return (path.parent / source).resolve()
    try:
        return _locate(source).resolve()
    except ScenarioError:
        raise _error(path, "scenario", f"'{source}' is neither a shipped scenario {sorted(shipped)} nor a file "
                     "(paths are relative to the study file's folder)", source) from None


def _read_scenario(path: Path | None, source: str, scenario_path: Path) -> dict[str, Any]:
    """The scenario's table as the scenario loader reads it (`extends` resolved)."""
    from ..errors import ScenarioError
    from ..scenario.loading import read_scenario_table

    try:
        return read_scenario_table(scenario_path)
    except ScenarioError as exc:
        raise _error(path, "scenario", f"the scenario '{source}' is refused: {exc}", source) from exc


def _parse_draws(path: Path | None, table: Any) -> Draws:
    if not isinstance(table, dict):
        raise _error(path, "draws", f"expected a table with samples, seed and distributions, got {table!r}")
    unknown = sorted(set(table) - DRAW_KEYS)
    if unknown:
        hint = (f" ('{unknown[0]}' is a top-level key: move it above the first [table] of the file)"
                if unknown[0] in STUDY_KEYS else "")
        raise _error(path, f"draws.{unknown[0]}", f"unknown key; allowed keys are {sorted(DRAW_KEYS)}{hint}", unknown[0])
    for required in ("samples", "seed"):
        if required not in table:
            raise _error(path, f"draws.{required}", "missing; give the number of random points (samples) and an integer seed")
    samples = _integer(path, table["samples"], "draws.samples", 1)
    seed = _integer(path, table["seed"], "draws.seed", 0)
    robots = table.get("robots")
    if robots is not None:
        if not isinstance(robots, list) or not robots or not all(isinstance(r, str) for r in robots):
            raise _error(path, "draws.robots", f"expected a list of robot names, got {robots!r}", robots)
        robots = tuple(robots)
    plant_table = table.get("plant", {})
    keys_table = table.get("keys", {})
    for name, sub in (("plant", plant_table), ("keys", keys_table)):
        if not isinstance(sub, dict):
            raise _error(path, f"draws.{name}", f"expected a table of distributions, got {sub!r}")
    plant = {}
    for name, value in plant_table.items():
        split_key(name)
        plant[name] = parse_distribution(path, value, f"draws.plant.{name}", "robot")
    keys = {}
    for name, value in _flatten_distributions(keys_table).items():
        split_key(name)
        keys[name] = parse_distribution(path, value, f"draws.keys.{name}", "point")
    if not plant and not keys:
        raise _error(path, "draws", "has no distributions; add [draws.plant] or [draws.keys] entries")
    return Draws(samples, seed, robots, plant, keys)


def _flatten_distributions(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Like `flatten`, but a table with a `distribution` entry is a leaf."""
    out: dict[str, Any] = {}
    for name, value in table.items():
        key = f"{prefix}.{name}" if prefix else str(name)
        if isinstance(value, dict) and "distribution" not in value and value:
            out.update(_flatten_distributions(value, key))
        else:
            out[key] = value
    return out
