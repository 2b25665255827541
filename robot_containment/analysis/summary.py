"""The summary of a run (`summary.json`, docs/specification.rst, "What a run reports"): numbers and flags, no warnings.

Per robot: errors at fixed times, torques, saturation, joint ranges and limit violations, the
limit guard's activity, the bound (10), the verdict (`verdict.py`: fine, cannot hold, saturates).
Per follower: the distance to the leaders' convex hull (degenerate hulls exact) and to its
closed-form point (I - A_FF)^-1 A_FL X_L, and when it stays within 1 mm. The storage function
and the accuracy verdict (`storage.py`). `flags` lists what a reader must know (an arm that
cannot hold or saturates, a joint past its limit, an adaptive law whose guarantee failed, an
inaccurate run); `notes` what qualifies the guarantees (the paper's sufficient condition (10)
not met, an adaptive storage that rose on the way), as data.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..team.graph import closed_form_points, coupling_matrices
from .adaptation import adaptation_flag, adaptation_note, adaptation_summary
from .metrics import HULL_TOLERANCE, first_unsaturated, hull_distance, settle_time
from .stability import stability_bounds
from .storage import accuracy
from .verdict import condition_note, robot_verdict

if TYPE_CHECKING:
    from ..sim.result import Result, RobotLog

SUMMARY_TIMES = (0.0, 1.0, 2.0, 5.0, 10.0, 20.0)  # [s] times of `error_norm_at`
LIMIT_TOLERANCE = 0.01  # [rad or m] a joint this far past its URDF limit is flagged


def limit_violation(log: RobotLog) -> tuple[np.ndarray, int, str]:
    """How far each joint went past its URDF limits over the run [rad or m] (0 inside them), the
    index of the worst joint and its name ("#<j + 1>" when the log has no joint names)."""
    violation = np.maximum(np.maximum(log.lower_limit - log.q.min(axis=0), log.q.max(axis=0) - log.upper_limit), 0.0)
    j = int(np.argmax(violation))
    return violation, j, log.joint_names[j] if log.joint_names else f"#{j + 1}"


def _error_norm_at(t: np.ndarray, e: np.ndarray) -> dict[str, float]:
    norms = np.linalg.norm(e, axis=1)
    out = {}
    for time in SUMMARY_TIMES:
        if time <= t[-1] + 1e-12:
            out[f"{time:g}"] = float(norms[int(np.argmin(np.abs(t - time)))])
    out[f"{t[-1]:g}"] = float(norms[-1])
    return out


def closed_form_targets(result: Result) -> dict[str, np.ndarray]:
    """Per follower, (I - A_FF(t))^-1 A_FL(t) X_L(t) at every logged step (from the logged weights)."""
    leaders = [r.name for r in result.leaders]
    followers = [r.name for r in result.followers]
    if not followers:
        return {}
    rows, m = len(result.t), result.leaders[0].X.shape[1]
    A_FL, A_FF = coupling_matrices(leaders, followers, result.neighbours, result.weights)
    X_L = np.stack([r.X for r in result.leaders], axis=1)  # (rows, leaders, m)
    targets = closed_form_points(A_FL, A_FF, X_L)
    assert targets.shape == (rows, len(followers), m)
    return {name: targets[:, i] for i, name in enumerate(followers)}


def containment(result: Result) -> dict[str, dict[str, Any]]:
    """Per follower: hull distance over time (array), its final value, the time from which it stays
    within 1 mm, the containment error, and the distance to the closed-form point."""
    if not result.followers:
        return {}
    vertices = np.stack([log.X for log in result.leaders], axis=1)
    targets = closed_form_targets(result)
    t = result.t
    out = {}
    for log in result.followers:
        dist = hull_distance(log.X, vertices)
        closed = np.linalg.norm(log.X - targets[log.name], axis=1)
        out[log.name] = {
            "hull_distance": dist,
            "hull_distance_final": float(dist[-1]),
            "hull_distance_max_after_1s": float(dist[t >= 1.0].max()) if t[-1] >= 1.0 else None,
            "within_1mm_of_hull_from_s": settle_time(t, dist, HULL_TOLERANCE),
            "containment_error_final": float(np.linalg.norm(log.e[-1])),
            "closed_form_distance_final": float(closed[-1]),
            "closed_form_distance_max_after_10s": float(closed[t >= 10.0].max()) if t[-1] >= 10.0 else None,
        }
    return out


def summarize(result: Any, team: Any, scenario_name: str, wall_time_s: float) -> dict[str, Any]:
    """The `summary.json` content (module docstring)."""
    return summarize_with_containment(result, team, scenario_name, wall_time_s)[0]


def summarize_with_containment(result: Any, team: Any, scenario_name: str,
                               wall_time_s: float) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """`summarize`, and the per-follower `containment` data it was made from (with the hull
    distance at every logged step, which `summary.json` leaves out)."""
    t = result.t
    robots = []
    flags: list[dict[str, Any]] = []
    notes: list[dict[str, Any]] = []
    for member, log in zip(team.members, result.robots):
        saturated = member.controller.saturation.saturated(log.tau_cmd)
        violation, j, joint = limit_violation(log)
        bound, bound_after = stability_bounds(member, log, t, after=(0.0, min(1.0, float(t[-1]))))
        holding = robot_verdict(member, log, t, saturated)
        if holding["kind"] != "fine":
            flags.append({"kind": holding["kind"], "robot": log.name, "message": holding["message"]})
        note = condition_note(log.name, bound_after)
        if note is not None:
            notes.append({"kind": "condition_10", "robot": log.name, "message": note})
        if violation.max() > LIMIT_TOLERANCE:
            flags.append({"kind": "joint_limit", "robot": log.name, "message": (
                f"robot '{log.name}': joint '{joint}' went {violation[j]:.3g} rad past its URDF limit")})
        active = log.limit_active != 0
        switches = int(np.count_nonzero(np.any(active[1:] != active[:-1], axis=1))) if len(t) > 1 else 0
        robots.append(
            {
                "name": log.name,
                "role": log.role,
                "dof": int(log.q.shape[1]),
                "error_norm_at": _error_norm_at(t, log.e),
                "max_abs_commanded_torque": np.abs(log.tau_cmd).max(axis=0).tolist(),
                "max_abs_applied_torque": np.abs(log.tau_applied).max(axis=0).tolist(),
                "torque_limit": log.torque_limit.tolist(),
                "saturated_fraction": saturated.mean(axis=0).tolist(),
                "first_unsaturated_s": first_unsaturated(t, saturated),
                "q_min": log.q.min(axis=0).tolist(),
                "q_max": log.q.max(axis=0).tolist(),
                "joint_limit_violation_max": violation.tolist(),
                "limit_guard_active_fraction": active.mean(axis=0).tolist(),
                "limit_guard_switches": switches,
                "min_manipulability": float(log.manipulability.min()),
                "max_damping": float(log.damping.max()),
                "stability_bound": {"phi_max": bound["phi_max"], "bound": bound["bound"], "details": bound,
                                    "after_1s": bound_after},
                "verdict": holding,
            }
        )
        adapted = adaptation_summary(log, t)
        if adapted is not None:
            robots[-1]["adaptation"] = adapted
            failed, rose = adaptation_flag(log.name, adapted), adaptation_note(log.name, adapted)
            if failed is not None:
                flags.append({"kind": "adaptation", "robot": log.name, "message": failed})
            elif rose is not None:
                notes.append({"kind": "adaptation_rise", "robot": log.name, "message": rose})
    V, residual = result.V, result.balance_residual
    verdict = accuracy(result)
    if not verdict.ok:
        flags.append({"kind": "accuracy", "robot": None,
                      "message": verdict.message(result.dt, result.control_period is not None)})
    per_follower = containment(result)
    summary: dict[str, Any] = {
        "scenario": scenario_name,
        "duration_s": float(t[-1]),
        "dt_s": result.dt,
        "integrator": result.integrator,
        "control_period_s": result.control_period,
        "wall_time_s": wall_time_s,
        "steps": int(round(t[-1] / result.dt)),
        "log_every": result.log_every,
        "robots": robots,
        "storage_function": {
            "V0": float(V[0]),
            "V_final": float(V[-1]),
            "max_increase": float(np.max(V - np.minimum.accumulate(V))),
            "balance_residual_max": float(np.abs(residual).max()),
            "balance_residual_relative": verdict.relative,
            "limit_guard_jumps": float(result.storage_jumps[-1] - result.storage_jumps[0]),
        },
        "accuracy": verdict.as_dict(),
        "followers": {name: {k: v for k, v in c.items() if k != "hull_distance"} for name, c in per_follower.items()},
        "flags": flags,
        "notes": notes,
    }
    if len(per_follower) == 1:
        only = next(iter(per_follower.values()))
        summary["containment"] = {k: only[k] for k in ("hull_distance_final", "hull_distance_max_after_1s",
                                                       "within_1mm_of_hull_from_s", "containment_error_final")}
    return summary, per_follower
