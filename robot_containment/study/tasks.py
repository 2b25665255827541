"""The task of one study point: rebuild the team from plain data inside the worker, run it, return its metrics.

Only plain data crosses the process boundary (`PointTask`: the scenario table, the overrides and the
point's parameters; the returned dict of numbers and strings), never a built robot, controller or
anything holding raw addresses, sockets or viewers. The run writes no files and opens no viewer.

Metric names (R is a robot's name; lengths in m, times in s, torques in N m):

- ``R.error_final``, ``R.error_at_<t>s`` (the summary's times), ``R.error_rms_second_half``,
  ``R.error_max_second_half``: the tracking error |e| (the follower's: containment error |e_F|);
- ``R.max_commanded_torque``, ``R.saturated_fraction`` (largest over joints), ``R.first_unsaturated_s``,
  ``R.joint_limit_violation`` [rad], ``R.min_manipulability``, ``R.stability_margin_after_1s``
  (bound (10) minus phi_max after t = 1 s; negative: (10) violated);
- per follower F: ``F.hull_distance_final``, ``F.hull_distance_max_after_1s``,
  ``F.hull_distance_rms_second_half`` (distance to the leaders' convex hull), ``F.within_1mm_of_hull_from_s``
  (NaN: never stays within 1 mm), ``F.outside_hull_final`` (more than 1 mm from the hull at the end),
  ``F.containment_error_final``, ``F.closed_form_distance_final``;
- per adaptive robot: ``R.adaptation_pulls`` (updates whose projection needed its fallback pull),
  ``R.V_a_final``, ``R.V_a_min``, ``R.V_a_max_rise`` [J] (its storage V_a, NaN where the plant's
  values are not known), ``R.adaptation_failed`` (its run has the ``adaptation`` flag);
- ``balance_residual_max``, ``balance_residual_relative`` (storage-function balance, docs/specification.rst, "The law"),
  ``accuracy_ok``, ``V_final``;
- ``wall_time_s`` (simulation only), ``status`` ("ok" or "failed"), ``error``, ``n_warnings``, ``warnings``
  (while building and running), ``flags`` (the summary's flags: a violated bound (10), an inaccurate run).
"""

from __future__ import annotations

import math
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..analysis.metrics import HULL_TOLERANCE as HULL_TOLERANCE_M  # [m] "outside the hull": farther than this

ROBOT_METRICS = ("error_final", "error_rms_second_half", "error_max_second_half", "max_commanded_torque",
                 "saturated_fraction", "first_unsaturated_s", "joint_limit_violation", "min_manipulability",
                 "stability_margin_after_1s")
FOLLOWER_METRICS = ("hull_distance_final", "hull_distance_max_after_1s", "hull_distance_rms_second_half",
                    "within_1mm_of_hull_from_s", "outside_hull_final", "containment_error_final",
                    "closed_form_distance_final")
ADAPTIVE_METRICS = ("adaptation_pulls", "V_a_final", "V_a_min", "V_a_max_rise", "adaptation_failed")
TEAM_METRICS = ("balance_residual_max", "balance_residual_relative", "accuracy_ok", "V_final")
ALWAYS = ("status", "error", "wall_time_s", "n_warnings", "warnings", "flags")


@dataclass(frozen=True)
class PointTask:
    """What a worker receives for one point (plain, picklable data).

    Attributes:
        key: The point's hash (see `points.point_key`).
        scenario_table: The scenario's table (`extends` resolved, see `Study.scenario_table`).
        scenario_path: Where its file is (relative URDF paths resolve against its folder).
        overrides: The study's common overrides, as (dotted key, value) pairs.
        params: The point's parameters, as (dotted key, value) pairs.
        package_version: The client's package version (the worker refuses another).
        shipped_name: The scenario's shipped name ("" if not shipped): the worker then resolves the
            scenario's relative paths against its own installed copy.
    """

    key: str
    scenario_table: dict[str, Any]
    scenario_path: str
    overrides: tuple[tuple[str, Any], ...]
    params: tuple[tuple[str, Any], ...]
    package_version: str = __version__
    shipped_name: str = ""


def run_point(task: PointTask) -> dict[str, Any]:
    """Run one point and return its metrics; a failure is returned as status "failed", never raised.

    Args:
        task: The point.

    Returns:
        ``{"key": ..., "metrics": {name: value}}`` with every name of the module docstring (NaN when
        unknown), ``status`` "ok" or "failed" and ``error`` the failure's message ("" when ok).
    """
    from ..scenario.loading import parse_scenario
    from ..scenario.running import run_scenario
    from .points import scenario_data

    try:
        if task.package_version != __version__:
            raise RuntimeError(f"this worker has robot_containment {__version__}, the client {task.package_version}; "
                               "install the same version on every worker")
        data = scenario_data(task.scenario_table, dict(task.overrides), dict(task.params))
        scenario = parse_scenario(data, _scenario_path(task))
        outcome = run_scenario(scenario)
        metrics = outcome_metrics(outcome)
    except Exception as exc:
        message = f"{type(exc).__name__}: {exc}"
        frame = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        if frame is not None and not isinstance(exc, _package_errors()):
            message += f" (at {Path(frame.filename).name}:{frame.lineno})"
        metrics = failed_metrics(message)
    return {"key": task.key, "metrics": metrics}


