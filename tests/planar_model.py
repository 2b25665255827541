"""An independent analytic model of a planar chain of uniform rods (test oracle only).

q_i is relative to the previous link; theta_i = q_1 + ... + q_i; u(t) = (cos t, sin t).
Centre of mass of link i: c_i = sum_{k<i} l_k u(theta_k) + l_i/2 u(theta_i); tip: sum_k l_k u(theta_k).
M = sum_i m_i Jc_i^T Jc_i + (m_i l_i^2 / 12) jw_i^T jw_i; C from Christoffel symbols of M;
G = dU/dq with U = g sum_i m_i (c_i)_y for a vertical arm, 0 for a horizontal one.
"""

import numpy as np

GRAVITY = 9.81


class PlanarChain:
    def __init__(self, lengths, masses, vertical=True):
        self.l = np.asarray(lengths, float)
        self.m = np.asarray(masses, float)
        self.n = len(lengths)
        self.vertical = vertical

    def _theta(self, q):
        return np.cumsum(q)

    @staticmethod
    def _u(t, order):
        # order-th derivative of (cos t, sin t)
        c, s = np.cos(t), np.sin(t)
        return [np.array([c, s]), np.array([-s, c]), np.array([-c, -s])][order]

    def _point_derivs(self, q, i, fraction, order, j=None, k=None):
        """Derivative (order 0, 1 wrt q_j, 2 wrt q_j q_k) of the point at `fraction` of link i."""
        th = self._theta(q)
        lo = 0 if order == 0 else (j if order == 1 else max(j, k))
        total = np.zeros(2)
        for a in range(lo, i):
            total += self.l[a] * self._u(th[a], order)
        if lo <= i:
            total += fraction * self.l[i] * self._u(th[i], order)
        return total

    def com_jacobian(self, q, i):
        return np.column_stack([self._point_derivs(q, i, 0.5, 1, j) for j in range(self.n)])

    def com_jacobian_derivative(self, q, i, k):
        return np.column_stack([self._point_derivs(q, i, 0.5, 2, j, k) for j in range(self.n)])

    def tip(self, q):
        return self._point_derivs(q, self.n - 1, 1.0, 0)

    def J(self, q):
        return np.column_stack([self._point_derivs(q, self.n - 1, 1.0, 1, j) for j in range(self.n)])

    def Jdot(self, q, qd):
        return sum(
            np.column_stack([self._point_derivs(q, self.n - 1, 1.0, 2, j, k) for j in range(self.n)]) * qd[k]
            for k in range(self.n)
        )

    def _jw(self, i):
        return (np.arange(self.n) <= i).astype(float)

    def M(self, q):
        M = np.zeros((self.n, self.n))
        for i in range(self.n):
            Jc = self.com_jacobian(q, i)
            jw = self._jw(i)
            M += self.m[i] * Jc.T @ Jc + self.m[i] * self.l[i] ** 2 / 12 * np.outer(jw, jw)
        return M

    def dM(self, q, k):
        D = np.zeros((self.n, self.n))
        for i in range(self.n):
            Jc = self.com_jacobian(q, i)
            dJc = self.com_jacobian_derivative(q, i, k)
            D += self.m[i] * (dJc.T @ Jc + Jc.T @ dJc)
        return D

    def C(self, q, qd):
        dM = [self.dM(q, k) for k in range(self.n)]
        C = np.zeros((self.n, self.n))
        for k in range(self.n):
            for j in range(self.n):
                C[k, j] = sum(0.5 * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * qd[i] for i in range(self.n))
        return C

    def G(self, q):
        if not self.vertical:
            return np.zeros(self.n)
        return GRAVITY * sum(self.m[i] * self.com_jacobian(q, i)[1] for i in range(self.n))
