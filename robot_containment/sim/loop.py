"""The closed loop of a team, integrated with a fixed step into a `Result` (SPEC sections 3, 6).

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

import math
import time
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from ..analysis.storage import accuracy
from ..analysis.summary import LIMIT_TOLERANCE, limit_violation
from ..errors import AccuracyWarning, ConfigurationError, JointLimitWarning
from .engine import MODE_CONTINUOUS, MODE_HOLD, TeamEngine
from .integrators import Integrator, make_integrator
from .recording import RunRecorder
from .result import Result, RobotLog

if TYPE_CHECKING:
    from ..team.graph import Team

MEMORY_FRACTION = 0.5  # of the available memory a log may use
STEP_TOLERANCE = 1e-9  # relative tolerance on "a whole number of steps dt"
PLANT_ENGINES = ("pinocchio", "mujoco")  # the `plant` choices of `simulate`


def whole_ratio(x: float, dt: float, *, floor: float = 0.0) -> int | None:
    """x / dt rounded, when x [s] is a whole number (>= 1) of steps dt [s] to within
    STEP_TOLERANCE * max(floor, x); else None (also when x / dt is not finite)."""
    ratio = x / dt
    if not math.isfinite(ratio):
        return None
    n = round(ratio)
    if n < 1 or abs(n * dt - x) > STEP_TOLERANCE * max(floor, x):
        return None
    return n


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigurationError(f"{name} = {value!r} must be a positive number of seconds", key=name, value=value)
    return float(value)


def available_memory() -> int:
    """Bytes of memory available to this process (MemAvailable, or physical memory)."""
    try:
        with open("/proc/meminfo") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    import os

    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def _size(count: float) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20)):
        if count >= scale:
            return f"{count / scale:.1f} {unit}"
    return f"{count / 1024:.1f} KiB"


def log_bytes(team: Team, rows: int) -> int:
    """Bytes of the logs of `rows` rows for the team."""
    per_row = 0
    for member in team.members:
        n, m = member.robot.dof, member.robot.task_dim
        per_row += 8 * (5 * n + 4 * m + 10)
    return per_row * rows


def simulate(
    team: Team,
    duration: float,
    dt: float = 1e-3,
    integrator: str | Integrator = "rk4",
    control_period: float | None = None,
    *,
    log_every: int = 1,
    sensor_noise: dict[str, float] | None = None,
    control_delay: int = 0,
    plant: str = "pinocchio",
    progress: Callable[[int, int], None] | None = None,
    on_step: Callable[[int, float, Result], None] | None = None,
    callback_every: int = 1,
) -> Result:
    """Integrate the team's closed loop from t = 0 to `duration` [s] with step `dt` [s].

    Args:
        team: The `Team`.
        duration: [s] A whole number of steps.
        dt: [s] The integration step.
        integrator: An `Integrator` or its name: "rk4" (default), "heun", "euler" (semi-implicit);
            the controllers are evaluated at every stage.
        control_period: [s] Sample-and-hold control at this period (a multiple of dt); None for
            continuous-time control.
        log_every: Log every N-th step (and the last one).
        sensor_noise: {"q": std [rad], "qd": std [rad/s], "seed": int}: noise on the states the
            controllers read at control instants (needs `control_period`).
        control_delay: Control periods between computing a torque and applying it (needs
            `control_period`).
        plant: "pinocchio" (the members' plants, Pinocchio ABA, integrated by `integrator`) or
            "mujoco" (each robot simulated by MuJoCo from its URDF, RK4 at dt, with its joint
            limits; needs `control_period`; see `sim/stepping.py`).
        progress: Called as progress(k, N) about every 1 % of the steps.
        on_step: Called as on_step(k, t_k, result) at logged steps (a multiple of `callback_every`);
            result.robots hold the rows logged so far (row = k // log_every).
        callback_every: See `on_step`.

    Returns:
        The `Result`.

    Raises:
        ConfigurationError: Bad timing arguments, or a log that would not fit in memory.
        DivergenceError: The state became non-finite (the message names the robot and suggests a smaller dt).
    """
    dt = _positive(dt, "dt")
    duration = _positive(duration, "duration")
    if not duration / dt < 1e12:
        raise ConfigurationError(f"duration / dt = {duration / dt:g} steps is beyond 1e12; give a larger dt or a shorter "
                                 "duration", key="duration", value=duration)
    steps = whole_ratio(duration, dt, floor=1.0)
    if steps is None:
        raise ConfigurationError(f"duration {duration} s is not a whole number of steps dt = {dt} s; adjust one",
                                 key="duration", value=duration)
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise ConfigurationError(f"log_every = {log_every!r} must be a whole number >= 1", key="log_every",
                                 value=log_every)
    ratio = None
    if control_period is not None:
        control_period = _positive(control_period, "control_period")
        ratio = whole_ratio(control_period, dt)
        if ratio is None:
            quotient = control_period / dt
            example = f"e.g. {max(round(quotient), 1) * dt:g}" if math.isfinite(quotient) else "their ratio overflows"
            raise ConfigurationError(
                f"control period {control_period} s must be a whole multiple of dt = {dt} s ({example})",
                key="control_period", value=control_period)
    logged = list(range(0, steps + 1, log_every))
    if logged[-1] != steps:
        logged.append(steps)
    rows = len(logged)
    needed, available = log_bytes(team, rows), available_memory()
    if needed > MEMORY_FRACTION * available:
        raise ConfigurationError(
            f"the log of {rows} steps needs {_size(needed)}, more than half the {_size(available)} available; log fewer "
            f"steps (log_every={int(math.ceil(needed / (MEMORY_FRACTION * available))) * log_every} or more), a larger dt "
            "or a shorter duration", key="log_every", value=needed)
    if plant not in PLANT_ENGINES:
        raise ConfigurationError(f"plant = {plant!r}; use 'pinocchio' or 'mujoco'", key="plant", value=plant)
    start = time.perf_counter()
    if plant == "mujoco":
        if ratio is None:
            raise ConfigurationError("the MuJoCo plant needs sample-and-hold control: give a control period (e.g. dt)",
                                     key="control_period")
        from .stepping import mujoco_plants, simulate_stepping

        result = simulate_stepping(team, mujoco_plants(team, dt), steps, dt, ratio, logged, sensor_noise=sensor_noise,
                                   control_delay=control_delay, progress=progress, on_step=on_step,
                                   callback_every=callback_every, log_every=log_every)
    else:
        result = _integrate(team, steps, dt, make_integrator(integrator), ratio, control_period, logged, log_every,
                            sensor_noise, control_delay, progress, on_step, callback_every)
    result.wall_time_s = time.perf_counter() - start
    verdict = accuracy(result)
    if verdict.applicable and not verdict.ok:
        warnings.warn(AccuracyWarning(verdict.message(dt, control_period is not None), value=verdict.relative,
                                      suggested_dt=verdict.suggested_dt), stacklevel=2)
    _warn_limit_violations(result)
    return result


def _integrate(team: Team, steps: int, dt: float, method: Integrator, ratio: int | None, control_period: float | None,
               logged: list[int], log_every: int, sensor_noise: dict[str, float] | None, control_delay: int,
               progress: Callable[[int, int], None] | None, on_step: Callable[[int, float, Result], None] | None,
               callback_every: int) -> Result:
    """The loop of `simulate` with Pinocchio plants integrated by `method`."""
    engine = TeamEngine(team, len(logged), dt, method, control_period=control_period, sensor_noise=sensor_noise,
                        control_delay=control_delay)
    engine.initial_state()
    record = RunRecorder(engine, logged, steps, dt, progress=progress, on_step=on_step, callback_every=callback_every,
                         integrator=method.name, control_period=control_period, log_every=log_every, order=method.order)
    result = record.result
    unlike = [m.name for m, p in zip(team.members, engine.plants) if not p.matches(m.robot.model)]
    if unlike:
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
