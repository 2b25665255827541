"""Plants: the robots the controllers act on, simulated or real (docs/specification.rst, "Simulation").

A plant turns the applied joint torques into motion. There are two kinds, and `simulate` runs
each with its own loop:

- `OdePlant`: forward dynamics qdd = f(q, qd, tau) (eq. (1): M qdd + C qd + G = tau +
  tau_friction) that the package's integrators step. All members are integrated together by the
  compiled integrator (`sim/loop.py`, `sim/engine.py`), the controllers evaluated at every stage.
  `PinocchioPlant` is eq. (1) by Pinocchio's ABA; its model may differ from the controller's
  (model mismatch, Remark 1: see `perturbation.py`).
- `SteppedPlant`: a plant that advances itself over a step with the held torque, and whose state
  is read, not set: a simulator with its own integrator, contacts and joint limits
  (`sim.mujoco_plant.MujocoPlant`), or a real robot behind its own interface. The loop is
  sample-and-hold (`sim/stepping.py`).

Friction, per joint, viscous b [N m s/rad] and Coulomb c [N m] (`viscous_friction`,
`coulomb_friction`, scalars or one value per joint, for every kind):

- ODE plants: ``tau_friction = -b qd - c tanh(qd / v_c)``, v_c = COULOMB_VELOCITY, a smooth
  Coulomb term so that the fixed-step integrators see a smooth right-hand side (the compiled
  integrator adds it to the applied torque);
- MuJoCo: joint `damping` b (the same viscous term, exactly) and `frictionloss` c (dry friction
  by MuJoCo's constraint solver: a force up to c opposing the motion). Both give
  -b qd - c sign(qd) while |qd| >> v_c; near rest both let a joint creep under torques below c,
  the smooth term as a damper of c / v_c (stiff on light links: it needs a small step), MuJoCo's
  constraint by its solver's softness. On sim_leader_1 swinging freely for 1 s (RK4, 1 ms) the
  two plants' joint angles agree to 2.6e-3 rad where the Coulomb term itself moves them by
  0.18 rad (tests/sim/test_mujoco_plant.py). Before a run, `check_friction_step` refuses a
  plant whose viscous term is a damper faster than its integrator can step (the run would
  diverge: the package's integrators, and MuJoCo's RK4, step damping explicitly; MuJoCo's Euler
  and implicit integrators do not), and warns where the smooth Coulomb term's slope at rest is
  (the joint chatters).

A new plant is one class deriving from `OdePlant` or `SteppedPlant` with `for_robot`, and one
entry in `sim.kinds.PLANT_KINDS` (kinds by name, and how a run builds and steps them).
"""

from __future__ import annotations

import math
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, cast

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import ConfigurationError, DiscreteTimeWarning
from ..kernel.binding import verify_live_aba
from ..validate import per_entry

if TYPE_CHECKING:
    from ..model.robot import Robot
    from .integrators import Integrator

COULOMB_VELOCITY = 1e-2  # [rad/s] v_c of the smooth Coulomb friction


def friction_coefficients(value: Any, dof: int, name: str, key: str) -> np.ndarray:
    """A friction coefficient per joint (>= 0) from a scalar or `dof` values.

    Raises:
        ConfigurationError: A negative, non-finite or wrongly sized value (robot= the plant's name).
    """
    try:
        return cast(np.ndarray, per_entry(value, key, dof, entries=f"the {dof} joints", non_negative=True))
    except ConfigurationError as exc:
        raise ConfigurationError(f"plant '{name}': {exc}", robot=name, key=exc.key, value=value, **exc.data) from None


class Plant(ABC):
    """A robot of `dof` joints that the controller's torques act on (module docstring).

    Attributes:
        name: For messages (the member's name).
        kind: The kind's name in `sim.kinds.PLANT_KINDS` (also the `Result.integrator` label of stepped plants).
        viscous: b [N m s/rad] per joint.
        coulomb: c [N m] per joint.
    """

    name: str
    kind: ClassVar[str]
    viscous: np.ndarray
    coulomb: np.ndarray

    @property
    @abstractmethod
    def dof(self) -> int:
        """Number of joints."""

    @classmethod
    @abstractmethod
    def for_robot(cls, robot: Robot, dt: float, **options: Any) -> Plant:
        """The plant of `robot` for a run with step dt [s] (what `simulate(plant=kind)` and the
        scenarios build). `options`: `viscous_friction`, `coulomb_friction` and the kind's own.

        Raises:
            ConfigurationError: An option this kind does not take, or a bad value.
        """

    def matches(self, model: pin.Model) -> bool:
        """Whether this plant is exactly the frictionless model `model`, so that the storage
        balance (15) of a controller using `model` holds along the motion (default: not known)."""
        return False

    def rigid_body_model(self) -> pin.Model | None:
        """The Pinocchio model whose eq. (1) with this plant's smooth friction (`OdePlant.friction`)
        is exactly this plant's motion, or None when not known (default): the true parameters an
        adaptive law's estimates are compared with (`sim/adaptive.py`)."""
        return None


