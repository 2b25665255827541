/* The adaptive law's arithmetic on its estimates (control/adaptation/): the membership test of the
   parameter set Theta, its cuts, and the least-squares step of the energy balance, in place (the
   projection onto Theta is projection.c).

   theta = [pi_1 .. pi_K, joint terms], ten parameters per body (model/regressor.py); row-major
   work arrays: maps (K, 16, 10) with vec(J_b) = L_b pi_b, spheres (K, 10) with tr(Q_b J_b) =
   spheres_b . pi_b, masses (K, 2) the bounds (m_lo, m_hi), upper (joints) the joint terms' upper
   bounds, gain (p, p) the symmetric least-squares gain P. The test writes what it finds into
   `found` (row-major (K, 5) then (joints, 2)): per body 1.0 where J_b >= 0, the sphere, the lower
   and the upper mass bound are violated (else 0.0) and the body's absolute tolerance; per joint
   term its lower and upper bound. The cuts (`parameter_cuts`) are the halfspaces c . theta >= d
   of the constraints violated, each a row of CUT_WIDTH: the index of its first parameter in theta,
   its width (10 for a body, 1 for a joint term), d, and its coefficients. */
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

/* Which of body k's constraints pi violates, into `flags`: J_b >= 0 (to -tol), the sphere, the
   lower and the upper mass bound (mass: m_lo, m_hi); J_b = L_b pi (row-major 4 x 4) and the body's
   absolute tolerance tol = F max(|m|, m_hi) alongside. The one statement of the membership rule. */
static void body_violations(const double *pi, const double *Lb, const double *sphere_row, const double *mass,
                            double F, double *J, double *tol, int flags[4])
{
    for (int r = 0; r < 16; r++) {
        double acc = 0.0;
        for (int c = 0; c < BODY_PARAMETERS; c++)
            acc += Lb[BODY_PARAMETERS * r + c] * pi[c];
        J[r] = acc;
    }
    *tol = F * fmax(fabs(J[15]), mass[1]);
    double sphere = 0.0;
    for (int c = 0; c < BODY_PARAMETERS; c++)
        sphere += sphere_row[c] * pi[c];
    flags[0] = indefinite(J, *tol);
    flags[1] = sphere < -*tol;
    flags[2] = pi[0] < mass[0] * (1 - F);
    flags[3] = pi[0] > mass[1] * (1 + F);
}

/* Whether a joint term below its lower bound 0 (flags[0]) or above `upper` (flags[1]). */
static void joint_violations(double value, double upper, double F, int flags[2])
{
    flags[0] = value < -F * fmax(upper, 1e-300);
    flags[1] = value > upper * (1 + F);
}

/* The eigenvalues `values` and eigenvectors (the columns of `vectors`, row-major 4 x 4) of the
   symmetric J, by cyclic Jacobi rotations to the last bit. */
static void eigen4(const double *J, double *values, double *vectors)
{
    double A[16];
    memcpy(A, J, sizeof(A));
    for (int i = 0; i < 16; i++)
        vectors[i] = i % 5 == 0 ? 1.0 : 0.0;
    for (int sweep = 0; sweep < 50; sweep++) {
        double off = 0.0, scale = 0.0;
        for (int i = 0; i < 4; i++)
            for (int j = 0; j < 4; j++) {
                if (i == j)
                    scale += A[4 * i + j] * A[4 * i + j];
                else
                    off += A[4 * i + j] * A[4 * i + j];
            }
        if (off <= 1e-32 * scale)
            break;
        for (int p = 0; p < 3; p++)
            for (int q = p + 1; q < 4; q++) {
                double apq = A[4 * p + q];
                if (apq == 0.0)
                    continue;
                double theta = (A[4 * q + q] - A[4 * p + p]) / (2.0 * apq);
                double t = (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0), sn = t * c;
                for (int k = 0; k < 4; k++) {  /* A <- A R (columns p, q) */
                    double akp = A[4 * k + p], akq = A[4 * k + q];
                    A[4 * k + p] = c * akp - sn * akq;
                    A[4 * k + q] = sn * akp + c * akq;
                }
                for (int k = 0; k < 4; k++) {  /* A <- R^T A (rows p, q) */
                    double apk = A[4 * p + k], aqk = A[4 * q + k];
                    A[4 * p + k] = c * apk - sn * aqk;
                    A[4 * q + k] = sn * apk + c * aqk;
                }
                for (int k = 0; k < 4; k++) {  /* V <- V R */
                    double vkp = vectors[4 * k + p], vkq = vectors[4 * k + q];
                    vectors[4 * k + p] = c * vkp - sn * vkq;
                    vectors[4 * k + q] = sn * vkp + c * vkq;
                }
            }
    }
    for (int i = 0; i < 4; i++)
        values[i] = A[5 * i];
}

