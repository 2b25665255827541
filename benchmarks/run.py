"""Benchmarks of the controller step and of a paper-sim run, as ratios measured in one process.

    python benchmarks/run.py                      # full budget, writes benchmarks/results/latest.json
    python benchmarks/run.py --quick --out x.json # tiny budget (the test suite runs this)
    python benchmarks/compare.py a.json b.json    # ratios side by side

Definitions (issue 6):
- floor of a controller step: the smallest set of Pinocchio calls returning everything the step
  needs: computeCoriolisMatrix, crba, computeGeneralizedGravity, then getFrameJacobian and
  getFrameJacobianTimeVariation (LOCAL_WORLD_ALIGNED) per task frame;
- our step: `Controller.compute` through the public API (commanded + applied torque, logged signals);
- naive peer: the step as written by hand (np.linalg.pinv, separate kinematics calls, zetadot by
  a central finite difference of zeta);
- simulation floor: (step floor + one aba) x robots x 4 RK4 stages x steps.
Times are medians over batches cycling through random states; min and max are reported too.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin

from robot_containment import Controller, JointCombinationCost, Robot, paper_robot
from robot_containment.model.paper_arms import PlanarArmSpec, planar_arm_urdf_string
from robot_containment.control.references import Harmonic
from robot_containment.team.weights import ConstantWeights
from robot_containment.scenario.loading import load_scenario
from robot_containment.sim.loop import simulate
from robot_containment.team.graph import Follower, Leader, Team

HERE = Path(__file__).resolve().parent


def timed(function, states, batches: int, per_batch: int) -> dict:
    """Median, min and max [us] per call of function(state) over batches cycling through states."""
    samples = []
    k = 0
    for _ in range(batches):
        start = time.perf_counter()
        for _ in range(per_batch):
            function(*states[k % len(states)])
            k += 1
        samples.append((time.perf_counter() - start) / per_batch * 1e6)
    return {"median_us": statistics.median(samples), "min_us": min(samples), "max_us": max(samples)}


def floor_call(robot: Robot):
    m, d, frames = robot.model, robot.model.createData(), robot.frame_ids
    lwa = pin.LOCAL_WORLD_ALIGNED

    def call(q, qd, *_):
        pin.computeCoriolisMatrix(m, d, q, qd)
        pin.crba(m, d, q)
        pin.computeGeneralizedGravity(m, d, q)
        for f in frames:
            pin.getFrameJacobian(m, d, f, lwa)
            pin.getFrameJacobianTimeVariation(m, d, f, lwa)

    return call


def naive_step(robot: Robot, phi=1.0, lam=1.0, sigma=1.0, bound=1e3, h=1e-6):
    """What a user would write by hand: pinv, separate kinematics calls, zetadot by differences."""
    m, d = robot.model, robot.model.createData()
    rows = robot.rows
    n = robot.dof

    def kinematics(q):
        pin.computeJointJacobians(m, d, q)
        pin.framesForwardKinematics(m, d, q)
        J = np.vstack([pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED) for f in robot.frame_ids])[rows]
        X = np.concatenate([d.oMf[f].translation for f in robot.frame_ids])[rows % 6 + 3 * (rows // 6)]
        return X, J

    def zeta(q, xr, xdr):
        X, J = kinematics(q)
        Jp = np.linalg.pinv(J)
        psi = -0.01 * np.convolve(np.convolve(q, [1, -2, 1], "valid"), [1, -2, 1], "full")
        return Jp @ (xdr - (X - xr)) + (np.eye(n) - Jp @ J) @ psi, X, J

    def step(q, qd, xr, xdr, xddr):
        z, X, J = zeta(q, xr, xdr)
        zp = zeta(q + h * qd, xr + h * xdr, xdr + h * xddr)[0]
        zm = zeta(q - h * qd, xr - h * xdr, xdr - h * xddr)[0]
        zd = (zp - zm) / (2 * h)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(m, d, q, qd)
        G = pin.computeGeneralizedGravity(m, d, q)
        e, edot = X - xr, J @ qd - xdr
        tau = M @ zd + C @ z + G - J.T @ (phi * np.arctan(e) / (1 + e**2) + lam * edot) - sigma * (qd - z)
        return np.clip(tau, -bound, bound)

    return step


def arm(name: str) -> tuple[Robot, dict]:
    if name == "planar-3":
        return paper_robot("sim_leader_1"), {"torque_limit": 20.0}
    if name == "panda":
        return Robot.load("panda", "panda_hand_tcp", "xyz", locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
                          load_geometry=False), {"torque_limit": 90.0}
    if name == "chain-12":
        spec = PlanarArmSpec("chain12", (0.1,) * 12, (0.1,) * 12, "vertical", 50.0)
        return Robot.load(planar_arm_urdf_string(spec), "tip", "xz", load_geometry=False), {"torque_limit": 50.0}
    if name == "baxter-2-arms":
        locked = ["head_pan", "l_gripper_l_finger_joint", "l_gripper_r_finger_joint", "r_gripper_l_finger_joint",
                  "r_gripper_r_finger_joint"]
        return Robot.load("baxter", ["left_gripper", "right_gripper"], "xyz", locked_joints=locked,
                          load_geometry=False), {"torque_limit": 200.0}
    raise ValueError(name)


def random_states(robot: Robot, count: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    lower, upper = np.maximum(robot.lower_limits, -2.5), np.minimum(robot.upper_limits, 2.5)
    states = []
    for _ in range(count):
        q = rng.uniform(lower, upper)
        states.append((q, rng.normal(size=robot.dof), rng.normal(size=robot.task_dim) * 0.1,
                       rng.normal(size=robot.task_dim) * 0.1, rng.normal(size=robot.task_dim) * 0.1))
    return states


def bench_step(name: str, batches: int, per_batch: int) -> dict:
    robot, options = arm(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        controller = Controller(robot, subtask=JointCombinationCost(robot.dof), **options)
    states = [s for s in random_states(robot, 64) if _regular(robot, s[0])]
    floor = timed(floor_call(robot), states, batches, per_batch)
    ours = timed(controller.compute, states, batches, per_batch)
    naive_fn = naive_step(robot, bound=options["torque_limit"]) if len(robot.frame_ids) == 1 else None
    naive = timed(naive_fn, states, max(3, batches // 3), max(10, per_batch // 5)) if naive_fn else None
    return {
        "arm": name, "dof": robot.dof, "task_dim": robot.task_dim, "floor": floor, "ours": ours, "naive": naive,
        "ratio_to_floor": ours["median_us"] / floor["median_us"],
        "naive_speedup": naive["median_us"] / ours["median_us"] if naive else None,
        "max_rel_difference_to_straightforward": _difference_to_straightforward(robot, controller, states),
    }


def _regular(robot, q) -> bool:
    J = robot.task_jacobian(q)
    return np.sqrt(np.linalg.det(J @ J.T)) > 1e-2


def _difference_to_straightforward(robot, controller, states) -> float:
    """max |tau_ours - tau_explicit| / max(1, |tau_explicit|) with the explicit J+ / d(J+)/dt
    formulas of SPEC section 2 (relative to the torque's size; absolute below 1 N m)."""
    worst = 0.0
    for q, qd, xr, xdr, xddr in states[:16]:
        tau = controller.compute(q, qd, xr, xdr, xddr).tau_cmd.copy()
        robot.update(q, qd)
        J, Jd, M, C, G, X = robot.J, robot.Jdot, robot.M, robot.C, robot.G, robot.X
        Ai = np.linalg.inv(J @ J.T)
        Jp = J.T @ Ai
        dJp = Jd.T @ Ai - J.T @ Ai @ (Jd @ J.T + J @ Jd.T) @ Ai
        e, edot = X - xr, J @ qd - xdr
        w, wdot = xdr - e, xddr - edot
        psi, dpsi = controller.subtask.psi(q), controller.subtask.psi_jacobian(q) @ qd
        N = np.eye(robot.dof) - Jp @ J
        z = Jp @ w + N @ psi
        zd = dJp @ w + Jp @ wdot - (dJp @ J + Jp @ Jd) @ psi + N @ dpsi
        explicit = M @ zd + C @ z + G - J.T @ (np.arctan(e) / (1 + e**2) + edot) - (qd - z)
        worst = max(worst, float(np.abs(tau - explicit).max() / max(1.0, np.abs(explicit).max())))
    return worst


def simulation_floor_us(team: Team, batches: int, per_batch: int) -> float:
    """(step floor + aba) summed over the team's robots, per dynamics evaluation [us]."""
    total = 0.0
    for member in team.members:
        robot = member.robot
        call = floor_call(robot)
        data = robot.model.createData()
        tau = np.zeros(robot.dof)

        def with_aba(q, qd, *rest, call=call, data=data, robot=robot, tau=tau):
            call(q, qd)
            pin.aba(robot.model, data, q, qd, tau)

        total += timed(with_aba, random_states(robot, 32), batches, per_batch)["median_us"]
    return total


def bench_simulation(duration: float, batches: int, per_batch: int) -> dict:
    scenario = load_scenario("paper-sim")
    team = scenario.build_team()
    simulate(team, 0.01, scenario.dt)  # warm (compiled kernels loaded)
    team = scenario.build_team()
    start = time.perf_counter()
    simulate(team, duration, scenario.dt)
    wall = time.perf_counter() - start
    steps = int(round(duration / scenario.dt))
    floor = simulation_floor_us(team, batches, per_batch) * 4 * steps * 1e-6
    return {"scenario": "paper-sim", "duration_s": duration, "steps": steps, "wall_s": wall, "floor_s": floor,
            "ratio_to_floor": wall / floor, "real_time_factor": duration / wall}


def _team_with_leaders(count: int) -> Team:
    leaders = []
    for z in range(count):
        robot = paper_robot("sim_leader_1", load_geometry=False)
        ctrl = Controller(robot, torque_limit=20.0, subtask=JointCombinationCost(3))
        ref = Harmonic.ellipse([-0.5 + 0.02 * z, 0.6], [0.15, 0.1])
        leaders.append(Leader(f"L{z}", ctrl, np.array([np.pi / 7, np.pi / 7, -np.pi / 7]), reference=ref))
    follower_robot = paper_robot("sim_follower", load_geometry=False)
    follower = Follower("F", Controller(follower_robot, torque_limit=20.0), np.array([np.pi / 8, np.pi / 4, -np.pi / 3]),
                        weights=ConstantWeights(np.full(count, 1.0 / count)))
    return Team(leaders, follower)


def bench_scaling(duration: float) -> dict:
    leaders = {}
    for count in (1, 2, 4, 8, 16):
        team = _team_with_leaders(count)
        start = time.perf_counter()
        simulate(team, duration, 1e-3)
        leaders[count] = (time.perf_counter() - start) / round(duration / 1e-3) * 1e6
    dof = {}
    for n in (3, 6, 12, 24):
        spec = PlanarArmSpec(f"chain{n}", (1.2 / n,) * n, (1.0 / n,) * n, "vertical", 50.0)
        robot = Robot.load(planar_arm_urdf_string(spec), "tip", "xz", load_geometry=False)
        controller = Controller(robot, torque_limit=50.0, subtask=JointCombinationCost(n))
        states = [s for s in random_states(robot, 32) if _regular(robot, s[0])]
        dof[n] = {"ours_us": timed(controller.compute, states, 5, 200)["median_us"],
                  "floor_us": timed(floor_call(robot), states, 5, 200)["median_us"]}
    return {"step_us_per_leader_count": leaders, "step_us_per_dof": dof}


def cold_start() -> dict:
    """Wall time of `robot-containment run paper-sim --no-plots` with the compiled-kernel cache
    emptied (as right after installation), then again warm."""
    import robot_containment

    package = Path(robot_containment.__file__).parent
    for cache in package.rglob("__pycache__"):
        for f in cache.glob("*.nb[ic]"):
            f.unlink()
    times = {}
    for label in ("cold", "warm"):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "robot_containment.cli", "run", "paper-sim", "--no-plots", "--out",
                        str(HERE / "results" / "cold-start-run")], check=True, capture_output=True)
        times[f"{label}_s"] = time.perf_counter() - start
    return times


