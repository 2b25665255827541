"""Recorded frames: ordering and thinning, the animation's keys, and the all-or-nothing write."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robot_containment.errors import OutputError
from robot_containment.viz.recording import KEYS_PER_SECOND, Frame, build_animation, thin, write_atomic


def _frame(t, value=0.0):
    return Frame(t, [np.array([value])], [np.zeros(2)])


def test_thin_sorts_keeps_the_last_of_equal_times_and_limits_the_rate():
    frames = [_frame(0.3, 1), _frame(0.0, 2), _frame(0.1, 3), _frame(0.1, 4), _frame(0.2, 5), _frame(0.25, 6)]
    kept = thin(frames, None)
    assert [f.t for f in kept] == [0.0, 0.1, 0.2, 0.25, 0.3]
    assert kept[1].qs[0][0] == 4  # recorded last at t = 0.1
    sparse = thin(frames, fps=8.0)  # at least 0.125 s apart, the final frame kept
    assert [f.t for f in sparse] == [0.0, 0.2, 0.3]
    assert thin([], 10.0) == []


def test_animation_keys_are_the_frames_transforms_at_their_times(rng):
    times = [0.5, 0.54, 0.61, 1.0]
    transforms = {t: {"robots/a/visuals/link": pin.SE3.Random().homogeneous,
                      "overlays/tip/F": pin.SE3(np.eye(3), rng.normal(size=3)).homogeneous} for t in times}
    frames = [_frame(t) for t in times]
    lowered = {clip["path"]: clip["clip"] for clip in build_animation(frames, lambda f: transforms[f.t]).lower()}
    assert set(lowered) == {"/meshcat/robots/a/visuals/link", "/meshcat/overlays/tip/F"}
    for path, clip in lowered.items():
        assert clip["fps"] == KEYS_PER_SECOND
        tracks = {track["name"]: track for track in clip["tracks"]}
        keys = [key["time"] for key in tracks[".position"]["keys"]]
        assert keys == [0, 40, 110, 500]  # milliseconds after the first frame
        for t, position, quaternion in zip(times, tracks[".position"]["keys"], tracks[".quaternion"]["keys"]):
            T = transforms[t][path.removeprefix("/meshcat/")]
            np.testing.assert_allclose(position["value"], T[:3, 3], atol=1e-15)
            x, y, z, w = quaternion["value"]  # three.js order
            R = pin.Quaternion(w, x, y, z).toRotationMatrix()
            np.testing.assert_allclose(R, T[:3, :3], atol=1e-12)


def test_write_atomic_writes_the_whole_text(tmp_path):
    path = tmp_path / "sub" / "run.html"
    text = "<html>é" + "x" * 100000 + "</html>"
    assert write_atomic(path, text) == len(text.encode("utf-8"))
    assert path.read_text(encoding="utf-8") == text
    assert sorted(p.name for p in path.parent.iterdir()) == ["run.html"]


def test_a_failed_write_leaves_nothing_partial(tmp_path, monkeypatch):
    path = tmp_path / "run.html"
    path.write_text("the previous file")

    def fail(self, target):
        raise OSError("disk full")

    monkeypatch.setattr(Path, "replace", fail)
    with pytest.raises(OutputError, match="disk full") as caught:
        write_atomic(path, "new content")
    assert caught.value.value == str(path)
    assert path.read_text() == "the previous file"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.html"]  # no partial file left
