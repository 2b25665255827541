"""Figures of a run: the analogues of the paper's Fig. 1a/1b and Fig. 2a/2b/2c, and V(t).

Planar tasks (task dimension 2) give the four figures of the paper's kind::

    task_space.png        desired and actual paths, the leaders' hull at a few instants (Fig. 1a/2a)
    errors.png            error components and |e| of every robot                     (Fig. 1b/2b)
    follower_torques.png  each follower's commanded and applied torques, the bounds   (Fig. 2c)
    storage_function.png  V(t) of (11) and the balance residual of (15)
    adaptation.png        with adaptive controllers: the estimates and V_a (`viz/adaptation.py`)

Spatial tasks (task dimension 3) replace task_space.png by three projections (x-y, x-z, y-z)
and a 3-D view, and add::

    hull_snapshots.png    at a few instants, per projection: the outline of the leaders' hull
                          (the 2-D convex hull of the projected leader points) and the followers
    hull_distance.png     each follower's distance to the leaders' hull over time (`hull_distance`)

Any number of followers: `[r for r in result.robots if r.role == "follower"]`.

Figures are `matplotlib.figure.Figure` objects (no pyplot state, no backend switch: they
render with Agg when saved). Every artist that carries data gets a `gid` ("hull:<panel>:<t>",
"hull_distance:<follower>", ...), so that tests can read back what was drawn.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import mpl_toolkits.mplot3d  # noqa: F401  (registers the "3d" projection)
import numpy as np
from matplotlib.figure import Figure

from ..analysis.metrics import HULL_TOLERANCE, hull_distance, hull_edges, hull_polygon
from ..sim.result import Result, RobotLog
from .adaptation import adaptation_figure
from .palette import role_colors

HULL_TIMES = (0.0, 2.0, 5.0, 10.0, 20.0)  # [s] instants of the hull snapshots
PROJECTIONS = ((0, 1), (0, 2), (1, 2))  # x-y, x-z, y-z
AXIS_NAMES = "xyz"


def _followers(result: Result) -> list[RobotLog]:
    return [r for r in result.robots if r.role == "follower"]


def _leaders(result: Result) -> list[RobotLog]:
    return [r for r in result.robots if r.role == "leader"]


def _colors(result: Result) -> dict[str, tuple[float, ...]]:
    """Each robot's colour: leaders and followers numbered in order of appearance."""
    return dict(zip((log.name for log in result.robots), role_colors([log.role for log in result.robots])))


def hull_times(result: Result, times: Sequence[float] = HULL_TIMES) -> list[float]:
    """The snapshot instants [s] within the run, the final time added when it is not among them."""
    end = float(result.t[-1])
    chosen = [float(t) for t in times if t <= end + 1e-12]
    if not chosen or end - chosen[-1] > 1e-9 * max(end, 1.0):
        chosen.append(end)
    return chosen


def step_at(result: Result, time: float) -> int:
    """The index of the logged step nearest to `time` [s]."""
    return int(np.argmin(np.abs(result.t - time)))


def hull_outline(points: np.ndarray) -> np.ndarray:
    """The closed outline of the 2-D convex hull of points (a segment or a point when degenerate).

    Args:
        points: (n, 2) points.

    Returns:
        (m + 1, 2) vertices in counter-clockwise order, the first repeated at the end.
    """
    points = np.asarray(points, dtype=float)
    ring = hull_polygon(points)
    return points[ring + ring[:1]]


def leader_vertices(result: Result) -> np.ndarray:
    """The leaders' task points per step, (N + 1, n_leaders, task dimension)."""
    return np.stack([log.X for log in _leaders(result)], axis=1)


