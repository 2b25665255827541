"""Figures of a run: the analogues of the paper's Fig. 1a/1b and Fig. 2a/2b/2c, and V(t)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis.metrics import hull_polygon  # noqa: E402
from ..viz.palette import FOLLOWER_COLOR, member_color  # noqa: E402
from ..sim.loop import Result  # noqa: E402



def _hull_outline(points: np.ndarray) -> np.ndarray:
    """The closed outline of the 2-D hull of `points` (a segment or a point when degenerate)."""
    ring = hull_polygon(points)
    return points[ring + ring[:1]]


def task_space_figure(result: Result, title: str, hull_times=(0.0, 2.0, 5.0, 10.0, 20.0)):
    """Fig. 1a / 2a: desired and actual task-space paths, the leaders' hull at several instants."""
    fig, ax = plt.subplots(figsize=(7.5, 6.5))
    for i, log in enumerate(result.leaders):
        color = member_color(i, follower=False)
        ax.plot(log.X_ref[:, 0], log.X_ref[:, 1], "--", color=color, lw=1.0, label=f"{log.name} desired")
        ax.plot(log.X[:, 0], log.X[:, 1], "-", color=color, lw=1.4, label=f"{log.name} actual")
        ax.plot(*log.X[0, :2], "o", color=color, ms=6)
    follower = result.follower
    if follower is not None:
        ax.plot(follower.X[:, 0], follower.X[:, 1], "-", color=FOLLOWER_COLOR, lw=1.6, label=f"{follower.name} (follower)")
        ax.plot(*follower.X[0, :2], "*", color=FOLLOWER_COLOR, ms=14, label=f"{follower.name} at t = 0")
    for j, time in enumerate(h for h in hull_times if h <= result.t[-1]):
        k = int(np.argmin(np.abs(result.t - time)))
        polygon = _hull_outline(np.array([log.X[k, :2] for log in result.leaders]))
        ax.plot(polygon[:, 0], polygon[:, 1], ":", color="0.35", lw=1.2, label="leaders' hull" if j == 0 else None)
        if follower is not None:
            ax.plot(*follower.X[k, :2], "x", color=FOLLOWER_COLOR, ms=7)
            ax.annotate(f"t = {time:g} s", follower.X[k, :2], textcoords="offset points", xytext=(6, 4), fontsize=8)
    ax.set_xlabel("task coordinate x [m]")
    ax.set_ylabel("task coordinate y [m]")
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def error_figure(result: Result, title: str):
    """Fig. 1b / 2b: error components e_x, e_y over time, and |e| on a log scale."""
    fig, (ax, ax_log) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    for i, log in enumerate(result.robots):
        color = member_color(i, follower=log.role == "follower")
        for j, (style, axis) in enumerate(zip(("-", "--", ":"), "xyz")):
            if j < log.e.shape[1]:
                ax.plot(result.t, log.e[:, j], style, color=color, lw=1.2, label=f"$e_{{{log.name},{axis}}}$")
        ax_log.semilogy(result.t, np.maximum(np.linalg.norm(log.e, axis=1), 1e-16), color=color, lw=1.2, label=log.name)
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


def torque_figure(result: Result, title: str, zoom: float = 0.5):
    """Fig. 2c: the follower's commanded and applied joint torques with the bounds +-B."""
    log = result.follower or result.robots[-1]
    fig, (ax, ax_zoom) = plt.subplots(2, 1, figsize=(8, 7))
    for axis, span in ((ax, result.t[-1]), (ax_zoom, min(zoom, result.t[-1]))):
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
    ax.set_title(f"{title}: {log.name} joint torques (dashed: bounds +-B)")
    ax_zoom.set_title(f"first {min(zoom, result.t[-1]):g} s")
    ax_zoom.set_xlabel("time [s]")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def storage_figure(result: Result, title: str):
    """The storage function V(t) of (11) and the balance residual V(t) - V(0) + integral of (15)."""
    fig, (ax, ax_res) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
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


def write_figures(result: Result, folder: Path, title: str) -> list[Path]:
    """Write every figure as PNG into `folder`; return the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    figures = {
        "task_space.png": task_space_figure(result, f"{title}: task-space paths and the leaders' hull"),
        "errors.png": error_figure(result, f"{title}: tracking and containment errors"),
        "follower_torques.png": torque_figure(result, title),
        "storage_function.png": storage_figure(result, title),
    }
    paths = []
    for name, fig in figures.items():
        path = folder / name
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    return paths
