"""Fixed-step integrators as explicit Butcher tableaus (docs/specification.rst, "Simulation").

The compiled team integrator (`sim/engine.py`) runs any explicit Runge-Kutta method of up to 8
stages: stage s is evaluated at x + dt sum_j a[s][j] k_j, time t + c_s dt, and the step is
x + dt sum_s b_s k_s. The controllers are evaluated at every stage (continuous-time control).
`SemiImplicitEuler` is the one partitioned method: qd <- qd + dt qdd, then q <- q + dt qd_new.
Add a method by subclassing `Integrator` with its tableau.
"""

from __future__ import annotations

import functools
from abc import ABC

import numpy as np

from ..errors import ConfigurationError
from ..kernel.binding import MAX_STAGES


class Integrator(ABC):
    """An explicit Runge-Kutta method.

    Attributes:
        name: Short name ("rk4", ...).
        a: (stages x stages) strictly lower-triangular coefficients.
        b: (stages,) weights, summing to 1.
        c: (stages,) nodes, c_s = sum_j a[s][j].
        semi_implicit: The partitioned velocity-then-position update (one stage only).
        order: The order of accuracy (for the accuracy monitor's step advice).
    """

    name: str
    a: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    semi_implicit: bool = False
    order: int = 1

    def __init__(self) -> None:
        a, b = np.asarray(self.a, dtype=float), np.asarray(self.b, dtype=float)
        stages = len(b)
        if not (1 <= stages <= MAX_STAGES) or a.shape != (stages, stages) or np.any(np.triu(a) != 0):
            raise ConfigurationError(f"integrator '{self.name}': a must be strictly lower triangular, {stages} x "
                                     f"{stages}, with 1 to {MAX_STAGES} stages", value=self.name)
        if abs(b.sum() - 1.0) > 1e-12 or not np.all(np.isfinite(a)):
            raise ConfigurationError(f"integrator '{self.name}': the weights b must sum to 1", value=self.name)
        if self.semi_implicit and stages != 1:
            raise ConfigurationError(f"integrator '{self.name}': the semi-implicit step has one stage", value=self.name)

    @property
    def stages(self) -> int:
        """Number of stages."""
        return len(self.b)

    @property
    def c(self) -> tuple[float, ...]:
        """The stage times as fractions of dt."""
        return tuple(float(sum(row)) for row in self.a)

    @property
    def damping_limit(self) -> float:
        """The largest lambda dt for which a step keeps a damper qd' = -lambda qd from growing: the
        end of the stability interval |R(-x)| <= 1, R(z) = 1 + z b^T (I - z A)^-1 1, on the negative
        real axis (RK4 2.785, Heun 2; the semi-implicit step integrates qd by explicit Euler: 2), to
        1e-9; computed once per tableau."""
        return _damping_limit(self.a, self.b)


@functools.cache
def _damping_limit(a_rows: tuple[tuple[float, ...], ...], b_weights: tuple[float, ...]) -> float:
    """`Integrator.damping_limit` of the tableau (a_rows, b_weights): a scan of |R(-x)| on a grid of
    0.01 to its first rise above 1, then bisection."""
    a, b = np.asarray(a_rows, dtype=float), np.asarray(b_weights, dtype=float)
    eye, ones = np.eye(len(b)), np.ones(len(b))

    def stable(x: float) -> bool:
        return abs(1.0 - x * float(b @ np.linalg.solve(eye + x * a, ones))) <= 1.0 + 1e-12

    low = 0.0
    while stable(low + 0.01) and low < 100.0:  # the first crossing, on a grid finer than any interval's end
        low += 0.01
    high = low + 0.01
    while high - low > 1e-9:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if stable(middle) else (low, middle)
    return low


class RK4(Integrator):
    """Classic fourth-order Runge-Kutta; the controller runs at every stage (continuous-time law)."""

    name = "rk4"
    a = ((0.0, 0.0, 0.0, 0.0), (0.5, 0.0, 0.0, 0.0), (0.0, 0.5, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0))
    b = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)
    order = 4


class Heun(Integrator):
    """Heun's second-order method (explicit trapezoid)."""

    name = "heun"
    a = ((0.0, 0.0), (1.0, 0.0))
    b = (0.5, 0.5)
    order = 2


class SemiImplicitEuler(Integrator):
    """qd <- qd + dt qdd, then q <- q + dt qd with the new velocity; quadratures by explicit Euler."""

    name = "euler"
    a = ((0.0,),)
    b = (1.0,)
    semi_implicit = True
    order = 1


INTEGRATORS: dict[str, type[Integrator]] = {"rk4": RK4, "heun": Heun, "euler": SemiImplicitEuler}


def make_integrator(integrator: str | Integrator | None) -> Integrator:
    """The integrator called `integrator` ('rk4', 'heun', 'euler'; None: RK4, the default), or the
    given instance.

    Raises:
        ConfigurationError: An unknown name.
    """
    if isinstance(integrator, Integrator):
        return integrator
    if integrator is None:
        return RK4()
    try:
        return INTEGRATORS[integrator]()
    except (KeyError, TypeError):
        raise ConfigurationError(f"integrator {integrator!r} is unknown; use one of {sorted(INTEGRATORS)}",
                                 key="integrator", value=integrator) from None
