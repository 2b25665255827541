"""Run metrics (SPEC section 6): hull distance, storage-function balance, bound (10), summary."""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np

from ..errors import StabilityBoundWarning
from ..model.robot import Robot

SUMMARY_TIMES = (0.0, 1.0, 2.0, 5.0, 10.0, 20.0)  # [s] times of `error_norm_at`
HULL_TOLERANCE = 1e-3  # [m] "within 1 mm of the hull"


# ----------------------------------------------------------------- gravity / Jacobian bounds
def sample_configurations(robot: Robot, count: int = 512, seed: int = 0) -> np.ndarray:
    """q = 0 (clipped into the limits) and `count` configurations uniform in the joint limits
    (wide limits cut to +-pi), from a fixed seed."""
    rng = np.random.default_rng(seed)
    lower = np.maximum(robot.lower_limits, -np.pi)
    upper = np.minimum(robot.upper_limits, np.pi)
    samples = rng.uniform(lower, upper, size=(count, robot.dof))
    return np.vstack([np.clip(np.zeros(robot.dof), lower, upper), samples])


def max_gravity_torque(robot: Robot, configurations: np.ndarray | None = None) -> np.ndarray:
    """Omega_i: the largest |G_i(q)| [N m] over `configurations` (default `sample_configurations`)."""
    qs = sample_configurations(robot) if configurations is None else configurations
    return np.max(np.abs([robot.gravity(q) for q in qs]), axis=0)


def max_jacobian_entry(robot: Robot, configurations: np.ndarray) -> float:
    """J_max = max |J_ji| over `configurations`."""
    return float(max(np.abs(robot.task_jacobian(q)).max() for q in configurations))


