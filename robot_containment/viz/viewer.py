"""Meshcat viewers: `Viewer` for any robots from your own loop, `ContainmentViewer` for a team.

Example::

    viewer = Viewer(robot)                     # starts a loopback-only meshcat server
    print(viewer.url)                          # open it in a browser to watch live
    for k in range(steps):                     # your loop
        ...
        if k % 40 == 0:
            viewer.display(q)                  # live (a blocking round trip: keep it rare)
            viewer.record(k * dt, q)           # and/or keep the frame for the recording
    viewer.save_html("run.html")               # one file that plays by itself, looping
    viewer.close()

Several robots: `Viewer([r1, r2], roles=["leader", "follower"], offsets=[...])` and a list of
configurations in `display`/`record`. `roles` (or `colors`) colour every robot, meshed arms
included; without them each robot keeps its own materials. `add_marker(name)` adds a sphere that
`display(..., markers={name: xyz})` moves (a target, say).

`ContainmentViewer(team)` is a `Viewer` of the team's members with the team's overlays (the
leaders' desired paths, task points and hull, each follower's target and task point, traces;
see overlays.py), live from a loop (`display(qs, t)`), replaying a `Result` (`play`), or written
as an HTML animation (`write_html`). The camera is framed on the robots: the target at the centre
of their bounding box, the eye far enough for the links' bounding boxes to span 85 % of the view.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any, Self, cast

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ConfigurationError, OutputError, StateError, ViewerError
from ..model.robot import Robot
from .camera import DEFAULT_DIRECTION, SIDE_BY_SIDE_DIRECTION, CameraView, direction_for_axes, frame_points
from .overlays import (
    FollowerOverlay,
    LeaderDrawing,
    LeaderOverlay,
    Overlay,
    TaskPlane,
    TraceOverlay,
    translation,
)
from .palette import TARGET_COLOR, as_rgba, hex_color, role_colors
from .recording import Frame, build_animation, thin, write_atomic
from .robots import RobotVisual
from .server import MeshcatServer, probe_server

if TYPE_CHECKING:
    from ..control.references import Reference
    from ..sim.result import Result
    from ..team.graph import Follower, Member, Team

__all__ = ["ContainmentViewer", "MeshcatServer", "Viewer", "ViewerError", "make_display_callback"]

CAMERA_SAMPLES = 60  # configurations sampled per robot to frame the camera on a recording


def _unique_names(names: Sequence[str]) -> list[str]:
    """Names made unique by suffixes _2, _3, ... (two Pandas are "panda" and "panda_2")."""
    seen: dict[str, int] = {}
    out = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        out.append(name if seen[name] == 1 else f"{name}_{seen[name]}")
    return out


class Viewer:
    """Robots in one meshcat scene: live display, recording from any loop, a self-playing HTML.

    Attributes:
        robots: The robots, in the order of the configurations given to `display`/`record`.
        names: Their scene names (`/robots/<name>`).
        offsets: [m] Each robot's display translation.
        url: The page to open in a browser.
        vis: The `meshcat.Visualizer` (send your own objects with `vis[path].set_object(...)`).
        camera: The last `CameraView` set, or None.
    """

    def __init__(self, robots: Robot | Sequence[Robot], *, zmq_url: str | None = None,
                 names: Sequence[str] | None = None,
                 colors: Sequence[Sequence[float] | str | int | None] | None = None,
                 roles: Sequence[str] | None = None, offsets: Sequence[ArrayLike] | None = None,
                 overlays: Sequence[Overlay] = (), camera_direction: Sequence[float] | None = None,
                 fill: float = 0.85) -> None:
        """Connect to (or start) a meshcat server and load the robots.

        Args:
            robots: A `Robot` or a list of them (each loaded with its geometry).
            zmq_url: Attach to a meshcat server you run; None starts our own, on 127.0.0.1 only,
                stopped by `close` or when this process ends.
            names: Scene names; default the robots' names, made unique (panda, panda_2).
            colors: An RGBA in [0, 1], "#rrggbb" or 0xRRGGBB per robot (None: its own materials).
            roles: "leader" or "follower" per robot: the team palette (ignored if colors given).
                Without colors and roles every robot keeps its own materials.
            offsets: [m] A display translation per robot (e.g. to put arms side by side).
            overlays: `Overlay` objects drawn with the robots.
            camera_direction: From the robots towards the eye (world frame, z up); None: along
                the normal of the robots' task plane when they share one (x-z, x-y, y-z),
                else from the front right and above.
            fill: Fraction of the view the robots span (their links' bounding boxes), in (0, 1].

        Raises:
            ViewerError: No server can be started or reached, or a robot has no geometry.
            ConfigurationError: names, colors, roles or offsets do not match the robots.
        """
        try:
            self.robots = [robots] if isinstance(robots, Robot) else list(robots)
        except TypeError:
            self.robots = []
        if not self.robots or not all(isinstance(r, Robot) for r in self.robots):
            hint = "; for a team use ContainmentViewer(team)" if hasattr(robots, "members") else ""
            raise ConfigurationError(f"give a Robot or a non-empty list of Robots to show, not {type(robots).__name__}"
                                     f"{hint}", key="robots")
        count = len(self.robots)
        if names is None:
            self.names = _unique_names([r.name for r in self.robots])
        else:
            self.names = [str(n) for n in names]
            if len(set(self.names)) != len(self.names):
                raise ConfigurationError(f"names {self.names} must be unique (they are scene paths)", key="names",
                                         value=self.names)
        if len(self.names) != count:
            raise ConfigurationError(f"names: {len(self.names)} given for {count} robots", key="names",
                                     value=self.names)
        rgba = self._colors(count, colors, roles)
        if offsets is None:
            offsets = [(0.0, 0.0, 0.0)] * count
        shifts = [np.asarray(o, dtype=float) for o in offsets]
        if len(shifts) != count or any(o.shape != (3,) or not np.all(np.isfinite(o)) for o in shifts):
            raise ConfigurationError(f"offsets: give one finite (x, y, z) [m] per robot ({count})", key="offsets")
        self.offsets = shifts
        if camera_direction is None:
            planes = {tuple(sorted(r.task.axis_index)) for r in self.robots}
            camera_direction = direction_for_axes(planes.pop()) if len(planes) == 1 else DEFAULT_DIRECTION
        self.camera_direction, self.fill = tuple(float(c) for c in camera_direction), float(fill)
        self._visuals = [RobotVisual(n, r, c, o) for n, r, c, o in zip(self.names, self.robots, rgba, offsets)]
        self.server: MeshcatServer | None = None
        self.vis: Any = None
        self._connect(zmq_url)
        self.camera: CameraView | None = None
        self._overlays: list[Overlay] = []
        self._markers: dict[str, str] = {}
        self._static_points: list[np.ndarray] = []
        self._frames: list[Frame] = []
        try:
            for visual in self._visuals:
                visual.load(self.vis)
            for overlay in overlays:
                self.add_overlay(overlay)
        except Exception:
            self.close()
            raise

    # ------------------------------------------------------------------ set-up
    @staticmethod
    def _colors(count: int, colors: Sequence[Any] | None, roles: Sequence[str] | None) -> list[Any]:
        if colors is not None:
            if len(colors) != count:
                raise ConfigurationError(f"colors: {len(colors)} given for {count} robots", key="colors")
            return [None if c is None else as_rgba(c) for c in colors]
        if roles is not None:
            if len(roles) != count:
                raise ConfigurationError(f"roles: {len(roles)} given for {count} robots", key="roles")
            return list(role_colors(roles))
        return [None] * count

    def _connect(self, zmq_url: str | None) -> None:
        import meshcat
        import zmq

        try:
            if zmq_url is None:
                self.server = MeshcatServer()
                zmq_url = self.server.zmq_url
            else:
                probe_server(zmq_url)
            self.vis = meshcat.Visualizer(zmq_url=zmq_url)
            socket = self.vis.window.zmq_socket
            socket.setsockopt(zmq.RCVTIMEO, 5000)  # [ms]: a dead server raises instead of hanging
            socket.setsockopt(zmq.SNDTIMEO, 5000)
            self.url: str = self.vis.url()
        except ViewerError:
            self.close()
            raise
        except Exception as exc:  # zmq / tornado errors of every kind
            self.close()
            raise ViewerError(f"cannot start or reach a meshcat server ({exc}); run without the viewer or give "
                              "zmq_url= of a server you run", key="zmq_url", value=zmq_url) from exc

    def add_overlay(self, overlay: Overlay) -> None:
        """Draw an `Overlay` with the robots from now on (its objects are sent now)."""
        overlay.create(self._scene())
        self._overlays.append(overlay)
        points = overlay.world_points()
        if len(points):
            self._static_points.append(np.asarray(points, dtype=float).reshape(-1, 3))

    def add_marker(self, name: str, radius: float = 0.015,
                   color: Sequence[float] | str | int = TARGET_COLOR) -> str:
        """A sphere that `display`/`record` move with `markers={name: (x, y, z)}`.

        Args:
            name: The marker's name (scene path `/markers/<name>`).
            radius: [m] Its radius.
            color: RGBA in [0, 1], "#rrggbb" or 0xRRGGBB.

        Returns:
            Its scene path.

        Raises:
            ConfigurationError: The radius is not positive or the name contains '/'.
        """
        import meshcat.geometry as g

        if not radius > 0 or not name or "/" in name:
            raise ConfigurationError(f"marker {name!r}: give a name without '/' and a radius > 0 [m] (got {radius})",
                                     key="name", value=name)
        rgba = as_rgba(color, key="color")
        path = f"markers/{name}"
        self._scene()[path].set_object(g.Sphere(float(radius)), g.MeshLambertMaterial(
            color=hex_color(rgba), opacity=rgba[3], transparent=rgba[3] < 1.0))
        self._markers[name] = path
        return path

    def add_path(self, name: str, points: np.ndarray, color: Sequence[float] | str | int = TARGET_COLOR) -> str:
        """A static polyline through world points [m] (a desired path, say); kept in view by the camera.

        Returns:
            Its scene path (`/paths/<name>`).

        Raises:
            ConfigurationError: The points are not an (N >= 2, 3) finite array.
        """
        import meshcat.geometry as g

        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2 or not np.all(np.isfinite(points)):
            raise ConfigurationError(f"path {name!r}: give an (N >= 2, 3) array of finite points [m], got shape "
                                     f"{points.shape}", key="points")
        path = f"paths/{name}"
        self._scene()[path].set_object(g.Line(g.PointsGeometry(points.T),
                                         g.LineBasicMaterial(color=hex_color(as_rgba(color, key="color")))))
        self._static_points.append(points)
        return path

    # ------------------------------------------------------------------ frames
    def _configurations(self, q: Any) -> list[np.ndarray]:
        """The configurations of every robot from q (one robot: its q; several: a list)."""
        if len(self.robots) == 1:
            arr = np.asarray(q[0] if isinstance(q, (list, tuple)) and len(q) == 1 and np.ndim(q[0]) == 1 else q,
                             dtype=float)
            qs = [arr]
        else:
            if not isinstance(q, (list, tuple)) or len(q) != len(self.robots):
                got = len(q) if isinstance(q, (list, tuple)) else f"an array of shape {np.shape(q)}"
                raise StateError(f"give a list of {len(self.robots)} configurations (robots {self.names}), got {got}",
                                 key="q")
            qs = [np.asarray(x, dtype=float) for x in q]
        for robot, name, x in zip(self.robots, self.names, qs):
            if x.shape != (robot.model.nq,):
                raise StateError(f"robot '{name}': q has shape {x.shape}, expected ({robot.model.nq},) "
                                 f"(joints {robot.joint_names})", robot=name, key="q", value=x.shape)
            if not np.all(np.isfinite(x)):
                raise StateError(f"robot '{name}': q has non-finite entries {x}", robot=name, key="q", value=x)
        return qs

    def _make_frame(self, t: float, q: Any, transforms: Mapping[str, np.ndarray] | None,
                    markers: Mapping[str, ArrayLike] | None, data: dict[str, Any] | None = None) -> Frame:
        return self._frame(t, self._configurations(q), transforms, markers, data)

    def _frame(self, t: float, qs: list[np.ndarray], transforms: Mapping[str, np.ndarray] | None,
               markers: Mapping[str, ArrayLike] | None, data: dict[str, Any] | None = None) -> Frame:
        """A frame of configurations that `_configurations` returned (copied here)."""
        if not math.isfinite(t):
            raise StateError(f"t = {t} s must be finite", key="t", value=t)
        qs = [x.copy() for x in qs]
        extra = {path: np.asarray(T, dtype=float) for path, T in (transforms or {}).items()}
        for name, p in (markers or {}).items():
            if name not in self._markers:
                raise ConfigurationError(f"marker {name!r} does not exist; add it first with add_marker({name!r}); "
                                         f"markers: {sorted(self._markers)}", key="markers", value=name)
            position = np.asarray(p, dtype=float)
            if position.shape != (3,) or not np.all(np.isfinite(position)):
                raise ConfigurationError(f"marker {name!r}: give its position as 3 finite numbers (x, y, z) [m], got "
                                         f"{p!r}", key="markers", value=name)
            extra[self._markers[name]] = translation(position)
        task = [r.task_position(x) for r, x in zip(self.robots, qs)] if self._overlays else []
        return Frame(float(t), qs, task, extra, data or {})

    def transforms(self, frame: Frame) -> dict[str, np.ndarray]:
        """Every moving node's transform at a frame: the robots' visuals, the overlays, your nodes.

        Args:
            frame: A frame (see `frames`).

        Returns:
            Scene path -> 4x4 transform (what `display` sends and the animation keys hold).
        """
        out: dict[str, np.ndarray] = {}
        for visual, q in zip(self._visuals, frame.qs):
            out.update(visual.placements(q))
        for overlay in self._overlays:
            out.update(overlay.transforms(frame))
        out.update(frame.transforms)
        return out

    def _scene(self) -> Any:
        """The live scene, or a ViewerError once the viewer is closed."""
        if self.vis is None:
            raise ViewerError("this viewer is closed; create a new Viewer to show or save more", key="viewer")
        return self.vis

    def _show(self, frame: Frame, update_overlays: bool = True) -> None:
        self._scene()
        if self.camera is None:
            self.frame_camera([frame.qs], self._marker_points([frame]))
        for path, T in self.transforms(frame).items():
            self.vis[path].set_transform(T)
        if update_overlays:
            for overlay in self._overlays:
                overlay.show(self.vis, frame)

    def _marker_points(self, frames: Sequence[Frame]) -> np.ndarray:
        paths = set(self._markers.values())
        points = [T[:3, 3] for f in frames for path, T in f.transforms.items() if path in paths]
        return np.array(points) if points else np.zeros((0, 3))

    # ------------------------------------------------------------------ public
    def display(self, q: Any, t: float = 0.0, *, transforms: Mapping[str, np.ndarray] | None = None,
                markers: Mapping[str, ArrayLike] | None = None) -> None:
        """Show the robots at q now (the first call also frames the camera on them).

        Args:
            q: The configuration (one robot) or a list of configurations (several robots).
            t: [s] Time (for overlays that depend on it).
            transforms: Scene path -> 4x4 transform of your own nodes.
            markers: Marker name -> (x, y, z) [m] (see `add_marker`).

        Raises:
            StateError: A configuration has the wrong size or non-finite entries.
            ConfigurationError: An unknown marker.
        """
        self._show(self._make_frame(t, q, transforms, markers))

    def record(self, t: float, q: Any, *, transforms: Mapping[str, np.ndarray] | None = None,
               markers: Mapping[str, ArrayLike] | None = None) -> None:
        """Keep a frame for `save_html` (nothing is sent to the scene; call `display` to watch live).

        Args:
            t: [s] The frame's time; frames play at their own times (any order, any rate).
            q: The configuration (one robot) or a list of configurations (several robots).
            transforms: Scene path -> 4x4 transform of your own nodes.
            markers: Marker name -> (x, y, z) [m] (see `add_marker`).

        Raises:
            StateError: A configuration has the wrong size or non-finite entries, or t is not finite.
            ConfigurationError: An unknown marker.
        """
        self._frames.append(self._make_frame(t, q, transforms, markers))

    @property
    def frames(self) -> list[Frame]:
        """The frames recorded so far."""
        return list(self._frames)

    def clear_recording(self) -> None:
        """Forget the recorded frames."""
        self._frames = []

    def frame_camera(self, qs: Sequence[Any] | None = None, points: np.ndarray | None = None) -> CameraView:
        """Point the camera at the robots so that their bounding box fills `fill` of the view.

        Args:
            qs: Configurations to keep in view, each what `display` takes (one robot: a list of
                q; several: a list of lists of q). Default: the robots' neutral configurations.
            points: Further world points [m] to keep in view.

        Returns:
            The `CameraView` set.
        """
        if qs is None:
            configurations = [[r.neutral() for r in self.robots]]
        else:
            configurations = [self._configurations(q) for q in qs]
        world = [v.world_points([c[i] for c in configurations]) for i, v in enumerate(self._visuals)]
        world += self._static_points
        if points is not None and len(points):
            world.append(np.asarray(points, dtype=float).reshape(-1, 3))
        self.camera = frame_points(np.vstack(world), self.camera_direction, self.fill)
        self.camera.apply(self._scene())
        return self.camera

    def save_html(self, path: str | Path, *, fps: float | None = None, loop: bool = True) -> int:
        """Write the recorded frames as one self-contained HTML page that plays by itself.

        The camera is framed on the robots over the whole recording; the page opens at the
        first frame and plays in real time, looping (meshcat's controls pause and scrub it).
        The file is written to a temporary name in the same folder and renamed: complete or absent.

        Args:
            path: The HTML file to write.
            fps: [1/s] Keep at most this many frames per second (None: every recorded frame).
            loop: Play forever (True) or once.

        Returns:
            The file's size [bytes].

        Raises:
            ConfigurationError: Nothing was recorded.
            OutputError: The file cannot be written (or `path` is a folder).
            ViewerError: The viewer is closed.
        """
        self._scene()
        if Path(path).is_dir():
            raise OutputError(f"{path} is a folder; give the HTML file's path, e.g. {Path(path) / 'run.html'}",
                              key="path", value=str(path))
        frames = thin(self._frames, fps)
        if not frames:
            raise ConfigurationError("nothing recorded: call record(t, q) in your loop before save_html", key="frames")
        step = max(1, len(frames) // CAMERA_SAMPLES)
        sampled = frames[::step] + [frames[-1]]
        self.frame_camera([f.qs for f in sampled], self._marker_points(frames))
        for overlay in self._overlays:
            overlay.finish(self.vis, frames)
        self._show(frames[0], update_overlays=False)
        animation = build_animation(frames, self.transforms)
        self.vis.set_animation(animation, play=True, repetitions=math.inf if loop else 1)
        return write_atomic(path, self.vis.static_html())

    def close(self) -> None:
        """Disconnect, and stop the server this viewer started (if any); safe to call twice."""
        vis = getattr(self, "vis", None)
        if vis is not None:
            with contextlib.suppress(Exception):  # already closed
                vis.window.zmq_socket.close(linger=0)
            self.vis = None
        server = getattr(self, "server", None)
        if server is not None:
            server.stop()
            self.server = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------- teams
def _desired_point(reference: Reference, t: float) -> np.ndarray:
    """A leader's desired task point X_d(t) [m] from its `Reference`."""
    return reference.sample(t)[0]


def _follower_target(team: Team, follower: Follower, qs: Sequence[np.ndarray], t: float) -> np.ndarray:
    """A follower's target point (task coordinates) at t for the configurations qs (team order).

    X_ref,i = sum_j a_ij(t) X_j of its neighbours' *actual* task points (SPEC section 2; the
    team's `reference_point`). The one place the viewer asks the team for a target.
    """
    points = {m.name: m.robot.task_position(q) for m, q in zip(team.members, qs)}
    return np.asarray(team.reference_point(follower.name, points, t), dtype=float)


class ContainmentViewer(Viewer):
    """A team in one scene: its robots in role colours and its overlays (see overlays.py).

    In each follower's task plane (SPEC section 5): the leaders' desired paths, task points and
    hull, the follower's target and its task point, and the traces of all task points.
    """

    def __init__(self, team: Team, *, zmq_url: str | None = None, side_by_side: float = 0.0,
                 duration: float = 20.0, camera_direction: Sequence[float] | None = None) -> None:
        """Args:
            team: The team.
            zmq_url: Attach to a meshcat server you run; None starts our own (127.0.0.1).
            side_by_side: [m] Draw robot k at y = k * side_by_side (planar teams in one plane).
            duration: [s] Span of the leaders' desired paths drawn.
            camera_direction: From the robots towards the eye; None: from the first follower's
                task plane (camera.PLANE_DIRECTIONS), more from the side for x-z arms drawn side by
                side (camera.SIDE_BY_SIDE_DIRECTION).

        Raises:
            ViewerError: No server can be started or reached, or a robot has no geometry.
        """
        self.team = team
        members = list(team.members)
        roles = team.roles
        offsets = [np.array([0.0, k * side_by_side, 0.0]) for k in range(len(members))]
        super().__init__([m.robot for m in members], zmq_url=zmq_url, names=[m.name for m in members], roles=roles,
                         offsets=offsets)
        self._member_index = {id(m): k for k, m in enumerate(members)}
        colors = [cast(tuple[float, ...], v.color) for v in self._visuals]  # role colours: never None here
        leaders = [LeaderDrawing(m.name, self._index(m), colors[self._index(m)],
                                 partial(_desired_point, m.reference) if m.reference is not None else None)
                   for m in team.leaders]
        self.followers = list(team.followers)
        self.planes: list[TaskPlane] = []
        followers_of: dict[Any, list[Any]] = {}
        anchors: list[Member] = [*self.followers] or list(team.leaders[:1])
        for member in anchors:
            k = self._index(member)
            plane = TaskPlane.for_robot(member.name, member.robot, self._visuals[k].task_point_world(member.q0))
            if plane.key not in followers_of:
                followers_of[plane.key] = []
                self.planes.append(plane)
            followers_of[plane.key].append(member)
        if camera_direction is None:
            spread = side_by_side != 0.0 and len(members) > 1 and tuple(sorted(self.planes[0].axes)) == (0, 2)
            camera_direction = SIDE_BY_SIDE_DIRECTION if spread else direction_for_axes(self.planes[0].axes)
        self.camera_direction = tuple(float(c) for c in camera_direction)
        try:
            for plane in self.planes:
                drawn = [m for m in self.followers if any(m is f for f in followers_of[plane.key])]
                self.add_overlay(LeaderOverlay(plane, leaders, duration))
                for follower in drawn:
                    k = self._index(follower)
                    self.add_overlay(FollowerOverlay(plane, follower.name, k, colors[k]))
                traced = [(m.name, self._index(m), colors[self._index(m)]) for m in list(team.leaders) + drawn]
                self.add_overlay(TraceOverlay(plane, traced))
            self.frame_camera([[m.q0 for m in members]])
        except Exception:
            self.close()
            raise

    def _index(self, member: Member) -> int:
        return self._member_index[id(member)]

    def to_world(self, x: Sequence[float] | np.ndarray) -> np.ndarray:
        """A task point as a world point of the first follower's plane (the first leader's without one)."""
        return self.planes[0].to_world(x)

    def follower_tip_world(self, q: np.ndarray, follower: Member | None = None) -> np.ndarray:
        """Where a follower's task frame is drawn [m] (default the first follower)."""
        member = follower or (self.followers[0] if self.followers else self.team.leaders[0])
        return self._visuals[self._index(member)].task_point_world(q)

    def _targets(self, qs: Sequence[np.ndarray], t: float) -> dict[str, np.ndarray]:
        return {f.name: _follower_target(self.team, f, qs, t) for f in self.followers}

    def result_frame(self, result: Result, k: int) -> Frame:
        """Logged row k of a `Result` as a frame; each follower's target is its logged reference X_ref[k]."""
        qs = [result.robot(name).q[k] for name in self.names]
        targets = {f.name: np.array(result.robot(f.name).X_ref[k]) for f in self.followers}  # the reference is the target
        return self._make_frame(float(result.t[k]), qs, None, None, {"targets": targets})

    def display(self, q: Any, t: float = 0.0, trace: bool = True, *,
                transforms: Mapping[str, np.ndarray] | None = None,
                markers: Mapping[str, ArrayLike] | None = None) -> None:
        """Show every robot at its configuration in q (team order) at time t [s].

        Args:
            q: One configuration per member (team order).
            t: [s] Time (the followers' targets depend on it).
            trace: Extend the traces by this frame.
            transforms: Scene path -> 4x4 transform of your own nodes.
            markers: Marker name -> (x, y, z) [m].
        """
        qs = self._configurations(q)
        self._show(self._frame(t, qs, transforms, markers, {"targets": self._targets(qs, t)}), trace)

    def record(self, t: float, q: Any, *, transforms: Mapping[str, np.ndarray] | None = None,
               markers: Mapping[str, ArrayLike] | None = None) -> None:
        """Keep a frame of the team (q in team order) for `save_html`; the targets are computed live."""
        qs = self._configurations(q)
        self._frames.append(self._frame(t, qs, transforms, markers, {"targets": self._targets(qs, t)}))

    def show_result(self, result: Result, k: int) -> None:
        """Show logged row k of a `Result` (the followers' targets from their logged references)."""
        self._show(self.result_frame(result, k))

    def play(self, result: Result, rate: float = 1.0, fps: float = 25.0) -> None:
        """Replay a `Result` at `rate` times real time, updating the scene at `fps` [1/s]."""
        if rate <= 0:
            return
        stride = max(1, round(1.0 / (fps * _row_period(result))))
        start = time.perf_counter()
        for k in range(0, len(result.t), stride):
            self.show_result(result, k)
            delay = result.t[k] / rate - (time.perf_counter() - start)
            if delay > 0:
                time.sleep(delay)

    def record_result(self, result: Result, fps: float = 20.0) -> None:
        """Replace the recording by a `Result` sampled at `fps` frames per second [1/s]."""
        stride = max(1, round(1.0 / (fps * _row_period(result))))
        steps = list(range(0, len(result.t), stride))
        if steps[-1] != len(result.t) - 1:
            steps.append(len(result.t) - 1)
        self._frames = [self.result_frame(result, k) for k in steps]

    def write_html(self, result: Result, path: str | Path, fps: float = 20.0) -> int:
        """Write a `Result` as one self-contained HTML animation that plays by itself, looping.

        Args:
            result: The run.
            path: The HTML file (written to a temporary name and renamed: complete or absent).
            fps: [1/s] Frames per second of simulated time.

        Returns:
            The file's size [bytes].
        """
        self.record_result(result, fps)
        return self.save_html(path)


def _row_period(result: Result) -> float:
    """[s] Time between logged rows of a `Result` (dt times its log_every)."""
    return float(result.t[1] - result.t[0]) if len(result.t) > 1 else float(result.dt)


def make_display_callback(viewer: ContainmentViewer, dt: float, fps: float = 25.0) -> Callable[[int, float, Any], None]:
    """An `on_step` callback for `simulate` that updates the viewer at `fps` [1/s] of simulated time.

    Args:
        viewer: The viewer.
        dt: [s] The simulation step (on_step's k counts steps; the result's row is k // log_every).
        fps: [1/s] Display updates per simulated second.

    Returns:
        on_step(k, t, result).
    """
    stride = max(1, math.ceil(1.0 / (fps * dt)))

    def on_step(k: int, t: float, result: Result) -> None:
        if k % stride == 0:
            viewer.show_result(result, k // getattr(result, "log_every", 1))  # step k is logged in this row

    return on_step
