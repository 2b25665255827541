"""Figures of a study's metrics against its parameters (matplotlib, written without a display).

- grid points: a line per metric for one grid key, heat maps for two, lines per key (median over the
  others, min-max band) for more;
- draws: scatter of the steady errors against the size of each drawn perturbation (per robot), and
  histograms of the errors and of the follower's distance to the leaders' hull;
- `overview.png`: the draws' main scatter and histogram plus the grid's first heat map (for a README).

Failed points are left out of every figure (they are in the table with their error message).
"""

from __future__ import annotations

import io
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.metrics import HULL_TOLERANCE
from .points import RobotInfo
from .spec import Study
from .store import StudyStore

OUTSIDE_COLOR = "#d62728"
INSIDE_COLOR = "#1f77b4"


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(store: StudyStore, fig: Any, name: str) -> Path:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    _pyplot().close(fig)
    return store.write_bytes(f"figures/{name}", buffer.getvalue())


def key_metrics(table: Any, robots: list[RobotInfo]) -> list[tuple[str, str]]:
    """The metrics shown in the figures (present in the table), with axis labels.

    Args:
        table: The results table.
        robots: The study's robots.

    Returns:
        [(column, label)].
    """
    follower = next((r for r in robots if r.role == "follower"), None)
    wanted: list[tuple[str, str]] = []
    if follower is not None:
        wanted += [(f"{follower.name}.error_rms_second_half", f"{follower.name} |e_F| RMS, 2nd half [m]"),
                   (f"{follower.name}.hull_distance_rms_second_half", f"{follower.name} distance to hull, RMS 2nd half [m]"),
                   (f"{follower.name}.within_1mm_of_hull_from_s", f"{follower.name} within 1 mm of hull from [s]"),
                   (f"{follower.name}.saturated_fraction", f"{follower.name} saturated fraction (worst joint)")]
    for robot in robots:
        if robot.role == "leader":
            wanted.append((f"{robot.name}.error_rms_second_half", f"{robot.name} |e| RMS, 2nd half [m]"))
    return [(c, label) for c, label in wanted if c in table.columns]


def perturbation_sizes(table: Any, study: Study, robots: list[RobotInfo]) -> dict[str, dict[str, Any]]:
    """Per drawn plant key and robot, the size of the perturbation of each point.

    For a `*_scale` key the size is the largest relative error over links, max_i |s_i - 1|; for the
    others the largest absolute value, max_i |v_i|.

    Args:
        table: The results table.
        study: The study.
        robots: The study's robots.

    Returns:
        ``{plant key: {robot name: array over the table's rows}}``.
    """
    out: dict[str, dict[str, Any]] = {}
    if study.draws is None:
        return out
    for name in study.draws.plant:
        per_robot = {}
        for robot in robots:
            base = f"param:{robot.prefix}.plant.{name}"
            columns = [c for c in table.columns if c == base or re.fullmatch(re.escape(base) + r"\[\d+\]", c)]
            if not columns:
                continue
            values = table[columns].to_numpy(dtype=float)
            per_robot[robot.name] = np.max(np.abs(values - 1.0) if name.endswith("_scale") else np.abs(values), axis=1)
        if per_robot:
            out[name] = per_robot
    return out


def _label(name: str) -> str:
    return {"mass_scale": "relative mass error, max over links",
            "inertia_scale": "relative inertia error, max over links",
            "length_scale": "relative length error, max over links",
            "viscous_friction": "viscous friction, max over joints [N m s/rad]",
            "coulomb_friction": "Coulomb friction, max over joints [N m]",
            "joint_offset": "joint offset, max over joints [rad]"}.get(name, f"|{name}|, max")


