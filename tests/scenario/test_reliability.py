"""The scenario loader never crashes or lies on bad input (issue 9, item 6 and the scenario parts of item 5).

Every reproduction is a TOML file in tmp_path; the oracle is the loader's contract: a
`ScenarioError` whose message is one line "<file>: <key>: <what is wrong and the fix>", with the
key the dotted path of the bad value. Two systematic tests walk a scenario that uses every key
(`RICH`): a value of the wrong type at any place, and an unknown key in any table, must be named
by their own path. Tests at the end give the same absurd values to the Python API (controller,
team weights, simulation), which refuses them with its own errors too.
"""

from __future__ import annotations

import copy
import re
import tomllib
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import BASE, URDF_DIR, write

from robot_containment import cli
from robot_containment.errors import ConfigurationError, ScenarioError
from robot_containment.scenario.loading import load_scenario

# ------------------------------------------------------------------ a scenario with every key
RICH = """
name = "rich"
description = "every key of the format once"
duration = 1.0
dt = 0.001
integrator = "rk4"
control_period = 0.002
leader_acceleration = "model"
acceleration_cutoff = 20.0
sensor_noise = { q = 0.0001, qd = 0.001, seed = 7 }
control_delay = 1
plant = "pinocchio"

[viewer]
side_by_side = 0.5

[defaults]
torque_limit = 20.0
phi = 1.0
lam = 1.0
sigma = 1.0
nonlinearity = { type = "atan", b = 1.0 }
subtask = { type = "joint_limits", gain = 1.0 }
singularity = { threshold = 0.001, max_damping = 0.05 }
limit_guard = { margin = 0.1, max_margin = 0.1, gain = 1.0 }
shaping = { rate_limit = 1000.0, cutoff_hz = 100.0 }

[[leaders]]
name = "L1"
urdf = "sim_leader_1.urdf"
task_frame = "tip"
task_axes = "xz"
base_placement = { xyz = [0.1, 0.0, 0.0], rpy = [0.0, 0.0, "pi"] }
q0 = ["pi/7", "pi/7", "-pi/7"]
qd0 = [0.0, 0.0, 0.0]
torque_limit = [20.0, 20.0, 20.0]
subtask = [{ type = "joint_combination", scale = 0.005, coefficients = [1, -2, 1], gain = 1.0, weight = 0.5 },
           { type = "manipulability", gain = 0.1, weight = 0.5 }]
plant = { mass_scale = 1.1, inertia_scale = [1.0, 1.0, 1.0], length_scale = 1.0, joint_offset = ["pi/100", 0, 0], viscous_friction = 0.01, coulomb_friction = [0.0, 0.0, 0.01] }
reference = { type = "constant", point = [0.5, 0.5] }

[[leaders]]
name = "L2"
urdf = "sim_leader_2.urdf"
task_frame = ["tip"]
task_axes = "xz"
q0 = ["pi/6", "pi/6", "-pi/6"]
subtask = { type = "joint_limit_barrier", gain = 1.0, margin = 0.02 }
reference = { type = "ellipse", center = [-0.4, 0.8], semi_axes = [0.12, 0.07], rate = 1.0 }

[[leaders]]
name = "L3"
urdf = "sim_leader_3.urdf"
task_frame = "tip"
task_axes = "xz"
joints = ["joint_1", "joint_2", "joint_3"]
q0 = ["pi/8", "pi/8", "pi/4"]
subtask = { type = "orientation", frame = "tip", target = [0.0, 0.0, 0.0], gain = 0.5 }
reference = { type = "harmonic", offset = [-0.3, 1.0], amplitude = [0.09, 0.04], rate = [1.0, 1.0], phase = [0.0, "pi/2"] }

[[leaders]]
name = "L4"
urdf = "exp_leader_1.urdf"
task_frame = "tip"
task_axes = "xz"
package_dirs = ["meshes"]
q0 = ["pi/4", "-2pi/5", "-2pi/5"]
subtask = { type = "default" }
reference = { type = "circle", center = [0.45, 0.45], radius = 0.2, rate = 1.0, phase = "2pi/3", plane = "xz" }

[[leaders]]
name = "L5"
urdf = "exp_leader_2.urdf"
task_frame = "tip"
task_axes = "xz"
locked_joints = ["joint_3"]
locked_configuration = { joint_3 = -0.5 }
q0 = ["pi/4", "-pi/3"]
reference = { type = "minimum_jerk", waypoints = [[0.3, 0.4], [0.35, 0.45]], times = [0.0, 0.5] }

[[followers]]
name = "F1"
urdf = "sim_follower.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = ["pi/8", "pi/4", "-pi/3"]
nonlinearity = { b = 0.5 }
singularity = { threshold = 0.002 }
limit_guard = false
subtask = { type = "none" }
neighbours = { L1 = 0.5, L2 = 0.5 }

[[followers]]
name = "F2"
urdf = "sim_follower.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = ["pi/6", "pi/5", "-pi/4"]
neighbours = ["F1", "L3"]
weights = [0.5, 0.5]

[[followers]]
name = "F3"
urdf = "sim_follower.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = ["pi/10", "pi/3", "-pi/3"]
neighbours = ["L4", "L5"]
weights = { type = "blend", start = [1.0, 0.0], end = [0.0, 1.0], t0 = 0.1, t1 = 0.5 }
"""
RICH_TABLE = tomllib.loads(RICH)


