"""Plant models that differ from the controller's (Remark 1): scaled masses, inertias and link
lengths, and joint offsets, applied to a copy of a Pinocchio model.

Per moving link j (the body of joint j, in the order of q):

- mass_scale s_m: the link's mass and rotational inertia scale by s_m (uniform density);
- inertia_scale s_I: the rotational inertia about the centre of mass scales by s_I in addition;
- length_scale s_l: the link's geometry scales by s_l: the placements of the joints and frames
  attached to it and its centre of mass, and its rotational inertia by s_l^2 (a rod's m l^2/12);
- joint_offset d_j [rad or m]: the joint's zero is displaced by d_j along its axis (a calibration
  error: the plant's joint sits at q_j + d_j when the controller reads q_j).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ..errors import ConfigurationError


def _per_link(value: Any, count: int, name: str, default: float) -> np.ndarray:
    if value is None:
        return np.full(count, default)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(count, float(arr))
    if arr.shape != (count,) or not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} needs one finite value per moving link ({count}) or a scalar, got {value!r}",
                                 key=name, value=value)
    return arr


def perturbed_model(
    model: pin.Model,
    *,
    mass_scale: ArrayLike | None = None,
    inertia_scale: ArrayLike | None = None,
    length_scale: ArrayLike | None = None,
    joint_offset: ArrayLike | None = None,
) -> pin.Model:
    """A copy of `model` with the perturbations of the module docstring.

    Raises:
        ConfigurationError: A value of the wrong size, or a non-positive scale.
    """
    result = pin.Model(model)
    n = model.njoints - 1
    masses = _per_link(mass_scale, n, "mass_scale", 1.0)
    inertias = _per_link(inertia_scale, n, "inertia_scale", 1.0)
    lengths = _per_link(length_scale, n, "length_scale", 1.0)
    offsets = _per_link(joint_offset, n, "joint_offset", 0.0)
    for label, values in (("mass_scale", masses), ("inertia_scale", inertias), ("length_scale", lengths)):
        if np.any(values <= 0):
            raise ConfigurationError(f"{label} = {values.tolist()} must be > 0 for every link", key=label,
                                     value=values.tolist())
    data = model.createData()
    zero = pin.neutral(model)
    pin.forwardKinematics(model, data, zero)
    at_zero = [pin.SE3(data.oMi[j]) for j in range(model.njoints)]
    for j in range(1, model.njoints):
        k = j - 1
        inertia = model.inertias[j]
        lever = np.array(inertia.lever) * lengths[k]
        rotational = np.array(inertia.inertia) * masses[k] * inertias[k] * lengths[k] ** 2
        result.inertias[j] = pin.Inertia(inertia.mass * masses[k], lever, rotational)
        if offsets[k] != 0.0:
            # the joint's own motion M_j(d) = oMi_j(0)^-1 oMi_j(d), the other joints at zero
            q = zero.copy()
            q[model.joints[j].idx_q] = offsets[k]
            pin.forwardKinematics(model, data, q)
            motion = at_zero[j].inverse() * data.oMi[j]
            result.jointPlacements[j] = result.jointPlacements[j] * motion
    for j in range(1, model.njoints):
        parent = model.parents[j]
        if parent > 0 and lengths[parent - 1] != 1.0:
            placement = result.jointPlacements[j]
            result.jointPlacements[j] = pin.SE3(placement.rotation, np.array(placement.translation) * lengths[parent - 1])
    for i, frame in enumerate(model.frames):
        parent = frame.parentJoint
        if parent > 0 and lengths[parent - 1] != 1.0:
            updated = result.frames[i]
            updated.placement = pin.SE3(frame.placement.rotation, np.array(frame.placement.translation) * lengths[parent - 1])
            result.frames[i] = updated
    return result