# ---------------------------------------------------------------------- planar
def task_space_figure(result: Result, title: str, hull_times_s: Sequence[float] = HULL_TIMES) -> Figure:
    """Fig. 1a / 2a: desired and actual task-space paths, the leaders' hull at several instants.

    Args:
        result: A run with a 2-D task.
        title: The figure's title.
        hull_times_s: [s] Instants of the hull outlines.

    Returns:
        The matplotlib figure.
    """
    fig = Figure(figsize=(7.5, 6.5))
    ax = fig.subplots()
    colors = _colors(result)
    for log in _leaders(result):
        color = colors[log.name]
        ax.plot(log.X_ref[:, 0], log.X_ref[:, 1], "--", color=color, lw=1.0, label=f"{log.name} desired")
        ax.plot(log.X[:, 0], log.X[:, 1], "-", color=color, lw=1.4, label=f"{log.name} actual")
        ax.plot(*log.X[0, :2], "o", color=color, ms=6)
    followers = _followers(result)
    for log in followers:
        color = colors[log.name]
        ax.plot(log.X[:, 0], log.X[:, 1], "-", color=color, lw=1.6, label=f"{log.name} (follower)", gid=f"path:{log.name}")
        ax.plot(*log.X[0, :2], "*", color=color, ms=14, label=f"{log.name} at t = 0")
    for j, time in enumerate(h for h in hull_times_s if h <= result.t[-1] + 1e-12):
        k = step_at(result, time)
        polygon = hull_outline(np.array([log.X[k, :2] for log in _leaders(result)]))
        ax.plot(polygon[:, 0], polygon[:, 1], ":", color="0.35", lw=1.2, label="leaders' hull" if j == 0 else None,
                gid=f"hull:xy:{time:g}")
        for i, log in enumerate(followers):
            ax.plot(*log.X[k, :2], "x", color=colors[log.name], ms=7)
            if i == 0:
                ax.annotate(f"t = {time:g} s", (log.X[k, 0], log.X[k, 1]), textcoords="offset points", xytext=(6, 4), fontsize=8)
    ax.set_xlabel("task coordinate x [m]")
    ax.set_ylabel("task coordinate y [m]")
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------- spatial
def _projection_label(axes: tuple[int, int]) -> str:
    return AXIS_NAMES[axes[0]] + AXIS_NAMES[axes[1]]


def task_space_3d_figure(result: Result, title: str) -> Figure:
    """Spatial tasks: the paths in the x-y, x-z and y-z projections and in a 3-D view.

    Desired (dashed) and actual paths of the leaders, the followers' paths, the start points,
    and the leaders' hull at the final instant (its outline in each projection, its edges in 3-D).

    Args:
        result: A run with a 3-D task.
        title: The figure's title.

    Returns:
        The matplotlib figure.
    """
    fig = Figure(figsize=(12, 10.5))
    colors = _colors(result)
    leaders, followers = _leaders(result), _followers(result)
    final = np.array([log.X[-1] for log in leaders])
    for panel, axes in enumerate(PROJECTIONS):
        ax = fig.add_subplot(2, 2, panel + 1)
        a, b = axes
        for log in leaders:
            color = colors[log.name]
            ax.plot(log.X_ref[:, a], log.X_ref[:, b], "--", color=color, lw=1.0, label=f"{log.name} desired")
            ax.plot(log.X[:, a], log.X[:, b], "-", color=color, lw=1.3, label=f"{log.name} actual")
            ax.plot(log.X[0, a], log.X[0, b], "o", color=color, ms=5)
        for log in followers:
            color = colors[log.name]
            ax.plot(log.X[:, a], log.X[:, b], "-", color=color, lw=1.6, label=f"{log.name} (follower)",
                    gid=f"path:{_projection_label(axes)}:{log.name}")
            ax.plot(log.X[0, a], log.X[0, b], "*", color=color, ms=12, label=f"{log.name} at t = 0")
            ax.plot(log.X[-1, a], log.X[-1, b], "x", color=color, ms=8)
        outline = hull_outline(final[:, [a, b]])
        ax.plot(outline[:, 0], outline[:, 1], ":", color="0.3", lw=1.2,
                label=f"leaders' hull at t = {result.t[-1]:g} s", gid=f"hull:{_projection_label(axes)}:final")
        ax.set_xlabel(f"{AXIS_NAMES[a]} [m]")
        ax.set_ylabel(f"{AXIS_NAMES[b]} [m]")
        ax.set_title(f"{AXIS_NAMES[a]}-{AXIS_NAMES[b]} projection", fontsize=10)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        if panel == 0:
            ax.legend(fontsize=7, loc="best")
    ax3 = fig.add_subplot(2, 2, 4, projection="3d")
    for log in leaders:
        color = colors[log.name]
        ax3.plot(*log.X_ref.T, "--", color=color, lw=0.9)
        ax3.plot(*log.X.T, "-", color=color, lw=1.2)
    for log in followers:
        ax3.plot(*log.X.T, "-", color=colors[log.name], lw=1.6)
        ax3.scatter(*log.X[0], marker="*", s=80, color=colors[log.name])
    for i, j in hull_edges(final):
        ax3.plot(*np.array([final[i], final[j]]).T, ":", color="0.3", lw=1.0)
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("3-D view", fontsize=10)
    _equal_3d(ax3, np.vstack([log.X for log in result.robots] + [log.X_ref for log in leaders]))
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def _equal_3d(ax: Any, points: np.ndarray) -> None:
    """Equal scales on the three axes of a 3-D plot, around the points."""
    lower, upper = points.min(axis=0), points.max(axis=0)
    centre, half = 0.5 * (lower + upper), 0.5 * max(float((upper - lower).max()), 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))


