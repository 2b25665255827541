"""The control law (5)-(8) with saturation (2), as one compiled kernel (SPEC section 2).

This is the package's only implementation of the law. It reads the rigid-body terms Pinocchio
computed for the state (M upper triangle from CRBA, C, G, the 6-row frame Jacobians and their
time variation) and writes the commanded and applied torques and every logged signal into one
output vector. Small dense algebra (epsilon x epsilon Cholesky solves, no explicit J+) is written
as loops: for arms of a few joints that costs less than one numpy call.

zetadot is exact. With A = J J^T (+ mu^2 I near singularities), v = w - J Psi, s = A^-1 v:
    zeta    = J^T s + Psi                                   (= J+ w + (I - J+ J) Psi, eq. 6)
    zetadot = Jdot^T s + J^T A^-1 (vdot - Adot s) + Psidot
    vdot    = wdot - Jdot Psi - J Psidot,  Adot = Jdot J^T + J Jdot^T (+ d(mu^2)/dt I)
which equals the SPEC's d(J+)/dt form.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import types
from numba.extending import intrinsic

# Scalars at the end of the output vector, after the per-joint and per-axis signals.
SCALARS = (
    "manipulability",  # sqrt(det(J J^T)) [m^epsilon]
    "damping",  # mu^2 added to J J^T (0 away from singularities)
    "dissipation",  # e^T dP/de Phi P(e) + edot^T Lambda edot  (-dV/dt, eq. 15)
    "storage_rate",  # dW/dt = -phi^T (S(tau) - Delta) >= 0 (integrand of (11), corrected)
    "upsilon",  # max_i |(M zetadot + C zeta - J^T Lambda edot)_i| (Theorem 1, corrected)
    "kinetic_storage",  # 1/2 phi^T M phi
    "potential_storage",  # 1/2 P^T Phi P + 1/2 e^T Lambda e
    "finite",  # 1.0 when every input and output is finite
)


def output_layout(dof: int, task_dim: int) -> dict[str, slice | int]:
    """Where each signal lives in the kernel's output vector."""
    n, m = dof, task_dim
    layout: dict[str, slice | int] = {}
    offset = 0
    for name, size in (
        ("tau_cmd", n), ("tau_applied", n), ("e", m), ("edot", m), ("zeta", n),
        ("zetadot", n), ("phi", n), ("delta", n), ("psi", n),
    ):
        layout[name] = slice(offset, offset + size)
        offset += size
    for name in SCALARS:
        layout[name] = offset
        offset += 1
    layout["size"] = offset
    return layout


def config_vector(rows, phi, lam, b, sigma, limits, H, c, user_nonlinearity: bool, mu_max2: float, det_threshold: float) -> np.ndarray:
    """Pack the controller's constants in the order `control_law` reads them."""
    return np.concatenate(
        [
            np.asarray(rows, dtype=float), phi, lam, b, sigma, limits, np.ravel(H), c,
            [1.0 if user_nonlinearity else 0.0, mu_max2, det_threshold],
        ]
    ).astype(float)


@numba.njit(cache=True)
def _cholesky_solve(L, rhs, out):
    """Solve L L^T x = rhs for the lower-triangular L."""
    m = L.shape[0]
    for i in range(m):
        acc = rhs[i]
        for k in range(i):
            acc -= L[i, k] * out[k]
        out[i] = acc / L[i, i]
    for i in range(m - 1, -1, -1):
        acc = out[i]
        for k in range(i + 1, m):
            acc -= L[k, i] * out[k]
        out[i] = acc / L[i, i]


@numba.njit(cache=True)
def _cholesky(A, L):
    """Lower Cholesky factor of the symmetric positive-definite A; False if not positive."""
    m = A.shape[0]
    for i in range(m):
        for j in range(i + 1):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            if i == j:
                if acc <= 0.0:
                    return False
                L[i, i] = np.sqrt(acc)
            else:
                L[i, j] = acc / L[j, j]
    return True