class OdePlant(Plant):
    """Forward dynamics the package's integrators step (eq. (1) with friction).

    The compiled integrator shares these float64 buffers with the plant for its lifetime:

    Attributes:
        tau: (dof,) the torque the plant receives, applied torque + friction [N m] (written by
            the integrator before every `dynamics` call).
        ddq: (dof,) the acceleration [rad/s^2] (written by the `dynamics` call).
    """

    tau: np.ndarray
    ddq: np.ndarray

    @abstractmethod
    def dynamics(self, q: np.ndarray, qd: np.ndarray) -> tuple[Callable[..., Any], tuple[Any, ...]]:
        """A call ``f(*args)`` that writes qdd into `ddq` for the torque in `tau` at the state
        (q, qd). `q`, `qd` are views of the integrator's stage state: their contents change
        between calls, their addresses do not. It runs once per evaluation (every stage), so it
        is one cheap call, e.g. ``(pinocchio.aba, (model, data, q, qd, tau))``."""

    def friction(self, qd: ArrayLike) -> np.ndarray:
        """The smooth friction torque -b qd - c tanh(qd / v_c) [N m] at the velocity qd [rad/s]."""
        qd = np.asarray(qd, dtype=float)
        return -self.viscous * qd - self.coulomb * np.tanh(qd / COULOMB_VELOCITY)

    def damping_rates(self, q: ArrayLike) -> list[tuple[float, int]]:
        """At rest at q [rad], the fastest rate [1/s] of the plant's friction as a damper and the
        joint (index) whose friction that mode loads most: first the viscous term,
        lambda_max(M^-1 diag(b)), then with the smooth Coulomb term's slope at rest,
        lambda_max(M^-1 diag(b + c / v_c)). M^-1 comes from `forward_dynamics` (its columns at
        unit torques; friction is zero at rest), so any OdePlant has them. An explicit step of dt
        integrates a damper while rate dt stays below its method's `damping_limit`."""
        q = np.asarray(q, dtype=float)
        zero = np.zeros(self.dof)
        rest = self.forward_dynamics(q, zero, zero)
        inverse = np.column_stack([self.forward_dynamics(q, zero, unit) - rest for unit in np.eye(self.dof)])
        return [damper_rate(inverse, self.viscous), damper_rate(inverse, self.viscous + self.coulomb / COULOMB_VELOCITY)]

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> np.ndarray:
        """qdd [rad/s^2] under the applied torque tau [N m], friction included (a copy)."""
        q_in, qd_in = np.array(q, dtype=float), np.array(qd, dtype=float)
        call, args = self.dynamics(q_in, qd_in)
        self.tau[:] = np.asarray(tau, dtype=float) + self.friction(qd_in)
        call(*args)
        return np.array(self.ddq)


def damper_rate(inverse_mass: np.ndarray, damping: np.ndarray) -> tuple[float, int]:
    """The fastest rate [1/s] of the joint dampers `damping` [N m s/rad] on an arm of inverse
    mass matrix `inverse_mass` (symmetrized here), lambda_max(M^-1 diag(b)), and the joint (index)
    whose damper that mode loads most."""
    root = np.sqrt(damping)
    values, vectors = np.linalg.eigh(root[:, None] * (0.5 * (inverse_mass + inverse_mass.T)) * root[None, :])
    return float(values[-1]), int(np.argmax(np.abs(vectors[:, -1])))


class DampedPlant(Protocol):
    """What `check_friction_step` reads of a plant: its friction and its `damping_rates`."""

    viscous: np.ndarray
    coulomb: np.ndarray

    def damping_rates(self, q: ArrayLike) -> list[tuple[float, int]]:
        """(rate [1/s], joint) of the viscous term, then of the smooth Coulomb term's slope at rest."""


