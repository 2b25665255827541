"""The joint-space inertia matrix M(q) as a full symmetric matrix.

Pinocchio's `crba` fills the upper triangle of data.M only; every user of the whole matrix takes it
from here.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def mass_matrix(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """M(q) [kg m^2, kg m, kg] (nv x nv, symmetric, a new array) by `crba` on `data`."""
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T
