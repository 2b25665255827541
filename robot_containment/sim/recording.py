"""What a closed loop records at the logged step times, shared by every loop (`loop.py`,
`stepping.py`): a row of every robot's signals (written by the compiled stepper), the followers'
weights, the user's callback and the progress report."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from .result import Result

if TYPE_CHECKING:
    from .engine import TeamEngine


class RunRecorder:
    """Records the steps `logged` of a run of `steps` steps into a new `Result`.

    Args:
        engine: The team's engine (its stepper writes the rows).
        logged: The step indices to log (increasing, the last one `steps`).
        steps: The number of steps of the run.
        dt: [s] The step.
        progress: Called as progress(k, steps) about every 1 % of the steps.
        on_step: Called as on_step(k, t_k, result) at logged steps that are multiples of `callback_every`.
        callback_every: See `on_step`.
        fields: The other `Result` fields (integrator, control_period, log_every, order, ...).
    """

    def __init__(self, engine: TeamEngine, logged: list[int], steps: int, dt: float, *,
                 progress: Callable[[int, int], None] | None, on_step: Callable[[int, float, Result], None] | None,
                 callback_every: int, **fields: Any) -> None:
        team = engine.team
        rows = len(logged)
        self.engine, self.logged, self.steps = engine, logged, steps
        self.progress, self.on_step, self.callback_every = progress, on_step, callback_every
        self.weights = {f.name: np.zeros((rows, len(team.neighbours[f.name]))) for f in team.followers}
        self.result = Result(t=np.array(logged, dtype=float) * dt, robots=engine.logs, dt=dt,
                             neighbours={f: tuple(n) for f, n in team.neighbours.items()}, weights=self.weights,
                             **fields)
        self._row, self._next = 0, logged[0]
        self._report_every = max(1, steps // 100)

    def __call__(self, k: int, t: float, held: bool) -> None:
        """After the stage-0 evaluation of step k at time t (held: sample-and-hold control)."""
        if k == self._next:
            row = self._row
            self.engine.log(row, held)
            for name, w in self.weights.items():
                w[row] = self.engine.weights[name][0]
            if self.on_step is not None and k % self.callback_every == 0:
                self.on_step(k, t, self.result)
            self._row = row + 1
            self._next = self.logged[self._row] if self._row < len(self.logged) else -1
        if self.progress is not None and (k % self._report_every == 0 or k == self.steps):
            self.progress(k, self.steps)
