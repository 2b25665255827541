"""The adaptive laws of a simulated team: their updates at control instants and what they log.

A controller with an `Adaptation` (`control/adaptation/law.py`) holds its estimates theta_hat in
its own model. Under sample-and-hold control the engine runs, per control instant and per adapting
member:

1. `read`: phi, zeta, zetadot of the law just evaluated at the state the controller reads (the
   law adds the estimated friction b zeta + c tanh(zeta / v_c) itself, from the coefficients
   `AdaptiveLaw.write` keeps in its buffer);
2. `update`: once the held torque is known (shaped and delayed), the law's update over the period
   T: the estimates held over the next period, written into the model and the friction buffer
   (where the shaper's limit held the torque off the law's, `AdaptiveLaw.sent` then leaves out
   the tracking step after it acts).

The estimates are therefore part of the state carried from one control instant to the next,
exactly. Under continuous control (the ODE loop of `simulate` without a control_period) the
estimates are integrated states instead, with the integrator's own tableau:

1. `stage`: at stage s of a step, theta_s = theta_0 + dt sum_j a_sj k_j goes into the model and
   the friction buffer before Pinocchio's calls and the law;
2. `stage_rate`: after the law, k_s = -P Y_u(q_s, qd_s, zeta_s, zetadot_s)^T phi_s (the tracking
   term), with the stage's work qd_s^T tau_s and friction power for the energy balance;
3. `finish_step`: theta = theta_0 + dt sum_s b_s k_s, the balance's integrals by the same
   quadrature, then the law's `settle` (least-squares step, projection) at the new state.

In simulation the plant's true parameters theta are known (`true_parameters`), so the log holds
what the storage V_a = V + 1/2 theta_tilde^T P^-1 theta_tilde of the adaptive law needs: the
kinetic term of V with the plant's own M, and the parameter term (`AdaptationLog`;
`analysis/adaptation.py` forms V_a and its monitor).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from ..control.adaptation import AdaptiveLaw
from ..errors import ConfigurationError
from ..model.inertia import mass_matrix
from .plant import OdePlant, Plant
from .result import AdaptationLog

if TYPE_CHECKING:
    from ..team.graph import Member

PERIOD_TOLERANCE = 1e-12  # relative: the simulation's control period is the controller's


def adaptive_law(member: Member, control_period: float | None, integrated: bool) -> AdaptiveLaw:
    """The started adaptive law of `member`, checked against the simulation's control period,
    restarted for the run (`AdaptiveLaw.restart`: the estimates and the gain are kept; an energy
    balance interval or a tracking pause left by an earlier run of the same controller is not).

    Args:
        member: The adapting member.
        control_period: [s] The sample-and-hold period, None for continuous control.
        integrated: Whether the loop integrates the estimates under continuous control (the ODE
            loop of `simulate`; a user's own loop through `TeamEvaluator` does not).

    Raises:
        ConfigurationError: Continuous control where the estimates are not integrated, or a
            period unlike the controller's `control_period` (the law's update is sized for it).
    """
    controller = member.controller
    law = controller.adaptive
    assert law is not None, "the member's controller adapts and was started by its Member"
    if control_period is None:
        if not integrated:
            raise ConfigurationError(
                f"robot '{member.name}' adapts its model, and its estimates are updated at control instants: give "
                f"control_period= (the controller's, {controller.control_period:g} s) for sample-and-hold control",
                robot=member.name, key="control_period")
    elif abs(control_period - law.period) > PERIOD_TOLERANCE * law.period:
        raise ConfigurationError(
            f"robot '{member.name}': the simulation's control_period {control_period:g} s is not its controller's "
            f"{law.period:g} s, for which the adaptive law is sized; give Controller(..., control_period="
            f"{control_period:g}) or control_period={law.period:g}", robot=member.name, key="control_period",
            value=control_period)
    law.restart()
    return law


def true_parameters(law: AdaptiveLaw, plant: Plant | None) -> tuple[pin.Model | None, np.ndarray | None, str, str]:
    """The plant's rigid-body model and values of theta, or None and why they are not known (None:
    a real arm); and why V_a is not a storage of the run although they are ("" when it is). The
    bodies' parameters come from the plant's model (it must have the controller's joints), the
    joint terms from its friction (viscous b, Coulomb c) and armature. A plant term the law does
    not estimate (friction or rotor inertia outside `law.kinds`) is outside theta: the storage
    argument does not cover it, so V_a may rise (the caveat names it and the option that estimates it)."""
    if plant is None:
        return None, None, "a real arm: its parameters are what is estimated", ""
    model = plant.rigid_body_model()
    if model is None:
        return None, None, f"a {type(plant).__name__}'s rigid-body parameters are not known to the package", ""
    if list(model.names) != list(law.robot.model.names) or model.nv != law.n:
        return None, None, "the plant's model does not have the controller's joints", ""
    zero = np.zeros(law.n)
    viscous, coulomb = (plant.viscous, plant.coulomb) if isinstance(plant, OdePlant) else (zero, zero)
    terms = {"viscous": (viscous, "viscous friction (up to {:.3g} N m s/rad)"),
             "coulomb": (coulomb, "Coulomb friction (up to {:.3g} N m)"),
             "rotor_inertia": (np.asarray(model.armature) - np.asarray(law.robot.model.armature),
                               "rotor inertia other than the model's (up to {:.3g} kg m^2)")}
    missing = {kind: what.format(float(np.abs(values).max())) for kind, (values, what) in terms.items()
               if kind not in law.kinds and np.any(values != 0)}
    caveat = ("" if not missing else
              f"the plant has {' and '.join(missing.values())} that the law does not estimate, outside the storage "
              f"argument: V_a may rise (Adaptation({_estimating(law, set(missing))}) estimates them)")
    return model, law.theta_of(model, viscous, coulomb), "", caveat


def _estimating(law: AdaptiveLaw, missing: set[str]) -> str:
    """The `Adaptation` options under which `law` would also estimate the joint terms `missing`."""
    wanted = set(law.kinds) | missing
    friction = "+".join(kind for kind in ("viscous", "coulomb") if kind in wanted)
    options = [] if law.config.terms == "full" else ['terms="full"']
    if missing & {"viscous", "coulomb"}:
        options.append(f"friction={friction!r}".replace("'", '"'))
    if "rotor_inertia" in missing:
        options.append("rotor_inertia=True")
    return ", ".join(options)


class AdaptiveMember:
    """One adapting member of a simulated team (module docstring).

    Args:
        law: The member's started adaptive law.
        state: (q, qd) views of the engine's state: what the controller reads at control instants
            (noise included), the true state when a row is logged.
        signals: (phi, zeta, zetadot) views of the law's outputs.
        stage: (q, qd) views of the stage state and the law's tau_applied output (continuous control).
        tableau: (a, b) of the integrator, (stages, stages) and (stages,) (continuous control).
        dt: [s] The integration step (continuous control).
        plant: The plant it acts on (for the true parameters), None for a real arm.
        rows: Logged rows.
    """

    def __init__(self, law: AdaptiveLaw, state: tuple[np.ndarray, np.ndarray],
                 signals: tuple[np.ndarray, np.ndarray, np.ndarray], plant: Plant | None, rows: int,
                 stage: tuple[np.ndarray, np.ndarray, np.ndarray], tableau: tuple[np.ndarray, np.ndarray],
                 dt: float) -> None:
        self.law, self.state, self.signals, self.stage_views = law, state, signals, stage
        a, b = tableau
        self._dt = float(dt)
        self._a, self._weights = dt * np.asarray(a, dtype=float), dt * np.asarray(b, dtype=float)  # dt a_sj, dt b_s
        stages = len(self._weights)
        n, p = law.n, law.space.size
        self._read = np.zeros((5, n))  # q, qd, phi, zeta, zetadot at the last control instant
        self._start = np.zeros(p)  # theta at the start of the integration step (continuous control)
        self._rates = np.zeros((stages, p))  # k_s of the tracking term
        self._work = np.zeros(stages)  # qd_s^T tau_s
        self._friction = np.zeros((stages, p))  # the friction-power rows at the stages
        model, true, note, caveat = true_parameters(law, plant)
        self._plant = None if model is None else (model, model.createData())
        nan = np.full(rows, np.nan)
        self.log = AdaptationLog(law.names(), np.full((rows, p), np.nan), law.nominal.copy(), true, note,
                                 nan.copy(), nan.copy(), np.zeros(rows, dtype=bool), caveat=caveat)
        self._pulls = law.pulls

    def read(self) -> None:
        """Keep the state read and the law's phi, zeta, zetadot of this control instant."""
        for row, value in zip(self._read, (*self.state, *self.signals)):
            row[:] = value

    def update(self, applied: np.ndarray) -> None:
        """The law's update over the coming period with `applied` [N m] held (the model follows)."""
        q, qd, phi, zeta, zetadot = self._read
        self.law.update(q, qd, phi, zeta, zetadot, applied)
        self.log.updates += 1
        self.log.pulls = self.law.pulls - self._pulls

    # ------------------------------------------------------------ continuous control
    def stage(self, s: int) -> None:
        """Stage s of an integration step: theta_s into the model and the friction buffer (module
        docstring)."""
        law = self.law
        if s == 0:
            self._start[:] = law.theta
            theta = self._start
        else:
            theta = self._start + self._a[s, :s] @ self._rates[:s]
        law.write(theta)

    def stage_rate(self, s: int) -> None:
        """After the law at stage s: the tracking term's rate, and the work rate and the friction
        power when the energy balance enters the update (`AdaptiveLaw.balanced`)."""
        q, qd, tau = self.stage_views
        self._rates[s] = self.law.rate(q, qd, *self.signals)
        if self.law.balanced:
            self._work[s] = float(qd @ tau)
            self._friction[s] = self.law.friction_power(qd)

    def finish_step(self) -> None:
        """The end of an integration step: theta and the energy balance's integrals by the tableau's
        weights, the law's `settle` at the new true state."""
        weights = self._weights
        theta = self._start + weights @ self._rates
        self.law.settle(theta, *self.state, float(weights @ self._work), weights @ self._friction,
                        interval=self._dt)
        self.log.updates += 1
        self.log.pulls = self.law.pulls - self._pulls

    def record(self, row: int) -> None:
        """Log theta_hat, whether it is in Theta, and with the true theta the two terms of V_a that
        differ from V at the logged (true) state: 1/2 phi^T M_plant(q) phi and
        1/2 theta_tilde^T P^-1 theta_tilde [J]."""
        law, log = self.law, self.log
        q, phi = self.state[0], self.signals[0]
        log.theta[row] = law.theta
        log.inside[row] = law.space.contains(law.theta)
        if self._plant is None or log.true is None:  # both or neither (`true_parameters`)
            return
        model, data = self._plant
        M = mass_matrix(model, data, q)
        log.plant_kinetic_storage[row] = 0.5 * float(phi @ M @ phi)
        tilde = law.theta - log.true
        log.parameter_storage[row] = 0.5 * float(tilde @ np.linalg.solve(law.gain, tilde))
