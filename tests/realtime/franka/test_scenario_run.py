"""`robot-containment run` of a scenario on Frankas (plant = "franka"), through the command's code path, on
simulated FR3s that each test starts on loopback addresses of its own and stops.

Oracles: the results folder against libfranka's log of the same run (q, qd and t equal, the torque the
robots were commanded within B), the end effectors against the poses the robots reported (O_T_EE
placed by the base placements: an independent forward kinematics), the follower's distance to the
segment between the two leaders computed here from those poses, and the rows of a run that a lost
connection or Ctrl-C ended equal to the cycles libfranka answered."""

import json
import re

import numpy as np
import pytest

pytest.importorskip("pylibfranka", reason="the [franka] extra is not installed")
pytest.importorskip("franky_sim", reason="the [franka] extra is not installed")

from conftest import register

from robot_containment import cli
from robot_containment.realtime.franka import FrankaLog, SimulatedFrankas
from robot_containment.realtime.franka.recording import TeamRecording
from robot_containment.scenario.loading import shipped_scenarios

BASES = {"L1": (0.0, 0.06, 0.0), "L2": (0.0, -0.06, 0.0), "F": (0.0, 0.0, -0.04)}  # the shipped file's [m]
ONE_ARM = """
name = "one-fr3"
duration = 3.0
plant = "franka"
late_after = 0.5

[[leaders]]
name = "L"
address = "{address}"
model_load = true
reference = {{ type = "circle", center = "start", radius = 0.02, plane = "yz", rate = 1.0 }}
"""


def shipped_on(addresses, seconds):
    """The shipped franka-team scenario on the given addresses, `seconds` long, tolerant of a busy machine."""
    text = shipped_scenarios()["franka-team"].read_text()
    for default, address in zip(("127.0.0.2", "127.0.0.3", "127.0.0.4"), addresses):
        assert f'"{default}"' in text
        text = text.replace(f'"{default}"', f'"{address}"')
    assert "duration = 6.0" in text
    return text.replace("duration = 6.0", f"duration = {seconds}\nlate_after = 0.5")