def write_figures(store: StudyStore, table: Any, study: Study, robots: list[RobotInfo]) -> list[Path]:
    """Write the study's figures into `<out>/figures/`.

    Args:
        store: The output folder.
        table: The results table.
        study: The study.
        robots: The study's robots.

    Returns:
        The files written.
    """
    if table is None or len(table) == 0:
        return []
    ok = table[table["status"] == "ok"]
    files: list[Path] = []
    metrics = key_metrics(ok, robots)
    if not metrics or len(ok) == 0:
        return files
    grid_rows = ok[ok["kind"].isin(["grid", "grid+draw"])]
    grid_keys = [k for k in study.grid if f"param:{k}" in ok.columns and _numeric(ok[f"param:{k}"])]
    if len(grid_rows) and grid_keys:
        files.append(_save(store, _grid_figure(grid_rows, grid_keys, metrics), "grid.png"))
    draw_rows = ok[ok["kind"].isin(["draw", "grid+draw"])]
    sizes = perturbation_sizes(draw_rows, study, robots) if len(draw_rows) else {}
    if len(draw_rows):
        if sizes:
            files.append(_save(store, _scatter_figure(draw_rows, sizes, robots), "draws_scatter.png"))
        files.append(_save(store, _histogram_figure(draw_rows, metrics), "draws_hist.png"))
    overview = _overview_figure(study, draw_rows, sizes, robots, grid_rows, grid_keys, metrics)
    if overview is not None:
        files.append(_save(store, overview, "overview.png"))
    return files


def _numeric(series: Any) -> bool:
    try:
        np.asarray(series, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _grid_figure(rows: Any, keys: list[str], metrics: list[tuple[str, str]]) -> Any:
    plt = _pyplot()
    n = len(metrics)
    cols = min(n, 3)
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(4.6 * cols, 3.6 * math.ceil(n / cols)), squeeze=False)
    for ax, (column, label) in zip(axes.flat, metrics):
        if len(keys) == 2:
            _heatmap(ax, rows, keys, column, label)
        else:
            missing: list[str] = []
            for key in keys if len(keys) > 1 else keys[:1]:
                grouped = rows.groupby(f"param:{key}")[column]
                x = np.array(sorted(grouped.groups), dtype=float)
                median = grouped.median().reindex(x).to_numpy(dtype=float)
                ax.plot(x, median, "o-", label=key)
                missing += [f"{v:g}" for v in x[~np.isfinite(median)]]
                if len(keys) > 1:
                    ax.fill_between(x, grouped.min().reindex(x), grouped.max().reindex(x), alpha=0.2)
            never = "never" if ".within" in column else "no value"
            if missing and not np.isfinite(rows[column].to_numpy(dtype=float)).any():
                values = rows[[f"param:{key}" for key in keys]].to_numpy(dtype=float)
                pad = 0.05 * max(float(values.max() - values.min()), 1.0)
                ax.set_xlim(float(values.min()) - pad, float(values.max()) + pad)
                ax.set_yticks([])
                ax.text(0.5, 0.5, f"{never} at any grid value", ha="center", va="center", transform=ax.transAxes)
            ax.set_xlabel((keys[0] if len(keys) == 1 else "grid value")
                          + (f"  ({never} at {', '.join(missing)})" if missing else ""))
            ax.set_ylabel(label)
            if len(keys) > 1:
                ax.legend(fontsize=7)
            ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle("grid: metrics against " + " x ".join(keys))
    fig.tight_layout()
    return fig


def _heatmap(ax: Any, rows: Any, keys: list[str], column: str, label: str) -> Any:
    pivot = rows.groupby([f"param:{keys[0]}", f"param:{keys[1]}"])[column].median().unstack()
    data = pivot.to_numpy(dtype=float)
    finite = data[np.isfinite(data)]
    if finite.size and finite.min() < finite.max():
        limits = {}
    else:  # constant or empty: a mid colour, not an extreme one
        centre = float(finite[0]) if finite.size else 0.0
        limits = {"vmin": centre - abs(centre) - 1.0, "vmax": centre + abs(centre) + 1.0}
    image = ax.imshow(data, origin="lower", aspect="auto", cmap="viridis", **limits)
    ax.set_xticks(range(data.shape[1]), [f"{v:g}" for v in pivot.columns])
    ax.set_yticks(range(data.shape[0]), [f"{v:g}" for v in pivot.index])
    ax.set_xlabel(keys[1])
    ax.set_ylabel(keys[0])
    ax.set_title(label, fontsize=9)
    low, high = image.get_clim()
    for i in range(data.shape[0]):
        for j in range(data.shape[1]):
            value = data[i, j]
            if not np.isfinite(value):
                text, colour = ("never" if ".within" in column else "n/a"), "black"
            else:
                text, colour = f"{value:.3g}", "black" if value > 0.5 * (low + high) else "white"
            ax.text(j, i, text, ha="center", va="center", fontsize=8, color=colour)
    ax.figure.colorbar(image, ax=ax, shrink=0.85)
    return image


