"""The figure of an adaptive run: the estimates against the plant's values, and V_a.

    adaptation.png   per adapting robot (one column each): every adapted body's estimated mass
                     divided by the plant's (1 = exact; the URDF's at t = 0), the estimated joint
                     friction against the plant's (a colour per joint, a line style per kind:
                     solid viscous, dashed Coulomb, dash-dot rotor inertia), and the storage V_a of
                     the adaptive law (`analysis/adaptation.py`; its caveat when it is no storage)

Artists that carry data have a `gid`: "mass:<robot>:<joint>", "joint_term:<robot>:<name>",
"V_a:<robot>".
"""

from __future__ import annotations

import textwrap

import numpy as np
from matplotlib.figure import Figure

from ..analysis.adaptation import adaptive_storage
from ..sim.result import Result

KIND_STYLES = {"viscous": "-", "coulomb": "--", "rotor_inertia": "-."}


def _colour(index: int, count: int) -> tuple[float, ...]:
    """The index-th of `count` distinct colours (tab10, tab20 beyond ten)."""
    from matplotlib import colormaps

    return tuple(colormaps["tab10" if count <= 10 else "tab20"](index % 20))


def adaptation_figure(result: Result, title: str) -> Figure | None:
    """The figure of the module docstring, or None when no robot adapts."""
    robots = [r for r in result.robots if r.adaptation is not None]
    if not robots:
        return None
    fig = Figure(figsize=(4.5 * len(robots), 8.5))
    axes = np.asarray(fig.subplots(3, len(robots), sharex=True, squeeze=False))
    for column, log in enumerate(robots):
        adaptation = log.adaptation
        assert adaptation is not None
        mass_ax, joint_ax, storage_ax = axes[:, column]
        reference = adaptation.true if adaptation.true is not None else adaptation.nominal
        against = "plant" if adaptation.true is not None else "URDF (plant unknown)"
        owners = [name.rsplit(".", 1) for name in adaptation.names]
        bodies = [owner for owner, parameter in owners if parameter == "m"]
        joints = list(dict.fromkeys(owner for owner, parameter in owners if parameter in KIND_STYLES))
        for index, (owner, parameter) in enumerate(owners):
            if parameter == "m":
                mass_ax.plot(result.t, adaptation.theta[:, index] / reference[index], label=owner,
                             color=_colour(bodies.index(owner), len(bodies)), gid=f"mass:{log.name}:{owner}")
            elif parameter in KIND_STYLES:
                colour = _colour(joints.index(owner), len(joints))
                joint_ax.plot(result.t, adaptation.theta[:, index], label=f"{owner}.{parameter}", color=colour,
                              linestyle=KIND_STYLES[parameter], gid=f"joint_term:{log.name}:{owner}.{parameter}")
                if adaptation.true is not None:
                    joint_ax.axhline(adaptation.true[index], color=colour, linestyle=":", linewidth=1)
        mass_ax.axhline(1.0, color="k", linewidth=0.8)
        mass_ax.set_title(f"{title}: {log.name}")
        mass_ax.set_ylabel(f"estimated mass / {against}")
        mass_ax.legend(fontsize=7)
        joint_ax.set_ylabel("joint terms (dotted: plant)" if adaptation.true is not None else "joint terms")
        if joint_ax.lines:
            joint_ax.legend(fontsize=6, ncol=2)
        else:
            joint_ax.text(0.5, 0.5, "no joint terms estimated", ha="center", va="center", transform=joint_ax.transAxes)
        if adaptation.true is not None:
            storage_ax.plot(result.t, adaptive_storage(log), color="k", gid=f"V_a:{log.name}")
            storage_ax.set_ylabel("V_a [J]")
            if adaptation.caveat:
                storage_ax.set_title(textwrap.fill(f"V_a is no storage here: {adaptation.caveat}", 70), fontsize=7)
        else:
            storage_ax.text(0.5, 0.5, f"V_a not monitored:\n{adaptation.note}", ha="center", va="center",
                            transform=storage_ax.transAxes, fontsize=8, wrap=True)
        storage_ax.set_xlabel("time [s]")
        for ax in (mass_ax, joint_ax, storage_ax):
            ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