def segment_distance(p, a, b):
    """Distance of points p to the segments [a, b] (rows)."""
    ab = b - a
    s = np.clip(np.sum((p - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def test_the_shipped_team_runs_on_simulated_fr3s_and_writes_what_they_measured(tmp_path, capsys):
    scenario, out = tmp_path / "team.toml", tmp_path / "out"
    with SimulatedFrankas(3) as sim:
        register(sim.process.pid)
        scenario.write_text(shipped_on(sim.addresses, 2.0))
        assert cli.main(["check", str(scenario)]) == 0  # read once at the measured start, no motion
        checked = capsys.readouterr().out
        assert re.findall(r"^(L1|L2|F) \((?:leader|follower)\): ", checked, re.M) == ["L1", "L2", "F"], checked
        assert cli.main(["run", str(scenario), "--out", str(out)]) == 0
    assert not sim.running
    printed = capsys.readouterr().out
    print(printed)
    log = FrankaLog.load(out / "franka-log.npz")
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "manifest.json").is_file() and (out / "figures" / "hull_distance.png").is_file()
    assert log.stop_reason == "completed" and log.addresses == sim.addresses
    with np.load(out / "trajectory.npz") as saved:
        trajectory = dict(saved)
    np.testing.assert_array_equal(trajectory["t"], log.t)  # every cycle, on the robots' clock
    # completed: the first state at 2 s or later ended the run, less than late_after after the last one logged
    # (states the robot went on without a command of ours make that gap more than one period)
    assert log.t[-1] >= 2.0 - log.late_after / log.rate_hz
    X = {}
    for i, (name, base) in enumerate(BASES.items()):
        np.testing.assert_array_equal(trajectory[f"{name}_q"], log.q[i])  # what libfranka measured
        np.testing.assert_array_equal(trajectory[f"{name}_qd"], log.qd[i])
        np.testing.assert_array_equal(trajectory[f"{name}_tau_applied"], log.tau_sent[i] + log.gravity[i])
        bound = np.array(summary["robots"][i]["torque_limit"])
        assert np.all(np.abs(trajectory[f"{name}_tau_applied"]) <= bound + 1e-9)  # |tau| <= B
        reported = log.pose[i][:, :3, 3] + np.array(base)  # O_T_EE in the team's world (the bases are not rotated)
        np.testing.assert_allclose(trajectory[f"{name}_X"], reported, atol=1e-5)
        X[name] = reported
    distance = segment_distance(X["F"], X["L1"], X["L2"])
    assert summary["containment"]["hull_distance_final"] == pytest.approx(distance[-1], abs=1e-5)
    assert abs(distance[0] - 0.04) < 1e-3  # it starts 4 cm outside the leaders' hull, as placed
    assert distance[-1] < 0.5 * distance[0]
    assert f"follower F: {distance[0] * 1e3:.2f} mm from the leaders' hull at the start, " in printed
    assert summary["franka"]["cycles"] == log.cycles and summary["franka"]["stop_reason"] == "completed"
    per_robot = summary["franka"]["skipped_states_per_robot"]  # each arm's own gaps; the total is per cycle, the most
    assert list(per_robot) == ["L1", "L2", "F"]  # any arm missed, so it lies between the largest and the sum
    assert max(per_robot.values()) <= summary["franka"]["skipped_states"] <= sum(per_robot.values())
    assert re.search(r"robot states without a command " + ", ".join(fr"{n} {name}" for name, n in per_robot.items()), printed)


def stop_at(monkeypatch, row, action):
    """`action()` when the recording is asked for the torques of cycle `row`."""
    original = TeamRecording.compute_torques

    def compute(self, t, states):
        if self.rows == row:
            action()
        return original(self, t, states)

    monkeypatch.setattr(TeamRecording, "compute_torques", compute)


def test_a_lost_robot_ends_the_run_and_the_cycles_before_are_written_whole(tmp_path, capsys, monkeypatch):
    scenario, out = tmp_path / "one.toml", tmp_path / "out"
    with SimulatedFrankas(1) as sim:
        register(sim.process.pid)
        scenario.write_text(ONE_ARM.format(address=sim.addresses[0]))
        stop_at(monkeypatch, 300, sim.kill)
        code = cli.main(["run", str(scenario), "--out", str(out), "--no-plots"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith(f"error: robot at {sim.addresses[0]}: the connection was lost at t = ")
    assert err[0].endswith(f"; the 300 cycles before are written whole in {out}")
    log = FrankaLog.load(out / "franka-log.npz")
    assert log.cycles == 300 and log.stop_reason == "robot failed"
    with np.load(out / "trajectory.npz") as trajectory:
        np.testing.assert_array_equal(trajectory["L_q"], log.q[0])
    assert json.loads((out / "summary.json").read_text())["franka"]["error"] == log.error


def test_ctrl_c_ends_the_motion_and_the_run_so_far_is_written(tmp_path, capsys, monkeypatch, simulated_arm):
    scenario, out = tmp_path / "one.toml", tmp_path / "out"
    scenario.write_text(ONE_ARM.format(address=simulated_arm.addresses[0]))

    def interrupt():
        raise KeyboardInterrupt

    stop_at(monkeypatch, 200, interrupt)
    assert cli.main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 130
    assert f"interrupted: the 200 cycles run are written whole in {out}" in capsys.readouterr().err
    log = FrankaLog.load(out / "franka-log.npz")
    assert log.cycles == 200 and log.stop_reason == "KeyboardInterrupt" and log.ramp_cycles >= 1
    with np.load(out / "trajectory.npz") as trajectory:
        np.testing.assert_array_equal(trajectory["L_q"], log.q[0])
        np.testing.assert_array_equal(trajectory["t"], log.t)


def test_a_loop_that_falls_behind_the_robot_exits_2_naming_late_after_and_flags_the_run(tmp_path, capsys, monkeypatch,
                                                                                          simulated_arm):
    """From a stranger's trial: a run the loop ended as late exited 0 with no flag, like a run that
    completed. It now ends as the other stops do (exit 2, one line, the cycles before written
    whole) and the summary flags how far it got."""
    import time

    scenario, out = tmp_path / "one.toml", tmp_path / "out"
    scenario.write_text(ONE_ARM.format(address=simulated_arm.addresses[0]).replace("late_after = 0.5", "late_after = 0.05"))
    stop_at(monkeypatch, 200, lambda: time.sleep(0.3))  # this process stalls: the robot's states go on
    assert cli.main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: the loop fell behind the robots at t = ")
    assert "late_after = 0.05 s" in err[0] and f"the 201 cycles before are written whole in {out}" in err[0]
    log = FrankaLog.load(out / "franka-log.npz")
    assert log.stop_reason == "late" and log.late[-1] and log.cycles == 202  # the late state is logged, without a command
    (flag,) = [f for f in json.loads((out / "summary.json").read_text())["flags"] if f["kind"] == "stopped"]
    assert flag["message"].startswith("the run ended at t = ") and "of the 3 s asked (late)" in flag["message"]


def test_no_robot_at_the_address_is_one_line_naming_it(tmp_path, capsys):
    scenario, out = tmp_path / "one.toml", tmp_path / "out"
    scenario.write_text(ONE_ARM.format(address="127.255.255.254"))
    assert cli.main(["run", str(scenario), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error: robot at 127.255.255.254: nothing accepts libfranka's connection there")
    assert err[0].endswith("or start a simulated one there: robot-containment franka-sim --addresses 127.255.255.254")
    assert not out.exists()  # nothing was written


@pytest.mark.parametrize("flag", [["--dt", "0.001"], ["--integrator", "euler"], ["--plant", "mujoco"],
                                  ["--control-period", "0.002"], ["--strict"], ["--viz"], ["--log-every", "2"],
                                  ["--duration", "0.0015"]])
def test_the_flags_of_a_simulation_are_refused_before_any_robot_is_reached(tmp_path, capsys, flag):
    scenario = tmp_path / "one.toml"
    scenario.write_text(ONE_ARM.format(address="127.255.255.254"))
    assert cli.main(["run", str(scenario), *flag, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {flag[0]}: "), err
    assert "connection" not in err[0] and not (tmp_path / "out").exists()