def failed_metrics(message: str) -> dict[str, Any]:
    """The metrics of a point that could not run.

    Args:
        message: Why (names the exception).

    Returns:
        status "failed", the message, and empty values for the other always-present columns.
    """
    return {"status": "failed", "error": message, "wall_time_s": math.nan, "n_warnings": 0, "warnings": "", "flags": ""}


def _scenario_path(task: PointTask) -> Path:
    if task.shipped_name:
        from ..scenario.loading import shipped_scenarios

        return shipped_scenarios().get(task.shipped_name, Path(task.scenario_path))
    return Path(task.scenario_path)


def _package_errors() -> tuple[type[BaseException], ...]:
    from ..errors import RobotContainmentError

    return (RobotContainmentError,)


def _second_half(t: np.ndarray) -> np.ndarray:
    return t >= 0.5 * t[-1]


def outcome_metrics(outcome: Any) -> dict[str, Any]:
    """The metrics of a finished run (see the module docstring for the names).

    Args:
        outcome: A `RunOutcome` of `run_scenario`.

    Returns:
        ``{name: value}`` (floats, ints, bools, strings).
    """
    result, summary = outcome.result, outcome.summary
    t = result.t
    late = _second_half(t)
    out: dict[str, Any] = {}
    per_follower = outcome.containment  # analysis.summary.containment, computed once by run_scenario
    for log, robot in zip(result.robots, summary["robots"]):
        name = log.name
        norms = np.linalg.norm(log.e, axis=1)
        out[f"{name}.error_final"] = float(norms[-1])
        for time_s, value in robot["error_norm_at"].items():
            out[f"{name}.error_at_{time_s}s"] = float(value)
        out[f"{name}.error_rms_second_half"] = float(np.sqrt(np.mean(norms[late] ** 2)))
        out[f"{name}.error_max_second_half"] = float(norms[late].max())
        out[f"{name}.max_commanded_torque"] = float(max(robot["max_abs_commanded_torque"]))
        out[f"{name}.saturated_fraction"] = float(max(robot["saturated_fraction"]))
        first = [v for v in robot["first_unsaturated_s"] if v is not None]
        out[f"{name}.first_unsaturated_s"] = float(max(first)) if len(first) == len(robot["first_unsaturated_s"]) else math.nan
        out[f"{name}.joint_limit_violation"] = float(max(robot["joint_limit_violation_max"]))
        out[f"{name}.min_manipulability"] = float(robot["min_manipulability"])
        after = robot["stability_bound"]["after_1s"]
        out[f"{name}.stability_margin_after_1s"] = float(after["bound"] - after["phi_max"])
        adapted = robot.get("adaptation")
        if adapted is not None:
            out[f"{name}.adaptation_pulls"] = int(adapted["pulls"])
            for key in ("V_a_final", "V_a_min", "V_a_max_rise"):
                out[f"{name}.{key}"] = math.nan if adapted[key] is None else float(adapted[key])
            out[f"{name}.adaptation_failed"] = any(f["kind"] == "adaptation" and f["robot"] == name for f in summary["flags"])
        if name in per_follower:
            cont = per_follower[name]
            dist = cont["hull_distance"]
            out[f"{name}.hull_distance_final"] = float(dist[-1])
            after_1s = cont["hull_distance_max_after_1s"]
            out[f"{name}.hull_distance_max_after_1s"] = math.nan if after_1s is None else float(after_1s)
            out[f"{name}.hull_distance_rms_second_half"] = float(np.sqrt(np.mean(dist[late] ** 2)))
            settle = cont["within_1mm_of_hull_from_s"]
            out[f"{name}.within_1mm_of_hull_from_s"] = math.nan if settle is None else float(settle)
            out[f"{name}.outside_hull_final"] = bool(dist[-1] > HULL_TOLERANCE_M)
            out[f"{name}.containment_error_final"] = float(cont["containment_error_final"])
            out[f"{name}.closed_form_distance_final"] = float(cont["closed_form_distance_final"])
    storage = summary["storage_function"]
    out["balance_residual_max"] = float(storage["balance_residual_max"])
    out["balance_residual_relative"] = float(storage["balance_residual_relative"])
    out["accuracy_ok"] = bool(summary["accuracy"]["ok"])
    out["V_final"] = float(storage["V_final"])
    messages = list(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in outcome.warnings))
    out.update(status="ok", error="", wall_time_s=float(outcome.wall_time_s), n_warnings=len(outcome.warnings),
               warnings=" | ".join(messages), flags=" | ".join(f"{f['kind']}: {f['message']}" for f in summary["flags"]))
    return out


def metric_names(robots: list[Any]) -> list[str]:
    """Every metric name a study of these robots produces (per-time errors as ``R.error_at_*s``).

    Args:
        robots: `points.RobotInfo` objects (their `name` and `role`).

    Returns:
        The names, per robot first.
    """
    names = [f"{r.name}.{m}" for r in robots for m in ROBOT_METRICS]
    names += [f"{r.name}.error_at_*s" for r in robots]
    names += [f"{r.name}.{m}" for r in robots if r.role == "follower" for m in FOLLOWER_METRICS]
    names += [f"{r.name}.{m}" for r in robots for m in ADAPTIVE_METRICS]  # present for adaptive robots
    return names + list(TEAM_METRICS) + list(ALWAYS)
