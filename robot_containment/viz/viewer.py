"""A meshcat viewer of a team: the arms, the leaders' hull, the paths, live or recorded.

    viewer = ContainmentViewer(team)          # starts a loopback-only meshcat server
    print(viewer.url)
    viewer.display([q_L1, q_L2, q_L3, q_F], t)  # from your own loop, at a display rate
    viewer.close()

Scene layout (meshcat paths):
    /robots/<name>/visuals/...      each arm (Pinocchio's MeshcatVisualizer), own root node
    /overlays/desired/<leader>      each leader's desired path          (static line)
    /overlays/trace/<name>          each task point's trace             (line)
    /overlays/hull/edge_<i>         the leaders' hull at the instant    (cylinders)
    /overlays/leader_point/<name>   each leader's task point            (sphere)
    /overlays/target                the follower's target sum a_z X_Lz  (sphere)
    /overlays/follower_tip          the follower's task point           (sphere)
Overlays are drawn in the follower's task plane: task coordinates (a, b) map through the
follower's task axes (SPEC section 5), so containment is visible even when the leaders move in
another plane. `side_by_side` [m] draws the arms apart along y (no task coordinate changes).
"""

from __future__ import annotations

import atexit
import math
import os
import subprocess
import sys
import time

import numpy as np

from ..errors import ViewerError
from ..analysis.metrics import hull_edges
from ..viz.palette import FOLLOWER_COLOR, member_color
from ..team.graph import Team

AXIS = {"x": 0, "y": 1, "z": 2}


def _hex(rgba) -> int:
    r, g, b = (int(round(255 * c)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _probe(zmq_url: str, timeout: float = 3.0) -> str:
    """Ask a meshcat server for its web URL, failing after `timeout` [s] instead of hanging."""
    import zmq

    socket = zmq.Context.instance().socket(zmq.REQ)
    socket.setsockopt(zmq.LINGER, 0)
    try:
        socket.connect(zmq_url)
        socket.send(b"url")
        if not socket.poll(int(timeout * 1000)):
            raise ViewerError(f"no meshcat server answers at {zmq_url} within {timeout:g} s; start one "
                              "(meshcat-server) or omit --zmq-url to let the package start its own")
        return socket.recv().decode()
    except zmq.ZMQError as exc:
        raise ViewerError(f"cannot reach a meshcat server at {zmq_url}: {exc}") from exc
    finally:
        socket.close(linger=0)


class MeshcatServer:
    """A meshcat server process of our own: loopback only, dies with us (see server.py)."""

    def __init__(self, timeout: float = 20.0) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "robot_containment.viz.server", "--parent", str(os.getpid())],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
            start_new_session=True, text=True,
        )
        urls = {}
        deadline = time.monotonic() + timeout
        while len(urls) < 2:
            line = self.process.stdout.readline()
            if not line:
                code = self.process.poll()
                raise ViewerError(f"the meshcat server exited (code {code}) before printing its URLs")
            if "=" in line:
                key, value = line.strip().split("=", 1)
                urls[key] = value
            if time.monotonic() > deadline:
                self.stop()
                raise ViewerError("the meshcat server did not start within 20 s")
        self.zmq_url, self.web_url = urls["zmq_url"], urls["web_url"]
        atexit.register(self.stop)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout:
            self.process.stdout.close()