def check_friction_step(plant: DampedPlant, name: str, joints: list[str], q0: ArrayLike, dt: float, method: str,
                        limit: float, alternative: str = "", step: str = "dt") -> None:
    """Refuse, before a run, a plant whose viscous friction at q0 is a damper faster than
    the integrator `method` (`damping_limit` = `limit`) can step at dt [s]: that mode grows by a
    factor every step, and the run would diverge within milliseconds. Warn when only the smooth
    Coulomb term's slope at rest (c / v_c) is that fast: there the joint chatters about rest at
    about v_c instead (its dry friction is not integrated faithfully).

    Args:
        plant: The plant of the team member `name`, whose joints are `joints`.
        q0: [rad] Where the run starts.
        dt: [s] The step.
        method: The integrator's name.
        limit: Its `damping_limit`.
        alternative: A further remedy the refusal names (such as another integrator).
        step: The name of the step in the remedy (a MuJoCo plant's is its `timestep`).

    Raises:
        ConfigurationError: Named by robot and joint, with the rate and the step that would do.
    """
    if not (np.any(plant.viscous) or np.any(plant.coulomb)):
        return
    (viscous, joint), (smooth, coulomb_joint) = plant.damping_rates(q0)

    def finer(rate: float) -> str:  # a step that divides dt (so every duration and control period dt did)
        k = math.ceil(rate * dt / limit * (1 + 1e-12))
        return f"{step} = {dt / k:.6g} s ({dt:g} / {k}) or less"

    if viscous * dt > limit:
        b = float(plant.viscous[joint])
        raise ConfigurationError(
            f"robot '{name}': the plant's viscous friction is a damper of rate {viscous:.3g} 1/s at q0 (joint "
            f"'{joints[joint]}', b = {b:g} N m s/rad), and {method} at {step} = {dt:g} s integrates dampers below "
            f"{limit / dt:.3g} 1/s: the run would diverge. Give {finer(viscous)}, less viscous_friction on that "
            f"joint (its inertia at q0 is what makes the damper fast){alternative}", robot=name,
            joint=joints[joint], key="viscous_friction", value=b)
    if smooth * dt > limit:
        c = float(plant.coulomb[coulomb_joint])
        warnings.warn(DiscreteTimeWarning(
            f"robot '{name}': the plant's smooth Coulomb friction at rest (c / v_c, v_c = {COULOMB_VELOCITY:g} "
            f"rad/s) is a damper of rate {smooth:.3g} 1/s at q0 (joint '{joints[coulomb_joint]}', c = {c:g} N m), "
            f"beyond the {limit / dt:.3g} 1/s that {method} at {step} = {dt:g} s integrates: near rest that joint "
            f"chatters at about v_c and its dry friction is not simulated faithfully. Give {finer(smooth)}, less "
            "coulomb_friction on it, or a MuJoCo plant (plant = \"mujoco\" with a control_period: its frictionloss "
            "is a constraint of the solver, not a smooth term)", robot=name, joint=joints[coulomb_joint], value=c),
            stacklevel=3)


def check_plant_step(plant: Plant, name: str, joints: list[str], q0: ArrayLike, dt: float,
                     integrator: str | Integrator) -> None:
    """Before a run from q0 [rad] of the team member `name` (joints `joints`): an ODE plant's
    friction against the package's `integrator` at the step dt [s] (`check_friction_step`), a
    stepped plant against its own step (`SteppedPlant.check_step`). The simulation engine, the
    stepping loop and the `check` command call this one rule.

    Raises:
        ConfigurationError: Named by robot and joint.
    """
    if isinstance(plant, OdePlant):
        from .integrators import make_integrator

        method = make_integrator(integrator)
        check_friction_step(plant, name, joints, q0, dt, method.name, method.damping_limit)
    elif isinstance(plant, SteppedPlant):
        plant.check_step(name, joints, q0)


