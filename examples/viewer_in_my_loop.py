"""Watch your own control loop in the browser: a team from a scenario file, stepped by hand.

Run it, open the printed URL, and watch the paper-experiment follower get contained.
"""

import numpy as np

from robot_containment.scenario.loading import load_scenario
from robot_containment.viz.viewer import ContainmentViewer

team = load_scenario("paper-experiment").build_team()
states = [(m.q0.copy(), m.qd0.copy()) for m in team.members]
dt = 1e-3
with ContainmentViewer(team) as viewer:
    print("open", viewer.url)
    for k in range(10001):
        t = k * dt
        qdds = team.commands(t, states)  # every controller (leaders first), then the plant (ABA)
        if k % 40 == 0:  # 25 display updates per simulated second
            viewer.display([q for q, _ in states], t)
        for (q, qd), qdd in zip(states, qdds):  # semi-implicit Euler
            qd += dt * qdd
            q += dt * qd
    print("follower containment error:", np.linalg.norm(team.follower.controller.step.e))
