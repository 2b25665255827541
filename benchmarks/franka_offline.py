"""The franka-team without libfranka and without real time: not a benchmark of speed.

    python benchmarks/franka_offline.py [--seconds 6]

franky-sim's own MuJoCo model of the FR3 (its `fr3.xml`: the link inertias, the rotor inertia,
joint damping and dry friction `frictionloss`, MuJoCo's implicitfast integrator, 1 ms steps, the
arm's actuators off as franky-sim sets them), three of them, stepped directly with the total
torques of the team's laws (`TeamEvaluator`, sample-and-hold at 1 ms). The team is the shipped
`franka-team`'s: the FR3 models `FrankaArm` builds (the URDF, the hand's load, the rotor
inertia; connected once to a franky-sim server for them and the start posture), two leaders on
2 cm circles, a follower of their midpoint starting 4 cm outside their hull, every controller
holding its start posture. What the README's Franka team table measures over libfranka, here
without the loop's timing: rows that differ only there are a matter of time per cycle.

Columns: the adaptation of the leaders and of the follower; the leaders' RMS error from 1 s; the
follower's distance to the leaders' hull at the end; the team's compute per cycle on this machine
(median and 90th percentile; franky-sim leaves a controller about 0.4 ms); the range of the
follower's mass estimates over the URDF's. Needs the extra: pip install '.[franka]'.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from typing import Any

import mujoco
import numpy as np

from robot_containment import Adaptation, Controller, Follower, Leader, Team
from robot_containment.analysis.metrics import hull_distance
from robot_containment.control import Harmonic
from robot_containment.realtime.franka import FrankaArm, SimulatedFrankas
from robot_containment.realtime.franka.model import FRANKY_SIM_ARMATURE
from robot_containment.sim.evaluation import TeamEvaluator

BASES = {"L1": (0.0, 0.06, 0.0), "L2": (0.0, -0.06, 0.0), "F": (0.0, 0.0, -0.04)}  # [m], the shipped team's
JOINTS = [f"fr3_joint{i}" for i in range(1, 8)]
LEADERS = Adaptation(friction="viscous+coulomb", identification=False)  # the shipped scenario's [defaults] line
ROWS: dict[str, tuple[Adaptation | None, Adaptation | None]] = {
    "none": (None, None),
    "the two leaders": (LEADERS, None),
    "every robot": (LEADERS, LEADERS),
    "every robot, gamma = 0.1": (Adaptation(friction="viscous+coulomb", identification=False, gamma=0.1),
                                 Adaptation(friction="viscous+coulomb", identification=False, gamma=0.1)),
}


class MujocoFr3:
    """franky-sim's FR3 model in MuJoCo at the posture q0, driven by total joint torques."""

    def __init__(self, q0: np.ndarray) -> None:
        import franky_sim

        assets = os.path.join(os.path.dirname(franky_sim.__file__), "assets")
        with open(os.path.join(assets, "fr3.xml"), encoding="utf-8") as file:
            text = file.read().replace('meshdir="assets"', f'meshdir="{os.path.join(assets, "meshes")}"')
        self.model = mujoco.MjModel.from_xml_string(text)
        self.model.opt.timestep = 1e-3
        for name in JOINTS:  # the arm's actuators produce nothing (as franky-sim sets them): torques only
            actuator = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            self.model.actuator_gainprm[actuator, :] = 0.0
            self.model.actuator_biasprm[actuator, :] = 0.0
        self.data = mujoco.MjData(self.model)
        self.qpos = [self.model.jnt_qposadr[self.model.joint(n).id] for n in JOINTS]
        self.dofs = [self.model.jnt_dofadr[self.model.joint(n).id] for n in JOINTS]
        self.data.qpos[self.qpos] = q0
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        return self.data.qpos[self.qpos].copy(), self.data.qvel[self.dofs].copy()

    def step(self, tau: np.ndarray) -> None:
        self.data.qfrc_applied[:] = 0.0
        self.data.qfrc_applied[self.dofs] = tau
        mujoco.mj_step(self.model, self.data)


def fr3_models() -> tuple[dict[str, Any], np.ndarray]:
    """The three robots as `FrankaArm` builds them (the hand's load, the rotor inertia), and the start posture."""
    robots = {}
    with SimulatedFrankas(len(BASES)) as sim:
        for (name, base), address in zip(BASES.items(), sim.addresses):
            with FrankaArm(address, name=name, base_placement={"xyz": list(base)}, model_load=True,
                           armature=FRANKY_SIM_ARMATURE) as arm:
                q0, _ = arm.read()
                robots[name] = arm.robot
    return robots, q0


def run(robots: dict[str, Any], q0: np.ndarray, leaders: Adaptation | None, follower: Adaptation | None,
        seconds: float) -> dict[str, Any]:
    """One row: the team on three MuJoCo FR3s for `seconds` (module docstring)."""
    members = []
    for name in ("L1", "L2"):
        robot = robots[name]
        circle = Harmonic(robot.task_position(q0), [0.0, 0.02, 0.02], 1.0, [0.0, np.pi / 2, 0.0])
        members.append(Leader(name, Controller(robot, q_reference=q0, adaptation=leaders), q0, reference=circle))
    chaser = Controller(robots["F"], q_reference=q0, adaptation=follower)
    team = Team(members, follower=Follower("F", chaser, q0, weights=[0.5, 0.5]))
    evaluator = TeamEvaluator(team, control_period=1e-3)
    arms = [MujocoFr3(q0) for _ in BASES]
    steps = int(round(seconds / 1e-3))
    X = np.zeros((steps, 3, 3))
    references = np.zeros((steps, 2, 3))
    compute = np.zeros(steps)
    for k in range(steps):
        states = [arm.state() for arm in arms]
        start = time.perf_counter()
        torques = evaluator.compute_torques(k * 1e-3, states)
        compute[k] = time.perf_counter() - start
        for i, (arm, tau, (q, _)) in enumerate(zip(arms, torques, states)):
            X[k, i] = robots[list(BASES)[i]].task_position(q)
            arm.step(tau)
        references[k] = [m.reference.sample(k * 1e-3)[0] for m in members]
    t = np.arange(steps) * 1e-3
    late = t >= 1.0
    leader_rms = float(np.sqrt(np.mean(np.sum((X[late, :2] - references[late]) ** 2, axis=2))))
    hull = hull_distance(X[-1:, 2], X[-1:, :2])[0]
    law = chaser.adaptive
    masses = "-"
    if law is not None:
        ratio = [law.theta[10 * k] / law.nominal[10 * k] for k in range(len(law.joints))]
        masses = f"{min(ratio):.2f}-{max(ratio):.2f}"
    return {"leaders_mm": leader_rms * 1e3, "hull_mm": hull * 1e3, "compute_ms": np.percentile(compute, [50, 90]) * 1e3,
            "masses": masses}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=6.0, help="[s] of simulated time")
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # the models' gravity-bound notes; not what this measures
    robots, q0 = fr3_models()
    print("| adaptation | leaders' RMS error from 1 s [mm] | follower from the hull at the end [mm] | compute per cycle, "
          "median / 90 % [ms] | follower's masses / URDF's |")
    print("|---|---|---|---|---|")
    for label, (leaders, follower) in ROWS.items():
        row = run(robots, q0, leaders, follower, args.seconds)
        median, high = row["compute_ms"]
        print(f"| {label} | {row['leaders_mm']:.2f} | {row['hull_mm']:.2f} | {median:.2f} / {high:.2f} | "
              f"{row['masses']} |", flush=True)


if __name__ == "__main__":
    main()