class SteppedPlant(Plant):
    """A plant that advances itself with the held torque, and whose state is read, not set.

    `simulate` (`sim/stepping.py`) calls, with k = 0, 1, ...: `reset(q0, qd0)` once; then per step
    `read()`, at control instants `set_torque(tau)`, and `advance(dt)`; and `finish()` at the end,
    also when the run fails. A simulator implements them on its own state; a real robot's backend
    checks in `reset` that the arm is at q0 (it cannot be moved there), returns the measured state
    in `read`, sends the torque (minus the gravity the robot adds itself) and waits for its next
    cycle in `advance`, and ends the motion with zero added torque in `finish`.

    Attributes:
        INTEGRATORS: The integrators by name that `for_robot(..., integrator=...)` takes (its own;
            a run's `integrator` picks one, `sim.kinds.integrator_options`); none for a plant without a
            choice (a real robot).
        integrator: The one this plant steps with ("" without a choice).
    """

    INTEGRATORS: ClassVar[tuple[str, ...]] = ()
    integrator: str = ""

    @abstractmethod
    def reset(self, q: ArrayLike, qd: ArrayLike | None = None) -> None:
        """Begin at (q [rad], qd [rad/s], default 0) with zero torque.

        Raises:
            StateError: A wrong size, non-finite entries, or (a real robot) an arm not at q.
        """

    @abstractmethod
    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The state (q [rad], qd [rad/s]) now, in the controller's joint order (copies)."""

    @abstractmethod
    def set_torque(self, tau: ArrayLike) -> None:
        """Apply the joint torques tau [N m], held until the next call.

        Raises:
            StateError: A wrong size or non-finite entries.
        """

    @abstractmethod
    def advance(self, dt: float) -> None:
        """Advance dt [s] with the held torque (a real robot: until its cycle dt later).

        Raises:
            ConfigurationError: dt is not a whole number of the plant's own steps.
            DivergenceError: The plant's state became non-finite or absurd (named).
        """

    def check_step(self, name: str, joints: list[str], q0: ArrayLike) -> None:
        """Before a run from q0 [rad] as the team member `name` (joints `joints`): refuse a step
        the plant cannot take (`check_friction_step`); nothing to check by default.

        Raises:
            ConfigurationError: Named by robot and joint.
        """

    def finish(self) -> None:
        """The run ended (or failed): release the plant (a real robot stops its motion)."""


class PinocchioPlant(OdePlant):
    """Eq. (1) by Pinocchio's ABA on its own model and data.

    Args:
        model: The plant's Pinocchio model (copied).
        name: For messages.
        viscous_friction: b [N m s/rad], scalar or per joint.
        coulomb_friction: c [N m], scalar or per joint.

    Attributes:
        tau: The input torque buffer the compiled integrator writes (applied torque + friction).
        ddq: Pinocchio's ABA output buffer (live).
    """

    kind = "pinocchio"

    def __init__(self, model: pin.Model, *, name: str = "plant", viscous_friction: ArrayLike = 0.0,
                 coulomb_friction: ArrayLike = 0.0) -> None:
        self.model = pin.Model(model)
        self.data = self.model.createData()
        self.name = name
        self.viscous = friction_coefficients(viscous_friction, self.dof, name, "viscous_friction")
        self.coulomb = friction_coefficients(coulomb_friction, self.dof, name, "coulomb_friction")
        self.ddq = verify_live_aba(self.model, self.data)
        self.tau = np.zeros(self.dof)

    @property
    def dof(self) -> int:
        """Number of joints (nv)."""
        return int(self.model.nv)

    @classmethod
    def from_robot(cls, robot: Robot, **kwargs: Any) -> PinocchioPlant:
        """A plant equal to the robot's model (base placement included)."""
        kwargs.setdefault("name", robot.name)
        return cls(robot.model, **kwargs)

    @classmethod
    def for_robot(cls, robot: Robot, dt: float, *, model: pin.Model | None = None, **friction: Any) -> PinocchioPlant:
        """The robot's plant (any dt): its own model, or `model` (e.g. `perturbed_model(robot.model, ...)`),
        with `viscous_friction` / `coulomb_friction`."""
        return cls(robot.model if model is None else model, name=robot.name, **friction)

    def matches(self, model: pin.Model) -> bool:
        if np.any(self.viscous) or np.any(self.coulomb) or self.model.njoints != model.njoints:
            return False
        for j in range(1, model.njoints):
            a, b = self.model.inertias[j], model.inertias[j]
            if not (a.mass == b.mass and np.array_equal(a.lever, b.lever) and np.array_equal(a.inertia, b.inertia)
                    and self.model.jointPlacements[j].isApprox(model.jointPlacements[j], 0.0)):
                return False
        return bool(np.array_equal(self.model.gravity.linear, model.gravity.linear))

    def rigid_body_model(self) -> pin.Model:
        return self.model

    def dynamics(self, q: np.ndarray, qd: np.ndarray) -> tuple[Callable[..., Any], tuple[Any, ...]]:
        return pin.aba, (self.model, self.data, q, qd, self.tau)