def _outside(rows: Any, follower: RobotInfo | None) -> Any:
    column = f"{follower.name}.outside_hull_final" if follower is not None else ""
    if column in rows.columns:
        return rows[column].astype(bool).to_numpy()
    return np.zeros(len(rows), dtype=bool)


def _scatter_figure(rows: Any, sizes: dict[str, dict[str, Any]], robots: list[RobotInfo]) -> Any:
    plt = _pyplot()
    follower = next((r for r in robots if r.role == "follower"), None)
    leaders = [r for r in robots if r.role == "leader"]
    panels = [("leaders", "leaders' |e| RMS, 2nd half [m]")]
    if follower is not None:
        panels += [(f"{follower.name}.error_rms_second_half", f"{follower.name} |e_F| RMS, 2nd half [m]"),
                   (f"{follower.name}.hull_distance_rms_second_half", "distance to the leaders' hull, RMS 2nd half [m]")]
    fig, axes = plt.subplots(len(sizes), len(panels), figsize=(4.6 * len(panels), 3.6 * len(sizes)), squeeze=False)
    outside = _outside(rows, follower)
    for row_axes, (name, per_robot) in zip(axes, sizes.items()):
        for ax, (column, label) in zip(row_axes, panels):
            if column == "leaders":
                for robot in leaders:
                    metric = f"{robot.name}.error_rms_second_half"
                    if robot.name in per_robot and metric in rows.columns:
                        ax.scatter(per_robot[robot.name], rows[metric], s=12, label=robot.name)
                ax.legend(fontsize=7)
            elif follower is not None and follower.name in per_robot and column in rows.columns:
                x = per_robot[follower.name]
                ax.scatter(x[~outside], rows[column].to_numpy()[~outside], s=12, color=INSIDE_COLOR, label="inside at the end")
                ax.scatter(x[outside], rows[column].to_numpy()[outside], s=12, color=OUTSIDE_COLOR,
                           label="outside (> 1 mm) at the end")
                ax.legend(fontsize=7)
            ax.set_xlabel(f"{_label(name)}" + (" (own)" if column == "leaders" else f" ({follower.name if follower else ''})"))
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
    fig.suptitle(f"{len(rows)} random plants against the nominal controller model")
    fig.tight_layout()
    return fig


