"""Figures read back against oracles: scipy's convex hulls, a QP hull distance, the logged data."""

import dataclasses

import numpy as np
import pytest
from scipy.optimize import minimize
from scipy.spatial import ConvexHull

from robot_containment.analysis.metrics import hull_distance
from robot_containment.sim.result import Result, RobotLog
from robot_containment.viz.figures import (
    PROJECTIONS,
    hull_distance_figure,
    hull_snapshot_figure,
    hull_times,
    step_at,
    task_space_3d_figure,
    task_space_figure,
    torque_figure,
    write_figures,
)

T_END, DT = 6.0, 0.02


def _log(name, role, X, rng, dof=3):
    rows = len(X)
    given = dict(
        name=name, role=role, torque_limit=np.full(dof, 2.0), lower_limit=-np.ones(dof), upper_limit=np.ones(dof),
        q=rng.normal(size=(rows, dof)), qd=np.zeros((rows, dof)), X=X, X_ref=X + 0.01, e=0.01 * np.ones_like(X),
        edot=np.zeros_like(X), tau_cmd=rng.normal(size=(rows, dof)), tau_applied=rng.normal(size=(rows, dof)),
    )
    # every other logged signal (storage terms, status, ...) is not drawn by these figures: zeros
    rest = {f.name: np.zeros(rows) for f in dataclasses.fields(RobotLog)
            if f.name not in given and f.name not in ("joint_names", "adaptation")}
    return RobotLog(**given, **rest)


def synthetic_result(rng, dim=3, leaders=5, followers=2):
    """Leaders on circles about random centres (some points interior to each projection), followers
    converging from outside the hull towards a convex combination."""
    t = np.arange(round(T_END / DT) + 1) * DT
    centres = rng.normal(size=(leaders, dim)) * 0.3
    logs = []
    for i, c in enumerate(centres):
        phase = np.column_stack([np.cos(t + i), np.sin(t + i)] + ([np.cos(2 * t + i)] if dim == 3 else []))
        logs.append(_log(f"L{i + 1}", "leader", c + 0.05 * phase, rng))
    points = np.stack([log.X for log in logs], axis=1)
    for j in range(followers):
        w = rng.dirichlet(np.ones(leaders))
        inside = np.einsum("n,tnd->td", w, points)
        start = inside[0] + 0.8 * (j + 1) * np.ones(dim)
        logs.append(_log(f"F{j + 1}", "follower", inside + np.exp(-t)[:, None] * (start - inside[0]), rng))
    return Result(t=t, robots=logs, dt=DT, integrator="rk4", control_period=None)


def _lines(fig, gid):
    return [line for ax in fig.axes for line in ax.get_lines() if line.get_gid() == gid]


def _assert_outline_is_scipy_hull(line, points2d):
    xy = np.column_stack(line.get_data())
    np.testing.assert_allclose(xy[0], xy[-1])  # closed
    vertices = points2d[ConvexHull(points2d).vertices]
    assert len(xy) - 1 == len(vertices)
    for v in vertices:  # the same vertex set (each hull vertex drawn once)
        assert np.min(np.linalg.norm(xy[:-1] - v, axis=1)) < 1e-12
    signed = np.sum(xy[:-1, 0] * xy[1:, 1] - xy[1:, 0] * xy[:-1, 1]) / 2.0
    assert signed == pytest.approx(ConvexHull(points2d).volume, rel=1e-12)  # a simple ring, not a tangle


def test_hull_snapshots_are_the_hulls_of_the_projected_points(rng):
    result = synthetic_result(rng)
    fig = hull_snapshot_figure(result, "synthetic")
    instants = hull_times(result)
    assert instants == [0.0, 2.0, 5.0, 6.0]
    leaders = [r for r in result.robots if r.role == "leader"]
    interior_seen = 0
    for time in instants:
        k = step_at(result, time)
        points = np.array([log.X[k] for log in leaders])
        for axes in PROJECTIONS:
            label = "xyz"[axes[0]] + "xyz"[axes[1]]
            (line,) = _lines(fig, f"hull:{label}:{time:g}")
            _assert_outline_is_scipy_hull(line, points[:, list(axes)])
            interior_seen += len(points) - len(ConvexHull(points[:, list(axes)]).vertices)
    assert interior_seen > 0  # the oracle saw points inside some projected hulls, and they were left out


