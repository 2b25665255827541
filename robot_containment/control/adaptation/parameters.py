"""The parameter set of the adaptive law: what is estimated, in which bounds, and the projection.

theta = [pi_b for every adapted body] + [b_i viscous] + [c_i Coulomb] + [a_i rotor inertia]
(joint terms only when asked). Every body's parameters pi_b (ten, `model.regressor`) stay in

    Theta_b = { pi : J(pi) >= 0,  tr(Q_b J(pi)) >= 0,  m_lo <= m <= m_hi },

J the pseudo-inertia with lengths scaled by the body's size l_b, Q_b the bounding sphere (centre
c_b, radius r_b): tr(Q J) = integral of rho(x) (r^2 - |x - c|^2) dx >= 0 holds for every mass
distribution inside the sphere. J >= 0 is physical consistency itself (a density exists), and with
the sphere and the mass bounds the set is compact, so |Y theta_hat| stays bounded: the bound (10)
of the adaptive law takes its largest value over Theta (`largest_gravity`). Joint terms lie in
[0, upper]. theta = nominal (the URDF) is in Theta whenever the URDF is consistent.

The projection of an update x onto Theta is done in the metric of the adaptation gain P (the
Lyapunov function carries 1/2 theta_tilde^T P^-1 theta_tilde), by cutting planes: halfspaces that
contain all of Theta (v^T J(pi) v >= 0 for every eigenvector v of a negative or nearly null
eigenvalue of J, and for the sums and differences of their pairs;
tr(Q J) >= 0; a mass bound; a joint bound), accumulated while the point violates them, x projected
onto their intersection. The P^-1-metric projection onto a convex set that contains the true
theta never increases |theta_hat - theta|_{P^-1}, so the projection keeps the storage argument (it
only removes storage). Should the rounds not end inside Theta (a large violation in a skewed
metric), the last round's point is pulled back to the boundary along the segment to a point
strictly inside near the previous estimate (which itself may lie on the boundary, as a thin rod's
URDF inertia does): the result is in Theta, moves continuously with the update, costs a few dozen
membership tests (a control period's budget), and is no farther from any point of Theta, in any
norm, than the farther of that anchor and the cutting planes' point (`ParameterSet.project`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ...kernel.estimates import ParameterBounds
from ...model.regressor import BODY_PARAMETERS, pseudo_inertia_map

FEASIBILITY = 1e-10  # relative tolerance of the set's constraints
PROJECTION_ROUNDS = 30  # cutting-plane rounds at the most before the fallback (each ends about 4x nearer Theta)
ACTIVE = 1e-9  # a cut whose multiplier is below this fraction of the largest is dropped
PULL_ANCHOR = 0.01  # the fallback pulls towards the previous estimate moved this fraction towards `interior`
PULL_STEPS = 40  # bisection steps of the fallback (the segment to the previous estimate, to 1e-12 of its length)
MIN_MASS_FRACTION = 1e-3  # of the nominal mass: the smallest lower mass bound (a body never loses its mass)
NEAR_NULL = 1e-6  # of J's largest eigenvalue: an eigenvalue below it is nearly null (its direction is cut)
MIN_SIZE = 0.02  # [m] the smallest body size l_b and sphere radius


@dataclass(frozen=True)
class BodyBounds:
    """Theta_b of one body (module docstring).

    Attributes:
        joint: The Pinocchio joint index of the body.
        length: l_b [m], the length unit of its pseudo-inertia.
        centre: c_b [m] (joint frame), the bounding sphere's centre.
        radius: r_b [m].
        mass: (m_lo, m_hi) [kg].
    """

    joint: int
    length: float
    centre: np.ndarray
    radius: float
    mass: tuple[float, float]

    @property
    def sphere(self) -> np.ndarray:
        """Q (4 x 4) with tr(Q J) >= 0 for the scaled pseudo-inertia J."""
        c, r = self.centre / self.length, self.radius / self.length
        return np.block([[-np.eye(3), c[:, None]], [c[None, :], np.array([[r * r - c @ c]])]])

    def interior(self, nominal_mass: float) -> np.ndarray:
        """A parameter vector strictly inside Theta_b: a uniform ball of radius r/2 at the centre, of
        the mass nearest `nominal_mass` [kg] within the bounds shrunk by a tenth of their span."""
        low, high = self.mass
        margin = 0.1 * (high - low)
        m = float(np.clip(nominal_mass, low + margin, high - margin))  # strictly within the mass bounds
        inertia = np.eye(3) * 0.4 * m * (0.5 * self.radius) ** 2
        return pin.Inertia(m, np.asarray(self.centre, dtype=float), inertia).toDynamicParameters()


def body_bounds(model: pin.Model, joint: int, mass_range: tuple[float, float], payload: float,
                radius_factor: float) -> BodyBounds:
    """Theta_b for the body of `joint`: the mass within `mass_range` times the nominal (plus
    `payload` [kg] on top), inside a sphere about the nominal centre of mass that holds the body's
    joint origins, frames and nominal extent, enlarged by `radius_factor`."""
    inertia = model.inertias[joint]
    mass, com = float(inertia.mass), np.array(inertia.lever)
    points = [np.zeros(3), com]
    points += [np.array(model.jointPlacements[k].translation) for k in range(1, model.njoints) if model.parents[k] == joint]
    points += [np.array(f.placement.translation) for f in model.frames if f.parentJoint == joint]
    reach = max(float(np.linalg.norm(p - com)) for p in points)
    rms = float(np.sqrt(max(0.5 * np.trace(np.array(inertia.inertia)), 0.0) / mass)) if mass > 0 else 0.0
    size = max(reach, rms, MIN_SIZE)
    low = max(mass_range[0], MIN_MASS_FRACTION) * mass
    high = mass_range[1] * mass + payload
    return BodyBounds(joint=joint, length=size, centre=com, radius=radius_factor * size, mass=(low, high))


class ParameterSet:
    """Theta (module docstring) over a layout of body and joint parameters.

    Args:
        bodies: The bounds of every adapted body, in theta's order.
        joint_upper: Upper bounds of the joint terms (viscous, Coulomb, rotor inertia: as laid out
            in theta after the bodies); their lower bounds are 0.
    """

    def __init__(self, bodies: list[BodyBounds], joint_upper: np.ndarray) -> None:
        self.bodies = bodies
        self.joint_upper = np.asarray(joint_upper, dtype=float)
        self.body_size = BODY_PARAMETERS * len(bodies)
        self.size = self.body_size + self.joint_upper.size
        count = len(bodies)
        self._maps = np.array([pseudo_inertia_map(b.length) for b in bodies]).reshape(count, 16, BODY_PARAMETERS)
        self._sphere_rows = np.array([Lb.T @ b.sphere.ravel() for Lb, b in zip(self._maps, bodies)]).reshape(
            count, BODY_PARAMETERS)
        self._mass = np.array([b.mass for b in bodies], dtype=float).reshape(count, 2)
        self._bounds = ParameterBounds(self._maps, self._sphere_rows, self._mass, self.joint_upper, FEASIBILITY)
        self.restart()

    def restart(self) -> None:
        """Forget the cuts kept from the previous projection (`project`)."""
        self._bounds.forget()

    def contains(self, theta: np.ndarray) -> bool:
        """Whether theta is in Theta (to the relative tolerance FEASIBILITY)."""
        return not self._bounds.violated(np.ascontiguousarray(theta, dtype=float))

    def project(self, theta: np.ndarray, gain: np.ndarray, inside: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
        """The P^-1-metric projection of theta onto Theta (module docstring), P = `gain`.

        By cutting planes (cheap, and enough for an update's small violation; the kernel's
        `ParameterBounds.project`): each round adds the supporting halfspaces the current point
        violates and projects theta (not the current point) onto the intersection of the cuts
        that are active so far (a polyhedron that contains Theta, so every round's point is no
        farther from any point of Theta than theta is; cuts whose multiplier is below ACTIVE of
        the largest are dropped, which bounds each round's work). The rounds start from the cuts
        that were active at the previous projection: every cut contains all of Theta whichever
        point it was formed at, and where the estimates rest on the boundary the next update
        leaves it across the same face, so the first round usually ends inside. When
        PROJECTION_ROUNDS have not ended inside Theta, or the cuts outnumber the dimensions (at
        most that many are independent at the projection; more come from a jump far outside Theta,
        and would make each round's least squares ever larger), or a round's least squares does
        not converge, the kept cuts are forgotten and the last point is pulled
        until it is in Theta towards a point strictly inside: `inside` (a point of Theta, such as
        the previous estimate, which may lie on the boundary) moved PULL_ANCHOR of the way to
        `interior`, or `interior(theta)` itself.

        Returns:
            (the projected theta, whether the pull was needed).
        """
        y = np.array(theta, dtype=float)
        x, ended_inside = self._bounds.project(y, gain, NEAR_NULL, ACTIVE, PROJECTION_ROUNDS)
        if ended_inside or not self._bounds.violated(x):
            return x, False
        centre = self.interior(y)
        anchor = centre if inside is None else (1 - PULL_ANCHOR) * np.asarray(inside, dtype=float) + PULL_ANCHOR * centre
        return self._pull(x, anchor), True

    def _pull(self, x: np.ndarray, inside: np.ndarray) -> np.ndarray:
        """The point of the segment from `inside` (strictly inside Theta) to x nearest x that is in
        Theta, by bisection (Theta is convex, so the segment crosses its boundary once, at a point
        that moves continuously with x)."""
        low, high = 0.0, 1.0
        for _ in range(PULL_STEPS):
            middle = 0.5 * (low + high)
            if self._bounds.violated(inside + middle * (x - inside)):
                high = middle
            else:
                low = middle
        return inside + low * (x - inside)

    def interior(self, nominal: np.ndarray) -> np.ndarray:
        """A point strictly inside Theta (the bodies' `interior` balls, the joint terms at half their bound)."""
        parts = [b.interior(nominal[BODY_PARAMETERS * k]) for k, b in enumerate(self.bodies)]
        return np.concatenate([*parts, 0.5 * self.joint_upper])
