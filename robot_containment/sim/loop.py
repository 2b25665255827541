"""The closed loop of a team, integrated with a fixed step into a `Result` (docs/specification.rst,
"Simulation" and "What a run reports").

Signals are logged at the step times t_k = k dt (every `log_every`-th step and the last), not at
intermediate stages. The storage function (11) is logged as V(t) = sum_k [1/2 phi^T M phi +
1/2 P^T Phi P + 1/2 e^T Lambda e + W_k(t)], with W_k and the dissipation integral D_k integrated
as extra states by the same integrator, so that V(t) - V(0) + sum_k D_k(t) is ~0 (the balance
of (15)) along accurate runs; `analysis.summary` turns its size into an accuracy verdict.

Control: continuous (the controller at every RK4 stage, the paper's simulation), or
sample-and-hold at `control_period` (a multiple of dt): the torque computed at a control instant
is held until the next. Between instants the controllers are still evaluated at every stage,
with the held torque applied: the log shows what they would command, and the storage integrand
-phi^T (u - Delta) uses the torque u actually applied, so that the balance of (15) stays a
check of the integration (the held torque is not S(tau(t)): see control/shaping.py).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, cast

from ..analysis.storage import accuracy
from ..analysis.summary import LIMIT_TOLERANCE, limit_violation
from ..errors import AccuracyWarning, ConfigurationError, JointLimitWarning, WorkspaceWarning
from ..kernel.binding import MODE_CONTINUOUS, MODE_HOLD
from ..validate import integer
from . import diagnosis, memory
from .engine import TeamEngine
from .integrators import Integrator, make_integrator
from .kinds import team_plants
from .options import Timing, check_noise, check_sampled, run_timing
from .plant import OdePlant, Plant, SteppedPlant
from .recording import RunRecorder
from .result import Result, RobotLog

if TYPE_CHECKING:
    from ..team.graph import Team

def simulate(
    team: Team,
    duration: float,
    dt: float = 1e-3,
    integrator: str | Integrator | None = None,
    control_period: float | None = None,
    *,
    log_every: int = 1,
    sensor_noise: Mapping[str, float] | None = None,
    control_delay: int = 0,
    plant: str = "pinocchio",
    plants: Mapping[str, Plant] | None = None,
    progress: Callable[[int, int], None] | None = None,
    on_step: Callable[[int, float, Result], None] | None = None,
    callback_every: int = 1,
) -> Result:
    """Run the team's closed loop from t = 0 to `duration` [s] with step `dt` [s].

    The plants decide the loop (`sim/plant.py`): ODE plants are integrated together by
    `integrator`, the controllers evaluated at every stage; stepped plants advance themselves
    by dt with the held torques under sample-and-hold control (`sim/stepping.py`).

    Args:
        team: The `Team`.
        duration: [s] A whole number of steps.
        dt: [s] The integration step.
        integrator: An `Integrator` or its name: "rk4" (None: the default), "heun", "euler"
            (semi-implicit); the controllers are evaluated at every stage (ODE plants). The plants
            built of a stepped kind step with it by name (`sim.kinds.integrator_options`: MuJoCo's
            "rk4" (None: the default), "euler", "implicit" or "implicitfast"); a stepped plant
            given in `plants` must have been built with it (None: with any).
        control_period: [s] Sample-and-hold control at this period (a multiple of dt, shorter
            than the run); None for continuous-time control.
        log_every: Log every N-th step (and the last one).
        sensor_noise: {"q": std [rad], "qd": std [rad/s], "seed": int}: noise on the states the
            controllers read at control instants (needs `control_period`).
        control_delay: Control periods between computing a torque and applying it (needs
            `control_period`).
        plant: The kind of the members' plants not in `plants` (`sim.kinds.PLANT_KINDS`): "pinocchio"
            (each controller's own model, Pinocchio's ABA) or "mujoco" (each robot simulated by
            MuJoCo from its URDF, `integrator` at dt, with its joint limits; needs `control_period`).
        plants: {member name: `Plant`}: the members' own plants (a perturbed model, friction, a
            MuJoCo model built by hand, ...); all plants of a run are of one protocol.
        progress: Called as progress(k, N) about every 1 % of the steps.
        on_step: Called as on_step(k, t_k, result) at logged steps (a multiple of `callback_every`);
            result.robots hold the rows logged so far (row = k // log_every).
        callback_every: See `on_step`.

    Returns:
        The `Result`.

    Raises:
        ConfigurationError: Bad options (`sim/options.py`), plants that do not fit the team, or a
            log that would not fit in memory.
        DivergenceError: The state became non-finite (the message names the robot and the cause).
    """
    timing = run_timing(duration, dt, control_period, control_delay)
    noise = check_noise(sensor_noise)
    log_every = integer(log_every, "log_every", minimum=1)
    callback_every = integer(callback_every, "callback_every", minimum=1)
    memory.check_log_fits(team, timing.duration, timing.dt, timing.steps, log_every, memory.available_memory())
    logged = list(range(0, timing.steps + 1, log_every))
    if logged[-1] != timing.steps:
        logged.append(timing.steps)
    members = team_plants(team, plants, plant, timing.dt, integrator)
    run = Run(team, timing, logged, log_every, noise, progress, on_step, callback_every)
    start = time.perf_counter()
    for protocol, loop in LOOPS:
        if all(isinstance(p, protocol) for p in members):
            result = loop(run, members, integrator)
            break
    else:
        kinds = sorted({type(p).__name__ for p in members})
        raise ConfigurationError(f"the plants {kinds} mix ODE plants and stepped plants; a run integrates all its "
                                 "plants one way: give plants of one protocol", key="plants", value=kinds)
    result.wall_time_s = time.perf_counter() - start
    unreachable = _warn_unreachable(team, result)
    verdict = accuracy(result)
    if verdict.applicable and not verdict.ok and not unreachable:
        warnings.warn(AccuracyWarning(verdict.message(timing.dt, timing.ratio is not None), value=verdict.relative,
                                      suggested_dt=verdict.suggested_dt), stacklevel=2)
    _warn_limit_violations(result)
    return result


def _warn_unreachable(team: Team, result: Result) -> bool:
    """A `WorkspaceWarning` per robot whose reference left its workspace (`sim/diagnosis.py`);
    whether there was one (then the accuracy advice, a smaller dt, does not apply)."""
    found = False
    for member, log in zip(team.members, result.robots):
        message = diagnosis.workspace(member.name, member.robot, log.X_ref, result.t)
        if message is not None:
            found = True
            warnings.warn(WorkspaceWarning(message + "; the storage balance of this run says nothing about dt",
                                           robot=member.name), stacklevel=3)
    return found


class Run:
    """The checked options of one `simulate` call, for the loops."""

    def __init__(self, team: Team, timing: Timing, logged: list[int], log_every: int,
                 sensor_noise: dict[str, float] | None, progress: Callable[[int, int], None] | None,
                 on_step: Callable[[int, float, Result], None] | None, callback_every: int) -> None:
        self.team, self.timing, self.logged, self.log_every = team, timing, logged, log_every
        self.sensor_noise, self.progress, self.on_step, self.callback_every = (sensor_noise, progress, on_step,
                                                                                callback_every)

    def recorder(self, engine: TeamEngine, **fields: Any) -> RunRecorder:
        """The recorder of this run's logged steps into a new `Result` with `fields`."""
        return RunRecorder(engine, self.logged, self.timing.steps, self.timing.dt, progress=self.progress,
                           on_step=self.on_step, callback_every=self.callback_every,
                           control_period=self.timing.control_period, log_every=self.log_every, **fields)


def _integrate(run: Run, plants: Sequence[Plant], integrator: str | Integrator | None) -> Result:
    """The loop of `simulate` with ODE plants (all of them: see `LOOPS`) integrated by `integrator`
    (None: RK4)."""
    method = make_integrator(integrator)
    team, timing = run.team, run.timing
    steps, dt, ratio = timing.steps, timing.dt, timing.ratio
    engine = TeamEngine(team, cast(Sequence[OdePlant], plants), len(run.logged), dt, method,
                        control_period=timing.control_period, sensor_noise=run.sensor_noise,
                        control_delay=timing.control_delay, integrate_estimates=True)
    engine.initial_state()
    record = run.recorder(engine, integrator=method.name, order=method.order)
    result = record.result
    unlike = [m.name for m, p in zip(team.members, plants) if not p.matches(m.robot.model)]
    adapting = [m.name for m in team.members if m.controller.adaptation is not None]
    if adapting:
        result.balance_exact = False
        result.balance_note = (f"the controllers of {adapting} adapt their models: V of (11) uses the estimated M and its "
                               "balance (15) does not hold; their storage V_a is monitored instead (analysis/adaptation.py)")
    elif unlike:
        result.balance_exact = False
        result.balance_note = (f"the plants of {unlike} differ from their controllers' models (or have friction): the "
                               "storage balance (15) measures the model error, not the integration")
    stages, nodes = method.stages, method.c
    held = ratio is not None
    stage_mode = MODE_HOLD if held else MODE_CONTINUOUS
    evaluate, advance = engine.evaluate, engine.advance
    for k in range(steps + 1):
        t = k * dt
        if ratio is None:
            evaluate(0, t, MODE_CONTINUOUS)
        elif k % ratio == 0:
            engine.control_instant(t)
        else:
            evaluate(0, t, MODE_HOLD)
        record(k, t, held)
        if k == steps:
            break
        for s in range(1, stages):
            evaluate(s, t + nodes[s] * dt, stage_mode)
        advance(t + dt, dt)
    return result


def _step(run: Run, plants: Sequence[Plant], integrator: str | Integrator | None) -> Result:
    """The loop of `simulate` with stepped plants (all of them: see `LOOPS`, `sim/stepping.py`);
    they step with their own integrators (`integrator` chose those `simulate` built)."""
    check_sampled(run.timing.control_period, stepped_plant=min(p.kind for p in plants))
    from .stepping import simulate_stepping

    return simulate_stepping(run, cast(Sequence[SteppedPlant], plants))


#: The loop of each plant protocol (`simulate` runs the first whose protocol all plants follow).
LOOPS: tuple[tuple[type[Plant], Callable[[Run, Sequence[Plant], str | Integrator | None], Result]], ...] = (
    (OdePlant, _integrate), (SteppedPlant, _step))


def _warn_limit_violations(result: Result) -> None:
    """A `JointLimitWarning` per robot whose joints went more than LIMIT_TOLERANCE past their URDF limits."""
    for log in result.robots:
        excess, j, joint = limit_violation(log)
        if excess.max() > LIMIT_TOLERANCE:
            warnings.warn(JointLimitWarning(
                f"robot '{log.name}': joint '{joint}' went {excess[j]:.3g} rad past its URDF limit during the run (no "
                "limit guard, or gains too fast for the step: see DiscreteTimeWarning)", robot=log.name, joint=joint,
                value=float(excess[j])), stacklevel=3)


__all__ = ["Result", "RobotLog", "simulate"]