def hull_snapshot_figure(result: Result, title: str, times: Sequence[float] = HULL_TIMES) -> Figure:
    """Spatial tasks: per instant (rows) and projection (columns), the leaders' hull and the followers.

    The hull of a projection is the 2-D convex hull of the projected leader points (not the
    projected 3-D edges, which cross): its outline is drawn closed and lightly filled, the leader
    points in their colours, the followers as crosses.

    Args:
        result: A run with a 3-D task.
        title: The figure's title.
        times: [s] Candidate instants (those within the run, and the final time).

    Returns:
        The matplotlib figure.
    """
    instants = hull_times(result, times)
    colors = _colors(result)
    leaders, followers = _leaders(result), _followers(result)
    everything = np.vstack([log.X for log in result.robots])
    centre = 0.5 * (everything.min(axis=0) + everything.max(axis=0))
    half = 0.53 * max(float(np.ptp(everything, axis=0).max()), 1e-3)  # one scale for every panel
    lower, upper = centre - half, centre + half
    fig = Figure(figsize=(11, 3.1 * len(instants) + 0.6))
    grid = fig.subplots(len(instants), 3, squeeze=False)
    for row, time in enumerate(instants):
        k = step_at(result, time)
        points = np.array([log.X[k] for log in leaders])
        for col, axes in enumerate(PROJECTIONS):
            ax = grid[row, col]
            a, b = axes
            outline = hull_outline(points[:, [a, b]])
            ax.fill(outline[:, 0], outline[:, 1], color="0.85", zorder=0)
            ax.plot(outline[:, 0], outline[:, 1], "-", color="0.3", lw=1.2,
                    gid=f"hull:{_projection_label(axes)}:{time:g}")
            for log in leaders:
                ax.plot(log.X[k, a], log.X[k, b], "o", color=colors[log.name], ms=6,
                        label=log.name if row == 0 and col == 0 else None)
            for log in followers:
                ax.plot(log.X[k, a], log.X[k, b], "x", color=colors[log.name], ms=9, mew=2,
                        label=log.name if row == 0 and col == 0 else None)
            ax.set_xlim(lower[a], upper[a])
            ax.set_ylim(lower[b], upper[b])
            ax.set_aspect("equal", adjustable="box")
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
            if row == len(instants) - 1:
                ax.set_xlabel(f"{AXIS_NAMES[a]} [m]", fontsize=8)
            ax.set_ylabel(f"{AXIS_NAMES[b]} [m]", fontsize=8)
            if row == 0:
                ax.set_title(f"{AXIS_NAMES[a]}-{AXIS_NAMES[b]} projection", fontsize=9)
        grid[row, 0].annotate(f"t = {result.t[k]:g} s", (0.02, 0.9), xycoords="axes fraction", fontsize=8,
                              fontweight="bold")
    handles, labels = grid[0, 0].get_legend_handles_labels()
    fig.suptitle(f"{title}: the leaders' hull (grey) and the followers (crosses)")
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 1.0 - 0.45 / fig.get_figheight()),
               ncol=min(len(labels), 6), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.75 / fig.get_figheight()))
    return fig