# ----------------------------------------------------------------- convex hull distance
def hull_distance(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Distance from each point p_k to the convex hull of the vertices V_k, exact for degenerate hulls.

    points: (T, d); vertices: (T, n, d). The closest point of conv(V) to p lies in the relative
    interior of a face spanned by <= d + 1 affinely independent vertices (Caratheodory). For every
    such subset S the projection of p on aff(S) is computed; it is feasible when its barycentric
    coordinates are >= 0, and the smallest feasible distance is the answer. Single vertices are
    always feasible, so points, segments and flat polygons in 3-D need no special case.
    """
    points = np.asarray(points, dtype=float)
    vertices = np.asarray(vertices, dtype=float)
    T, n, d = vertices.shape
    best = np.full(T, np.inf)
    for size in range(1, min(n, d + 1) + 1):
        for subset in itertools.combinations(range(n), size):
            base = vertices[:, subset[0]]
            if size == 1:
                dist = np.linalg.norm(points - base, axis=1)
                best = np.minimum(best, dist)
                continue
            D = vertices[:, subset[1:]] - base[:, None, :]  # (T, size-1, d)
            G = D @ np.swapaxes(D, 1, 2)  # Gram (T, k, k)
            rhs = D @ (points - base)[:, :, None]
            scale = np.einsum("tii->t", G)
            det = np.linalg.det(G)
            independent = det > 1e-12 * np.maximum(scale, 1e-300) ** (size - 1)
            if not np.any(independent):
                continue
            coef = np.zeros((T, size - 1))
            coef[independent] = np.linalg.solve(G[independent], rhs[independent])[:, :, 0]
            bary_first = 1.0 - coef.sum(axis=1)
            feasible = independent & np.all(coef >= -1e-12, axis=1) & (bary_first >= -1e-12)
            projection = base + np.einsum("tk,tkd->td", coef, D)
            dist = np.linalg.norm(points - projection, axis=1)
            best = np.where(feasible, np.minimum(best, dist), best)
    return best


def hull_polygon(points: np.ndarray) -> list[int]:
    """Indices of the 2-D convex hull's vertices in counter-clockwise order (monotone chain).
    Collinear points give the two ends of the segment, coincident points a single index."""
    order = sorted(range(len(points)), key=lambda i: (points[i][0], points[i][1]))

    def cross(o, a, b):
        pa, pb, po = points[a], points[b], points[o]
        return (pa[0] - po[0]) * (pb[1] - po[1]) - (pa[1] - po[1]) * (pb[0] - po[0])

    lower: list[int] = []
    for i in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], i) <= 1e-15:
            lower.pop()
        lower.append(i)
    upper: list[int] = []
    for i in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], i) <= 1e-15:
            upper.pop()
        upper.append(i)
    hull = lower[:-1] + upper[:-1]
    if not hull or np.allclose(points[hull], points[hull[0]]):
        return [order[0]]
    return hull


def hull_edges(points: np.ndarray) -> list[tuple[int, int]]:
    """Edges (index pairs) of the convex hull of 2-D or 3-D points; degenerate hulls give a
    polygon in their plane, a segment or nothing (a point)."""
    points = np.asarray(points, dtype=float)
    centred = points - points.mean(axis=0)
    _, singular, basis = np.linalg.svd(centred, full_matrices=False)
    rank = int(np.sum(singular > 1e-9 * max(1.0, singular.max(initial=0.0))))
    if rank <= 2:
        flat = centred @ basis[:2].T if points.shape[1] > 2 or rank < 2 else points
        if flat.shape[1] < 2:
            flat = np.column_stack([flat, np.zeros(len(flat))])
        ring = hull_polygon(flat)
        if len(ring) == 1:
            return []
        if len(ring) == 2:
            return [(ring[0], ring[1])]
        return [(ring[i], ring[(i + 1) % len(ring)]) for i in range(len(ring))]
    from scipy.spatial import ConvexHull

    edges = set()
    for simplex in ConvexHull(points).simplices:
        for a, b in ((0, 1), (1, 2), (2, 0)):
            edges.add(tuple(sorted((int(simplex[a]), int(simplex[b])))))
    return sorted(edges)


def settle_time(t: np.ndarray, values: np.ndarray, tolerance: float) -> float | None:
    """The time after which values stay <= tolerance until the end (None if the last one is above)."""
    above = np.flatnonzero(values > tolerance)
    if above.size == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return None
    return float(t[above[-1] + 1])


def first_unsaturated(t: np.ndarray, saturated: np.ndarray) -> list[float]:
    """Per joint: the time after which it never saturates again (0 if never saturated)."""
    out = []
    for column in saturated.T:
        idx = np.flatnonzero(column)
        out.append(0.0 if idx.size == 0 else float(t[min(idx[-1] + 1, len(t) - 1)]))
    return out


# ----------------------------------------------------------------- stability bound (10)
def stability_bounds(member, log, t: np.ndarray, after: tuple[float, ...] = (0.0,),
                     configurations: np.ndarray | None = None) -> list[dict]:
    """The right side of (10): (B_min - Omega_max - Upsilon) / (epsilon varpi_max J_max N_max),
    one dict per start time in `after`.

    Omega_max and J_max over sampled configurations and the run's (computed once); Upsilon is the
    supremum over t >= after of max_i |(M zetadot + C zeta - J^T Lambda edot)_i| along the run
    (SPEC typo 10).
    """
    controller, robot = member.controller, member.robot
    qs = sample_configurations(robot) if configurations is None else configurations
    qs = np.vstack([qs, log.q[:: max(1, len(t) // 200)]])
    omega = float(max_gravity_torque(robot, qs).max())
    j_max = max_jacobian_entry(robot, qs)
    p = controller.nonlinearity
    denominator = robot.task_dim * p.slope_bound * j_max * p.bound
    b_min, phi_max = float(controller.torque_limit.min()), float(controller.phi.max())
    bounds = []
    for start in after:
        mask = t >= start
        upsilon = float(log.upsilon[mask].max()) if np.any(mask) else math.nan
        bound = (b_min - omega - upsilon) / denominator
        bounds.append({
            "phi_max": phi_max,
            "bound": bound,
            "after_s": start,
            "B_min": b_min,
            "Omega_max": omega,
            "Upsilon": upsilon,
            "J_max": j_max,
            "satisfied": bool(phi_max < bound),
        })
    return bounds


# ----------------------------------------------------------------- summary
def _error_norm_at(t: np.ndarray, e: np.ndarray) -> dict[str, float]:
    norms = np.linalg.norm(e, axis=1)
    out = {}
    for time in SUMMARY_TIMES:
        if time <= t[-1] + 1e-12:
            out[f"{time:g}"] = float(norms[int(np.argmin(np.abs(t - time)))])
    out[f"{t[-1]:g}"] = float(norms[-1])
    return out


def containment(result) -> dict | None:
    """Follower distance to the leaders' hull over time and when it stays within 1 mm."""
    follower = result.follower
    if follower is None:
        return None
    vertices = np.stack([log.X for log in result.leaders], axis=1)
    dist = hull_distance(follower.X, vertices)
    return {
        "hull_distance": dist,
        "hull_distance_final": float(dist[-1]),
        "hull_distance_max_after_1s": float(dist[result.t >= 1.0].max()) if result.t[-1] >= 1.0 else None,
        "within_1mm_of_hull_from_s": settle_time(result.t, dist, HULL_TOLERANCE),
        "containment_error_final": float(np.linalg.norm(follower.e[-1])),
    }


def summarize(result, team, scenario_name: str, wall_time_s: float) -> dict:
    """The `summary.json` content (SPEC section 6; issue keys)."""
    t = result.t
    robots = []
    for member, log in zip(team.members, result.robots):
        saturated = np.abs(log.tau_cmd) > log.torque_limit
        lower, upper = log.lower_limit, log.upper_limit
        violation = np.maximum(np.maximum(lower - log.q.min(axis=0), log.q.max(axis=0) - upper), 0.0)
        bound, bound_after = stability_bounds(member, log, t, after=(0.0, min(1.0, float(t[-1]))))
        if not bound_after["satisfied"]:
            warnings.warn(
                f"robot '{log.name}': phi_max = {bound_after['phi_max']} violates the stability condition (10) "
                f"(bound {bound_after['bound']:.3g} after t = 1 s); lower phi or raise the torque limit",
                StabilityBoundWarning,
                stacklevel=2,
            )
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
                "min_manipulability": float(log.manipulability.min()),
                "max_damping": float(log.damping.max()),
                "stability_bound": {"phi_max": bound["phi_max"], "bound": bound["bound"], "details": bound,
                                    "after_1s": bound_after},
            }
        )
    V, residual = result.V, result.balance_residual
    cont = containment(result)
    summary = {
        "scenario": scenario_name,
        "duration_s": float(t[-1]),
        "dt_s": result.dt,
        "integrator": result.integrator,
        "control_period_s": result.control_period,
        "wall_time_s": wall_time_s,
        "steps": len(t) - 1,
        "robots": robots,
        "storage_function": {
            "V0": float(V[0]),
            "V_final": float(V[-1]),
            "max_increase": float(np.max(V - np.minimum.accumulate(V))),
            "balance_residual_max": float(np.abs(residual).max()),
        },
    }
    if cont is not None:
        summary["containment"] = {k: v for k, v in cont.items() if k != "hull_distance"}
    return summary
