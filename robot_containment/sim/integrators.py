"""Fixed-step integrators over a team's stacked state (SPEC section 3).

The state is one vector: every member's (q, qd), then the quadratures of the storage rate
(W of eq. 11) and of the dissipation (eq. 15). `derivative(t, x)` returns its time derivative;
`StateLayout` says which entries are positions and which velocities.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigurationError

Derivative = Callable[[float, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class StateLayout:
    positions: np.ndarray  # indices of every q entry in the stacked state
    velocities: np.ndarray  # indices of the matching qd entries


class Integrator:
    """One fixed step x(t) -> x(t + dt), given k1 = derivative(t, x) already evaluated."""

    name: str

    def step(self, derivative: Derivative, t: float, x: np.ndarray, dt: float, k1: np.ndarray, layout: StateLayout) -> np.ndarray:
        raise NotImplementedError


class RK4(Integrator):
    """Classic fourth-order Runge-Kutta; the controller runs at every stage (continuous-time law)."""

    name = "rk4"

    def step(self, derivative, t, x, dt, k1, layout):
        h = 0.5 * dt
        k2 = derivative(t + h, x + h * k1)
        k3 = derivative(t + h, x + h * k2)
        k4 = derivative(t + dt, x + dt * k3)
        return x + (dt / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


class SemiImplicitEuler(Integrator):
    """qd <- qd + dt qdd, then q <- q + dt qd with the new velocity; quadratures by explicit Euler."""

    name = "euler"

    def step(self, derivative, t, x, dt, k1, layout):
        new = x + dt * k1
        new[layout.positions] = x[layout.positions] + dt * new[layout.velocities]
        return new


INTEGRATORS = {"rk4": RK4, "euler": SemiImplicitEuler}


def make_integrator(name: str) -> Integrator:
    """The integrator called `name` ('rk4' or 'euler')."""
    try:
        return INTEGRATORS[name]()
    except KeyError:
        raise ConfigurationError(f"integrator '{name}' is unknown; use one of {sorted(INTEGRATORS)}") from None
