"""The adaptive bounded-input law: (8) with the model terms from estimated parameters.

The law (8) cancels M zetadot + C zeta + G with the model's terms. The adaptive law replaces them
by Y(q, qd, zeta, zetadot) theta_hat (`model/regressor.py`): the bodies' terms, the rotor inertia
Ia zetadot and the joint friction fed forward at zeta, b zeta + c tanh(zeta / v_c). The controller's
model holds theta_hat (its inertias and `armature` are written from it) and the compiled law adds
the friction from the coefficients `write` puts in its buffer. With phi = qd - zeta, the sliding
variable of (11),

    theta_hat_dot = -P (Y_u^T phi + rho A^T eps),   theta_hat in Theta (projection, `parameters.py`)

- Y_u^T phi is the Slotine-Li tracking term, Y_u = Y with the friction columns at qd (qd and
  tanh(qd / v_c)): where the arm lags zeta (dry friction holding it) the estimates do not wind up;
  A period after one whose torque sent was not the law's (`sent`: a rate limit, a clip) has no
  tracking term: phi then carries the torque the arm did not get (conditional integration);
- A theta = B is the energy balance of the arm over the last periods, filtered: per control
  period T with the torque u held, E(q_k, qd_k) - E(q_k-1, qd_k-1) + (friction work) = (q_k -
  q_k-1)^T u_k-1, E the energy regressor; eps = A theta_hat - B = A theta_tilde its prediction
  error. P is the recursive least-squares gain of that balance (P(0) = Gamma, P^-1 grows by
  rho A^T A), so parameters converge at a rate that does not depend on how unevenly the task
  excites them (composite adaptation, Slotine and Li 1989).

Storage: V_a = V + 1/2 theta_tilde^T P^-1 theta_tilde (V of (11) with the plant's M). Along the
closed loop dV/dt = -(e^T dP/de Phi P + edot^T Lambda edot) + phi^T Y theta_tilde - phi^T F_phi
(saturated or not, as in (15)), F_phi = b phi + c (tanh(qd / v_c) - tanh(zeta / v_c)) the plant's
friction beyond its value at zeta. The tracking term leaves phi^T (Y - Y_u) theta_tilde =
-phi^T F_phi(theta_tilde), and the two together are -phi^T F_phi(theta_hat) <= 0: the friction
estimates are >= 0 and tanh increases. The least-squares term adds -1/2 rho eps^2, forgetting (P
moving back to Gamma) and the projection only remove storage: V_a never increases. Friction fed
forward at qd would be positive velocity feedback of loop gain b T / M_ii over a held period
(unstable beyond 1: a light wrist could not cancel its friction); zeta depends on q and the
reference, not on qd, so the friction estimates need no such bound.

Gamma (the default sizing): per body the metric of the body's scaled pseudo-inertia (Frobenius),
scaled so that the body's excited directions adapt at the same rate (a body excited less than
WEAKEST_BODY times the most excited one, such as a first link that only turns about a fixed axis,
is scaled as if excited that much: its gain would otherwise be 1e5-1e8 times the others', and
every period's update would leave the parameter set far behind), all together at the bandwidth
omega_a = kappa omega, omega = min_i sigma_i / M_ii(q_ref) the velocity loop's rate, capped by
sqrt(0.25 omega / T). The sampled loop of phi (rate omega) and the adaptation (an integrator of phi
at omega_a^2), with d periods between reading the state and applying the torque, has the poles
(z - 1)(z - 1 + omega T) z^d + omega_a^2 T^2 = 0, inside the unit circle while T omega_a^2 / omega <
1 / (1 + d) (omega T << 1): 1 without delay (the package's sample-and-hold simulation), 1/2 with the
period a real robot's loop takes (libfranka applies a torque in the cycle after the state it was
computed from). 0.25 is half the one-period limit and stays stable up to three periods of delay:
four times the gain tracks better in the simulator without delay, but made the simulated FR3 over
libfranka diverge, and UR5 with two periods of delay.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...errors import DiscreteTimeWarning
from ...kernel.estimates import least_squares_step
from ...model.regressor import BODY_PARAMETERS, PARAMETER_NAMES, Regressor, dynamic_parameters, pseudo_inertia_map
from ...model.robot import Robot
from .config import Adaptation
from .parameters import ParameterSet, body_bounds

ENERGY_FILTER = 5.0  # [1/s] the energy balance's filter rate
SAMPLED_LIMIT = 0.25  # T omega_a^2 / omega at the most (module docstring)
WEAKEST_BODY = 1e-3  # of the most excited body's excitation: the least a body's gain is sized for (module docstring)
NOISE_FRACTION = 1e-4  # default energy_noise: this fraction of m g (reach)
DEFICIT = 1e-3  # of B: a torque sent this far from the law's pauses a tracking step (`AdaptiveLaw.sent`)


@dataclass(frozen=True)
class ParameterEstimate:
    """The estimates at one instant.

    Attributes:
        theta: The whole vector (bodies, then the joint terms).
        bodies: Per adapted body (by joint name): its ten parameters (`model.regressor` order).
        viscous: [N m s/rad] per joint (zeros when not estimated).
        coulomb: [N m] per joint.
        rotor_inertia: [kg m^2] per joint.
    """

    theta: np.ndarray
    bodies: dict[str, np.ndarray]
    viscous: np.ndarray
    coulomb: np.ndarray
    rotor_inertia: np.ndarray

    def mass(self, joint: str) -> float:
        """The estimated mass [kg] of the body of `joint`."""
        return float(self.bodies[joint][0])


def default_energy_noise(model: pin.Model) -> float:
    """The default `Adaptation.energy_noise` [J]: NOISE_FRACTION of m g (reach), m the moving mass,
    g Pinocchio's gravity (1 where it is zero), the reach the chain's joint offsets plus its
    farthest frame (0.1 m at the least). The energy balance's least-squares weight is
    1 / energy_noise^2."""
    moving = sum(model.inertias[j].mass for j in range(1, model.njoints))
    reach = sum(float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(2, model.njoints))
    reach += max(float(np.linalg.norm(f.placement.translation)) for f in model.frames if f.parentJoint > 0)
    return NOISE_FRACTION * moving * float(np.linalg.norm(model.gravity.linear) or 1.0) * max(reach, 0.1)


def _metric(length: float) -> np.ndarray:
    """A^-1 W^-1 A^-T: the pi-space gain whose metric is the Frobenius norm of the scaled pseudo-inertia."""
    L = pseudo_inertia_map(length)
    iu = [4 * i + j for i in range(4) for j in range(i, 4)]
    A = L[iu]
    W = np.diag([1.0 if i % 5 == 0 else 2.0 for i in iu])  # off-diagonal entries count twice
    inverse = np.linalg.inv(A)
    return inverse @ np.linalg.inv(W) @ inverse.T


class AdaptiveLaw:
    """The estimates of one controller and their update (module docstring).

    Args:
        config: The `Adaptation`.
        robot: The controller's robot: its model receives theta_hat (the controller's own copy).
        sigma: Sigma of (8), per joint.
        torque_limit: B [N m] per joint.
        q_reference: [rad] Where Gamma is sized.
        period: [s] The control period T.
    """

    def __init__(self, config: Adaptation, robot: Robot, sigma: np.ndarray, torque_limit: np.ndarray,
                 q_reference: np.ndarray, period: float) -> None:
        self.config, self.robot, self.period = config, robot, float(period)
        model = robot.model
        n = robot.dof
        self.n = n
        self.regressor = Regressor(model)
        payload_joints = {model.frames[f].parentJoint for f in robot.frame_ids}
        moving = sum(model.inertias[j].mass for j in range(1, model.njoints))
        payload = config.payload if config.payload is not None else 0.5 * moving
        self.joints = [j for j in range(1, model.njoints) if model.inertias[j].mass > 0 or j in payload_joints]
        bodies = [body_bounds(model, j, config.mass_range, payload if j in payload_joints else 0.0, config.radius_factor)
                  for j in self.joints]
        self._columns = np.concatenate([np.arange(BODY_PARAMETERS * (j - 1), BODY_PARAMETERS * j) for j in self.joints])
        M = robot.mass_matrix(q_reference)
        inertia = np.diag(M)
        B = np.asarray(torque_limit, dtype=float)
        self._limit = B
        upper = []
        self.kinds = [kind for kind, used in (("viscous", config.viscous), ("coulomb", config.coulomb),
                                              ("rotor_inertia", config.rotor_inertia)) if used]
        for kind in self.kinds:
            bound = {"viscous": config.viscous_max, "coulomb": config.coulomb_max,
                     "rotor_inertia": config.rotor_inertia_max}[kind]
            default = {"viscous": 0.1 * B, "coulomb": 0.1 * B, "rotor_inertia": 10.0 * inertia}[kind]
            upper.append(np.full(n, bound) if bound is not None else default)
        self.space = ParameterSet(bodies, np.concatenate(upper) if upper else np.zeros(0))
        self._kind_slice = {kind: slice(self.space.body_size + n * k, self.space.body_size + n * (k + 1))
                            for k, kind in enumerate(self.kinds)}
        self._every_body = bool(np.array_equal(self._columns, np.arange(self.regressor.width)))  # no gather needed
        self._blocks = [(j, slice(BODY_PARAMETERS * k, BODY_PARAMETERS * (k + 1))) for k, j in enumerate(self.joints)]
        self.nominal = self.theta_of(model, np.zeros(n), np.zeros(n))
        self.gain0 = self._sized_gain(config, robot, sigma, M, q_reference)
        noise = config.energy_noise or default_energy_noise(model)
        self.weight = 1.0 / noise**2 if config.identification else 0.0
        self.balanced = self.weight > 0 and config.terms == "full"  # whether the energy balance enters the update
        self._filter = math.exp(-ENERGY_FILTER * self.period)
        self.pulls = 0  # projections that needed the fallback pull (`ParameterSet.project`)
        self._feed: np.ndarray | None = None  # the compiled law's friction buffer (`bind`)
        self.reset()

    # ------------------------------------------------------------------ sizing
    def _sized_gain(self, config: Adaptation, robot: Robot, sigma: np.ndarray, M: np.ndarray,
                    q: np.ndarray) -> np.ndarray:
        """Gamma of the module docstring."""
        n, p = self.n, self.space.size
        omega = float(np.min(np.asarray(sigma) / np.diag(M)))
        bandwidth = min(config.bandwidth * omega, math.sqrt(SAMPLED_LIMIT * omega / self.period))
        self._check_sampled(robot, config.gamma * self.period * bandwidth**2 / omega, config.gamma)
        zero = np.zeros(n)
        excitations = [self.regressor.gravity(q)] + [self.regressor.torque(q, zero, zero, unit) - self.regressor.gravity(q)
                                                     for unit in np.eye(n)]
        chol = np.linalg.cholesky(M)
        whiten = np.linalg.inv(chol)
        gain = np.zeros((p, p))
        metrics, energies = [], []
        for k, bounds in enumerate(self.space.bodies):
            metric = _metric(bounds.length)
            columns = self._columns[BODY_PARAMETERS * k : BODY_PARAMETERS * (k + 1)]
            metrics.append(metric)
            energies.append(sum(whiten @ Y[:, columns] @ metric @ Y[:, columns].T @ whiten.T for Y in excitations))
        largest = np.array([float(np.linalg.eigvalsh(energy)[-1]) for energy in energies])
        floor = WEAKEST_BODY * float(largest.max(initial=0.0))
        for k, (metric, energy) in enumerate(zip(metrics, energies)):
            scale = 1.0 / max(largest[k], floor) if floor > 0 else 0.0
            block = slice(BODY_PARAMETERS * k, BODY_PARAMETERS * (k + 1))
            gain[block, block] = scale * metric
            energies[k] = scale * energy
        total = float(np.linalg.eigvalsh(sum(energies))[-1]) if energies else 0.0
        if total > 0:
            gain[: self.space.body_size, : self.space.body_size] *= bandwidth**2 / total
        for block in self._kind_slice.values():
            gain[block, block] = np.diag(bandwidth**2 * np.diag(M))
        return config.gamma * gain

    @staticmethod
    def _check_sampled(robot: Robot, ratio: float, gamma: float) -> None:
        """A `DiscreteTimeWarning` when T omega_a^2 / omega (`ratio`) is beyond 1, the sampled loop's
        limit without delay (module docstring): the estimates then oscillate and leave their set
        under sample-and-hold control at the controller's period (a simulation under continuous
        control integrates them instead, so the limit is the one of its step)."""
        if ratio > 1.0 + 1e-9:  # gamma = 4 at the default cap is the limit itself
            warnings.warn(DiscreteTimeWarning(
                f"robot '{robot.name}': Adaptation(gamma={gamma:g}) puts the sampled loop of phi and the estimates at "
                f"T omega_a^2 / omega = {ratio:.3g}, beyond the 1 it is stable below without delay (1 / (1 + d) with d "
                f"periods of delay; the default is {SAMPLED_LIMIT:g} at most): the estimates will oscillate and leave "
                f"their set under sample-and-hold control at {robot.name}'s control period. Use gamma <= "
                f"{gamma / ratio:.3g}, or a shorter control period", robot=robot.name,
                value=ratio), stacklevel=4)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """theta_hat = the URDF's parameters (zero joint terms), P = Gamma; the model follows."""
        self.theta = self.nominal.copy()
        self.gain = self.gain0.copy()
        self.space.restart()
        self._previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # q, the held torque, friction power
        self._energy: np.ndarray | None = None
        self.restart()
        self.write()

    def restart(self) -> None:
        """A new run from here: the energy balance starts afresh (no interval before it), the
        estimates and the gain are kept."""
        self._A = np.zeros(self.space.size)
        self._B = 0.0
        self._previous = None
        self._energy = None
        self._assumed: np.ndarray | None = None  # the torque the last update assumed held
        self._pauses = 0  # bit i: the i-th next update without its tracking term (`sent`)

    def estimate(self) -> ParameterEstimate:
        """A copy of the current estimates."""
        model = self.robot.model
        bodies = {model.names[j]: self.theta[block].copy() for j, block in self._blocks}
        joint_terms = {kind: self._joint_terms(kind).copy() for kind in ("viscous", "coulomb", "rotor_inertia")}
        return ParameterEstimate(self.theta.copy(), bodies, **joint_terms)

    def theta_of(self, model: pin.Model, viscous: np.ndarray, coulomb: np.ndarray) -> np.ndarray:
        """theta laid out as theta_hat for an arm with the controller's joints: the adapted bodies'
        ten parameters from `model`, then the estimated joint terms (viscous b [N m s/rad], Coulomb
        c [N m], the model's armature as rotor inertia [kg m^2])."""
        terms = {"viscous": viscous, "coulomb": coulomb, "rotor_inertia": np.array(model.armature)}
        return np.concatenate([dynamic_parameters(model)[self._columns], *(terms[kind] for kind in self.kinds)])

    def names(self) -> tuple[str, ...]:
        """The names of theta's entries: "<joint>.<parameter>" per adapted body (the body of that
        joint, `model.regressor.PARAMETER_NAMES`), then "<joint>.<kind>" per joint term."""
        model = self.robot.model
        names = [f"{model.names[j]}.{p}" for j in self.joints for p in PARAMETER_NAMES]
        names += [f"{model.names[j]}.{kind}" for kind in self.kinds for j in range(1, model.njoints)]
        return tuple(names)

    def _joint_terms(self, kind: str) -> np.ndarray:
        if kind not in self._kind_slice:
            return np.zeros(self.n)
        return self.theta[self._kind_slice[kind]]

    def write(self, theta: np.ndarray | None = None) -> None:
        """Put theta (default: theta_hat) into the controller's model: the inertias of the adapted
        bodies and the armature (rotor inertia), and the friction coefficients into the compiled
        law's buffer (`bind`). Every mass must be > 0 (in Theta they are)."""
        theta = self.theta if theta is None else theta
        model = self.robot.model
        inertias, build = model.inertias, pin.Inertia.FromDynamicParameters
        for j, block in self._blocks:
            inertias[j] = build(theta[block])
        if "rotor_inertia" in self._kind_slice:
            model.armature[:] = theta[self._kind_slice["rotor_inertia"]]
        if self._feed is not None:
            for row, kind in enumerate(("viscous", "coulomb")):
                if kind in self._kind_slice:
                    self._feed[row] = theta[self._kind_slice[kind]]

    # ------------------------------------------------------------------ the terms
    def bind(self, feed: np.ndarray) -> None:
        """Write the estimated friction into `feed` from now on: the compiled law's (3, n) friction
        buffer (`kernel.binding.LawBinding.friction`), which adds b zeta + c tanh(zeta / v_c) to
        (8); `write` keeps it current."""
        self._feed = feed
        feed[:] = 0.0
        feed[2] = self.config.coulomb_velocity
        self.write()

    def torque_regressor(self, q: np.ndarray, qd: np.ndarray, zeta: np.ndarray, zetadot: np.ndarray,
                         friction_at: np.ndarray | None = None) -> np.ndarray:
        """Y of the module docstring (n x p): Y theta = M zetadot + C(q, qd) zeta + G + b w +
        c tanh(w / v_c) + Ia zetadot, with the friction at w = `friction_at` (default zeta, where
        the compiled law feeds it forward; qd: the tracking term's Y_u)."""
        bodies = self._body_regressor(q, qd, zeta, zetadot)[:, self._columns]
        w = zeta if friction_at is None else friction_at
        return np.hstack([bodies, *(np.diag(self._joint_column(kind, w, zetadot)) for kind in self.kinds)])

    def _body_regressor(self, q: np.ndarray, qd: np.ndarray, zeta: np.ndarray, zetadot: np.ndarray) -> np.ndarray:
        """The bodies' columns of every body (n x 10 K, `model.regressor`): the terms' regressor."""
        if self.config.terms == "gravity":
            return self.regressor.gravity(q)
        return self.regressor.torque(q, qd, zeta, zetadot)

    def _joint_column(self, kind: str, w: np.ndarray, zetadot: np.ndarray) -> np.ndarray:
        """The diagonal of a joint term's columns with the friction at the velocity w: w (viscous),
        tanh(w / v_c) (Coulomb), zetadot (rotor)."""
        if kind == "coulomb":
            return np.tanh(w / self.config.coulomb_velocity)
        return w if kind == "viscous" else zetadot

    def gravity(self, q: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """G(q; theta) [N m]: the gravity torque of the arm whose parameters are `theta` (laid out as
        theta_hat, `theta_of`), Y_G(q) theta over the bodies' columns."""
        return self.regressor.gravity(q)[:, self._columns] @ np.asarray(theta)[: self.space.body_size]

    def largest_gravity(self, configurations: np.ndarray) -> np.ndarray:
        """Omega_i of (10) over Theta: an upper bound of |G_i(q; theta)| [N m] for every theta in
        Theta and q in `configurations`. G is linear in each body's (m, m c) and Theta_b keeps
        m <= m_hi and c in the sphere (c_b, r_b), so body b adds at most
        m_hi (|y_m + y_c . c_b| + |y_c| r_b), y the body's columns of the static regressor."""
        largest = np.zeros(self.n)
        for q in configurations:
            Y = self.regressor.gravity(q)[:, self._columns]
            bound = np.zeros(self.n)
            for k, body in enumerate(self.space.bodies):
                y = Y[:, BODY_PARAMETERS * k : BODY_PARAMETERS * k + 4]
                reach = np.abs(y[:, 0] + y[:, 1:] @ np.asarray(body.centre)) + np.linalg.norm(y[:, 1:], axis=1) * body.radius
                bound += body.mass[1] * reach
            largest = np.maximum(largest, bound)
        return largest

    def _bodies(self, row: np.ndarray) -> np.ndarray:
        """The adapted bodies' entries of a row over every body's ten parameters."""
        return row if self._every_body else row[..., self._columns]

    def energy_row(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """E (p,): E theta = the arm's kinetic plus potential energy [J] (rotor inertia 1/2 Ia qd^2)."""
        row = np.zeros(self.space.size)
        row[: self.space.body_size] = self._bodies(self.regressor.energy(q, qd))
        if "rotor_inertia" in self._kind_slice:
            row[self._kind_slice["rotor_inertia"]] = 0.5 * qd * qd
        return row

    def friction_power(self, qd: np.ndarray) -> np.ndarray:
        """(p,): the row whose product with theta is the power the estimated friction dissipates [W]."""
        row = np.zeros(self.space.size)
        if "viscous" in self._kind_slice:
            row[self._kind_slice["viscous"]] = qd * qd
        if "coulomb" in self._kind_slice:
            row[self._kind_slice["coulomb"]] = qd * np.tanh(qd / self.config.coulomb_velocity)
        return row

    # ------------------------------------------------------------------ the update
    def rate(self, q: np.ndarray, qd: np.ndarray, phi: np.ndarray, zeta: np.ndarray, zetadot: np.ndarray) -> np.ndarray:
        """The tracking term's theta_hat_dot = -P Y_u^T phi [parameter units / s], Y_u = Y with the
        friction columns at qd (module docstring)."""
        gradient = np.empty(self.space.size)  # Y_u^T phi, Y_u not formed
        gradient[: self.space.body_size] = self._bodies(phi @ self._body_regressor(q, qd, zeta, zetadot))
        for kind, block in self._kind_slice.items():
            gradient[block] = self._joint_column(kind, qd, zetadot) * phi
        return -(self.gain @ gradient)

    def update(self, q: np.ndarray, qd: np.ndarray, phi: np.ndarray, zeta: np.ndarray, zetadot: np.ndarray,
               applied: np.ndarray) -> None:
        """One control period of sample-and-hold control: the tracking term at the state the law
        just used (explicit over the period T), then `settle` with the energy balance since the
        previous call (the torque held over it: work (q - q_prev)^T u_prev exactly, friction work by
        the trapezoid rule). `applied` [N m] is the torque held from now until the next call."""
        T = self.period
        paused, self._pauses = self._pauses & 1, self._pauses >> 1
        theta = self.theta if paused else self.theta + T * self.rate(q, qd, phi, zeta, zetadot)
        self._assumed = np.array(applied, dtype=float)  # never written in place (`held` replaces the tuple's entry)
        work, friction = 0.0, self._A  # unused: settle forms no interval without the balance or before a run's first update
        if self.balanced:
            power = self.friction_power(qd)
            if self._previous is not None:
                q0, u0, power0 = self._previous
                work = float((q - q0) @ u0)
                friction = 0.5 * T * (power0 + power)
            self._previous = (np.array(q, dtype=float), self._assumed, power)
        self.settle(theta, q, qd, work, friction)

    def held(self, applied: np.ndarray) -> None:
        """The torque [N m] actually held since the last `update`, in place of the `applied` it was
        given (a robot's rate limit, a shaper or a late cycle changed it): the energy balance's next
        interval does its work (q - q_prev)^T u with this u (`controller.adaptive.held(u)`; the
        real-time loops call it). Nothing without the balance, or before the first update of a run."""
        if self._previous is not None:
            q0, _, power0 = self._previous
            self._previous = (q0, np.array(applied, dtype=float), power0)

    def sent(self, torque: np.ndarray, law: np.ndarray | None = None, delay: int = 0) -> None:
        """The torque [N m] sent for the coming period in place of the law's `law` (default: the
        `applied` of the last `update`), held off it by a rate limit or a clip (not a linear
        filter's lag: callers pass only a limited torque), and applied `delay` periods later: where
        one joint's differs from the law's by more than DEFICIT of its B (or is not finite), the
        update `delay + 1` periods on leaves out its tracking term (conditional integration: phi
        then carries the torque the arm did not get, not the model's error; the gradient of a
        rate-limited start wound the estimates up). The deficit's trace in phi outlasts that
        period (the velocity loop's time constant); only its start is left out. The real-time
        loops call it, and the controller and the simulation when they limit their own torque."""
        reference = self._assumed if law is None else np.asarray(law, dtype=float)
        if reference is not None and not bool(np.all(np.abs(np.asarray(torque, dtype=float) - reference) <=
                                                      DEFICIT * self._limit)):
            self._pauses |= 1 << int(delay)

    def settle(self, theta: np.ndarray, q: np.ndarray, qd: np.ndarray, work: float, friction: np.ndarray,
               interval: float | None = None) -> np.ndarray:
        """The end of a period (or of an integration step) at the state (q, qd): the least-squares
        step of the energy balance E(q, qd) - E_prev + friction . theta = work since the previous
        call (`friction` the integral of `friction_power`, `work` of qd^T u over the interval),
        forgetting, the projection onto Theta; the model then holds the result, which is returned.
        `interval` [s]: the time since the previous call (default: the control period T)."""
        T = self.period if interval is None else float(interval)
        if self.balanced:
            decay = self._filter if interval is None else math.exp(-ENERGY_FILTER * T)
            energy = self.energy_row(q, qd)
            if self._energy is not None:
                self._A = decay * self._A + (energy - self._energy + friction)
                self._B = decay * self._B + work
                theta = np.array(theta, dtype=float)
                least_squares_step(self.gain, theta, self._A, self._B, 1.0 / self.weight)
            self._energy = energy
        if self.config.forgetting > 0:
            self.gain += min(1.0, self.config.forgetting * T) * (self.gain0 - self.gain)
        self.theta, pulled = self.space.project(theta, self.gain, inside=self.theta)
        self.pulls += pulled
        self.write()
        return self.theta