def _histogram_figure(rows: Any, metrics: list[tuple[str, str]]) -> Any:
    plt = _pyplot()
    n = len(metrics)
    cols = min(n, 3)
    fig, axes = plt.subplots(math.ceil(n / cols), cols, figsize=(4.6 * cols, 3.4 * math.ceil(n / cols)), squeeze=False)
    for ax, (column, label) in zip(axes.flat, metrics):
        values = rows[column].to_numpy(dtype=float)
        finite = values[np.isfinite(values)]
        if finite.size:
            ax.hist(finite, bins=min(30, max(5, finite.size // 3)), color=INSIDE_COLOR)
        never = int((~np.isfinite(values)).sum())
        ax.set_xlabel(label + (f"  ({never} never)" if never else ""))
        ax.set_ylabel("points")
        if ".hull_distance" in column:
            ax.axvline(HULL_TOLERANCE, color=OUTSIDE_COLOR, lw=1, label="1 mm")
            ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    fig.suptitle(f"distribution over {len(rows)} random plants")
    fig.tight_layout()
    return fig


def _overview_figure(study: Study, draws: Any, sizes: dict[str, dict[str, Any]], robots: list[RobotInfo],
                     grid: Any, grid_keys: list[str], metrics: list[tuple[str, str]]) -> Any:
    plt = _pyplot()
    follower = next((r for r in robots if r.role == "follower"), None)
    panels = []
    if len(draws) and sizes:
        panels += ["scatter_leaders", "scatter_follower", "hist"]
    if len(grid) and len(grid_keys) == 2 and follower is not None:
        panels.append("heat")
    if not panels:
        return None
    fig, axes = plt.subplots(1, max(len(panels), 1), figsize=(4.8 * max(len(panels), 1), 3.9), squeeze=False)
    name = next(iter(sizes), None)
    outside = _outside(draws, follower) if len(draws) else np.zeros(0, dtype=bool)
    for ax, panel in zip(axes.flat, panels):
        if panel == "scatter_leaders" and name is not None:
            for robot in robots:
                metric = f"{robot.name}.error_rms_second_half"
                if robot.name in sizes[name] and metric in draws.columns:
                    ax.scatter(sizes[name][robot.name], draws[metric], s=10, label=robot.name,
                               marker="^" if robot.role == "follower" else "o")
            ax.set_xlabel(_label(name) + " (own)")
            ax.set_ylabel("tracking |e| RMS over the 2nd half [m]")
            ax.legend(fontsize=7)
        elif panel == "scatter_follower" and name is not None and follower is not None and follower.name in sizes[name]:
            x = sizes[name][follower.name]
            y = draws[f"{follower.name}.hull_distance_rms_second_half"].to_numpy()
            ax.scatter(x[~outside], y[~outside], s=10, color=INSIDE_COLOR, label="inside the hull at the end")
            ax.scatter(x[outside], y[outside], s=10, color=OUTSIDE_COLOR, label="outside (> 1 mm) at the end")
            ax.set_xlabel(_label(name) + f" ({follower.name})")
            ax.set_ylabel("distance to the leaders' hull, RMS 2nd half [m]")
            ax.legend(fontsize=7)
        elif panel == "hist" and follower is not None and f"{follower.name}.hull_distance_final" in draws.columns:
            values = draws[f"{follower.name}.hull_distance_final"].to_numpy(dtype=float)
            ax.hist(values * 1e3, bins=20, color=INSIDE_COLOR)
            ax.axvline(1e3 * HULL_TOLERANCE, color=OUTSIDE_COLOR, lw=1, label="1 mm")
            ax.set_xlabel("follower's final distance to the hull [mm]")
            ax.set_ylabel("random plants")
            ax.legend(fontsize=7)
        elif panel == "heat" and follower is not None:  # "heat" is only listed with a follower
            _heatmap(ax, grid, grid_keys, f"{follower.name}.hull_distance_rms_second_half",
                     f"{follower.name} hull distance RMS, 2nd half [m] (nominal plant)")
        ax.grid(alpha=0.3)
    fig.suptitle(f"study '{study.name}' on '{study.scenario_source}'")
    fig.tight_layout()
    return fig


def describe(table: Any, robots: list[RobotInfo], grid_keys: list[str] | None = None) -> list[str]:
    """A few lines in numbers: per kind of point (and per grid value of a product), the steady errors
    and how many points leave the hull.

    Args:
        table: The results table.
        robots: The study's robots.
        grid_keys: The study's grid keys (for a product of grid and draws: one line per grid point).

    Returns:
        Lines of text (no trailing newlines).
    """
    lines: list[str] = []
    ok = table[table["status"] == "ok"]
    groups: list[tuple[str, Any]] = []
    for kinds, title in ((("grid",), "grid"), (("draw",), "draws"), (("nominal",), "nominal")):
        rows = ok[ok["kind"].isin(kinds)]
        if len(rows):
            groups.append((title, rows))
    product = ok[ok["kind"] == "grid+draw"]
    columns = [f"param:{k}" for k in (grid_keys or []) if f"param:{k}" in product.columns]
    if len(product) and columns:
        for values, rows in list(product.groupby(columns, sort=False))[:12]:
            values = values if isinstance(values, tuple) else (values,)
            label = ", ".join(f"{c[6:]} = {v}" for c, v in zip(columns, values))
            groups.append((f"draws at {label}", rows))
    elif len(product):
        groups.append(("draws", product))
    for title, rows in groups:
        parts = []
        for robot in robots:
            column = f"{robot.name}.error_rms_second_half"
            if column in rows:
                values = rows[column].to_numpy(dtype=float)
                parts.append(f"{robot.name} {_mm(np.median(values))} [{_mm(values.min())}, {_mm(values.max())}]")
        lines.append(f"{title} ({len(rows)} points): |e| RMS over the 2nd half, median [min, max] in mm: " + ", ".join(parts))
        for robot in robots:
            if robot.role != "follower" or f"{robot.name}.outside_hull_final" not in rows:
                continue
            outside = rows[f"{robot.name}.outside_hull_final"].astype(bool)
            dist = rows[f"{robot.name}.hull_distance_final"].to_numpy(dtype=float)
            lines.append(f"  {robot.name} more than 1 mm outside the leaders' hull at the end: {int(outside.sum())} of "
                         f"{len(rows)} (final distance median {_mm(np.median(dist))} mm, max {_mm(dist.max())} mm)")
    return lines


def _mm(value_m: float) -> str:
    value = value_m * 1e3
    return f"{value:.0f}" if abs(value) >= 100 else f"{value:.3g}"
