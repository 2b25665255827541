"""The colours of the team, shared by the URDF visuals, the figures and the viewer (RGBA in [0, 1])."""

from __future__ import annotations

LEADER_COLORS = (
    (0.85, 0.33, 0.10, 1.0),
    (0.93, 0.69, 0.13, 1.0),
    (0.47, 0.67, 0.19, 1.0),
    (0.49, 0.18, 0.56, 1.0),
    (0.30, 0.75, 0.93, 1.0),
    (0.64, 0.08, 0.18, 1.0),
)
FOLLOWER_COLOR = (0.0, 0.45, 0.74, 1.0)


def member_color(index: int, follower: bool) -> tuple[float, float, float, float]:
    """The colour of team member `index` (leaders cycle through LEADER_COLORS)."""
    return FOLLOWER_COLOR if follower else LEADER_COLORS[index % len(LEADER_COLORS)]