def test_task_space_3d_shows_every_projection_and_the_final_hull(rng):
    result = synthetic_result(rng)
    fig = task_space_3d_figure(result, "synthetic")
    final = np.array([log.X[-1] for log in result.robots if log.role == "leader"])
    for axes in PROJECTIONS:
        label = "xyz"[axes[0]] + "xyz"[axes[1]]
        (hull,) = _lines(fig, f"hull:{label}:final")
        _assert_outline_is_scipy_hull(hull, final[:, list(axes)])
        for name in ("F1", "F2"):
            (path,) = _lines(fig, f"path:{label}:{name}")
            np.testing.assert_array_equal(np.column_stack(path.get_data()), result.robot(name).X[:, list(axes)])
    assert sum(ax.name == "3d" for ax in fig.axes) == 1


def _qp_distance(p, vertices):
    """min |V^T w - p| over the simplex, by SLSQP (an oracle independent of hull_distance)."""
    n = len(vertices)
    res = minimize(lambda w: np.sum((w @ vertices - p) ** 2), np.full(n, 1.0 / n), method="SLSQP",
                   bounds=[(0, 1)] * n, constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1.0}],
                   options={"ftol": 1e-16, "maxiter": 500})
    return float(np.sqrt(max(res.fun, 0.0)))


def test_hull_distance_figure_plots_each_followers_distance(rng):
    result = synthetic_result(rng)
    fig = hull_distance_figure(result, "synthetic")
    vertices = np.stack([log.X for log in result.robots if log.role == "leader"], axis=1)
    for name in ("F1", "F2"):
        (line,) = _lines(fig, f"hull_distance:{name}")
        t, millimetres = line.get_data()
        np.testing.assert_array_equal(t, result.t)
        np.testing.assert_allclose(millimetres, 1e3 * hull_distance(result.robot(name).X, vertices), rtol=0, atol=0)
        for k in (0, 25, 60, 150, len(t) - 1):
            assert millimetres[k] / 1e3 == pytest.approx(_qp_distance(result.robot(name).X[k], vertices[k]), abs=2e-6)
        assert millimetres[0] > 100 and millimetres[-1] < millimetres[0] / 50  # outside, then converging


def test_planar_task_space_outline_and_several_followers(rng):
    result = synthetic_result(rng, dim=2, leaders=4, followers=3)
    fig = task_space_figure(result, "planar")
    leaders = [r for r in result.robots if r.role == "leader"]
    for time in (0.0, 2.0, 5.0):
        (line,) = _lines(fig, f"hull:xy:{time:g}")
        _assert_outline_is_scipy_hull(line, np.array([log.X[step_at(result, time)] for log in leaders]))
    for name in ("F1", "F2", "F3"):
        (path,) = _lines(fig, f"path:{name}")
        np.testing.assert_array_equal(np.column_stack(path.get_data()), result.robot(name).X)
    colors = {_lines(fig, f"path:{n}")[0].get_color() for n in ("F1", "F2", "F3")}
    assert len(colors) == 3  # followers told apart


def test_torques_of_every_follower(rng):
    result = synthetic_result(rng, followers=2)
    fig = torque_figure(result, "synthetic")
    assert len(fig.axes) == 4  # per follower: the whole run and its first 0.5 s
    for row, name in enumerate(("F1", "F2")):
        applied = [line for line in fig.axes[2 * row].get_lines() if line.get_label().endswith("applied")]
        np.testing.assert_array_equal(np.column_stack([line.get_ydata() for line in applied]),
                                      result.robot(name).tau_applied)


@pytest.mark.slow
@pytest.mark.parametrize(("dim", "names"), [
    (2, ["errors.png", "follower_torques.png", "storage_function.png", "task_space.png"]),
    (3, ["errors.png", "follower_torques.png", "hull_distance.png", "hull_snapshots.png", "storage_function.png",
         "task_space.png"]),
])
def test_write_figures_per_task_dimension(rng, tmp_path, dim, names):
    paths = write_figures(synthetic_result(rng, dim=dim, leaders=3, followers=1), tmp_path / "figures", "run")
    assert sorted(p.name for p in paths) == names == sorted(p.name for p in (tmp_path / "figures").iterdir())
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_of_leaders_alone_has_no_hull_figures(rng, tmp_path):
    """No follower, so no hull to be driven into (a stranger's leader-only run had an empty snapshot)."""
    paths = write_figures(synthetic_result(rng, dim=3, leaders=2, followers=0), tmp_path / "figures", "run")
    assert not {"hull_snapshots.png", "hull_distance.png"} & {p.name for p in paths}
