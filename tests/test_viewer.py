"""The meshcat viewer in a real browser (Debian's Chromium driven by Playwright).

Screenshots are kept under test-artifacts/ (the path is printed). Under CI=true these tests
must run: a missing browser is a failure there, a skip elsewhere.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import REPO

from robot_containment import cli
from robot_containment.scenario.loading import load_scenario
from robot_containment.sim.loop import simulate
from robot_containment.viz.viewer import ContainmentViewer, MeshcatServer

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
ARTIFACTS = REPO / "test-artifacts"
FLAGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

SCENE_PATHS = """() => {
  const out = {};
  const walk = (node, path) => {
    const obj = node.object;
    let meshes = 0;
    if (obj) obj.traverse(o => { if (o.isMesh || o.isLine) meshes += 1; });
    out[path] = meshes;
    for (const [k, c] of Object.entries(node.children)) walk(c, path + '/' + k);
  };
  walk(window.viewer.scene_tree, '');
  return out;
}"""

# Position of a node in meshcat's (z-up) world: relative to the /meshcat root, whose three.js
# parent turns z-up into three.js's y-up.
WORLD_POSITION = """(path) => {
  const find = (p) => { let n = window.viewer.scene_tree;
    for (const part of p.split('/').filter(x => x)) n = n.children[part]; return n.object; };
  const obj = find(path), root = find('/meshcat');
  obj.updateWorldMatrix(true, false);
  const m = root.matrixWorld.clone().invert().multiply(obj.matrixWorld).elements;
  return [m[12], m[13], m[14]];
}"""


@pytest.fixture(scope="module")
def browser():
    if not os.path.exists(CHROMIUM):
        if os.environ.get("CI") == "true":
            pytest.fail("Chromium is not installed (apt-get install chromium); required under CI=true")
        pytest.skip("Chromium is not installed (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        if os.environ.get("CI") == "true":
            pytest.fail("playwright is not installed; required under CI=true")
        pytest.skip("playwright is not installed")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield b
        b.close()


def _wait_for_scene(page, required, timeout=30.0):
    """Poll the page's scene tree until every required path holds geometry."""
    deadline = time.monotonic() + timeout
    while True:
        paths = page.evaluate("() => window.viewer ? 1 : 0") and page.evaluate(SCENE_PATHS)
        if paths and all(paths.get(r, 0) > 0 for r in required):
            page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
            return paths
        if time.monotonic() > deadline:
            missing = [r for r in required if not paths or paths.get(r, 0) == 0]
            raise AssertionError(f"scene not built within {timeout} s; missing {missing}")
        time.sleep(0.2)


def _screenshot(page, name):
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / name
    page.screenshot(path=str(path))
    print(f"screenshot: {path}")
    assert path.stat().st_size > 10000
    return path


def _required_paths(team, links):
    req = []
    for member in team.members:
        for g in member.robot.visual_model.geometryObjects:
            if g.name.startswith("link_"):
                req.append(f"/meshcat/robots/{member.name}/visuals/{g.name}")
        assert sum(1 for g in member.robot.visual_model.geometryObjects if g.name.startswith("link_")) == 2 * links[member.name]
    req += [f"/meshcat/overlays/desired/{leader.name}" for leader in team.leaders]
    req += [f"/meshcat/overlays/hull/edge_{i}" for i in range(3)]
    req += ["/meshcat/overlays/target", "/meshcat/overlays/follower_tip"]
    return req


def _geometry_world(member, q, name, offset):
    robot = member.robot
    data, gdata = robot.model.createData(), pin.GeometryData(robot.visual_model)
    pin.forwardKinematics(robot.model, data, q)
    pin.updateGeometryPlacements(robot.model, data, robot.visual_model, gdata)
    return gdata.oMg[robot.visual_model.getGeometryId(name)].translation + offset


def test_live_viewer_paper_sim(browser):
    scenario = load_scenario("paper-sim")
    team = scenario.build_team()
    result = simulate(team, 0.5, 1e-3)
    with ContainmentViewer(team, side_by_side=0.5, duration=20.0) as viewer:
        for k in range(0, len(result.t), 100):  # a live display, at 10 Hz of simulated time
            viewer.show_result(result, k)
        page = browser.new_page(viewport={"width": 1100, "height": 800})
        page.goto(viewer.url)
        required = _required_paths(team, {"L1": 3, "L2": 3, "L3": 3, "F": 3})
        paths = _wait_for_scene(page, required + [f"/meshcat/overlays/trace/{m.name}" for m in team.members])
        assert all(paths[f"/meshcat/robots/{m.name}/visuals/link_{i}_0"] > 0 for m in team.members for i in (1, 2, 3))
        q_f = result.follower.q[500]
        tip = np.array(page.evaluate(WORLD_POSITION, "/meshcat/overlays/follower_tip"))
        np.testing.assert_allclose(tip, viewer.follower_tip_world(q_f), atol=1e-6)
        expected_tip = pin.SE3.Identity()
        data = team.follower.robot.model.createData()
        pin.framesForwardKinematics(team.follower.robot.model, data, q_f)
        expected_tip = data.oMf[team.follower.robot.model.getFrameId("tip")].translation + [0.0, 1.5, 0.0]
        np.testing.assert_allclose(tip, expected_tip, atol=1e-6)
        offset = viewer.offsets[-1]
        rod = np.array(page.evaluate(WORLD_POSITION, "/meshcat/robots/F/visuals/link_3_0"))
        np.testing.assert_allclose(rod, _geometry_world(team.follower, q_f, "link_3_0", offset), atol=1e-6)
        _screenshot(page, "viewer-paper-sim-live.png")
        page.close()


