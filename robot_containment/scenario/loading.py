"""Scenario files (TOML): the shipped ones and the user's, read and checked (see `schema.py`).

    scenario = load_scenario("paper-sim")          # or a path to a .toml file
    team = scenario.build_team()
    plants = scenario.build_plants(team)           # the robots' own plants ([plant] tables)
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

from ..errors import ConfigurationError, ScenarioError
from ..sim.options import Timing, run_timing
from ..sim.plant import Plant
from ..team.graph import Team
from ..validate import problem_of
from .building import Started, build_plants, build_team, is_file
from .context import Context, one_line, show
from .schema import parse_spec
from .specs import ScenarioSpec

MAX_FILE_BYTES = 10 * 2**20  # a scenario is a small text file


def shipped_scenarios() -> dict[str, Path]:
    """Names and paths of the scenario files shipped with the package."""
    folder = Path(str(files("robot_containment.scenario") / "files"))
    return {p.stem: p for p in sorted(folder.glob("*.toml"))}


@dataclass(frozen=True, kw_only=True)
class Scenario(ScenarioSpec):
    """A parsed, checked scenario; `build_team()` makes the robots and controllers.

    Attributes:
        path: The file (for messages and relative URDF paths).
        data: The raw TOML table (studies apply overrides to it and parse again).
        (and the checked values of `ScenarioSpec`: name, duration [s], dt [s], ..., robots)
    """

    path: Path = Path("scenario.toml")
    data: dict[str, Any] = field(default_factory=dict)

    def build_team(self, *, geometry: bool = True, started: Started | None = None) -> Team:
        """The `Team`.

        Args:
            geometry: Load the robots' visual meshes (those whose `load_geometry` key is not
                false); False loads none, for a run without a viewer: faster, and a mesh that
                does not resolve does not matter.
            started: {name: (model, q, qd)}: the connected arms of a scenario on Frankas (which
                needs them; `realtime.franka.scenario`).

        Raises:
            ScenarioError: A value that only the built model can check is wrong (q0's length or
                limits, a frame, a joint name), naming the key.
        """
        return build_team(self, self.path, geometry=geometry, started=started)

    def build_plants(self, team: Team, dt: float | None = None, plant: str | None = None,
                     integrator: str | None = None) -> dict[str, Plant]:
        """The plants of `team` (built from this scenario) that differ from the default, by robot
        name: those of the robots with a `plant` table, of kind `plant` (default: the scenario's)
        at step dt [s] (default: the scenario's), a stepped kind stepped by `integrator` (default:
        the scenario's). Pass them to `simulate(..., plants=...)` with the same integrator.

        Raises:
            ScenarioError: A plant refuses a value, or the integrator the kind, naming the key.
        """
        return build_plants(self, self.path, team, self.dt if dt is None else dt, plant or self.plant,
                            integrator or self.integrator)

    def timing(self, duration: float | None = None, dt: float | None = None, control_period: float | None = None, *,
               names: Mapping[str, str] | None = None) -> Timing:
        """The run's timing with the given values overriding the file's (None keeps the file's),
        checked by the run's rules (`sim.options.run_timing`).

        Args:
            duration: [s] Overrides the duration.
            dt: [s] Overrides the step.
            control_period: [s] Overrides the control period.
            names: How the caller names the overrides in messages (the command: {"dt": "--dt", ...}).

        Raises:
            ConfigurationError: An overridden value is refused: "<name>: <problem>".
            ScenarioError: A value of the file is refused with the overrides: "<file>: <key>: <problem>".
        """
        given = {k: v for k, v in (("duration", duration), ("dt", dt), ("control_period", control_period))
                 if v is not None}
        values = {"duration": self.duration, "dt": self.dt, "control_period": self.control_period, **given}
        try:
            return run_timing(values["duration"], values["dt"], values["control_period"], self.control_delay)
        except ConfigurationError as exc:
            if exc.key not in given:
                raise Context(self.path).located(exc, exc.key or "") from None
            name = (names or {}).get(exc.key, exc.key)
            raise ConfigurationError(f"{name}: {problem_of(exc)}", key=name, value=exc.value, **exc.data) from None


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML table of `path`.

    Raises:
        ScenarioError: Not a file, too large, not UTF-8 text, or not valid TOML.
    """
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(f"{path}: {size} bytes is too large for a scenario file (limit {MAX_FILE_BYTES}); "
                                "check the path", path=path)
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not a text (UTF-8) file ({exc.reason} at byte {exc.start}); give a TOML "
                            "scenario file", path=path) from exc
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read ({exc.strerror}); check the path and its permissions",
                            path=path) from exc
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {one_line(str(exc))}; fix the file (a scenario is TOML, see "
                            "the shipped paper-sim.toml)", path=path) from exc
    except RecursionError as exc:  # tomllib parses nested arrays and inline tables recursively
        raise ScenarioError(f"{path}: not a scenario: its arrays or tables are nested too deeply for the TOML reader; "
                            "a scenario nests a few levels at most", path=path) from exc


MAX_EXTENDS = 32  # bases in a chain of `extends`
MERGED_TABLES = ("defaults", "viewer")  # merged key by key under `extends`; other keys are replaced
EXCLUSIVE = {"follower": "followers", "followers": "follower"}


def _locate(source: str | Path, relative_to: Path | None = None) -> Path:
    """The file of a scenario name or path (`relative_to`: the file whose `extends` names it).

    Raises:
        ScenarioError: Neither a shipped scenario nor a file (prefixed with `relative_to` and
            "extends: " when it is a base).
    """
    shipped = shipped_scenarios()
    if str(source) in shipped:
        return shipped[str(source)]
    path = Path(source)
    if relative_to is not None and not path.is_absolute() and not is_file(path):
        path = relative_to.parent / path
    if not is_file(path):
        where = f"{relative_to}: extends: " if relative_to is not None else ""
        raise ScenarioError(f"{where}scenario {show(str(source))} is neither a shipped scenario {sorted(shipped)} nor "
                            "a file; give a shipped name or the path of a scenario file", path=relative_to or path,
                            key="extends" if relative_to is not None else None, value=str(source))
    return path


def read_scenario_table(path: Path, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The scenario table of `path`, with `extends = "<scenario>"` resolved: the base's table,
    then this file's keys on top (`defaults` and `viewer` merged key by key, every other key
    replaced; [[followers]] replaces the base's [follower] and the other way round).

    Raises:
        ScenarioError: An unreadable file, an `extends` that is not a string, or a cycle of `extends`.
    """
    data = read_toml(path)
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ScenarioError(f"{path}: extends: expected a scenario name or path (a string), got {show(base)}",
                            path=path, key="extends", value=base)
    base_path = _locate(base, path)
    if base_path.resolve() in _seen or base_path.resolve() == path.resolve():
        raise ScenarioError(f"{path}: extends: {show(base)} extends this file again (a cycle); remove one", path=path,
                            key="extends", value=base)
    if len(_seen) >= MAX_EXTENDS:
        raise ScenarioError(f"{path}: extends: more than {MAX_EXTENDS} bases in a chain; extend a scenario that is "
                            "complete instead", path=path, key="extends", value=base)
    merged = read_scenario_table(base_path, _seen + (path.resolve(),))
    for key, value in data.items():
        if key in MERGED_TABLES and isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
        if key in EXCLUSIVE:
            merged.pop(EXCLUSIVE[key], None)
    if "name" not in data:
        merged.pop("name", None)  # the derived file's own name: its file name (see `parse_spec`)
    return merged


def load_scenario(source: str | Path) -> Scenario:
    """Read a scenario: a shipped name ('paper-sim') or a path to a TOML file.

    Raises:
        ScenarioError: Unknown name, unreadable or invalid file (the message names the key and the fix).
    """
    if not isinstance(source, (str, Path)):
        raise ScenarioError(f"load_scenario: {show(source)} is not a scenario name or path; give e.g. 'paper-sim' or "
                            "'my-scenario.toml'", value=source)
    path = _locate(source)
    return parse_scenario(read_scenario_table(path), path)


def parse_scenario(data: dict[str, Any], path: Path) -> Scenario:
    """Check a raw scenario table (`path` names it in messages and anchors relative URDF paths).

    Raises:
        ScenarioError: A key is unknown, missing or of the wrong type.
    """
    spec = parse_spec(data, path)
    return Scenario(**{name: getattr(spec, name) for name in ScenarioSpec.__dataclass_fields__}, path=Path(path),
                    data=data)
