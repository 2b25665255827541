"""The per-arm table of the README: eleven example_robot_data arms on the default controller.

    python benchmarks/any_arm_table.py                 # every arm, Markdown table on stdout
    python benchmarks/any_arm_table.py --arms ur10 z1  # a subset
    python benchmarks/any_arm_table.py --adaptive      # the arms not being their URDF, with and without Adaptation()

The runs are those of `tests/test_any_arm.py` (the arms, start poses and joint subsets are
imported from there, so the table and the acceptance tests cannot drift apart): the default
`Controller(robot, q_reference=q0)` evaluated every 1 ms with the torque held in between,
Pinocchio's ABA as the plant, a 3 cm circle (period 4 s) in the x-y plane about the start point,
6 s. Columns: joints controlled; |X(6 s) - X_d(6 s)| from forward kinematics of the final state;
the largest excursion past a URDF joint limit (0 when inside); the fraction of the steps after
1 s in which some joint's commanded torque exceeded its bound; the warnings raised while building
the controller and simulating; the wall time of the 6 s simulation alone (this machine, one
process; model loading is not included). Not a test: nothing is asserted.

With --adaptive the runs are those of `tests/test_any_arm_adaptive.py` instead (plants with
masses +-30 %, a payload of 20 % of the moving mass at the task frame, viscous friction 0.1
N m s/rad; 20 s): the RMS of |e| over 10-20 s without adaptation, with `Adaptation()` (the
composite law, whose energy-balance identification the paper's scenarios need) and with
`Adaptation(identification=False)` (the gradient law alone) and with the energy balance trusted
(`trusted_balance` of the test module: `energy_noise` = TRUSTED_BALANCE times the default,
`control.adaptation.law.default_energy_noise`, a least-squares weight about 1100 times the
default's, for a balance as exact as this simulator's);
for the default law the largest |tau| over B, the projection's pulls and whether every estimate
stayed in the parameter set.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def acceptance_module(name: str = "test_any_arm") -> ModuleType:
    """`tests/<name>.py`, imported by path (tests/ is not a package).

    Raises:
        ImportError: The test module is missing (the table needs a source checkout).
    """
    path = REPO / "tests" / f"{name}.py"
    if not path.is_file():
        raise ImportError(f"{path} not found: run this script from a source checkout of robot_containment")
    sys.path.insert(0, str(path.parent))  # the adaptive module imports test_any_arm
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules[name] = module  # dataclasses resolve their module by name
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def measure(module: ModuleType, name: str) -> dict[str, Any]:
    """One arm's row: the acceptance run and its numbers.

    Args:
        module: `acceptance_module()`.
        name: The arm (a key of its `ARMS`).

    Returns:
        {"arm", "dof", "error_m", "limit_violation_rad", "saturated_after_1s", "warnings",
        "wall_s", "torque_bound"}.
    """
    case = module.ARMS[name]
    robot = case.load(load_geometry=False)
    run = module.run_circle(case, robot)
    log, t = run.log, run.result.t
    error = float(np.linalg.norm(robot.task_position(log.q[-1]) - run.reference.sample(t[-1])[0]))
    bounded = np.isfinite(log.lower_limit) & np.isfinite(log.upper_limit)
    past = np.maximum(log.lower_limit - log.q.min(axis=0), log.q.max(axis=0) - log.upper_limit)
    violation = float(max(np.max(past[bounded], initial=0.0), 0.0))
    late = t >= 1.0
    saturated = float(np.mean(np.any(np.abs(log.tau_cmd[late]) > log.torque_limit, axis=1)))
    names = []
    for caught in run.warnings:
        joint = getattr(caught.message, "joint", None)
        detail = joint or ""
        if joint and caught.category.__name__ == "GravityBoundWarning":
            worst = np.atleast_1d(caught.message.value)[0]  # the joint's largest gravity torque [N m]
            detail += f": B = {run.controller.torque_limit[robot.joint_names.index(joint)]:.3g} < {worst:.3g} N m"
        names.append(caught.category.__name__ + (f" ({detail})" if detail else ""))
    bound = "URDF"
    if case.torque_limit is not None:
        unset = [j for j, b in zip(robot.joint_names, robot.effort_limits) if not b > 0]
        bound = f"given: {', '.join(f'{b:g}' for b in sorted(set(case.torque_limit)))} N m (URDF effort 0 on {', '.join(unset)})"
    return {
        "arm": name,
        "dof": robot.dof,
        "error_m": error,
        "limit_violation_rad": violation,
        "saturated_after_1s": saturated,
        "warnings": names,
        "wall_s": float(run.result.wall_time_s),
        "torque_bound": bound,
    }


def measure_adaptive(module: ModuleType, name: str) -> str:
    """One arm's row of the --adaptive table (module docstring), as Markdown."""
    from robot_containment import Adaptation

    case = module.ARMS[name]
    robot = case.load(load_geometry=False)
    plain = module.run_real_arm(case, robot, None)
    adaptive = module.run_real_arm(case, robot, Adaptation())
    gradient = module.run_real_arm(case, robot, Adaptation(identification=False))
    trusted = module.run_real_arm(case, robot, module.trusted_balance(robot))
    peak = float(np.max(np.abs(adaptive.log.tau_applied) / adaptive.log.torque_limit))
    return (f"| {name} | {robot.dof} | {plain.rms * 1e3:.3g} | {adaptive.rms * 1e3:.3g} | {gradient.rms * 1e3:.3g} | "
            f"{trusted.rms * 1e3:.3g} | {peak:.2f} | {adaptive.log.adaptation.pulls} | "
            f"{adaptive.log.adaptation.inside.all()} |")


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    lines = [
        ("| arm | dof | torque bound | \\|e\\| at 6 s [m] | max joint-limit violation [rad] | saturated after 1 s "
         "| warnings | wall time [s] |"),
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['arm']} | {r['dof']} | {r['torque_bound']} | {r['error_m']:.2e} | {r['limit_violation_rad']:.3g} "
            f"| {100 * r['saturated_after_1s']:.1f} % | {', '.join(r['warnings']) or 'none'} | {r['wall_s']:.2f} |")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Print the table; returns the exit code."""
    module = acceptance_module()
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--arms", nargs="+", choices=sorted(module.ARMS), default=list(module.ARMS),
                        help="arms to run (default: all eleven)")
    parser.add_argument("--adaptive", action="store_true", help="the arms not being their URDF (module docstring)")
    args = parser.parse_args(argv)
    if args.adaptive:
        adaptive = acceptance_module("test_any_arm_adaptive")
        print("| arm | dof | RMS \\|e\\| over 10-20 s, no adaptation [mm] | with `Adaptation()` [mm] | with "
              "`Adaptation(identification=False)` [mm] | with the balance trusted (`energy_noise` x "
              f"{adaptive.TRUSTED_BALANCE:g}) [mm] | max \\|tau\\| / B | projection pulls | estimates in the set |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name in args.arms:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                print(measure_adaptive(adaptive, name), flush=True)
        return 0
    rows = []
    for name in args.arms:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # recorded per run in the table, not printed
            rows.append(measure(module, name))
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