/* Appends the cut c . theta >= d of width `width` at theta's index `start` to `cuts`. */
static void add_cut(double *cuts, long *count, long start, int width, double d, const double *c)
{
    double *row = cuts + CUT_WIDTH * (*count)++;
    row[0] = (double)start;
    row[1] = (double)width;
    row[2] = d;
    for (int i = 0; i < BODY_PARAMETERS; i++)
        row[3 + i] = i < width ? c[i] : 0.0;
}

/* The PSD cut v^T J(pi) v >= 0 of body k: coefficients L_b^T vec(v v^T). */
static void psd_cut(double *cuts, long *count, long k, const double *Lb, const double *v)
{
    double c[BODY_PARAMETERS] = {0};
    for (int a = 0; a < 4; a++)
        for (int b = 0; b < 4; b++) {
            const double w = v[a] * v[b];
            for (int j = 0; j < BODY_PARAMETERS; j++)
                c[j] += Lb[BODY_PARAMETERS * (4 * a + b) + j] * w;
        }
    add_cut(cuts, count, BODY_PARAMETERS * k, BODY_PARAMETERS, 0.0, c);
}

/* The sizes K (bodies), joint terms and the relative tolerance of a call with `expected`
   arguments (`usage` names them); 0, or -1 with an exception set. */
int parameter_sizes(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t expected, const char *usage, long *K,
                    long *nj, double *F)
{
    if (nargs != expected) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd arguments", usage, expected);
        return -1;
    }
    *K = PyLong_AsLong(args[0]);
    *nj = PyLong_AsLong(args[1]);
    *F = PyFloat_AsDouble(args[2]);
    if (PyErr_Occurred())
        return -1;
    if (*K < 0 || *nj < 0) {
        PyErr_Format(PyExc_ValueError, "%s: negative sizes", usage);
        return -1;
    }
    return 0;
}

/* theta, maps, spheres, masses, upper and the writable output (`last` doubles, named `last_name`)
   from `arrays`; 0, or -1 with an exception set (the caller releases every buffer). */
int parameter_buffers(PyObject *const *arrays, long K, long nj, Py_ssize_t last, const char *last_name, Buffer b[6])
{
    const Py_ssize_t counts[6] = {BODY_PARAMETERS * K + nj, 16 * BODY_PARAMETERS * K, BODY_PARAMETERS * K, 2 * K, nj,
                                  last};
    const char *names[6] = {"theta", "maps", "spheres", "masses", "upper", last_name};
    for (int i = 0; i < 6; i++)
        if (acquire(arrays[i], counts[i], 'C', i == 5, &b[i], names[i]) < 0)
            return -1;
    return 0;
}

/* The cuts of the constraints theta violates into `cuts` (rows of CUT_WIDTH, at most
   CUTS_PER_BODY per body and one per joint term); their number. */
