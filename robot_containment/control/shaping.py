"""Command shaping after the saturation (2): torque-rate limiting and a first-order low-pass filter.

Real torque interfaces ask for a smooth command: libfranka's rate limiter caps dtau/dt at
1000 N m/s per joint and its default low-pass cutoff is 100 Hz. A `CommandShaper` sits in the
controller's output path after (8): it saturates the command, shapes it per joint, and always
keeps |tau_out_i| <= B_i. Wherever a controller's torque is shaped (`Controller(shaping=...)`,
the simulation engine, the `ControlLoop`), the applied torque is u = S(shaper(tau_cmd)) with the
controller's S of (2) last, and a shaper whose bound B differs from the controller's (or holds a
member whose bound does) is refused (`Controller.check_shaper`): |u_i| <= B_i whatever the
shaping. On its own::

    shaper = ShapingChain([TorqueRateLimiter(B, max_rate=1000.0), LowPassFilter(B, cutoff_hz=100.0)])
    shaper.reset(tau_now)                      # the torque the robot applies right now [N m]
    tau_out = np.zeros(n)
    for each control instant:
        step = controller.compute(q, qd, x, xd, xdd)
        shaper.apply(step.tau_cmd, dt, out=tau_out)   # no allocation with out=
        send(tau_out)

Shapers
-------
- `NoShaping`: tau_out = S(tau_cmd), the paper's applied torque (2).
- `TorqueRateLimiter`: tau_out_k = tau_out_{k-1} + clip(S(tau_cmd_k) - tau_out_{k-1}, -r dt, r dt);
  |tau_out_k - tau_out_{k-1}| <= r_i dt per joint (libfranka's `limitRate` for torques).
- `LowPassFilter`: the first-order lag T_c y' = u - y, T_c = 1 / (2 pi f_c), discretised exactly
  for the sample period dt with the input u = S(tau_cmd_k) held over the period:
  y_k = a y_{k-1} + (1 - a) u_k, a = exp(-dt / T_c). The output y_k is the continuous lag's value
  one period after u_k is applied, so a step of u gives y_k = 1 - exp(-(k + 1) dt / T_c) at
  k = 0, 1, ...: the sampled continuous step response, time constant T_c.
  (libfranka's `lowpassFilter` uses the gain dt / (dt + T_c), the first-order approximation of
  1 - a.)
- `ShapingChain([...])`: the members in order; its bound is the smallest of theirs.

Every shaper saturates its input first, so its output lies between its previous output and
S(tau_cmd) (rate limiter) or is a convex combination of the two (filter): |tau_out| <= B always
(a final clip guards against rounding and against subclasses that move elsewhere). The state
starts at zero torque; `reset(tau)` sets it to S(tau) (e.g. the torque the robot applies when
the loop starts).

What shaping does to the storage-function argument (eq. (11), (13), (A.3); docs/specification.rst, "The law")
-------------------------------------------------------------------------------------------------------------
Write u = S(shaper(tau_cmd)) for the applied torque (|u| <= B), Delta = M zetadot + C zeta + G - J^T (dP/de Phi P + Lambda edot)
(so tau_cmd = Delta - Sigma phi, docs/specification.rst, correction 4) and d = u - S(tau_cmd) for the shaping deviation.
The paper's closed loop (9) becomes M phidot + C phi = Theta + u. Two storage functions:

1. With the integrand evaluated at the *applied* torque,
   w_u = -phi^T (u - Delta), V_u = 1/2 phi^T M phi + 1/2 P^T Phi P + 1/2 e^T Lambda e + int w_u,
   the computation (14)-(15) goes through unchanged: dV_u/dt = -(e^T dP/de Phi P + edot^T Lambda
   edot) exactly. So the logged balance V(t) - V(0) + int dissipation stays ~0 *only if the
   integrand of W uses the applied torque u*; with S(tau_cmd) it is off by int phi^T d (below).
   But (A.3), i.e. w_u >= 0, can now fail: u_i need not lie between Delta_i and
   S(Delta_i - sigma_i phi_i) (a rate-limited or lagging torque can push along phi_i), so W_u can
   decrease and V_u is no longer known to be bounded below: the Lyapunov argument is lost.
2. With the paper's integrand w_S = -phi^T (S(tau_cmd) - Delta), which is >= 0 by (A.3) under
   (10), V_S keeps its meaning and is positive definite, and along the shaped loop ::

       dV_S/dt = -(e^T dP/de Phi P + edot^T Lambda edot) + phi^T d.

   So the shaper acts as an input d into a passive loop: phi^T d is the power it injects
   (`injected_power`), and V_S(t) = V_S(0) - int_0^t dissipation + int_0^t phi^T d.

What can then be said: if the injected energy int_0^t phi^T d stays below some c for all t,
V_S(t) <= V_S(0) + c, so phi, P(e), e stay bounded and P(e), edot are in L2 (Theorem 1's
conclusions follow by the same Barbalat step). A rate limiter gives d = 0 whenever S(tau_cmd)
moved slower than the rate over the last cycles: d is non-zero only in transients (the follower's
t = 0 spike), a finite injected energy, so the conclusions hold from the state where d vanishes
on. A low-pass filter never makes d vanish while the command changes: for |dS(tau_cmd)/dt| <= rho
its steady lag is |d| <= rho T_c, so dV_S/dt <= -dissipation + |phi|_1 rho T_c only gives
ultimately bounded errors of order rho T_c, not convergence. Log phi^T d (and its integral) next
to the balance to see the difference. Sample-and-hold control is itself such a deviation
(d(t) = S(tau_cmd(t_k)) - S(tau_cmd(t)) within a period); the shapers add theirs on top.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from .. import validate
from ..errors import ConfigurationError, StateError

_TWO_PI = 2.0 * math.pi


def _positive_per_joint(value: ArrayLike, size: int | None, name: str) -> np.ndarray:
    """`value` (scalar or per joint) as a positive, finite float vector of `size` entries
    (`validate.per_entry`); `size` None takes the length of `value` (a scalar gives 1).

    Raises:
        ConfigurationError: A wrong size or a non-positive or non-finite entry, keyed `name`.
    """
    entries = validate.per_entry(value, name, size, entries=f"the {size} joints", positive=True)
    return np.array(entries, dtype=float, ndmin=1)


class CommandShaper(abc.ABC):
    """Shapes the commanded torque per joint and keeps |tau_out_i| <= B_i.

    Subclasses implement `_advance(target, dt)`, which moves the state (the last output) towards
    the saturated command `target` = S(tau_cmd) in place, without allocating, and set `limited`
    when a limit (not a linear filter's lag) held it off the command: an adaptive law leaves out
    the tracking term that such a period would feed (`AdaptiveLaw.sent`).

    Args:
        torque_limit: B [N m], a scalar or one positive value per joint.
        dof: The number of joints; needed when `torque_limit` is a scalar, unless `per_joint` is a vector.
        per_joint: A subclass's parameter given per joint (its length is the number of joints), or None.

    Raises:
        ConfigurationError: A non-positive or non-finite bound, a size mismatch, or a scalar
            bound without `dof`.
    """

    def __init__(self, torque_limit: ArrayLike, dof: int | None = None, per_joint: ArrayLike | None = None) -> None:
        if dof is None and per_joint is not None and np.ndim(torque_limit) == 0 and np.ndim(per_joint) == 1:
            dof = int(np.size(per_joint))  # a per-joint parameter of the subclass gives the number of joints
        if dof is None and np.ndim(torque_limit) == 0:
            raise ConfigurationError(
                f"{type(self).__name__}: torque_limit = {torque_limit!r} is a scalar; give one bound per joint "
                "(e.g. controller.torque_limit) or dof=<number of joints>", key="torque_limit", value=torque_limit)
        self._upper = _positive_per_joint(torque_limit, dof, "torque_limit")
        self._lower = -self._upper
        self.dof = self._upper.size
        self._state = np.zeros(self.dof)  # the last output [N m]
        self._target = np.zeros(self.dof)  # S(tau_cmd) of the current call [N m]
        self.limited = False  # the last `apply` held the output off S(tau_cmd) by a limit (not a filter's lag)

    @property
    def torque_limit(self) -> np.ndarray:
        """B [N m] per joint (a copy)."""
        return self._upper.copy()

    @property
    def output(self) -> np.ndarray:
        """The last output [N m] (a copy)."""
        return self._state.copy()

    def reset(self, tau: ArrayLike | None = None) -> None:
        """Set the shaper's state to S(tau) (default: zero torque), as if it had settled there.

        Args:
            tau: The torque being applied now [N m], one per joint, or None for zero.

        Raises:
            StateError: `tau` has the wrong size or non-finite entries.
        """
        if tau is None:
            self._state[:] = 0.0
        else:
            np.clip(self._checked(tau), self._lower, self._upper, out=self._state)
        self.limited = False
        self._reset_extra()

    def _reset_extra(self) -> None:  # noqa: B027 (an optional hook: doing nothing is the default)
        """Hook for subclasses with more state than the last output."""

    def apply(self, tau_cmd: np.ndarray, dt: float, out: np.ndarray | None = None) -> np.ndarray:
        """The shaped torque for the command `tau_cmd` [N m] after `dt` [s] since the last call.

        Args:
            tau_cmd: The commanded torque (8) [N m], one per joint (the saturation is applied here).
            dt: The time since the previous call [s], > 0 (the control period).
            out: A float64 array of `dof` entries to write the result into (no allocation); it may
                be `tau_cmd` itself.

        Returns:
            `out` if given, otherwise a new array; |entries| <= B.

        Raises:
            ConfigurationError: dt is not positive and finite.
            StateError: tau_cmd has the wrong size or a non-finite entry (the state is unchanged).
        """
        if not 0.0 < dt < math.inf:
            raise ConfigurationError(f"{type(self).__name__}.apply: dt = {dt} s must be positive and finite",
                                     key="dt", value=dt)
        tau_cmd = self._checked(tau_cmd)
        np.maximum(tau_cmd, self._lower, out=self._target)  # S(tau_cmd); two ufuncs cost less than np.clip
        np.minimum(self._target, self._upper, out=self._target)
        self._advance(self._target, dt)
        np.maximum(self._state, self._lower, out=self._state)
        np.minimum(self._state, self._upper, out=self._state)
        if out is None:
            return self._state.copy()
        out[:] = self._state
        return out

    def _checked(self, tau: ArrayLike) -> np.ndarray:
        """`tau` as a finite float64 vector of `dof` entries (no copy when it already is one)."""
        if not (type(tau) is np.ndarray and tau.dtype == np.float64 and tau.shape == self._state.shape):
            tau = np.asarray(tau, dtype=float)
            if tau.shape != self._state.shape:
                raise StateError(f"{type(self).__name__}: torque of shape {tau.shape} for {self.dof} joints; "
                                 f"give one value per joint [N m]", value=tau)
        if not math.isfinite(tau.sum()):
            bad = np.flatnonzero(~np.isfinite(tau))
            raise StateError(f"{type(self).__name__}: the commanded torque has non-finite entries at joints "
                             f"{bad.tolist()}: {tau}; fix the controller's inputs", value=tau)
        return tau

    @abc.abstractmethod
    def _advance(self, target: np.ndarray, dt: float) -> None:
        """Move `self._state` towards `target` = S(tau_cmd) over `dt` [s], in place."""

    def bound_mismatch(self, limits: np.ndarray) -> CommandShaper | None:
        """This shaper, when its bound B is not exactly `limits` [N m] (one per joint), else None."""
        return None if np.array_equal(self._upper, limits) else self


class NoShaping(CommandShaper):
    """tau_out = S(tau_cmd): the paper's applied torque (2), for a uniform output path."""

    def _advance(self, target: np.ndarray, dt: float) -> None:
        self._state[:] = target


class TorqueRateLimiter(CommandShaper):
    """Limits |d tau_out / dt| to `max_rate` [N m/s] per joint (libfranka caps it at 1000 N m/s).

    tau_out_k = tau_out_{k-1} + clip(S(tau_cmd_k) - tau_out_{k-1}, -r dt, r dt).

    Args:
        torque_limit: B [N m], scalar or per joint.
        max_rate: r [N m/s], scalar or per joint, > 0.
        dof: The number of joints when both are scalars.

    Raises:
        ConfigurationError: A non-positive or non-finite bound or rate, or a size mismatch.
    """

    def __init__(self, torque_limit: ArrayLike, max_rate: ArrayLike = 1000.0, dof: int | None = None) -> None:
        super().__init__(torque_limit, dof, per_joint=max_rate)
        self.max_rate = _positive_per_joint(max_rate, self.dof, "max_rate")
        self._step = np.zeros(self.dof)  # r dt [N m]
        self._negative_step = np.zeros(self.dof)
        self._delta = np.zeros(self.dof)
        self._step_dt = -1.0

    def _advance(self, target: np.ndarray, dt: float) -> None:
        if dt != self._step_dt:
            np.multiply(self.max_rate, dt, out=self._step)
            np.negative(self._step, out=self._negative_step)
            self._step_dt = dt
        delta = self._delta
        np.subtract(target, self._state, out=delta)
        self.limited = bool((delta > self._step).any() or (delta < self._negative_step).any())
        np.minimum(delta, self._step, out=delta)
        np.maximum(delta, self._negative_step, out=delta)
        self._state += delta


class LowPassFilter(CommandShaper):
    """First-order low-pass filter of the saturated command, exact for the sample period.

    y_k = a y_{k-1} + (1 - a) S(tau_cmd_k), a = exp(-2 pi f_c dt): the continuous lag
    T_c y' = u - y (T_c = 1 / (2 pi f_c)) over one period with u held (module docstring).
    Transfer function for a fixed dt: H(z) = (1 - a) / (1 - a z^-1); unit DC gain.

    Args:
        torque_limit: B [N m], scalar or per joint.
        cutoff_hz: f_c [Hz], scalar or per joint, > 0 (libfranka's default is 100 Hz).
        dof: The number of joints when both are scalars.

    Raises:
        ConfigurationError: A non-positive or non-finite bound or cutoff, or a size mismatch.
    """

    def __init__(self, torque_limit: ArrayLike, cutoff_hz: ArrayLike = 100.0, dof: int | None = None) -> None:
        super().__init__(torque_limit, dof, per_joint=cutoff_hz)
        self.cutoff_hz = _positive_per_joint(cutoff_hz, self.dof, "cutoff_hz")
        self._rate = _TWO_PI * self.cutoff_hz  # 1 / T_c [1/s]
        self._gain = np.zeros(self.dof)  # 1 - a
        self._gain_dt = -1.0
        self._delta = np.zeros(self.dof)

    @property
    def time_constant(self) -> np.ndarray:
        """T_c = 1 / (2 pi f_c) [s] per joint."""
        return 1.0 / self._rate

    def pole(self, dt: float) -> np.ndarray:
        """a = exp(-dt / T_c) per joint, the pole of H(z) for the period dt [s]."""
        return np.exp(-self._rate * dt)

    def _advance(self, target: np.ndarray, dt: float) -> None:
        if dt != self._gain_dt:
            np.multiply(self._rate, -dt, out=self._gain)
            np.expm1(self._gain, out=self._gain)  # a - 1, accurate for small dt / T_c
            np.negative(self._gain, out=self._gain)
            self._gain_dt = dt
        delta = self._delta
        np.subtract(target, self._state, out=delta)
        delta *= self._gain
        self._state += delta


class ShapingChain(CommandShaper):
    """Several shapers in order (e.g. rate limiter, then low-pass); the bound is the smallest of theirs.

    Args:
        shapers: The members, all for the same number of joints.

    Raises:
        ConfigurationError: No member, a member that is not a `CommandShaper`, or sizes that differ.
    """

    def __init__(self, shapers: Sequence[CommandShaper]) -> None:
        shapers = list(shapers)
        if not shapers:
            raise ConfigurationError("ShapingChain needs at least one shaper (or use NoShaping)", key="shapers")
        for s in shapers:
            if not isinstance(s, CommandShaper):
                raise ConfigurationError(f"ShapingChain: {s!r} is not a CommandShaper", key="shapers", value=s)
        sizes = {s.dof for s in shapers}
        if len(sizes) != 1:
            raise ConfigurationError(f"ShapingChain: members are for {[s.dof for s in shapers]} joints; give one size",
                                     key="shapers", value=[s.dof for s in shapers])
        super().__init__(np.min([s.torque_limit for s in shapers], axis=0))
        self.shapers = shapers

    def bound_mismatch(self, limits: np.ndarray) -> CommandShaper | None:
        """The chain or the first member whose bound B is not exactly `limits` [N m], else None."""
        found = super().bound_mismatch(limits)
        for s in self.shapers:
            found = found or s.bound_mismatch(limits)
        return found

    def _reset_extra(self) -> None:
        for s in self.shapers:
            s.reset(self._state)

    def _advance(self, target: np.ndarray, dt: float) -> None:
        value = target
        for s in self.shapers:
            value = s.apply(value, dt, out=self._state)
        self.limited = any(s.limited for s in self.shapers)


def injected_power(phi: np.ndarray, tau_out: np.ndarray, tau_saturated: np.ndarray) -> float:
    """phi^T (tau_out - S(tau_cmd)) [W]: the power the shaping injects into the paper's balance.

    dV_S/dt = -dissipation + this (module docstring): integrate it next to the storage function.

    Args:
        phi: phi = qd - zeta [rad/s], per joint.
        tau_out: The applied (shaped) torque [N m].
        tau_saturated: S(tau_cmd) [N m] (the controller's `tau_applied`).

    Returns:
        The injected power [W].
    """
    return float(np.dot(phi, np.subtract(tau_out, tau_saturated)))
