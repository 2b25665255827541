"""Camera framing against an independent perspective projection built like three.js's."""

import math

import numpy as np
import pytest

from robot_containment.errors import ConfigurationError
from robot_containment.viz.camera import (
    DEFAULT_DIRECTION,
    FIELD_OF_VIEW_DEG,
    MIN_RADIUS,
    PLANE_DIRECTIONS,
    direction_for_axes,
    frame_points,
)


def three_js_ndc(points, eye, target, aspect, fov_deg=FIELD_OF_VIEW_DEG):
    """Object3D.lookAt (camera looks down its -z, world z up) then PerspectiveCamera's projection."""
    z = (eye - target) / np.linalg.norm(eye - target)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    rel = (np.atleast_2d(points) - eye) @ np.column_stack([x, y, z])  # camera coordinates
    f = 1.0 / math.tan(math.radians(fov_deg) / 2.0)
    return np.column_stack([f / aspect * rel[:, 0] / -rel[:, 2], f * rel[:, 1] / -rel[:, 2]])


@pytest.mark.parametrize("aspect", [4 / 3, 16 / 9, 0.75])
@pytest.mark.parametrize("direction", [DEFAULT_DIRECTION, (0.45, -1.0, 0.45), (-2.0, 0.3, 0.1)])
def test_points_span_the_fill_fraction(rng, aspect, direction):
    points = rng.normal(size=(40, 3)) * [0.4, 0.2, 0.3] + [0.3, -0.1, 0.5]
    view = frame_points(points, direction, fill=0.8, aspect=aspect)
    ndc = three_js_ndc(points, view.eye, view.target, aspect)
    assert np.abs(ndc).max() == pytest.approx(0.8, abs=1e-9)  # the limiting point sits at the fill fraction
    np.testing.assert_allclose(view.project(points, aspect), ndc, atol=1e-12)  # our projection is three.js's
    np.testing.assert_allclose(view.target, 0.5 * (points.min(axis=0) + points.max(axis=0)), atol=1e-15)
    offset = view.eye - view.target
    np.testing.assert_allclose(offset / np.linalg.norm(offset), np.array(direction) / np.linalg.norm(direction),
                               atol=1e-12)


def test_a_nearer_camera_would_not_fit():
    points = np.array([[0.0, 0.0, 0.0], [0.5, 0.2, 0.8]])
    view = frame_points(points, fill=0.9)
    closer = view.target + 0.98 * (view.eye - view.target)
    assert np.abs(three_js_ndc(points, closer, view.target, 4 / 3)).max() > 0.9


def test_a_single_point_is_framed_as_a_small_box():
    view = frame_points(np.array([[0.2, 0.3, 0.4]]))
    np.testing.assert_allclose(view.target, [0.2, 0.3, 0.4])
    distance = np.linalg.norm(view.eye - view.target)
    assert MIN_RADIUS / 2 < distance < 10 * MIN_RADIUS


def test_looking_straight_down():
    points = np.array([[0.0, 0.0, 0.0], [1.0, 0.5, 0.0]])
    view = frame_points(points, (0.0, 0.0, 1.0), fill=0.7)
    forward, right, up = view.basis()
    np.testing.assert_allclose(forward, [0.0, 0.0, -1.0])
    assert abs(np.dot(right, up)) < 1e-12
    assert np.abs(view.project(points, 4 / 3)).max() == pytest.approx(0.7, abs=1e-9)


@pytest.mark.parametrize("kwargs", [{"points": np.zeros((0, 3))}, {"points": np.full((2, 3), np.nan)},
                                    {"points": np.zeros((2, 3)), "direction": (0, 0, 0)},
                                    {"points": np.zeros((2, 3)), "fill": 0.0},
                                    {"points": np.zeros((2, 3)), "fill": 1.5}])
def test_bad_inputs_are_refused(kwargs):
    with pytest.raises(ConfigurationError):
        frame_points(**kwargs)


def test_planar_directions():
    assert direction_for_axes((0, 2)) == PLANE_DIRECTIONS[(0, 2)]
    assert direction_for_axes((2, 0)) == PLANE_DIRECTIONS[(0, 2)]
    assert direction_for_axes((0, 1, 2)) == DEFAULT_DIRECTION
    for axes, direction in PLANE_DIRECTIONS.items():
        normal = ({0, 1, 2} - set(axes)).pop()
        d = np.array(direction) / np.linalg.norm(direction)
        assert abs(d[normal]) == np.abs(d).max()  # seen mostly along the plane's normal