# ------------------------------------------------------------------ helpers
def toml_value(value: Any) -> str:
    """TOML text of a value (tables and arrays inline)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return "{" + ", ".join(f'"{k}" = {toml_value(v)}' for k, v in value.items()) + "}"


def write_table(folder: Path, table: dict[str, Any], name: str = "s.toml") -> Path:
    (folder / "meshes").mkdir(exist_ok=True)
    path = folder / name
    path.write_text("".join(f'"{k}" = {toml_value(v)}\n' for k, v in table.items()), encoding="utf-8")
    return path


def failure(path: Path, *, build: bool = True, named: Path | None = None) -> ScenarioError:
    """The ScenarioError of loading (and building) `path`; checks it is one line starting with the file
    (`named`: the file the error is in, when it is a base of `path`)."""
    with pytest.raises(ScenarioError) as info:
        scenario = load_scenario(path)
        if build:
            scenario.build_team()
    message = str(info.value)
    assert "\n" not in message and "\r" not in message, message
    assert message.startswith(f"{named or path}: "), message
    return info.value


def assert_names(error: ScenarioError, path: Path, key: str, *fixes: str) -> None:
    """The message is "<file>: <key>: ..." (or a key inside it) and contains every fix."""
    message = str(error)
    assert re.match(re.escape(f"{path}: {key}") + r"[:.\[]", message), message
    for fix in fixes:
        assert fix in message, f"{fix!r} not in {message!r}"


def nodes(value: Any, key: str = "") -> list[tuple[tuple[Any, ...], str, Any]]:
    """(path in the table, dotted key, value) of every node below a table, depth first."""
    out = []
    items = value.items() if isinstance(value, dict) else enumerate(value)
    for k, v in items:
        dotted = (f"{key}.{k}" if key else k) if isinstance(value, dict) else f"{key}[{k}]"
        out.append(((k,), dotted, v))
        if isinstance(v, (dict, list)):
            out += [((k, *p), d, w) for p, d, w in nodes(v, dotted)]
    return out


def replaced(table: dict[str, Any], path: tuple[Any, ...], value: Any) -> dict[str, Any]:
    table = copy.deepcopy(table)
    node: Any = table
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    return table


def test_the_rich_scenario_builds_with_every_key(tmp_path: Path) -> None:
    """The systematic tests below start from a valid file (so each error is the mutation's)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        team = load_scenario(write(tmp_path, RICH)).build_team()
    assert [m.name for m in team.members] == ["L1", "L2", "L3", "L4", "L5", "F1", "F2", "F3"]
    assert team.members[4].robot.dof == 2  # joint_3 locked
    assert team.neighbours["F3"] == ("L4", "L5")
    np.testing.assert_allclose(team.weights["F3"].sample(0.5)[0], [0.0, 1.0])


WRONG_TYPES = [(path, key, 3 if isinstance(value, dict) else {"wrong": 1})
               for path, key, value in nodes(RICH_TABLE)]


@pytest.mark.parametrize("path, key, value", WRONG_TYPES, ids=[k for _, k, _ in WRONG_TYPES])
def test_a_wrong_type_anywhere_is_named_by_its_key(tmp_path: Path, path: tuple[Any, ...], key: str,
                                                   value: Any) -> None:
    """A table where a number (string, list) is expected, and a number where a table is expected."""
    file = write_table(tmp_path, replaced(RICH_TABLE, path, value))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert_names(failure(file), file, key)


TABLES = [("", ())] + [(key, path) for path, key, value in nodes(RICH_TABLE) if isinstance(value, dict)]


@pytest.mark.parametrize("key, path", TABLES, ids=[k or "top" for k, _ in TABLES])
def test_an_unknown_key_in_any_table_is_named(tmp_path: Path, key: str, path: tuple[Any, ...]) -> None:
    table = copy.deepcopy(RICH_TABLE)
    node: Any = table
    for part in path:
        node = node[part]
    node["bogus_key"] = 1.0
    file = write_table(tmp_path, table)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        error = failure(file)
    assert_names(error, file, f"{key}.bogus_key" if key else "bogus_key")


# ------------------------------------------------------------------ the findings of issue 9, item 6
REF = 'reference = { type = "constant", point = [0.5, 0.5] }'
FINDINGS = [
    ("pi/0", 'q0 = [0.1, 0.2, 0.3]', 'q0 = ["pi/0", 0.2, 0.3]', "leaders[0].q0[0]", ["divides by zero", "'pi/4'"]),
    ("ragged waypoints", REF, 'reference = { type = "minimum_jerk", waypoints = [[0.5, 0.5], [0.6]], times = [0, 1] }',
     "leaders[0].reference.waypoints[1]", ["has 1 entries", "give every waypoint one entry per task axis"]),
    ("3-D waypoints", REF, ('reference = { type = "minimum_jerk", waypoints = [[0.5, 0.5, 0], [0.6, 0.5, 0]], '
                            'times = [0, 1] }'), "leaders[0].reference.waypoints[0]", ["3 entries for the 2 task axes ('xz')"]),
    ("3-D ellipse centre", REF, 'reference = { type = "ellipse", center = [-0.5, 0.6, 0.0], semi_axes = [0.15, 0.1] }',
     "leaders[0].reference.center", ["3 entries for the 2 task axes", "give 2 coordinates [m]"]),
    ("3-D constant point", REF, 'reference = { type = "constant", point = [0.5, 0.5, 0.5] }',
     "leaders[0].reference.point", ["give 2 coordinates"]),
    ("3-D harmonic offset", REF, 'reference = { type = "harmonic", offset = [0.5, 0.5, 0.5], amplitude = 0.1 }',
     "leaders[0].reference.offset", ["give 2 coordinates"]),
    ("3 amplitudes", REF, 'reference = { type = "harmonic", offset = "start", amplitude = [0.1, 0.1, 0.1] }',
     "leaders[0].reference.amplitude", ["give a scalar or 2 entries"]),
    ("3-D circle centre", REF, 'reference = { type = "circle", center = [0.5, 0.5, 0.5], radius = 0.1 }',
     "leaders[0].reference.center", ["give 2 coordinates"]),
    ("circle outside the task plane", REF, ('reference = { type = "circle", center = "start", radius = 0.1, '
                                            'plane = "xy" }'), "leaders[0].reference.plane", ["two of the task axes 'xz'"]),
    ("task_axes = 3", 'task_axes = "xz"', 'task_axes = 3', "leaders[0].task_axes", ['e.g. "xz"']),
    ("package_dirs = 5", 'task_axes = "xz"', 'task_axes = "xz"\npackage_dirs = 5', "leaders[0].package_dirs",
     ['package_dirs = ["meshes"]']),
    ("missing package dir", 'task_axes = "xz"', 'task_axes = "xz"\npackage_dirs = ["no-such-folder"]',
     "leaders[0].package_dirs[0]", ["not found", "fix the path"]),
    ("locked_joints as a string", 'task_axes = "xz"', 'task_axes = "xz"\nlocked_joints = "joint_3"',
     "leaders[0].locked_joints", ['locked_joints = ["joint_3"]']),
    ("one semi-axis", REF, 'reference = { type = "ellipse", center = [0.5, 0.5], semi_axes = [0.15] }',
     "leaders[0].reference.semi_axes", ["expected 2 entries, got 1"]),
    ("q0 outside the limits", 'q0 = [0.1, 0.2, 0.3]', 'q0 = [100, 0, 0]', "leaders[0].q0[0]",
     ["joint 'joint_1'", "[-6.28319, 6.28319]", "start inside the limits"]),
    ("q0 = 100 rad as a scalar", 'q0 = [0.1, 0.2, 0.3]', 'q0 = 100', "leaders[0].q0", ["expected a list of angles"]),
    ("evil name", 'name = "t"', 'name = "../../evil"', "name", ["not a plain name", "letters, digits"]),
    ("evil robot name", 'name = "L1"', 'name = "../L1"', "leaders[0].name", ["not a plain name"]),
    ("side_by_side wide", 'duration = 1.0', 'duration = 1.0\n[viewer]\nside_by_side = "wide"',
     "viewer.side_by_side", ["side_by_side = 0.5"]),
]


@pytest.mark.parametrize("old, new, key, fixes", [f[1:] for f in FINDINGS], ids=[f[0] for f in FINDINGS])
def test_findings_of_item_6(tmp_path: Path, old: str, new: str, key: str, fixes: list[str]) -> None:
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new, 1))
    assert_names(failure(path), path, key, *fixes)


