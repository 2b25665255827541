"""`Adaptation`: what the adaptive law estimates and how fast (the user's choice, checked once).

    controller = Controller(robot, adaptation=Adaptation())                 # the defaults
    controller = Controller(robot, adaptation=Adaptation(friction="viscous+coulomb", rotor_inertia=True))

The defaults are sized for the arm and the control period like `Gains.for_robot` (see
`control/adaptation/law.py`): `Adaptation()` alone works on any arm.
"""

from __future__ import annotations

from dataclasses import dataclass

from ... import validate

FRICTION = ("none", "viscous", "coulomb", "viscous+coulomb")
TERMS = ("full", "gravity")


@dataclass(frozen=True)
class Adaptation:
    """The adaptive law's options (module docstring of `control/adaptation/law.py` for the maths).

    Attributes:
        gamma: Scale of the default adaptation gain Gamma (> 0; 1: the default sizing).
        bandwidth: kappa: the tracking term's adaptation bandwidth, in units of the velocity
            loop's rate min_i sigma_i / M_ii(q_ref), capped by the sampled-loop limit.
        friction: Joint friction terms estimated: "none", "viscous" (b qd), "coulomb"
            (c tanh(qd / v_c)) or "viscous+coulomb"; the law feeds them forward at zeta (b zeta +
            c tanh(zeta / v_c)), and the plant's rest, b (qd - zeta) + ..., only dissipates.
        rotor_inertia: Estimate a rotor inertia per joint (added to M's diagonal, like
            Pinocchio's `armature`).
        terms: "full" (every inertial parameter, Y of M zetadot + C zeta + G) or "gravity" (masses
            and first moments through the gravity regressor alone: cheaper, for slow tasks).
        mass_range: (low, high) factors of each body's URDF mass bounding its estimate.
        payload: [kg] Extra mass allowed on the bodies that carry the task frames (a payload the
            URDF lacks); None: half the arm's moving mass.
        radius_factor: The bounding sphere of each body is this many times its size.
        identification: Add the energy-balance identification term (composite adaptation with a
            recursive least-squares gain): parameters converge where the tracking term alone
            crawls. False: the gradient law theta_hat_dot = -Gamma Y^T phi alone.
        energy_noise: [J] The expected error of the measured energy balance over a period (sets
            the least-squares weight 1/energy_noise^2); None: `law.default_energy_noise`, 1e-4 of
            the arm's m g (reach), for a real arm's errors. Where the balance is exact (the
            package's simulator) 0.03 of that tracks far better; on the simulated FR3 it diverged.
        forgetting: [1/s] Rate at which the least-squares gain returns to Gamma (0: never), so that
            estimates keep following a changing payload.
        coulomb_velocity: [rad/s] v_c of the smooth Coulomb term c tanh(qd / v_c) (the package's
            plants use the same, `sim.plant.COULOMB_VELOCITY`).
        viscous_max: [N m s/rad] Upper bound of every viscous coefficient; None: 0.1 B_i s/rad.
        coulomb_max: [N m] Upper bound of every Coulomb coefficient; None: 0.1 B_i.
        rotor_inertia_max: [kg m^2] Upper bound of every rotor inertia; None: 10 M_ii(q_ref).
    """

    gamma: float = 1.0
    bandwidth: float = 8.0
    friction: str = "viscous"
    rotor_inertia: bool = False
    terms: str = "full"
    mass_range: tuple[float, float] = (0.5, 2.0)
    payload: float | None = None
    radius_factor: float = 2.0
    identification: bool = True
    energy_noise: float | None = None
    forgetting: float = 0.0
    coulomb_velocity: float = 0.01
    viscous_max: float | None = None
    coulomb_max: float | None = None
    rotor_inertia_max: float | None = None

    def __post_init__(self) -> None:
        validate.positive(self.gamma, "gamma")
        validate.positive(self.bandwidth, "bandwidth")
        validate.choice(self.friction, "friction", FRICTION)
        validate.choice(self.terms, "terms", TERMS)
        for name in ("rotor_inertia", "identification"):
            if not isinstance(getattr(self, name), bool):
                raise validate.invalid(f"{name}", f"expected true or false, got {validate.show(getattr(self, name))}",
                                       getattr(self, name))
        low, high = validate.vector(self.mass_range, "mass_range", 2, positive=True)
        if not low <= 1.0 <= high:
            raise validate.invalid("mass_range", f"({low:g}, {high:g}) must bracket 1 (the URDF's mass): "
                                                             "low <= 1 <= high", self.mass_range)
        object.__setattr__(self, "mass_range", (float(low), float(high)))
        if self.payload is not None:
            validate.non_negative(self.payload, "payload")
        factor = validate.positive(self.radius_factor, "radius_factor")
        if factor < 1.0:
            raise validate.invalid("radius_factor", f"{factor:g} must be >= 1 (the sphere holds the body)",
                                   self.radius_factor)
        validate.non_negative(self.forgetting, "forgetting")
        validate.positive(self.coulomb_velocity, "coulomb_velocity")
        for name in ("energy_noise", "viscous_max", "coulomb_max", "rotor_inertia_max"):
            if getattr(self, name) is not None:
                validate.positive(getattr(self, name), f"{name}")
        if self.terms == "gravity" and (self.friction != "none" or self.rotor_inertia):
            raise validate.invalid("terms", "'gravity' estimates masses and first moments only; set friction = "
                                                        "'none' and rotor_inertia = false, or use terms = 'full'", self.terms)

    @property
    def viscous(self) -> bool:
        """Whether viscous coefficients are estimated."""
        return self.friction in ("viscous", "viscous+coulomb")

    @property
    def coulomb(self) -> bool:
        """Whether Coulomb coefficients are estimated."""
        return self.friction in ("coulomb", "viscous+coulomb")
