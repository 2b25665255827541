"""The binding of the adaptive law's estimates (`control/adaptation/`) to the compiled kernel:
the parameter set's membership test, its cuts and the projection onto it (`estimates.c`,
`projection.c`), and the least-squares step of the energy balance. Like `binding.py`, for the
other half of the kernel, it is the only Python that hands these arrays to the C code; every
array goes as contiguous float64 (the kernel checks the lengths).
"""

from __future__ import annotations

import numpy as np

from . import _kernel
from .binding import CUT_WIDTH, CUTS_PER_BODY


class ParameterBounds:
    """A parameter set's arrays (`control/adaptation/parameters.py`), which the kernel tests and
    projects theta against (`estimates.c`, `projection.c`), and the cuts kept from its last
    projection.

    Args:
        maps: (K, 16, 10) vec(J_b) = L_b pi_b per body.
        spheres: (K, 10) the rows with tr(Q_b J_b) = spheres_b . pi_b.
        masses: (K, 2) the mass bounds (low, high) [kg].
        upper: The joint terms' upper bounds (their lower bounds are 0).
        tolerance: The constraints' relative tolerance.
    """

    def __init__(self, maps: np.ndarray, spheres: np.ndarray, masses: np.ndarray, upper: np.ndarray,
                 tolerance: float) -> None:
        self._maps, self._spheres, self._masses, self._upper = (np.ascontiguousarray(a, dtype=float)
                                                                 for a in (maps, spheres, masses, upper))
        self._tolerance = float(tolerance)
        bodies, joints = len(masses), len(upper)
        self.size = 10 * bodies + joints
        self._found = np.zeros(5 * bodies + 2 * joints)  # what `violated` finds (estimates.c)
        self._cuts = np.zeros((CUTS_PER_BODY * bodies + joints, CUT_WIDTH))
        self._kept = np.zeros((self.size + CUTS_PER_BODY * bodies + joints, CUT_WIDTH))  # `project`'s cuts
        self._count = 0

    def violated(self, theta: np.ndarray) -> int:
        """How many constraints theta (a contiguous float64 vector) violates: 0 when it is in the set."""
        return _kernel.parameter_check(len(self._masses), len(self._upper), self._tolerance, theta, self._maps,
                                       self._spheres, self._masses, self._upper, self._found)

    def cuts(self, theta: np.ndarray, near_null: float) -> np.ndarray:
        """The halfspaces c . theta >= d of the constraints theta (a contiguous float64 vector)
        violates, one row each (none: theta is in the set): the index of c's first entry in theta,
        its width (10 for a body, 1 for a joint term), d, and c (zero-padded to 10). A body whose
        pseudo-inertia J_b is not positive semidefinite is cut at v^T J_b v >= 0 for every
        eigenvector v of an eigenvalue below near_null times its largest, and for the sums and
        differences of their pairs (over sqrt 2). A view, overwritten by the next call."""
        count = _kernel.parameter_cuts(len(self._masses), len(self._upper), self._tolerance, float(near_null), theta,
                                       self._maps, self._spheres, self._masses, self._upper, self._cuts)
        return self._cuts[:count]

    def project(self, y: np.ndarray, gain: np.ndarray, near_null: float, active: float,
                rounds: int) -> tuple[np.ndarray, bool]:
        """The gain-metric projection of y onto the set by cutting planes (`ParameterSet.project`):
        from the cuts kept by the last projection that ended in the set when y violates one, then
        at most `rounds` rounds, each adding the cuts (`cuts`, near_null) the current point
        violates and projecting y onto all the cuts so far (`cut_projection`), dropping those whose
        multiplier is at most `active` times the largest. The rounds stop when the point is in the
        set (its cuts are kept for the next call), or unsuccessfully when they run out, the cuts
        outnumber the dimensions or an active set does not converge (the kept cuts are forgotten).

        Returns:
            (the last point, whether it is in the set).
        """
        x = np.zeros(self.size)
        found = _kernel.parameter_projection(
            len(self._masses), len(self._upper), self._tolerance, float(near_null), float(active), int(rounds),
            np.ascontiguousarray(y, dtype=float), self._maps, self._spheres, self._masses, self._upper, x,
            np.ascontiguousarray(gain, dtype=float), self._kept, self._count)
        self._count = max(found, 0)
        return x, found >= 0

    def forget(self) -> None:
        """Forget the kept cuts (`project`)."""
        self._count = 0


def cut_projection(gain: np.ndarray, cuts: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The projection x of y onto the cuts c_a . y[s_a : s_a + w_a] >= d_a (rows of CUT_WIDTH as
    `ParameterBounds.cuts` writes them, width at most ten) in the metric gain^-1 (gain (p, p)
    positive definite), and its multipliers lam >= 0: x = y + gain C^T lam, lam the argmin over
    lam >= 0 of 1/2 lam^T G lam - h^T lam, G = C gain C^T (with a ridge of 1e-14 k G_aa on each
    diagonal entry, k cuts), h = d - C y, by Lawson and Hanson's active set on each connected
    component of G scaled to a unit diagonal (`projection.c`).

    Raises:
        RuntimeError: The active set did not converge, or a passive block of G is not positive definite.
    """
    x, lam = np.zeros(len(y)), np.zeros(len(cuts))
    if not _kernel.cut_projection(np.ascontiguousarray(gain, dtype=float), np.ascontiguousarray(cuts, dtype=float),
                                  np.ascontiguousarray(y, dtype=float), x, lam):
        raise RuntimeError("cut_projection: the active set did not converge")
    return x, lam


def least_squares_step(gain: np.ndarray, theta: np.ndarray, row: np.ndarray, target: float, noise: float) -> None:
    """The recursive least-squares step of row . theta = target with error variance `noise`, in
    place: k = P row / (noise + row^T P row), theta -= k (row . theta - target), P -= k (P row)^T
    (gain P (p, p) and theta contiguous float64)."""
    _kernel.least_squares_step(gain, theta, np.ascontiguousarray(row, dtype=float), float(target), float(noise))