@numba.njit(cache=True)
def _determinant(A, U):
    """det(A) by Gaussian elimination with partial pivoting, in the scratch matrix U."""
    m = A.shape[0]
    for r in range(m):
        for k in range(m):
            U[r, k] = A[r, k]
    det = 1.0
    for col in range(m):
        pivot = col
        for r in range(col + 1, m):
            if abs(U[r, col]) > abs(U[pivot, col]):
                pivot = r
        if U[pivot, col] == 0.0:
            return 0.0
        if pivot != col:
            for k in range(m):
                U[col, k], U[pivot, k] = U[pivot, k], U[col, k]
            det = -det
        det *= U[col, col]
        for r in range(col + 1, m):
            f = U[r, col] / U[col, col]
            for k in range(col, m):
                U[r, k] -= f * U[col, k]
    return det


@numba.njit(cache=True)
def _determinant_rate(A, Adot, B, U):
    """d det(A)/dt = sum_i det(A with column i replaced by Adot's) (Jacobi), valid when singular."""
    m = A.shape[0]
    total = 0.0
    for r in range(m):
        for k in range(m):
            B[r, k] = A[r, k]
    for i in range(m):
        for r in range(m):
            B[r, i] = Adot[r, i]
        total += _determinant(B, U)
        for r in range(m):
            B[r, i] = A[r, i]
    return total


@intrinsic
def _pointer(typingctx, address):
    """The int64 `address` as a float64 pointer (for views on buffers owned by Pinocchio)."""
    sig = types.CPointer(types.float64)(types.int64)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return sig, codegen


# Layout of the address vector built by `Controller`: sizes, then addresses (P_FRAME0 onwards:
# rotation, translation, offset of each task frame).
(P_DOF, P_TASK, P_FRAMES, P_CFG_SIZE, P_OUT_SIZE, P_WORK_SIZE,
 P_M, P_C, P_G, P_X, P_CFG, P_OUT, P_PSI, P_USER, P_WORK, P_FRAME0) = range(16)


def workspace_size(dof: int, task_dim: int) -> int:
    """Entries of the kernel's scratch vector: J, Jdot, Psi, Psidot, ten task vectors, five A-sized."""
    n, m = dof, task_dim
    return 2 * m * n + 2 * n + 10 * m + 5 * m * m


@numba.njit(cache=True)
def control_law(ptrs, J6, dJ6, q, qd, x_ref, xd_ref, xdd_ref):
    """Evaluate eq. (5)-(8) and (2) for one robot; see the module docstring and `output_layout`.

    `ptrs` holds the sizes and the addresses of the buffers that persist between calls: M
    (upper triangle, column-major, from CRBA), C, G and the task frames' parent placements
    (Pinocchio's own data), X (written here), the constants, the outputs and a workspace.
    """
    n = ptrs[P_DOF]
    m = ptrs[P_TASK]
    frames = ptrs[P_FRAMES]
    M_upper = numba.farray(_pointer(ptrs[P_M]), (n, n))
    C = numba.farray(_pointer(ptrs[P_C]), (n, n))
    g = numba.carray(_pointer(ptrs[P_G]), n)
    X = numba.carray(_pointer(ptrs[P_X]), m)
    cfg = numba.carray(_pointer(ptrs[P_CFG]), ptrs[P_CFG_SIZE])
    out = numba.carray(_pointer(ptrs[P_OUT]), ptrs[P_OUT_SIZE])
    psi_extra = numba.carray(_pointer(ptrs[P_PSI]), (n + 1, n))
    user_p = numba.carray(_pointer(ptrs[P_USER]), (2, m))
    work = numba.carray(_pointer(ptrs[P_WORK]), ptrs[P_WORK_SIZE])
    return _law(M_upper, C, g, X, cfg, out, psi_extra, user_p, work, ptrs, frames, J6, dJ6, q, qd, x_ref, xd_ref, xdd_ref)


