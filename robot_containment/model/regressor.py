"""The dynamics as linear functions of the inertial parameters (Pinocchio's regressors).

Every term of the rigid-body dynamics is linear in the robot's inertial parameters, ten per
body in Pinocchio's order (`pinocchio.Inertia.toDynamicParameters`, about the joint frame)::

    pi_j = [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]

so that, with theta = [pi_1, ..., pi_K] (K = number of moving bodies, joints of the reduced
model: a locked joint's bodies are merged into its parent's),

    M(q) a + C(q, v) w + G(q) = Y(q, v, w, a) theta        (the Slotine-Li regressor)
    T(q, v) + U(q)            = E(q, v) theta              (kinetic plus potential energy).

Pinocchio's joint-torque regressor R(q, v, a) gives M a + C(q, v) v + G. The Christoffel C is
symmetric in its two velocity arguments, so C(q, v) w is the polarisation of h(u) = C(q, u) u:
with u = v + w/4 and u' = v - w/4, h(u) - h(u') = C(q, v) w. Two regressor calls give Y exactly::

    Y(q, v, w, a) = 2 R(q, (v + w/4) / sqrt(2), a) - R(q, v - w/4, a)

(the first call gives M a + 1/2 h(v + w/4) + G, doubled; the second subtracts M a + h(v - w/4) + G).
The joint-level parameters the package adds (viscous and Coulomb friction, rotor inertia per
joint) have their own columns: diag(v), diag(tanh(v / v_c)), diag(a).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

BODY_PARAMETERS = 10
PARAMETER_NAMES = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
_HALF_SQRT2 = 1.0 / math.sqrt(2.0)


def dynamic_parameters(model: pin.Model) -> np.ndarray:
    """theta: the ten parameters of every moving body (joints 1..njoints-1), concatenated."""
    return np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])


def set_dynamic_parameters(model: pin.Model, theta: np.ndarray) -> None:
    """Write theta (ten per body, `dynamic_parameters`' order) into `model.inertias` (each mass > 0)."""
    for j in range(1, model.njoints):
        model.inertias[j] = pin.Inertia.FromDynamicParameters(np.asarray(theta[BODY_PARAMETERS * (j - 1):
                                                                                 BODY_PARAMETERS * j], dtype=float))


def pseudo_inertia(pi: np.ndarray, length: float = 1.0) -> np.ndarray:
    """The body's pseudo-inertia J = [[Sigma, h], [h^T, m]] (4 x 4), with the length scaled by
    `length` [m] (Sigma / length^2, h / length, m: every entry in kg). Sigma = 1/2 tr(I) 1 - I is
    the second moment of the mass about the joint frame's origin. The body is physically
    consistent (a density exists with these moments) if and only if J is positive semidefinite
    (Wensing, Kim, Slotine 2017)."""
    m, h = pi[0], np.asarray(pi[1:4])
    inertia = np.array([[pi[4], pi[5], pi[7]], [pi[5], pi[6], pi[8]], [pi[7], pi[8], pi[9]]])
    sigma = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    J = np.empty((4, 4))
    J[:3, :3] = sigma / length**2
    J[:3, 3] = J[3, :3] = h / length
    J[3, 3] = m
    return J


def unpseudo_inertia(J: np.ndarray, length: float = 1.0) -> np.ndarray:
    """pi of a pseudo-inertia (the inverse of `pseudo_inertia`)."""
    sigma, h, m = J[:3, :3] * length**2, J[:3, 3] * length, J[3, 3]
    inertia = np.trace(sigma) * np.eye(3) - sigma
    return np.array([m, *h, inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2], inertia[1, 2], inertia[2, 2]])


def pseudo_inertia_map(length: float = 1.0) -> np.ndarray:
    """L (16 x 10): vec(J) = L pi for `pseudo_inertia(pi, length)` (row-major vec)."""
    L = np.zeros((16, BODY_PARAMETERS))
    for k in range(BODY_PARAMETERS):
        unit = np.zeros(BODY_PARAMETERS)
        unit[k] = 1.0
        L[:, k] = pseudo_inertia(unit, length).ravel()
    return L


class Regressor:
    """Y (torque) and E (energy) of the module docstring for one model, on data of its own.

    Args:
        model: The Pinocchio model (its kinematics; the parameters it holds do not matter).

    Attributes:
        width: Columns of Y: ten per moving body.
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.data = model.createData()
        self.width = BODY_PARAMETERS * (model.njoints - 1)
        self._zero = np.zeros(model.nv)

    def torque(self, q: np.ndarray, v: np.ndarray, w: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Y(q, v, w, a) (n x width): Y theta = M(q) a + C(q, v) w + G(q) [N m]."""
        model, data = self.model, self.data
        first = 2.0 * pin.computeJointTorqueRegressor(model, data, q, _HALF_SQRT2 * (v + 0.25 * w), a)
        first -= pin.computeJointTorqueRegressor(model, data, q, v - 0.25 * w, a)
        return first

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Y_G(q) (n x width): Y_G theta = G(q) [N m]."""
        return np.array(pin.computeJointTorqueRegressor(self.model, self.data, q, self._zero, self._zero))

    def energy(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """E(q, v) (width,): E theta = T(q, v) + U(q) [J], U = -m g . c with Pinocchio's gravity."""
        model, data = self.model, self.data
        kinetic = pin.computeKineticEnergyRegressor(model, data, q, v)
        return np.asarray(kinetic + pin.computePotentialEnergyRegressor(model, data, q), dtype=float)
