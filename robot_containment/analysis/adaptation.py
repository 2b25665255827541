"""What an adaptive run reports: the estimates against the plant's values and the storage V_a.

With the plant's own inertia M_p and parameters theta (known in simulation, `sim/adaptive.py`),

    V_a = 1/2 phi^T M_p phi + (potential terms of (11)) + W + 1/2 theta_tilde^T P^-1 theta_tilde,

the storage function of the adaptive law (docs/mathematics.rst, "The adaptive law"). Along the
continuous-time closed loop it never increases, and it is a sum of terms that are >= 0 while the
saturation keeps (10)'s premise (W >= 0); under sample-and-hold control it may rise by the
sampling error, which shrinks with the control period (at most 0.3 % of V_a(0) on UR5 and the
Panda at a 5 ms period, none at 1 ms; 12 % in the fast start of a paper-sim leader at 1 ms, none
at 0.5 ms). Its largest rise above its running minimum and its least value are reported. The run
is flagged (`adaptation_flag`) when V_a falls below zero or ends above its start, by more than
RISE_FRACTION of V_a(0) (estimates whose torques the saturation cuts, W < 0; a wrong sign, a
broken projection), when the projection
needed its fallback pull at more than PULL_FRACTION of the updates (a gain beyond the sampled
loop's limit), or when the estimates left their set; a rise of more than RISE_FRACTION of V_a(0)
on the way is a note (`adaptation_note`). A plant with terms the law does not estimate
(`AdaptationLog.caveat`) has no such storage: then V_a is reported with the caveat and not
judged (the pulls and the parameter set still are).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..sim.result import RobotLog

RISE_FRACTION = 0.05  # of V_a(0): a larger rise is noted, a larger net rise or fall below zero flagged
PULL_FRACTION = 0.01  # of the updates: more fallback pulls flag the run
V_FLOOR = 1e-9  # [J] the least V_a(0) the fractions are taken of (as the accuracy verdict's V_floor)


def adaptive_storage(log: RobotLog) -> np.ndarray:
    """V_a of robot `log` at the logged steps [J] (module docstring); NaN where the plant's values
    are not known."""
    adaptation = log.adaptation
    if adaptation is None:
        raise ValueError(f"robot '{log.name}' does not adapt")
    return (adaptation.plant_kinetic_storage + log.potential_storage + log.storage_integral
            + adaptation.parameter_storage)


def largest_rise(values: np.ndarray) -> tuple[float, int]:
    """(max over t of V(t) - min over s <= t of V(s), the row where it peaks): how far a storage
    function rose above its running minimum (0 at row 0 when it never rose; NaN when unknown)."""
    if values.size == 0 or not math.isfinite(float(values[0])):
        return math.nan, 0
    rises = values - np.minimum.accumulate(values)
    row = int(np.argmax(rises))
    return float(max(0.0, rises[row])), row


def adaptation_summary(log: RobotLog, t: np.ndarray) -> dict[str, Any] | None:
    """The `adaptation` entry of a robot in `summary.json` (`t` [s]: the logged times), or None for
    a robot that does not adapt.

    Keys: updates, pulls (projections that needed the fallback), inside (theta_hat in Theta at
    every logged step), V_a0 / V_a_final / V_a_min / V_a_max_rise [J] (None without the plant's
    values; the rise above the running minimum) and V_a_max_rise_at_s [s] (when it peaked), mass
    (per adapted body: nominal, final estimate, plant [kg]) and joint_terms (per kind and joint:
    final estimate, plant), note (why the plant's values are not known), caveat (why V_a is not a
    storage of this run, `AdaptationLog.caveat`).
    """
    adaptation = log.adaptation
    if adaptation is None:
        return None
    final = adaptation.theta[-1]
    true = adaptation.true
    masses = {}
    joints: dict[str, dict[str, float | None]] = {}
    for index, name in enumerate(adaptation.names):
        owner, parameter = name.rsplit(".", 1)
        if parameter == "m":
            masses[owner] = {"nominal": float(adaptation.nominal[index]), "estimate": float(final[index]),
                             "plant": None if true is None else float(true[index])}
        elif parameter in ("viscous", "coulomb", "rotor_inertia"):
            joints[name] = {"estimate": float(final[index]) + 0.0,  # + 0.0: a bound of 0 reads 0, not -0
                            "plant": None if true is None else float(true[index])}
    known = true is not None
    storage = adaptive_storage(log) if known else None
    rise, row = largest_rise(storage) if storage is not None else (math.nan, 0)
    return {
        "updates": adaptation.updates,
        "pulls": adaptation.pulls,
        "inside": bool(adaptation.inside.all()),
        "V_a0": float(storage[0]) if storage is not None else None,
        "V_a_final": float(storage[-1]) if storage is not None else None,
        "V_a_min": float(np.min(storage)) if storage is not None else None,
        "V_a_max_rise": rise if storage is not None else None,
        "V_a_max_rise_at_s": float(t[row]) if storage is not None else None,
        "mass": masses,
        "joint_terms": joints,
        "note": adaptation.note,
        "caveat": adaptation.caveat,
    }


def adaptation_flag(name: str, entry: dict[str, Any]) -> str | None:
    """The flag of an adaptive robot's run (module docstring), one line naming what failed and what
    to try, or None when its law kept its guarantee. `entry` is its `adaptation_summary`."""
    problems = []
    if not entry["inside"]:
        problems.append("the estimates left the parameter set")
    if entry["pulls"] > PULL_FRACTION * max(entry["updates"], 1):
        problems.append(f"the projection needed its fallback pull at {entry['pulls']} of {entry['updates']} updates")
    if entry["V_a0"] is not None and not entry["caveat"]:
        margin = RISE_FRACTION * _scale(entry)
        if entry["V_a_min"] < -margin:
            problems.append(f"its storage V_a fell from {entry['V_a0']:.4g} J to {entry['V_a_min']:.4g} J, below zero "
                            "(W < 0: the saturation cut torques the estimated model asked for)")
        if entry["V_a_final"] > entry["V_a0"] + margin:
            problems.append(f"its storage V_a ended above its start ({entry['V_a0']:.4g} -> {entry['V_a_final']:.4g} J): "
                            "the law did not dissipate")
    if not problems:
        return None
    return (f"robot '{name}': the adaptive law's guarantee did not hold: {'; '.join(problems)}. Lower the adaptation "
            "gain (Adaptation(gamma=...): the default 1 keeps the sampled loop at a quarter of its limit), or a shorter "
            "control period")


def _scale(entry: dict[str, Any]) -> float:
    """[J] What RISE_FRACTION is of: V_a(0), at least V_FLOOR (an arm that starts at rest on its
    reference has V_a(0) = 0, and rounding is no rise)."""
    return max(float(entry["V_a0"]), V_FLOOR)


def adaptation_note(name: str, entry: dict[str, Any]) -> str | None:
    """The note of an adaptive robot whose V_a rose by more than RISE_FRACTION of V_a(0) on the way
    and did not end above its start (the sampled loop's error at its control period: on a paper-sim
    leader 12 % at 1 ms, none at 0.5 ms), or None."""
    if entry["V_a0"] is None or entry["caveat"] or entry["V_a_max_rise"] <= RISE_FRACTION * _scale(entry):
        return None
    share = f" ({100 * entry['V_a_max_rise'] / entry['V_a0']:.3g} % of V_a(0))" if entry["V_a0"] > 0 else ""
    return (f"robot '{name}': the adaptive law's storage V_a rose by {entry['V_a_max_rise']:.3g} J{share} up to t = "
            f"{entry['V_a_max_rise_at_s']:.4g} s before falling again: the sampled loop's error at this control period "
            "(a shorter period removes it)")


def adaptation_line(name: str, entry: dict[str, Any]) -> str:
    """One console line for a robot's `adaptation` summary entry."""
    parts = [f"  adaptation {name}: {entry['updates']} updates"]
    masses = entry["mass"]
    if masses and all(m["plant"] for m in masses.values()):
        worst = max(abs(m["estimate"] - m["plant"]) / m["plant"] for m in masses.values())
        start = max(abs(m["nominal"] - m["plant"]) / m["plant"] for m in masses.values())
        parts.append(f"masses off by at most {100 * start:.1f} % at the start, {100 * worst:.1f} % at the end")
    if entry["V_a0"] is not None:
        parts.append(f"V_a {entry['V_a0']:.4g} -> {entry['V_a_final']:.4g} J (least {entry['V_a_min']:.4g}), max rise "
                     f"{entry['V_a_max_rise']:.2e}" + (f" (not a storage here: {entry['caveat']})" if entry["caveat"] else ""))
    else:
        parts.append(f"V_a not monitored ({entry['note']})")
    if entry["pulls"]:
        parts.append(f"{entry['pulls']} fallback pulls of the projection")
    if not entry["inside"]:
        parts.append("ESTIMATES LEFT THE PARAMETER SET")
    return ", ".join(parts)
