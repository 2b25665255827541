"""The README's Franka tables, measured on simulated FR3s over libfranka: not a benchmark of speed.

    python benchmarks/franka_tables.py [--seconds 6]

Every row starts a fresh franky-sim server (its own loopback address), so that each run starts from
franky-sim's posture. Needs the extra: pip install '.[franka]'.

1. A 3 cm circle (centre at the start point, 1 rad/s, in the horizontal plane) tracked by one FR3:
   the default `Controller(arm.robot)`; the same holding the start posture in the null space
   (`q_reference`); and the model completed with what franky-sim's arm has besides the URDF (the
   hand's load the robot reports, the rotor inertia); then with the adaptive law estimating the
   joints' friction too (`Adaptation(friction="viscous+coulomb")`, rotor inertia estimated where the
   model lacks it), as the gradient law alone (identification=False: franky-sim's joints have dry
   friction, which the energy balance's smooth friction power misstates, so the least-squares term
   biases the estimates), and as the default composite law. RMS error over [1 s, end], over the
   second half (10-20 s in a 20 s run, the window of the eleven arms' table) and over the last 2 s,
   cycles per wall second, robot
   states without a command of ours, the largest rate of the command the robot applied.
The containment numbers come from examples/franka/franka_team.py (it prints them).
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

from robot_containment import Adaptation, Controller
from robot_containment.control import Harmonic
from robot_containment.realtime.franka import FrankaArm, FrankaLoop, SimulatedFrankas
from robot_containment.realtime.franka.model import FRANKY_SIM_ARMATURE

FULL = {"model_load": True, "armature": FRANKY_SIM_ARMATURE}
FRICTION = Adaptation(friction="viscous+coulomb", identification=False)
VARIANTS: dict[str, tuple[dict, bool, Adaptation | None]] = {
    "default Controller(arm.robot)": ({}, False, None),
    "q_reference = start posture": ({}, True, None),
    "model + hand load + rotor inertia, start posture": (FULL, True, None),
    "Adaptation(friction=\"viscous+coulomb\", rotor_inertia=True, identification=False), URDF model, start posture":
        ({}, True, Adaptation(friction="viscous+coulomb", rotor_inertia=True, identification=False)),
    "Adaptation(friction=\"viscous+coulomb\", identification=False), model + hand load + rotor inertia, start posture":
        (FULL, True, FRICTION),
    "Adaptation(friction=\"viscous+coulomb\") (composite), model + hand load + rotor inertia, start posture":
        (FULL, True, Adaptation(friction="viscous+coulomb")),
}


def circle(options: dict, hold_start: bool, seconds: float, adaptation: Adaptation | None = None) -> dict:
    with SimulatedFrankas(1) as sim, FrankaArm(sim.addresses[0], **options) as arm:
        q0, _ = arm.read()
        reference = Harmonic(arm.robot.task_position(q0), [0.03, 0.03, 0.0], 1.0, [np.pi / 2, 0.0, 0.0])
        start = {"q_reference": q0} if hold_start else {}
        controller = Controller(arm.robot, adaptation=adaptation, **start)
        log = FrankaLoop(controller, arm, reference=reference, late_after=0.5).run(duration=seconds)
    X = np.array([arm.robot.task_position(q) for q in log.q[0]])
    error = np.linalg.norm(X - np.array([reference.sample(t)[0] for t in log.t]), axis=1)
    summary = log.summary()
    return {"rms": float(np.sqrt(np.mean(error[log.t >= 1.0] ** 2))),
            "rms_half": float(np.sqrt(np.mean(error[log.t >= 0.5 * seconds] ** 2))),
            "rms_late": float(np.sqrt(np.mean(error[log.t >= log.t[-1] - 2.0] ** 2))),
            "wall_rate": summary["cycles_per_wall_second"],
            "skipped": summary["skipped_states"], "periods": log.deadlines,
            "max_rate": summary["max_command_rate_Nm_per_s"], "latency": summary["latency_mean_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=6.0, help="[s] of robot time per run")
    parser.add_argument("--rows", nargs="*", type=int, help="only these rows (0-based)")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    print("| 3 cm circle, one FR3 | RMS error over [1 s, end] [mm] | over the second half [mm] | over the last 2 s [mm] | "
          "cycles per wall second | states without a command | largest rate of the applied command [N m/s] |")
    print("|---|---|---|---|---|---|---|")
    for index, (label, (options, hold_start, adaptation)) in enumerate(VARIANTS.items()):
        if args.rows and index not in args.rows:
            continue
        row = circle(options, hold_start, args.seconds, adaptation)
        print(f"| {label} | {row['rms'] * 1e3:.1f} | {row['rms_half'] * 1e3:.1f} | {row['rms_late'] * 1e3:.1f} | "
              f"{row['wall_rate']:.0f} | "
              f"{row['skipped']} of {row['periods']} | {row['max_rate']:.0f} |", flush=True)

if __name__ == "__main__":
    main()