def machine() -> dict:
    import numba

    return {"python": platform.python_version(), "platform": platform.platform(), "processor": platform.processor(),
            "cpus": os.cpu_count(), "pinocchio": pin.__version__, "numpy": np.__version__, "numba": numba.__version__}


def print_table(report: dict) -> None:
    print(f"{'arm':16s} {'dof':>4s} {'task':>4s} {'floor us':>9s} {'ours us':>9s} {'ratio':>6s} {'naive us':>9s} {'speedup':>8s} {'rel diff':>10s}")
    for row in report["steps"]:
        naive = row["naive"]["median_us"] if row["naive"] else float("nan")
        speedup = row["naive_speedup"] or float("nan")
        print(f"{row['arm']:16s} {row['dof']:4d} {row['task_dim']:4d} {row['floor']['median_us']:9.2f} "
              f"{row['ours']['median_us']:9.2f} {row['ratio_to_floor']:6.2f} {naive:9.2f} {speedup:8.1f} "
              f"{row['max_rel_difference_to_straightforward']:10.1e}")
    s = report["simulation"]
    print(f"\npaper-sim {s['duration_s']:g} s ({s['steps']} RK4 steps): wall {s['wall_s']:.2f} s, floor {s['floor_s']:.2f} s, "
          f"ratio {s['ratio_to_floor']:.2f}, real-time factor {s['real_time_factor']:.2f}")
    sc = report["scaling"]
    print("step time per leader count [us]:", {k: round(v, 1) for k, v in sc["step_us_per_leader_count"].items()})
    print("controller step per dof [us]:", {k: (round(v["ours_us"], 1), round(v["floor_us"], 1)) for k, v in sc["step_us_per_dof"].items()})
    if "cold_start" in report:
        print("cold start / warm run of paper-sim [s]:", report["cold_start"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="tiny budget (checks that the benchmark runs)")
    parser.add_argument("--cold-start", action="store_true", help="also time a cold and a warm CLI run of paper-sim")
    parser.add_argument("--out", default=str(HERE / "results" / "latest.json"))
    args = parser.parse_args()
    batches, per_batch = (3, 20) if args.quick else (21, 500)
    arms = ["planar-3", "panda"] if args.quick else ["planar-3", "panda", "chain-12", "baxter-2-arms"]
    report = {"machine": machine(), "quick": args.quick,
              "steps": [bench_step(a, batches, per_batch) for a in arms],
              "simulation": bench_simulation(0.05 if args.quick else 20.0, batches, per_batch),
              "scaling": bench_scaling(0.01 if args.quick else 0.5)}
    if args.cold_start:
        report["cold_start"] = cold_start()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    print_table(report)
    print(f"\nwritten to {out}")


if __name__ == "__main__":
    main()
