"""The verdict of a run per robot: can the arm do what it was asked, and what (10) says.

Two questions that the paper's bound (10) mixes, answered apart (docs: mathematics, "What the
flags of a run mean").

**Can the arm do it?** Along the run (the logged configurations, and the start):

- "cannot hold": some joint's gravity torque |G_i(q)| reaches its bound B_i: holding the arm
  there alone needs more than B_i, so it saturates and sags whatever the gains;
- "saturates": the command still exceeds B after the start-up transient (`TRANSIENT_S`): the
  bound limits tracking, not only the first instants.

Either is a flag of the summary (kind "cannot_hold" or "saturation"), shown on the console.

**Does the paper's sufficient condition (10) certify the run?** (10) compares the smallest bound
B_min with the largest gravity torque Omega_max over all joints. On most real arms a wrist's
B_min is below a shoulder's Omega_max, so (10) fails for every phi although each joint holds its
own gravity with margin: then the note says so ("B_min < Omega_max of another joint"); otherwise
it names the phi_max that (10) would allow. A failed (10) is a note, not a flag: the condition is
sufficient, not necessary.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..sim.result import RobotLog
    from ..team.graph import Member

TRANSIENT_S = 1.0  # [s] saturation before this time is the start-up transient
GRAVITY_ROWS = 200  # logged configurations at which gravity is evaluated (evenly spaced)
KINDS = ("fine", "cannot_hold", "saturation")


def robot_verdict(member: Member, log: RobotLog, t: np.ndarray, saturated: np.ndarray) -> dict[str, Any]:
    """What the arm could do along the run (module docstring, question 1).

    Args:
        member: The team member (its controller's B, its robot's gravity).
        log: Its log.
        t: [s] The logged times.
        saturated: (rows, joints) |tau_cmd| > B.

    Returns:
        {"kind": one of `KINDS`, "message": one line, "joint": the joint named or None,
        "value": the number named}.
    """
    B, (gravity_of, whose) = member.controller.torque_limit, _gravity(member, log)
    rows = np.unique(np.r_[np.linspace(0, len(t) - 1, min(GRAVITY_ROWS, len(t))).astype(int)])
    gravity = np.abs([gravity_of(q) for q in np.vstack([member.q0, log.q[rows]])])
    share = gravity.max(axis=0) / B
    names = log.joint_names or [f"#{j + 1}" for j in range(len(B))]
    j = int(np.argmax(share))
    if share[j] >= 1.0:
        return {"kind": "cannot_hold", "joint": names[j], "value": float(gravity[:, j].max()), "message": (
            f"robot '{log.name}' cannot hold its pose: joint {names[j]} needs {gravity[:, j].max():.3g} > {B[j]:.3g} "
            f"N m against gravity{whose}; choose another pose (robot-containment check) or a larger torque_limit")}
    late = t >= min(TRANSIENT_S, float(t[-1]))
    fraction = saturated[late].mean(axis=0) if np.any(late) else np.zeros(len(B))
    j = int(np.argmax(fraction))
    if fraction[j] > 0.0:
        return {"kind": "saturation", "joint": names[j], "value": float(fraction[j]), "message": (
            f"robot '{log.name}' saturates after the first {TRANSIENT_S:g} s: joint {names[j]} is at its bound "
            f"B = {B[j]:.3g} N m in {100 * fraction[j]:.3g} % of the steps; the path asks more than B allows")}
    return {"kind": "fine", "joint": None, "value": None, "message": f"robot '{log.name}' holds and tracks within B"}


def _gravity(member: Member, log: RobotLog) -> tuple[Callable[[np.ndarray], np.ndarray], str]:
    """G(q) of the arm itself, and how the message names it: the controller's model, or for an
    adaptive controller (whose model holds the estimates) the plant's parameters where known,
    else the URDF's."""
    law = member.controller.adaptive
    if law is None:
        return member.robot.gravity, ""
    true = log.adaptation.true if log.adaptation is not None else None
    theta, whose = (law.nominal, " (the URDF's parameters)") if true is None else (true, " (the plant's parameters)")
    return (lambda q: law.gravity(q, theta)), whose


def condition_note(name: str, bound: dict[str, Any]) -> str | None:
    """The note on the paper's sufficient condition (10) (module docstring, question 2), or None
    when (10) holds. `bound` is a `stability_bounds` entry."""
    if bound["satisfied"]:
        return None
    if bound["B_min"] <= bound["Omega_max"]:
        why = (f"B_min = {bound['B_min']:.4g} N m is below Omega_max = {bound['Omega_max']:.4g} N m of another joint, so "
               "(10) fails for every phi, as on most real arms")
    else:
        why = f"phi_max = {bound['phi_max']:.4g} is above the {bound['bound']:.3g} that (10) allows"
    return (f"robot '{name}': the paper's sufficient condition (10) does not certify this run after "
            f"t = {bound['after_s']:g} s ({why}); it is sufficient, not necessary")
