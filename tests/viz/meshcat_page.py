"""Driving Debian's Chromium with Playwright on meshcat pages: scene-tree queries and screenshots;
and the commands a saved page replays, read without a browser.

Flags and facts: shared/notes/meshcat.md. Screenshots are kept under test-artifacts/.
"""

from __future__ import annotations

import base64
import re
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "test-artifacts"
FLAGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

# Every scene-tree path with the number of meshes/lines below it.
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

# Position of a node in meshcat's (z-up) world: relative to the /meshcat root (whose three.js
# parents turn z-up into y-up and shift the scene for the camera).
WORLD_POSITION = """(path) => {
  const find = (p) => { let n = window.viewer.scene_tree;
    for (const part of p.split('/').filter(x => x)) n = n.children[part]; return n.object; };
  const obj = find(path), root = find('/meshcat');
  obj.updateWorldMatrix(true, false);
  const m = root.matrixWorld.clone().invert().multiply(obj.matrixWorld).elements;
  return [m[12], m[13], m[14]];
}"""

# The animation's time and a node's position read in one go (no frame can run in between).
TIME_AND_POSITION = """(path) => {
  const find = (p) => { let n = window.viewer.scene_tree;
    for (const part of p.split('/').filter(x => x)) n = n.children[part]; return n.object; };
  const obj = find(path), root = find('/meshcat');
  obj.updateWorldMatrix(true, false);
  const m = root.matrixWorld.clone().invert().multiply(obj.matrixWorld).elements;
  const a = window.viewer.animator;
  return {time: a.actions[0].time, playing: a.playing, position: [m[12], m[13], m[14]]};
}"""

# Normalized device coordinates (x right, y up; on screen within [-1, 1]) of the corners of the
# world-space bounding box of every mesh below `path`, with the page's own camera.
PROJECTED_BOX = """(path) => {
  let node = window.viewer.scene_tree;
  for (const part of path.split('/').filter(x => x)) node = node.children[part];
  const cam = window.viewer.camera;
  cam.updateMatrixWorld(true);
  node.object.updateWorldMatrix(true, true);
  const inv = cam.matrixWorld.clone().invert();
  const out = [];
  node.object.traverse(o => {
    if (!o.isMesh) return;
    o.geometry.computeBoundingBox();
    const b = o.geometry.boundingBox;
    for (const x of [b.min.x, b.max.x]) for (const y of [b.min.y, b.max.y]) for (const z of [b.min.z, b.max.z]) {
      const v = o.localToWorld(new cam.position.constructor(x, y, z));
      v.applyMatrix4(inv).applyMatrix4(cam.projectionMatrix);
      out.push([v.x, v.y]);
    }
  });
  return out;
}"""

# (r, g, b) of every mesh material below `path` (materials may be arrays).
MATERIAL_COLORS = """(path) => {
  let node = window.viewer.scene_tree;
  for (const part of path.split('/').filter(x => x)) node = node.children[part];
  const out = [];
  node.object.traverse(o => {
    if (!o.isMesh) return;
    for (const m of (Array.isArray(o.material) ? o.material : [o.material])) out.push([m.color.r, m.color.g, m.color.b]);
  });
  return out;
}"""

# A point of meshcat's world (the /meshcat frame) in normalized device coordinates of the page's camera.
PROJECT = """(p) => {
  const root = window.viewer.scene_tree.children['meshcat'].object, cam = window.viewer.camera;
  root.updateWorldMatrix(true, false); cam.updateMatrixWorld(true);
  const v = root.localToWorld(new cam.position.constructor(p[0], p[1], p[2])).project(cam);
  return [v.x, v.y];
}"""

SET_VISIBLE = """([path, visible]) => {
  let node = window.viewer.scene_tree;
  for (const part of path.split('/').filter(x => x)) node = node.children[part];
  node.object.visible = visible;
  window.viewer.set_dirty();
}"""

# two rendered frames, or 2 s when the page renders none (a page without frames must not hang the test)
TWO_FRAMES = "() => new Promise(r => { requestAnimationFrame(() => requestAnimationFrame(r)); setTimeout(r, 2000); })"


def wait_for_scene(page: Any, required: list[str], timeout: float = 30.0) -> dict[str, int]:
    """Poll the page's scene tree until every required path holds geometry, then wait two frames."""
    deadline = time.monotonic() + timeout
    while True:
        paths = page.evaluate("() => window.viewer ? 1 : 0") and page.evaluate(SCENE_PATHS)
        if paths and all(paths.get(r, 0) > 0 for r in required):
            page.evaluate(TWO_FRAMES)
            return paths
        if time.monotonic() > deadline:
            missing = [r for r in required if not paths or paths.get(r, 0) == 0]
            raise AssertionError(f"scene not built within {timeout} s; missing {missing}")
        time.sleep(0.2)


def screenshot(page: Any, name: str) -> Path:
    """Save a screenshot under test-artifacts/ and return its path."""
    ARTIFACTS.mkdir(exist_ok=True)
    path = ARTIFACTS / name
    page.screenshot(path=str(path))
    print(f"screenshot: {path}")
    assert path.stat().st_size > 10000
    return path


def pixels(page: Any) -> np.ndarray:
    """The page as an (H, W, 3) uint8 array (a PNG screenshot decoded by matplotlib)."""
    import io

    import matplotlib.image

    image = matplotlib.image.imread(io.BytesIO(page.screenshot()), format="png")
    return (np.asarray(image)[..., :3] * 255).round().astype(np.uint8)


def paused_at(page: Any, time_s: float) -> None:
    """Pause the page's animation and show it at time_s [s] (then wait two frames)."""
    page.evaluate("(t) => { const a = window.viewer.animator; a.pause(); a.seek(t); }", time_s)
    page.evaluate(TWO_FRAMES)


def page_commands(html: str) -> list[dict[str, Any]]:
    """The meshcat commands a static page replays (msgpack blobs in base64 data URLs)."""
    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in re.findall(r'base64,([A-Za-z0-9+/=]+)"', html)]


def camera_of(html: str) -> tuple[np.ndarray, np.ndarray]:
    """(target, eye) [m] of the camera a saved page sets last: the scene shift is -target, the
    camera's position property is eye - target in meshcat's y-up camera frame (viz/camera.py)."""
    commands = page_commands(html)
    shift = [c for c in commands if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    target = -np.reshape(shift[-1]["matrix"], (4, 4)).T[:3, 3]
    eye = [c for c in commands if c["type"] == "set_property" and c["path"] == "/Cameras/default/rotated/<object>"]
    x, z, minus_y = eye[-1]["value"]
    return target, target + np.array([x, -minus_y, z])