def hull_distance_figure(result: Result, title: str, distances: Mapping[str, np.ndarray] | None = None) -> Figure:
    """Each follower's distance to the convex hull of the leaders' task points over time.

    Top: the distance [mm] with the 1 mm tolerance of the summary; bottom: on a log scale
    (0, inside the hull, is drawn at a tenth of the smallest positive distance).

    Args:
        result: A run with at least one follower.
        title: The figure's title.
        distances: Per follower, its distance to the hull at every logged step [m], when already
            computed (`RunOutcome.containment[name]["hull_distance"]`); by default computed here.

    Returns:
        The matplotlib figure.
    """
    fig = Figure(figsize=(8, 6.5))
    ax, ax_log = fig.subplots(2, 1, sharex=True)
    colors = _colors(result)
    if distances is None:
        vertices = leader_vertices(result)
        distances = {log.name: hull_distance(log.X, vertices) for log in _followers(result)}
    else:
        distances = {log.name: distances[log.name] for log in _followers(result)}
    positive = [d[d > 0].min() for d in distances.values() if np.any(d > 0)]
    floor = max(1e-12, 0.1 * min(positive)) if positive else 1e-12  # [m] where 0 (inside) is drawn
    for name, distance in distances.items():
        ax.plot(result.t, 1e3 * distance, color=colors[name], lw=1.3, label=name, gid=f"hull_distance:{name}")
        ax_log.semilogy(result.t, np.maximum(distance, floor), color=colors[name], lw=1.3, label=name)
    for axis, value in ((ax, 1e3 * HULL_TOLERANCE), (ax_log, HULL_TOLERANCE)):
        axis.axhline(value, color="k", lw=0.8, ls="--", label="1 mm" if axis is ax else None)
        axis.grid(alpha=0.3, which="both")
    ax.set_ylabel("distance to the leaders' hull [mm]")
    ax.set_title(f"{title}: followers' distance to the leaders' convex hull")
    ax.legend(fontsize=8)
    inside = any(np.any(d == 0) for d in distances.values())
    ax_log.set_ylabel("distance [m]" + (f" (0 drawn at {floor:.0e})" if inside else ""))
    ax_log.set_xlabel("time [s]")
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------- any task
def error_figure(result: Result, title: str) -> Figure:
    """Fig. 1b / 2b: error components e_x, e_y (, e_z) over time, and |e| on a log scale."""
    fig = Figure(figsize=(8, 7))
    ax, ax_log = fig.subplots(2, 1, sharex=True)
    colors = _colors(result)
    for log in result.robots:
        color = colors[log.name]
        for j, (style, axis) in enumerate(zip(("-", "--", ":"), "xyz")):
            if j < log.e.shape[1]:
                ax.plot(result.t, log.e[:, j], style, color=color, lw=1.2, label=f"$e_{{{log.name},{axis}}}$")
        ax_log.semilogy(result.t, np.maximum(np.linalg.norm(log.e, axis=1), 1e-16), color=color, lw=1.2,
                        label=log.name)
    ax.set_ylabel("error [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=4)
    ax_log.set_ylabel("|e| [m]")
    ax_log.set_xlabel("time [s]")
    ax_log.grid(alpha=0.3, which="both")
    ax_log.legend(fontsize=8, ncol=4)
    fig.tight_layout()
    return fig


def torque_figure(result: Result, title: str, zoom: float = 0.5) -> Figure:
    """Fig. 2c: each follower's commanded (dotted) and applied joint torques with the bounds +-B.

    One row per follower (the last robot when there is none): the whole run, and its first
    `zoom` seconds.
    """
    logs = _followers(result) or [result.robots[-1]]
    single = len(logs) == 1
    fig = Figure(figsize=(8, 7) if single else (13, 3.4 * len(logs)))
    grid = fig.subplots(2 if single else len(logs), 1 if single else 2, squeeze=False)
    for row, log in enumerate(logs):
        panels = (grid[0, 0], grid[1, 0]) if single else (grid[row, 0], grid[row, 1])
        for axis, span in zip(panels, (result.t[-1], min(zoom, result.t[-1]))):
            mask = result.t <= span + 1e-12
            for j in range(log.tau_cmd.shape[1]):
                color = f"C{j}"
                axis.plot(result.t[mask], log.tau_cmd[mask, j], ":", color=color, lw=1.0, label=f"joint {j + 1} commanded")
                axis.plot(result.t[mask], log.tau_applied[mask, j], "-", color=color, lw=1.3, label=f"joint {j + 1} applied")
            for b in np.unique(log.torque_limit):
                axis.axhline(b, color="k", lw=0.8, ls="--")
                axis.axhline(-b, color="k", lw=0.8, ls="--")
            axis.set_ylabel("torque [N m]")
            axis.grid(alpha=0.3)
            axis.set_ylim(-1.6 * log.torque_limit.max(), 1.6 * log.torque_limit.max())
        panels[0].set_title(f"{title}: {log.name} joint torques (dashed: bounds +-B)", fontsize=10)
        panels[1].set_title(f"{log.name}: first {min(zoom, result.t[-1]):g} s", fontsize=10)
        panels[0].legend(fontsize=7, ncol=2)
    for axis in grid[-1]:
        axis.set_xlabel("time [s]")
    fig.tight_layout()
    return fig


def storage_figure(result: Result, title: str) -> Figure:
    """The storage function V(t) of (11) and the balance residual V(t) - V(0) + integral of (15)."""
    fig = Figure(figsize=(8, 6))
    ax, ax_res = fig.subplots(2, 1, sharex=True)
    ax.plot(result.t, result.V, color="k")
    ax.set_ylabel("V [J]")
    ax.set_title(f"{title}: storage function (11)")
    ax.grid(alpha=0.3)
    ax_res.plot(result.t, result.balance_residual, color="C3")
    ax_res.set_ylabel("balance residual [J]")
    ax_res.set_xlabel("time [s]")
    ax_res.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def figures(result: Result, title: str, hull_distances: Mapping[str, np.ndarray] | None = None) -> dict[str, Figure]:
    """Every figure of a run by file name (see the module docstring for which ones).

    Args:
        result: The run.
        title: The figures' title prefix (the scenario's name).
        hull_distances: Per follower, the distance to the leaders' hull per logged step [m], if
            already computed (see `hull_distance_figure`).

    Returns:
        File name -> matplotlib figure.
    """
    spatial = result.robots[0].X.shape[1] == 3
    out: dict[str, Figure] = {}
    if spatial:
        out["task_space.png"] = task_space_3d_figure(result, f"{title}: task-space paths (projections and 3-D)")
        if _leaders(result) and _followers(result):  # the hull is what followers are driven into
            out["hull_snapshots.png"] = hull_snapshot_figure(result, title)
            out["hull_distance.png"] = hull_distance_figure(result, title, hull_distances)
    else:
        out["task_space.png"] = task_space_figure(result, f"{title}: task-space paths and the leaders' hull")
    out["errors.png"] = error_figure(result, f"{title}: tracking and containment errors")
    out["follower_torques.png"] = torque_figure(result, title)
    out["storage_function.png"] = storage_figure(result, title)
    adaptive = adaptation_figure(result, title)
    if adaptive is not None:
        out["adaptation.png"] = adaptive
    return out


def write_figures(result: Result, folder: Path, title: str,
                  hull_distances: Mapping[str, np.ndarray] | None = None) -> list[Path]:
    """Write every figure as PNG into `folder`; return the paths.

    Args:
        result: The run.
        folder: The folder (created if needed).
        title: The figures' title prefix.
        hull_distances: As for `figures` (e.g. from `RunOutcome.containment`), else computed.

    Returns:
        The PNG files written.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures(result, title, hull_distances).items():
        path = folder / name
        fig.savefig(path, dpi=120)
        paths.append(path)
    return paths