long parameter_cuts_of(const ParameterArrays *set, const double *theta, double near_null, double *cuts)
{
    long count = 0;
    const long K = set->K, nj = set->nj;
    const double F = set->F, *maps = set->maps, *spheres = set->spheres, *masses = set->masses, *upper = set->upper;
    const double unit[BODY_PARAMETERS] = {1.0}, minus[BODY_PARAMETERS] = {-1.0};
    for (long k = 0; k < K; k++) {
        const double *pi = theta + BODY_PARAMETERS * k, *Lb = maps + 16 * BODY_PARAMETERS * k;
        double J[16], tol;
        int flags[4];
        body_violations(pi, Lb, spheres + BODY_PARAMETERS * k, masses + 2 * k, F, J, &tol, flags);
        if (flags[0]) {
            /* every negative or nearly null direction, and their pairs' sums and differences (a rod's
               null plane: the pairs cut its off-diagonal) */
            double values[4], V[16], near_vectors[4][4];
            eigen4(J, values, V);
            double largest = fmax(fmax(values[0], values[1]), fmax(values[2], values[3]));
            int r = 0;
            for (int i = 0; i < 4; i++)
                if (values[i] < near_null * fmax(largest, tol)) {
                    for (int a = 0; a < 4; a++)
                        near_vectors[r][a] = V[4 * a + i];
                    r++;
                }
            for (int i = 0; i < r; i++)
                psd_cut(cuts, &count, k, Lb, near_vectors[i]);
            for (int i = 0; i < r; i++)
                for (int j = i + 1; j < r; j++) {
                    double sum[4], difference[4];
                    for (int a = 0; a < 4; a++) {
                        sum[a] = (near_vectors[i][a] + near_vectors[j][a]) / sqrt(2.0);
                        difference[a] = (near_vectors[i][a] - near_vectors[j][a]) / sqrt(2.0);
                    }
                    psd_cut(cuts, &count, k, Lb, sum);
                    psd_cut(cuts, &count, k, Lb, difference);
                }
        }
        if (flags[1])
            add_cut(cuts, &count, BODY_PARAMETERS * k, BODY_PARAMETERS, 0.0, spheres + BODY_PARAMETERS * k);
        if (flags[2])
            add_cut(cuts, &count, BODY_PARAMETERS * k, BODY_PARAMETERS, masses[2 * k], unit);
        else if (flags[3])  /* one of the two (they exclude each other for m_lo <= m_hi): CUTS_PER_BODY holds */
            add_cut(cuts, &count, BODY_PARAMETERS * k, BODY_PARAMETERS, -masses[2 * k + 1], minus);
    }
    const double *joints = theta + BODY_PARAMETERS * K;
    for (long i = 0; i < nj; i++) {
        int flags[2];
        joint_violations(joints[i], upper[i], F, flags);
        if (flags[0])
            add_cut(cuts, &count, BODY_PARAMETERS * K + i, 1, 0.0, unit);
        else if (flags[1])
            add_cut(cuts, &count, BODY_PARAMETERS * K + i, 1, -upper[i], minus);
    }
    return count;
}

PyObject *kernel_parameter_cuts(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    long K, nj;
    double F;
    if (parameter_sizes(args, nargs, 10, "parameter_cuts(bodies, joints, tolerance, near_null, theta, maps, spheres, "
                                         "masses, upper, cuts)", &K, &nj, &F) < 0)
        return NULL;
    const double near = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred())
        return NULL;
    Buffer b[6] = {0};
    PyObject *result = NULL;
    if (parameter_buffers(args + 4, K, nj, CUT_WIDTH * (CUTS_PER_BODY * K + nj), "cuts", b) < 0)
        goto done;
    const ParameterArrays set = {K, nj, F, PTR(b[1]), PTR(b[2]), PTR(b[3]), PTR(b[4])};
    result = PyLong_FromLong(parameter_cuts_of(&set, PTR(b[0]), near, PTR(b[5])));
done:
    for (int i = 0; i < 6; i++)
        release(&b[i]);
    return result;
}

PyObject *kernel_parameter_check(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    long K, nj;
    double F;
    if (parameter_sizes(args, nargs, 9, "parameter_check(bodies, joints, tolerance, theta, maps, spheres, masses, "
                                        "upper, found)", &K, &nj, &F) < 0)
        return NULL;
    Buffer b[6] = {0};
    PyObject *result = NULL;
    if (parameter_buffers(args + 3, K, nj, 5 * K + 2 * nj, "found", b) < 0)
        goto done;
    const double *theta = PTR(b[0]), *maps = PTR(b[1]), *spheres = PTR(b[2]), *masses = PTR(b[3]), *upper = PTR(b[4]);
    double *found = PTR(b[5]);
    long violated = 0;
    for (long k = 0; k < K; k++) {
        const double *pi = theta + BODY_PARAMETERS * k, *Lb = maps + 16 * BODY_PARAMETERS * k;
        double J[16], tol, *row = found + 5 * k;
        int flags[4];
        body_violations(pi, Lb, spheres + BODY_PARAMETERS * k, masses + 2 * k, F, J, &tol, flags);
        for (int c = 0; c < 4; c++) {
            row[c] = flags[c];
            violated += flags[c];
        }
        row[4] = tol;
    }
    const double *joints = theta + BODY_PARAMETERS * K;
    for (long i = 0; i < nj; i++) {
        double *row = found + 5 * K + 2 * i;
        int flags[2];
        joint_violations(joints[i], upper[i], F, flags);
        row[0] = flags[0];
        row[1] = flags[1];
        violated += flags[0] + flags[1];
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