class ContainmentViewer:
    """Every robot of a team, its paths and the leaders' hull in one meshcat scene.

    team         -- the `Team` to show
    zmq_url      -- attach to a meshcat server the user runs; None starts our own (127.0.0.1)
    side_by_side -- [m] draw robot k at y = k * side_by_side (planar teams in one plane)
    duration     -- [s] span of the leaders' desired paths to draw
    """

    def __init__(self, team: Team, *, zmq_url: str | None = None, side_by_side: float = 0.0, duration: float = 20.0):
        import meshcat
        import meshcat.geometry as g
        from pinocchio.visualize import MeshcatVisualizer

        self.team, self.g = team, g
        self.server = None
        try:
            if zmq_url is None:
                self.server = MeshcatServer()
                zmq_url = self.server.zmq_url
            else:
                _probe(zmq_url)
            self.vis = meshcat.Visualizer(zmq_url=zmq_url)
        except ViewerError:
            raise
        except Exception as exc:  # zmq / tornado errors of every kind
            self.close()
            raise ViewerError(f"cannot start or reach a meshcat server ({exc}); run without the viewer") from exc
        self._set_timeout()
        self.url = self.vis.url()
        self.offsets = [np.array([0.0, k * side_by_side, 0.0]) for k in range(len(team.members))]
        self.visualizers = []
        for k, member in enumerate(team.members):
            robot = member.robot
            if robot.visual_model is None:
                raise ViewerError(f"robot '{member.name}' was loaded without geometry; load it with load_geometry=True")
            color = member_color(k, member is team.follower)
            viz = MeshcatVisualizer(robot.model, None, robot.visual_model)
            viz.initViewer(viewer=self.vis)
            viz.loadViewerModel(rootNodeName=f"robots/{member.name}", visual_color=list(color))
            self.vis[f"robots/{member.name}"].set_transform(self._translation(self.offsets[k]))
            self.visualizers.append(viz)
        self._plane = self._follower_plane()
        self._traces = [[] for _ in team.members]
        self._build_overlays(duration)
        self._set_camera()

    # ------------------------------------------------------------------ set-up
    def _set_timeout(self, milliseconds: int = 5000) -> None:
        import zmq

        socket = self.vis.window.zmq_socket
        socket.setsockopt(zmq.RCVTIMEO, milliseconds)
        socket.setsockopt(zmq.SNDTIMEO, milliseconds)

    @staticmethod
    def _translation(p) -> np.ndarray:
        T = np.eye(4)
        T[:3, 3] = p
        return T

    def _follower_plane(self):
        """(axes, base point) mapping task coordinates into the follower's displayed plane."""
        reference = self.team.follower or self.team.leaders[0]
        k = self.team.members.index(reference)
        robot = reference.robot
        axes = [AXIS[a] for a in robot.task_axes]
        base = np.zeros(3)
        import pinocchio as pin

        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, reference.q0)
        base[:] = data.oMf[robot.frame_ids[0]].translation + self.offsets[k]
        return axes, base

    def to_world(self, x: np.ndarray) -> np.ndarray:
        """A task point (in the follower's task coordinates) as a world point of its plane."""
        axes, base = self._plane
        p = base.copy()
        for value, axis in zip(x, axes):
            p[axis] = value
        return p

    def _build_overlays(self, duration: float) -> None:
        g = self.g
        for k, leader in enumerate(self.team.leaders):
            color = _hex(member_color(k, follower=False))
            ts = np.linspace(0.0, duration, max(2, int(duration * 20) + 1))
            path = np.array([self.to_world(leader.reference.sample(t)[0]) for t in ts])
            self.vis[f"overlays/desired/{leader.name}"].set_object(
                g.Line(g.PointsGeometry(path.T), g.LineBasicMaterial(color=color, opacity=0.6, transparent=True)))
            self.vis[f"overlays/leader_point/{leader.name}"].set_object(
                g.Sphere(0.012), g.MeshLambertMaterial(color=color))
        if self.team.follower is not None:
            self.vis["overlays/target"].set_object(g.Sphere(0.014), g.MeshLambertMaterial(color=0xff00ff, opacity=0.8, transparent=True))
            self.vis["overlays/follower_tip"].set_object(g.Sphere(0.010), g.MeshLambertMaterial(color=_hex(FOLLOWER_COLOR)))
        n = len(self.team.leaders)
        self._edge_count = max(1, n * (n - 1) // 2)
        for i in range(self._edge_count):
            self.vis[f"overlays/hull/edge_{i}"].set_object(g.Cylinder(1.0, 0.004), g.MeshLambertMaterial(color=0x333333))

    def _set_camera(self) -> None:
        """meshcat 0.3.2 orbits the world origin (the arms' bases): vertical task planes are seen
        from the front and slightly from the side, so that arms drawn side by side stay apart."""
        axes, _ = self._plane
        eye = np.array([0.9, -2.3, 1.0]) if sorted(axes) == [0, 2] else np.array([0.7, -1.5, 1.6])
        x, y, z = eye  # the camera node is y-up: world (x, y, z) is (x, z, -y) there
        self.vis["/Cameras/default/rotated/<object>"].set_property("position", [float(x), float(z), float(-y)])

    # ------------------------------------------------------------------ display
    @staticmethod
    def _edge_transform(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Map meshcat's unit cylinder (along y, centred) onto the segment p-q."""
        d = q - p
        length = float(np.linalg.norm(d))
        T = np.eye(4)
        T[:3, 3] = 0.5 * (p + q)
        if length < 1e-12:
            T[:3, :3] = 0.0
            return T
        y = d / length
        helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
        x = np.cross(y, helper)
        x /= np.linalg.norm(x)
        z = np.cross(x, y)
        T[:3, :3] = np.column_stack([x, y * length, z])
        return T

    def scene_transforms(self, qs, t: float) -> dict[str, np.ndarray]:
        """The overlay transforms at (qs, t): leader points, hull edges, target, follower tip."""
        team = self.team
        X = [m.robot.task_position(q) for m, q in zip(team.members, qs)]
        leader_points = np.array(X[: len(team.leaders)])
        transforms = {}
        world = [self.to_world(x) for x in leader_points]
        for leader, p in zip(team.leaders, world):
            transforms[f"overlays/leader_point/{leader.name}"] = self._translation(p)
        edges = hull_edges(leader_points)
        for i in range(self._edge_count):
            if i < len(edges):
                a, b = edges[i]
                transforms[f"overlays/hull/edge_{i}"] = self._edge_transform(world[a], world[b])
            else:
                transforms[f"overlays/hull/edge_{i}"] = self._edge_transform(world[0], world[0])
        if team.follower is not None:
            a = team.follower.weights.sample(t)[0]
            transforms["overlays/target"] = self._translation(self.to_world(a @ leader_points))
            transforms["overlays/follower_tip"] = self._translation(self.to_world(X[-1]))
        return transforms

    def follower_tip_world(self, q) -> np.ndarray:
        """Where the follower's task frame is drawn: Pinocchio's placement plus the display offset."""
        import pinocchio as pin

        member = self.team.follower or self.team.leaders[0]
        robot = member.robot
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        return data.oMf[robot.frame_ids[0]].translation + self.offsets[self.team.members.index(member)]

    def display(self, qs, t: float = 0.0, trace: bool = True) -> None:
        """Show every robot at its configuration in `qs` (team order) at time t [s]."""
        for viz, q in zip(self.visualizers, qs):
            viz.display(np.asarray(q, dtype=float))
        for path, T in self.scene_transforms(qs, t).items():
            self.vis[path].set_transform(T)
        if trace:
            self._update_traces(qs)

    def _update_traces(self, qs) -> None:
        g = self.g
        for k, (member, q) in enumerate(zip(self.team.members, qs)):
            self._traces[k].append(self.to_world(member.robot.task_position(q)))
            if len(self._traces[k]) >= 2:
                color = member_color(k, member is self.team.follower)
                self.vis[f"overlays/trace/{member.name}"].set_object(
                    g.Line(g.PointsGeometry(np.array(self._traces[k]).T), g.LineBasicMaterial(color=_hex(color))))

    def show_result(self, result, k: int) -> None:
        """Show step k of a `Result`."""
        self.display([log.q[k] for log in result.robots], float(result.t[k]))

    def play(self, result, rate: float = 1.0, fps: float = 25.0) -> None:
        """Replay a `Result` at `rate` times real time, updating the scene at `fps` [1/s]."""
        if rate <= 0:
            return
        stride = max(1, int(round(1.0 / (fps * result.dt))))
        start = time.perf_counter()
        for k in range(0, len(result.t), stride):
            self.show_result(result, k)
            delay = result.t[k] / rate - (time.perf_counter() - start)
            if delay > 0:
                time.sleep(delay)

    def record(self, result, fps: float = 20.0) -> None:
        """Load the whole run as a meshcat animation (transforms at `fps` frames per second)."""
        from meshcat.animation import Animation

        stride = max(1, int(round(1.0 / (fps * result.dt))))
        animation = Animation(default_framerate=fps)
        for frame_index, k in enumerate(range(0, len(result.t), stride)):
            qs = [log.q[k] for log in result.robots]
            with animation.at_frame(self.vis, frame_index) as frame:
                for viz, q in zip(self.visualizers, qs):
                    viewer, viz.viewer = viz.viewer, frame
                    try:
                        viz.display(q)
                    finally:
                        viz.viewer = viewer
                for path, T in self.scene_transforms(qs, float(result.t[k])).items():
                    frame[path].set_transform(T)
        g = self.g
        for k, log in enumerate(result.robots):  # complete traces, static
            member = self.team.members[k]
            color = member_color(k, member is self.team.follower)
            points = np.array([self.to_world(x) for x in log.X[::stride]])
            self.vis[f"overlays/trace/{member.name}"].set_object(
                g.Line(g.PointsGeometry(points.T), g.LineBasicMaterial(color=_hex(color))))
        self.show_result(result, 0)
        self.vis.set_animation(animation, play=False)

    def write_html(self, result, path, fps: float = 20.0) -> int:
        """Write one self-contained HTML file with the run as an animation; returns its size [bytes].
        Written to a temporary file and renamed: the file is complete or absent."""
        from pathlib import Path

        self.record(result, fps)
        html = self.vis.static_html()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_name(f".{path.name}.partial-{os.getpid()}")
        try:
            partial.write_text(html)
            partial.replace(path)
        finally:
            partial.unlink(missing_ok=True)
        return len(html.encode())

    def close(self) -> None:
        """Disconnect and stop the server this viewer started (if any)."""
        vis = getattr(self, "vis", None)
        if vis is not None:
            try:
                vis.window.zmq_socket.close(linger=0)
            except Exception:  # already closed
                pass
            self.vis = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    def __enter__(self) -> "ContainmentViewer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def make_display_callback(viewer: ContainmentViewer, dt: float, fps: float = 25.0):
    """An `on_step` callback for `simulate` that updates the viewer at `fps` of simulated time."""
    stride = max(1, int(math.ceil(1.0 / (fps * dt))))

    def on_step(k: int, t: float, result) -> None:
        if k % stride == 0:
            viewer.show_result(result, k)

    return on_step