@numba.njit(cache=True, inline="always")
def _law(M_upper, C, g, X, cfg, out, psi_extra, user_p, work, ptrs, frames, J6, dJ6, q, qd, x_ref, xd_ref, xdd_ref):
    n = qd.shape[0]
    m = X.shape[0]
    o = 0
    rows = cfg[o : o + m]
    o += m
    phi_gain = cfg[o : o + m]
    o += m
    lam = cfg[o : o + m]
    o += m
    b = cfg[o : o + m]
    o += m
    sigma = cfg[o : o + n]
    o += n
    limits = cfg[o : o + n]
    o += n
    H = cfg[o : o + n * n].reshape((n, n))
    o += n * n
    c = cfg[o : o + n]
    o += n
    user_nonlinearity = cfg[o] > 0.5
    mu_max2 = cfg[o + 1]
    det_threshold = cfg[o + 2]

    w0 = 0
    J = work[w0 : w0 + m * n].reshape((m, n))
    w0 += m * n
    Jd = work[w0 : w0 + m * n].reshape((m, n))
    w0 += m * n
    psi = work[w0 : w0 + n]
    w0 += n
    psid = work[w0 : w0 + n]
    w0 += n
    e = work[w0 : w0 + m]
    edot = work[w0 + m : w0 + 2 * m]
    w = work[w0 + 2 * m : w0 + 3 * m]
    wdot = work[w0 + 3 * m : w0 + 4 * m]
    v = work[w0 + 4 * m : w0 + 5 * m]
    vdot = work[w0 + 5 * m : w0 + 6 * m]
    s = work[w0 + 6 * m : w0 + 7 * m]
    sd = work[w0 + 7 * m : w0 + 8 * m]
    rhs = work[w0 + 8 * m : w0 + 9 * m]
    f = work[w0 + 9 * m : w0 + 10 * m]
    w0 += 10 * m
    A = work[w0 : w0 + m * m].reshape((m, m))
    Adot = work[w0 + m * m : w0 + 2 * m * m].reshape((m, m))
    L = work[w0 + 2 * m * m : w0 + 3 * m * m].reshape((m, m))
    U = work[w0 + 3 * m * m : w0 + 4 * m * m].reshape((m, m))
    B = work[w0 + 4 * m * m : w0 + 5 * m * m].reshape((m, m))

    # Task position X = R_parent p_local + t_parent of each task frame (Pinocchio's oMi).
    per_frame = m // frames
    for k in range(frames):
        R = numba.farray(_pointer(ptrs[P_FRAME0 + 3 * k]), (3, 3))
        t = numba.carray(_pointer(ptrs[P_FRAME0 + 3 * k + 1]), 3)
        p = numba.carray(_pointer(ptrs[P_FRAME0 + 3 * k + 2]), 3)
        for i in range(per_frame):
            axis = int(rows[k * per_frame + i]) - 6 * k
            X[k * per_frame + i] = t[axis] + R[axis, 0] * p[0] + R[axis, 1] * p[1] + R[axis, 2] * p[2]

    for i in range(m):
        r = int(rows[i])
        for j in range(n):
            J[i, j] = J6[r, j]
            Jd[i, j] = dJ6[r, j]
    # Sub-task Psi = psi_extra - (H q - c) and Psidot = (dPsi/dq) qd (Section VI).
    for i in range(n):
        acc = psi_extra[0, i] + c[i]
        accd = 0.0
        for j in range(n):
            acc -= H[i, j] * q[j]
            accd += (psi_extra[1 + i, j] - H[i, j]) * qd[j]
        psi[i] = acc
        psid[i] = accd

    # Errors (5); w = Xd_ref - e and its derivative.
    for i in range(m):
        e[i] = X[i] - x_ref[i]
        acc = 0.0
        for j in range(n):
            acc += J[i, j] * qd[j]
        edot[i] = acc - xd_ref[i]
        w[i] = xd_ref[i] - e[i]
        wdot[i] = xdd_ref[i] - edot[i]

    # A = J J^T and Adot = Jdot J^T + J Jdot^T.
    for i in range(m):
        for k in range(m):
            acc = 0.0
            accd = 0.0
            for j in range(n):
                acc += J[i, j] * J[k, j]
                accd += Jd[i, j] * J[k, j] + J[i, j] * Jd[k, j]
            A[i, k] = acc
            Adot[i, k] = accd

    # Singularity policy: mu^2 = mu_max^2 (1 - det/det_threshold) below the threshold (exact rate).
    det = _determinant(A, U)
    manipulability = np.sqrt(max(det, 0.0))
    mu2 = 0.0
    if det < det_threshold:
        mu2 = mu_max2 * (1.0 - max(det, 0.0) / det_threshold)
        mu2_rate = 0.0
        if det > 0.0:
            mu2_rate = -mu_max2 * _determinant_rate(A, Adot, B, U) / det_threshold
        for i in range(m):
            A[i, i] += mu2
            Adot[i, i] += mu2_rate
    ok = _cholesky(A, L)

    # zeta and zetadot (6) with two solves.
    for i in range(m):
        acc = 0.0
        accd = 0.0
        for j in range(n):
            acc += J[i, j] * psi[j]
            accd += Jd[i, j] * psi[j] + J[i, j] * psid[j]
        v[i] = w[i] - acc
        vdot[i] = wdot[i] - accd
    for i in range(m):
        s[i] = 0.0
        sd[i] = 0.0
    if ok:
        _cholesky_solve(L, v, s)
        for i in range(m):
            acc = vdot[i]
            for k in range(m):
                acc -= Adot[i, k] * s[k]
            rhs[i] = acc
        _cholesky_solve(L, rhs, sd)

    # Output views.
    tau = out[0:n]
    applied = out[n : 2 * n]
    e_out = out[2 * n : 2 * n + m]
    edot_out = out[2 * n + m : 2 * n + 2 * m]
    base = 2 * n + 2 * m
    zeta = out[base : base + n]
    zetadot = out[base + n : base + 2 * n]
    phi = out[base + 2 * n : base + 3 * n]
    delta = out[base + 3 * n : base + 4 * n]
    psi_out = out[base + 4 * n : base + 5 * n]
    sc = base + 5 * n

    for j in range(n):
        acc = psi[j]
        accd = psid[j]
        for i in range(m):
            acc += J[i, j] * s[i]
            accd += Jd[i, j] * s[i] + J[i, j] * sd[i]
        zeta[j] = acc
        zetadot[j] = accd
        phi[j] = qd[j] - acc
        psi_out[j] = psi[j]

    # P(e), dP/de; f = dP/de Phi P(e) + Lambda edot.
    dissipation = 0.0
    potential = 0.0
    for i in range(m):
        if user_nonlinearity:
            p = user_p[0, i]
            dp = user_p[1, i]
        else:
            p = b[i] * np.arctan(e[i])
            dp = b[i] / (1.0 + e[i] * e[i])
        f[i] = dp * phi_gain[i] * p + lam[i] * edot[i]
        dissipation += e[i] * dp * phi_gain[i] * p + edot[i] * lam[i] * edot[i]
        potential += 0.5 * phi_gain[i] * p * p + 0.5 * lam[i] * e[i] * e[i]
        e_out[i] = e[i]
        edot_out[i] = edot[i]

    # Delta = M zetadot + C zeta + G - J^T f; tau = Delta - Sigma phi (8); applied = S(tau) (2).
    upsilon = 0.0
    kinetic = 0.0
    storage_rate = 0.0
    finite = ok
    for i in range(n):
        inertial = 0.0
        mphi = 0.0
        for j in range(n):
            Mij = M_upper[i, j] if i <= j else M_upper[j, i]
            inertial += Mij * zetadot[j] + C[i, j] * zeta[j]
            mphi += Mij * phi[j]
        kinetic += 0.5 * phi[i] * mphi
        jf = 0.0
        jl = 0.0
        for k in range(m):
            jf += J[k, i] * f[k]
            jl += J[k, i] * lam[k] * edot[k]
        upsilon = max(upsilon, abs(inertial - jl))
        delta[i] = inertial + g[i] - jf
        tau[i] = delta[i] - sigma[i] * phi[i]
        applied[i] = min(max(tau[i], -limits[i]), limits[i])
        storage_rate += -phi[i] * (applied[i] - delta[i])
        if not (np.isfinite(tau[i]) and np.isfinite(qd[i]) and np.isfinite(q[i])):
            finite = False
    for i in range(m):
        if not (np.isfinite(x_ref[i]) and np.isfinite(xd_ref[i]) and np.isfinite(xdd_ref[i])):
            finite = False
    out[sc] = manipulability
    out[sc + 1] = mu2
    out[sc + 2] = dissipation
    out[sc + 3] = storage_rate
    out[sc + 4] = upsilon
    out[sc + 5] = kinetic
    out[sc + 6] = potential
    out[sc + 7] = 1.0 if finite else 0.0
    # 0: the exact law, finite; 1: damped or refused near a singularity, or non-finite
    return 0 if (finite and det >= det_threshold) else 1
