/* The adaptive law's arithmetic on its estimates (control/adaptation/): the membership test of the
   parameter set Theta and the least-squares step of the energy balance, in place.

   theta = [pi_1 .. pi_K, joint terms], ten parameters per body (model/regressor.py); row-major
   work arrays: maps (K, 16, 10) with vec(J_b) = L_b pi_b, spheres (K, 10) with tr(Q_b J_b) =
   spheres_b . pi_b, masses (K, 2) the bounds (m_lo, m_hi), upper (joints) the joint terms' upper
   bounds, gain (p, p) the symmetric least-squares gain P. The test writes what it finds into
   `found` (row-major (K, 5) then (joints, 2)): per body 1.0 where J_b >= 0, the sphere, the lower
   and the upper mass bound are violated (else 0.0) and the body's absolute tolerance; per joint
   term its lower and upper bound. */
#include "kernel.h"

#define BODY_PARAMETERS 10

/* Body k of theta violates J_b >= 0 (to -tol): J_b + tol 1 has no Cholesky factor, that is its
   smallest eigenvalue is below -tol. */
static int indefinite(const double *J, double tol)
{
    double shifted[16], L[16];
    for (int i = 0; i < 16; i++)
        shifted[i] = J[i] + (i % 5 == 0 ? tol : 0.0);
    return !cholesky(shifted, L, 4);
}

PyObject *kernel_parameter_check(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "parameter_check(bodies, joints, tolerance, theta, maps, spheres, masses, "
                                         "upper, found) takes 9 arguments");
        return NULL;
    }
    long K = PyLong_AsLong(args[0]), nj = PyLong_AsLong(args[1]);
    double F = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred())
        return NULL;
    if (K < 0 || nj < 0) {
        PyErr_SetString(PyExc_ValueError, "parameter_check: negative sizes");
        return NULL;
    }
    Buffer b[6] = {0};
    const Py_ssize_t counts[6] = {BODY_PARAMETERS * K + nj, 16 * BODY_PARAMETERS * K, BODY_PARAMETERS * K, 2 * K, nj,
                                  5 * K + 2 * nj};
    const char *names[6] = {"theta", "maps", "spheres", "masses", "upper", "found"};
    PyObject *result = NULL;
    for (int i = 0; i < 6; i++)
        if (acquire(args[3 + i], counts[i], 'C', i == 5, &b[i], names[i]) < 0)
            goto done;
    const double *theta = PTR(b[0]), *maps = PTR(b[1]), *spheres = PTR(b[2]), *masses = PTR(b[3]), *upper = PTR(b[4]);
    double *found = PTR(b[5]);
    long violated = 0;
    for (long k = 0; k < K; k++) {
        const double *pi = theta + BODY_PARAMETERS * k, *Lb = maps + 16 * BODY_PARAMETERS * k;
        double J[16];
        for (int r = 0; r < 16; r++) {
            double acc = 0.0;
            for (int c = 0; c < BODY_PARAMETERS; c++)
                acc += Lb[BODY_PARAMETERS * r + c] * pi[c];
            J[r] = acc;
        }
        double low = masses[2 * k], high = masses[2 * k + 1];
        double tol = F * fmax(fabs(J[15]), high), sphere = 0.0;
        for (int c = 0; c < BODY_PARAMETERS; c++)
            sphere += spheres[BODY_PARAMETERS * k + c] * pi[c];
        double *row = found + 5 * k;
        row[0] = indefinite(J, tol);
        row[1] = sphere < -tol;
        row[2] = pi[0] < low * (1 - F);
        row[3] = pi[0] > high * (1 + F);
        row[4] = tol;
        violated += (long)(row[0] + row[1] + row[2] + row[3]);
    }
    const double *joints = theta + BODY_PARAMETERS * K;
    for (long i = 0; i < nj; i++) {
        double *row = found + 5 * K + 2 * i;
        row[0] = joints[i] < -F * fmax(upper[i], 1e-300);
        row[1] = joints[i] > upper[i] * (1 + F);
        violated += (long)(row[0] + row[1]);
    }
    result = PyLong_FromLong(violated);
done:
    for (int i = 0; i < 6; i++)
        release(&b[i]);
    return result;
}

PyObject *kernel_least_squares_step(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "least_squares_step(gain, theta, row, target, noise) takes 5 arguments");
        return NULL;
    }
    double target = PyFloat_AsDouble(args[3]), noise = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred())
        return NULL;
    Py_ssize_t p = PyObject_Length(args[1]);
    if (p < 0)
        return NULL;
    Buffer b[3] = {0};
    const Py_ssize_t counts[3] = {p * p, p, p};
    const char *names[3] = {"gain", "theta", "row"};
    const int writable[3] = {1, 1, 0};
    PyObject *result = NULL;
    double *PA = NULL;
    for (int i = 0; i < 3; i++)
        if (acquire(args[i], counts[i], 'C', writable[i], &b[i], names[i]) < 0)
            goto done;
    double *P = PTR(b[0]), *theta = PTR(b[1]);
    const double *A = PTR(b[2]);
    PA = PyMem_Malloc((size_t)(p > 0 ? p : 1) * sizeof(double));
    if (PA == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    /* The recursive least-squares step of A . theta = target with the error variance `noise`:
       k = P A / (noise + A^T P A), theta -= k (A . theta - target), P -= k (P A)^T, formed on the
       upper triangle and mirrored (P stays exactly symmetric). */
    double denominator = noise, error = -target;
    for (Py_ssize_t i = 0; i < p; i++) {
        double acc = 0.0;
        for (Py_ssize_t j = 0; j < p; j++)
            acc += P[i * p + j] * A[j];
        PA[i] = acc;
        denominator += A[i] * acc;
        error += A[i] * theta[i];
    }
    if (denominator > 0.0) {
        for (Py_ssize_t i = 0; i < p; i++) {
            double k = PA[i] / denominator;
            theta[i] -= k * error;
            for (Py_ssize_t j = i; j < p; j++)
                P[j * p + i] = P[i * p + j] -= k * PA[j];
        }
    }
    Py_INCREF(Py_None);
    result = Py_None;
done:
    PyMem_Free(PA);
    for (int i = 0; i < 3; i++)
        release(&b[i]);
    return result;
}