def test_recorded_html_paper_experiment(browser, tmp_path):
    html, out = tmp_path / "run.html", tmp_path / "out"
    assert cli.main(["run", "paper-experiment", "--duration", "2", "--out", str(out), "--no-plots", "--html", str(html)]) == 0
    size = html.stat().st_size
    assert 1e5 < size < 2e7
    traj = np.load(out / "trajectory.npz")
    team = load_scenario("paper-experiment").build_team()
    page = browser.new_page(viewport={"width": 1100, "height": 800})
    page.goto(html.as_uri())
    _wait_for_scene(page, _required_paths(team, {"L1": 3, "L2": 3, "L3": 3, "F": 4}))
    frame_time = 1.5  # [s]; the animation runs at 20 frames/s of simulated time
    page.evaluate("(t) => { const a = window.viewer.animator; a.play(); a.pause(); a.seek(t); }", frame_time)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    k = int(round(frame_time / 1e-3))
    q_f = traj["F_q"][k]
    member = team.follower
    data = member.robot.model.createData()
    pin.framesForwardKinematics(member.robot.model, data, q_f)
    expected = data.oMf[member.robot.model.getFrameId("tip")].translation
    tip = np.array(page.evaluate(WORLD_POSITION, "/meshcat/overlays/follower_tip"))
    np.testing.assert_allclose(tip, expected, atol=1e-6)
    rod = np.array(page.evaluate(WORLD_POSITION, "/meshcat/robots/F/visuals/link_4_0"))
    np.testing.assert_allclose(rod, _geometry_world(member, q_f, "link_4_0", np.zeros(3)), atol=1e-6)
    start = np.array(page.evaluate(WORLD_POSITION, "/meshcat/overlays/leader_point/L1"))
    assert np.linalg.norm(start - np.array([*traj["L1_X"][k], 0.0])) < 1e-6  # leaders drawn in the follower's plane
    _screenshot(page, "viewer-paper-experiment-recorded.png")
    page.close()


def _listening_addresses(pid):
    """Local (address, port) of the TCP sockets in LISTEN state owned by pid (from /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A" and fields[9] in inodes:  # 0A = LISTEN
                address, port = fields[1].split(":")
                found.append((address, int(port, 16)))
    return found


def test_server_listens_on_loopback_only():
    server = MeshcatServer()
    try:
        addresses = _listening_addresses(server.process.pid)
        assert len(addresses) >= 2, addresses  # zmq and http/websocket
        loopback = {"0100007F", "00000000000000000000000001000000"}
        assert all(a in loopback for a, _ in addresses), addresses
    finally:
        server.stop()
    assert server.process.poll() is not None


def test_server_does_not_outlive_a_killed_parent():
    script = ("import sys, time; from robot_containment.viz.viewer import MeshcatServer; s = MeshcatServer(); "
              "print(s.process.pid, flush=True); time.sleep(60)")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    server_pid = int(parent.stdout.readline())
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and Path(f"/proc/{server_pid}").exists():
        status = Path(f"/proc/{server_pid}/status").read_text() if Path(f"/proc/{server_pid}/status").exists() else ""
        if "zombie" in status:
            break
        time.sleep(0.2)
    assert not Path(f"/proc/{server_pid}").exists() or "zombie" in Path(f"/proc/{server_pid}/status").read_text()


def test_run_succeeds_when_no_viewer_can_start(tmp_path, capsys):
    out = tmp_path / "o"
    code = cli.main(["run", "paper-sim", "--duration", "0.05", "--out", str(out), "--no-plots", "--viz",
                     "--zmq-url", "tcp://127.0.0.1:1", "--viz-rate", "0"])
    assert code == 0
    assert "viewer unavailable, running without it" in capsys.readouterr().err
    assert json.loads((out / "summary.json").read_text())["steps"] == 50


def test_live_cli_viewer_cleans_up(tmp_path):
    before = _meshcat_servers()
    assert cli.main(["run", "paper-sim", "--duration", "0.1", "--out", str(tmp_path / "o"), "--no-plots", "--viz", "--viz-rate", "0"]) == 0
    assert _meshcat_servers() == before


def _meshcat_servers():
    pids = set()
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                cmd = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if b"robot_containment.viz.server" in cmd and "zombie" not in (proc / "status").read_text():
                pids.add(int(proc.name))
    return pids


def test_no_server_left_behind():
    """Runs last in this module: every server started above is gone."""
    time.sleep(0.5)
    assert _meshcat_servers() == set()