def test_locked_joints_as_a_string_does_not_blame_joint_j(tmp_path: Path) -> None:
    path = write(tmp_path, BASE.replace('task_axes = "xz"', 'task_axes = "xz"\nlocked_joints = "joint_3"', 1))
    assert "'j'" not in str(failure(path))


@pytest.mark.parametrize("old, new, key", [
    ('name = "t"', "name = 2", "name"),
    ('duration = 1.0', 'duration = 1.0\n[viewer]\nside_by_side = "wide"', "viewer.side_by_side"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 0.0015', "control_period"),
])
def test_fails_at_load_before_anything_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str,
                                            key: str) -> None:
    """`load_scenario` alone refuses it, and the command exits 2 without creating its output folder."""
    path = write(tmp_path, BASE.replace(old, new, 1))
    assert_names(failure(path, build=False), path, key)
    out = tmp_path / "out"
    assert cli.main(["run", str(path), "--duration", "0.01", "--out", str(out), "--no-plots"]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert f"{path}: {key}: " in err and len(err.strip().splitlines()) == 1


def test_a_binary_scenario_file(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_bytes(bytes(range(256)) * 4)
    message = str(failure(path, build=False))
    assert "not a text (UTF-8) file" in message and "give a TOML scenario file" in message


def test_a_deeply_nested_file_is_refused_not_a_recursion_error(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    assert "nested too deeply" in str(failure(path, build=False))


def test_a_file_name_that_is_no_plain_name_needs_a_name_key(tmp_path: Path) -> None:
    path = write(tmp_path, BASE.replace('name = "t"\n', "", 1), name="my scenario.toml")
    assert_names(failure(path, build=False), path, "name", "add e.g. name = ")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert load_scenario(write(tmp_path, BASE.replace('name = "t"\n', "", 1), name="plain.toml")).name == "plain"


# ------------------------------------------------------------------ item 5: the scenario's URDF
def _urdf(text: str, folder: Path) -> str:
    (folder / "arm.urdf").write_text(text)
    return 'urdf = "arm.urdf"'


SIM_FOLLOWER = (URDF_DIR / "sim_follower.urdf").read_text()
INERTIA = 'ixx="2.1e-05" ixy="0.0" ixz="0.0" iyy="0.008749999999999999"'
LIMITS = 'lower="-6.283185307179586" upper="6.283185307179586"'
AXIS = '<axis xyz="0.0 -1.0 0.0"/>'
BAD_URDFS = [
    ("lower > upper", LIMITS, 'lower="1.0" upper="-1.0"', ["joint 'joint_1'", "lower limit 1 > upper limit -1"]),
    ("mass = -1", '<mass value="0.42"/>', '<mass value="-1"/>', ["link 'link_1'", "mass -1"]),
    ("mass = nan", '<mass value="0.42"/>', '<mass value="nan"/>', ["link 'link_1'", "'nan' is not a number"]),
    ("mass = abc", '<mass value="0.42"/>', '<mass value="abc"/>', ["'abc' is not a number"]),
    ("negative inertia", INERTIA, INERTIA.replace('iyy="0.', 'iyy="-0.'), ["link 'link_1'", "positive semi-definite"]),
    ("triangle inequality", INERTIA, INERTIA.replace('ixx="2.1e-05"', 'ixx="1.0"'), ["triangle inequality"]),
    ("zero axis", AXIS, '<axis xyz="0 0 0"/>', ["joint 'joint_1'", "zero axis"]),
    ("negative effort", 'effort="20.0"', 'effort="-20.0"', ["joint 'joint_1'", "negative effort"]),
    ("mimic joint", AXIS, AXIS + '<mimic joint="joint_2"/>', ["joint 'joint_1'", "mimic"]),
    ("two parents", "</robot>", ('<joint name="x" type="fixed"><parent link="base_link"/><child link="link_2"/>'
                                 "</joint></robot>"), ["link 'link_2' has two parents"]),
]


@pytest.mark.parametrize("old, new, fixes", [b[1:] for b in BAD_URDFS], ids=[b[0] for b in BAD_URDFS])
def test_an_invalid_urdf_is_refused_with_the_scenario_key_in_front(tmp_path: Path, old: str, new: str,
                                                                   fixes: list[str]) -> None:
    assert old in SIM_FOLLOWER
    source = _urdf(SIM_FOLLOWER.replace(old, new, 1), tmp_path)
    path = write(tmp_path, BASE.replace('urdf = "sim_follower.urdf"', source))
    assert_names(failure(path), path, "follower.urdf", *fixes)


@pytest.mark.parametrize("option, key", [
    ('joints = []', "follower.urdf"),
    ('locked_joints = ["joint_1", "joint_2", "joint_3"]', "follower.urdf"),
    ('locked_joints = ["joint_9"]', "follower.locked_joints"),
    ('locked_joints = ["joint_3"]\nlocked_configuration = { joint_9 = 0.1 }', "follower.locked_configuration.joint_9"),
    ('locked_joints = ["joint_3"]\nlocked_configuration = { joint_3 = 100 }', "follower.locked_configuration.joint_3"),
    ('task_frame = "tool0"', "follower.task_frame"),
    ('task_frame = ["tip", "tip"]', "follower.task_frame"),
])
def test_model_options_are_named(tmp_path: Path, option: str, key: str) -> None:
    text = BASE.replace('urdf = "sim_follower.urdf"\ntask_frame = "tip"\n', 'urdf = "sim_follower.urdf"\n'
                        + ("" if option.startswith("task_frame") else 'task_frame = "tip"\n') + option + "\n", 1)
    path = write(tmp_path, text)
    if "joint_3" in option and "locked" in option:
        path = write(tmp_path, text.replace("q0 = [0.1, 0.2, 0.3]\ntorque_limit = 20.0\nweights",
                                            "q0 = [0.1, 0.2]\ntorque_limit = 20.0\nweights"))
    assert_names(failure(path), path, key)


# ------------------------------------------------------------------ keys, types, timing
@pytest.mark.parametrize("old, new, key, fix", [
    ('duration = 1.0', 'duration = 0', "duration", "must be > 0"),
    ('duration = 1.0', 'duration = -1.0', "duration", "must be > 0"),
    ('duration = 1.0', 'duration = inf', "duration", "finite"),
    ('duration = 1.0', 'duration = 1.0\ndt = 0.0', "dt", "e.g. dt = 0.001"),
    ('duration = 1.0', 'duration = 1.0\ndt = -0.001', "dt", "must be > 0"),
    ('duration = 1.0', 'duration = 1.0\ndt = nan', "dt", "finite"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 0', "control_period", "must be > 0"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = -0.001', "control_period", "must be > 0"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 0.0015', "control_period",
     "not a whole multiple of dt = 0.001 s; use e.g. control_period = 0.002"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 0.0001', "control_period", "control_period = 0.001"),
    ('duration = 1.0', 'duration = 1e-300\ndt = 1e-300\ncontrol_period = 1e9', "control_period", "their ratio overflows"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 2.0', "control_period", "longer than the run"),
    ('duration = 1.0', 'duration = 1.0005', "duration", "not a whole number of steps"),
    ('duration = 1.0', 'duration = 1e308\ndt = 1e-300', "duration", "beyond the range"),
    ('duration = 1.0', 'duration = 1' + '0' * 400, "duration", "finite"),
    ('duration = 1.0', 'duration = 1.0\nacceleration_cutoff = 0', "acceleration_cutoff", "must be > 0"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_delay = -1', "control_delay", "whole number >= 0"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 0.001\ncontrol_delay = 1000', "control_delay",
     "shorter than the duration"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_delay = 1', "control_delay", "set control_period"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 0.001\ncontrol_delay = 1' + '0' * 400, "control_delay",
     "shorter than the duration"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 0.001\nsensor_noise = { q = -0.1 }', "sensor_noise.q",
     "must be >= 0"),
    ('duration = 1.0', 'duration = 1.0\ncontrol_period = 0.001\nsensor_noise = { seed = 100000000000000000000 }',
     "sensor_noise.seed", "from 0 to"),
    ('duration = 1.0', 'duration = 1.0\nintegrator = "rk5"', "integrator", "use one of ['rk4', 'heun', 'euler']"),
    ('duration = 1.0', 'duration = 1.0\nintegrator = ["rk4"]', "integrator", "use one of"),
    ('duration = 1.0', 'duration = 1.0\nleader_acceleration = { a = 1 }', "leader_acceleration", "use one of"),
    ('torque_limit = 20.0\nweights', 'torque_limit = 1e308\nweights', "follower.torque_limit", "beyond the range"),
    ('torque_limit = 20.0\nweights', 'torque_limit = [20.0, 20.0]\nweights', "follower.torque_limit",
     "give a scalar or 3 entries"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nphi = [1.0, 1.0, 1.0]', "follower.phi", "2 task axes"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nsigma = 1e308', "follower.sigma", "beyond the range"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nsingularity = { threshold = 0 }', "follower.singularity.threshold",
     "must be > 0"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nlimit_guard = { margin = 0.7 }', "follower.limit_guard.margin",
     "below 0.5"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nlimit_guard = "yes"', "follower.limit_guard", "expected a table"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nnonlinearity = { type = "tanh" }', "follower.nonlinearity.type",
     "only 'atan'"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nnonlinearity = { b = 2 }', "follower.nonlinearity.b",
     "outside (0, 1]"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nsubtask = { type = "default", gain = 2 }',
     "follower.subtask.gain", "it takes no options"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nsubtask = { type = "joint_limits", weight = 2 }',
     "follower.subtask.weight", "belongs to a sub-task in a list"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nsubtask = []', "follower.subtask", "one or more sub-task tables"),
    ('weights = [0.5, 0.5]', ('weights = [0.5, 0.5]\nsubtask = { type = "joint_combination", coefficients = '
                              '[1, 1, 1, 1] }'), "follower.subtask.coefficients", "give at most 3"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nsubtask = { type = "orientation", frame = "nope" }',
     "follower.subtask.frame", "does not exist"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nplant = { mass_scale = 1e6 }', "follower.plant.mass_scale",
     "within [0.001, 1000]"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nplant = { viscous_friction = [0.1, 0.1] }',
     "follower.plant.viscous_friction", "give a scalar or 3 entries"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nshaping = { rate_limit = 100 }', "shaping",
     "set control_period"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.5]\nqd0 = [0.0, 0.0]', "follower.qd0", "expected 3 entries"),
    ('weights = [0.5, 0.5]', 'weights = { type = "blend", start = [1, 0], end = [0, 1], t0 = 1, t1 = 1 }',
     "follower.weights.t1", "must be after t0"),
    ('weights = [0.5, 0.5]', 'weights = { type = "blend", start = [1, 0], end = [0, 1], t0 = 0, t1 = 1e-300 }',
     "follower.weights.t1", "give the step more time"),
    ('weights = [0.5, 0.5]', 'weights = { type = "blend", start = [1, 0], end = [0.5, 0.6], t0 = 0, t1 = 1 }',
     "follower.weights.end", "scale them to sum to 1"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, -0.5]', "follower.weights[1]", "must be >= 0"),
    ('weights = [0.5, 0.5]', 'weights = [0.2, 0.3, 0.5]', "follower.weights",
     "one weight per robot it follows ['L1', 'L2']"),
    ('[follower]', '[[follower]]', "follower", "write [follower] for the paper's one follower"),
    ('weights = [0.5, 0.5]', 'weights = [0.5, 0.6]', "follower.weights", "scale them to sum to 1"),
    (REF, 'reference = { type = "minimum_jerk", waypoints = [[0.5, 0.5], [0.6, 0.5]], times = [1, 0] }',
     "leaders[0].reference.times", "must increase strictly"),
    (REF, 'reference = { type = "ellipse", center = [0.5, 0.5], semi_axes = [0.1, 0.1], rate = 1e300 }',
     "leaders[0].reference.rate", "beyond the range"),
    (REF, 'reference = { type = "circle", center = "start", radius = 0 }', "leaders[0].reference.radius",
     "must be > 0"),
    (REF, 'reference = { type = "constant" }', "leaders[0].reference.point", "missing"),
    (REF, 'reference = { point = [0.5, 0.5] }', "leaders[0].reference.type", "missing; use one of"),
    ('q0 = [0.1, 0.2, 0.3]', 'q0 = ["1e999", 0.2, 0.3]', "leaders[0].q0[0]", "not a finite angle"),
    ('q0 = [0.1, 0.2, 0.3]', 'q0 = ["' + "9" * 400 + 'pi", 0.2, 0.3]', "leaders[0].q0[0]", "not a finite angle"),
    ('q0 = [0.1, 0.2, 0.3]', 'q0 = [true, 0.2, 0.3]', "leaders[0].q0[0]", "expected an angle"),
    ('q0 = [0.1, 0.2, 0.3]', 'q0 = [1979-05-27, 0.2, 0.3]', "leaders[0].q0[0]", "expected an angle"),
])
def test_values_out_of_range_or_of_the_wrong_type(tmp_path: Path, old: str, new: str, key: str, fix: str) -> None:
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert_names(failure(path), path, key, fix)


def test_keys_that_are_not_bare_are_quoted_in_one_line(tmp_path: Path) -> None:
    path = write(tmp_path, BASE.replace('duration = 1.0', 'duration = 1.0\n"bad\\nkey" = 1', 1))
    assert_names(failure(path), path, '"bad\\u000akey"', "unknown key")


# ------------------------------------------------------------------ the graph
GRAPH = """
name = "g"
duration = 1.0
[[leaders]]
name = "L1"
urdf = "sim_leader_1.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = [0.1, 0.2, 0.3]
reference = { type = "constant", point = [0.5, 0.5] }
[[followers]]
name = "F1"
urdf = "sim_follower.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = [0.1, 0.2, 0.3]
neighbours = { L1 = 0.5, F2 = 0.5 }
[[followers]]
name = "F2"
urdf = "sim_follower.urdf"
task_frame = "tip"
task_axes = "xz"
q0 = [0.1, 0.2, 0.3]
neighbours = { F1 = 1.0 }
"""


@pytest.mark.parametrize("old, new, key, fixes", [
    ("neighbours = { F1 = 1.0 }", "neighbours = { F9 = 1.0 }", "followers[1].neighbours.F9",
     ["'F9' is not a robot of this scenario ['L1', 'F1', 'F2']"]),
    ("neighbours = { F1 = 1.0 }", 'neighbours = ["F9"]\nweights = [1.0]', "followers[1].neighbours[0]",
     ["not a robot"]),
    ("neighbours = { F1 = 1.0 }", "neighbours = { F2 = 1.0 }", "followers[1].neighbours.F2", ["lists itself"]),
    ("neighbours = { F1 = 1.0 }", "neighbours = { F1 = 0.9 }", "followers[1].neighbours", ["sum to 0.9",
                                                                                          "scale them to sum to 1"]),
    ("neighbours = { F1 = 1.0 }", "neighbours = { F1 = -1.0 }", "followers[1].neighbours.F1", ["must be >= 0"]),
    ("neighbours = { F1 = 1.0 }", "neighbours = {}", "followers[1].neighbours", ["empty"]),
    ("neighbours = { F1 = 1.0 }", 'neighbours = ["F1"]', "followers[1].weights", ["missing; give 1 weights"]),
    ("neighbours = { F1 = 1.0 }", 'neighbours = { F1 = 1.0 }\nweights = [1.0]', "followers[1].weights",
     ["remove one"]),
    ("neighbours = { L1 = 0.5, F2 = 0.5 }", "neighbours = { L1 = 0.0, F2 = 1.0 }", "followers[0].neighbours",
     ["F1", "F2", "no directed path", "from a leader"]),
    ('name = "F2"', 'name = "F1"', "followers[1].name", ["already the name of followers[0]"]),
    ('name = "F2"', 'name = "L1"', "followers[1].name", ["already the name of leaders[0]"]),
    ('task_axes = "xz"\nq0 = [0.1, 0.2, 0.3]\nneighbours = { F1', ('task_axes = "x"\nq0 = [0.1, 0.2, 0.3]\n'
                                                                 "neighbours = { F1"), "followers[1].task_axes", ["1-D task", "same number of task axes"]),
])
def test_graph_errors(tmp_path: Path, old: str, new: str, key: str, fixes: list[str]) -> None:
    assert old in GRAPH
    path = write(tmp_path, GRAPH.replace(old, new, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert_names(failure(path), path, key, *fixes)


def test_the_graph_builds(tmp_path: Path) -> None:
    """The graph tests mutate a valid file: F2 is led through F1."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        team = load_scenario(write(tmp_path, GRAPH)).build_team()
    assert team.neighbours == {"F1": ("L1", "F2"), "F2": ("F1",)}


# ------------------------------------------------------------------ extends
def test_extends_cycles_and_missing_bases(tmp_path: Path) -> None:
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text('extends = "b.toml"\n')
    b.write_text('extends = "a.toml"\n')
    assert_names(failure(a, build=False, named=b), b, "extends", "a cycle")
    a.write_text('extends = "a.toml"\n')
    assert_names(failure(a, build=False), a, "extends", "a cycle")
    a.write_text('extends = "no-such-base"\n')
    assert_names(failure(a, build=False), a, "extends", "neither a shipped scenario", "'paper-sim'")
    a.write_text('extends = "bad\\u0000name"\n')
    assert_names(failure(a, build=False), a, "extends", "neither a shipped scenario")
    a.write_text('extends = 3\n')
    assert_names(failure(a, build=False), a, "extends", "expected a scenario name or path (a string)")
    a.write_text('extends = "paper-sim"\n[defaults]\nsigma = "high"\n')
    assert_names(failure(a, build=False), a, "defaults.sigma", "expected a number")


def test_extends_of_a_valid_base_builds_the_base_team(tmp_path: Path) -> None:
    a = write(tmp_path, 'extends = "paper-sim"\nduration = 2.0\n', name="a.toml")
    scenario = load_scenario(a)
    assert (scenario.name, scenario.duration) == ("a", 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert [m.name for m in scenario.build_team().members] == ["L1", "L2", "L3", "F"]


def test_a_long_extends_chain_is_refused(tmp_path: Path) -> None:
    for i in range(40):
        (tmp_path / f"s{i}.toml").write_text(f'extends = "s{i + 1}.toml"\n')
    (tmp_path / "s40.toml").write_text('extends = "paper-sim"\n')
    error = failure(tmp_path / "s0.toml", build=False, named=tmp_path / "s32.toml")
    assert_names(error, tmp_path / "s32.toml", "extends", "more than 32 bases")


def test_load_scenario_of_a_number() -> None:
    with pytest.raises(ScenarioError, match="not a scenario name or path"):
        load_scenario(5)  # type: ignore[arg-type]


# ------------------------------------------------------------------ the same values through the Python API
def _robot() -> Any:
    from robot_containment.model.robot import Robot

    return Robot.from_urdf(URDF_DIR / "sim_follower.urdf", "tip", "xz")


def _controller(**kwargs: Any) -> Any:
    from robot_containment.control.controller import Controller

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        return Controller(_robot(), **kwargs)


def test_controller_refuses_a_huge_sigma_with_its_own_error() -> None:
    with pytest.raises(ConfigurationError):
        _controller(sigma=1e308)


def test_controller_refuses_a_huge_lambda_with_its_own_error() -> None:
    with pytest.raises(ConfigurationError):
        _controller(lam=1e308)


def test_controller_refuses_a_huge_guard_gain_with_its_own_error() -> None:
    from robot_containment.control.controller import JointLimitGuard

    with pytest.raises(ConfigurationError):
        _controller(limit_guard=JointLimitGuard(gain=1e308), sigma=10.0)


def test_controller_refuses_a_huge_singularity_threshold_with_its_own_error() -> None:
    from robot_containment.control.controller import SingularityPolicy

    with pytest.raises(ConfigurationError):
        _controller(singularity=SingularityPolicy(threshold=1e308))


def test_blended_weights_refuse_times_whose_difference_overflows() -> None:
    from robot_containment.team.weights import BlendedWeights

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(ConfigurationError):
            BlendedWeights([1.0, 0.0], [0.0, 1.0], -1e308, 1e308)


def test_a_minimum_jerk_step_too_short_to_sample_is_refused() -> None:
    from robot_containment.control.references import MinimumJerk

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(ConfigurationError):
            MinimumJerk([[0.0], [1.0]], [0.0, 1e-300]).sample(0.5e-300)


def test_simulate_refuses_a_step_count_that_overflows() -> None:
    from robot_containment.sim.loop import simulate

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        team = load_scenario("paper-sim").build_team()
    with pytest.raises(ConfigurationError):
        simulate(team, 1e308, 1e-10)


def test_the_scenario_keeps_those_values_away_from_the_controller(tmp_path: Path) -> None:
    """The values refused by the Python API above are refused by the scenario too, naming the key."""
    for line, key in [("sigma = 1e308", "follower.sigma"), ("lam = 1e308", "follower.lam"),
                      ("limit_guard = { gain = 1e308 }", "follower.limit_guard.gain"),
                      ("singularity = { threshold = 1e308 }", "follower.singularity.threshold"),
                      ("singularity = { max_damping = 1e308 }", "follower.singularity.max_damping")]:
        path = write(tmp_path, BASE.replace("weights = [0.5, 0.5]", f"weights = [0.5, 0.5]\n{line}", 1))
        assert_names(failure(path), path, key, "beyond the range")
