/* The projection of the adaptive law's estimates onto the parameter set Theta
   (control/adaptation/parameters.py), in the metric P^-1 of the gain P (p x p, row-major,
   symmetric positive definite).

   A cut is a row of CUT_WIDTH (estimates.c): the index of its first entry in theta, its width w
   (at most ten), d, and its coefficients c, for the halfspace c . theta[start, start + w) >= d.
   The projection of y onto the intersection of k cuts is x = y + P C^T lam, lam the multipliers of
   the dual, argmin over lam >= 0 of 1/2 lam^T G lam - h^T lam with G = C P C^T (plus a ridge of
   1e-14 k G_aa on each diagonal entry, which keeps G regular when two cuts are parallel) and
   h = d - C y, solved scaled to a unit diagonal (below). Cuts that P does
   not couple (G_ab = 0, as between two bodies under a block-diagonal gain) make independent duals:
   each connected component of G is solved alone, which is exact. */
#include "kernel.h"

/* Solves G_S z_S = h_S on the index set S (`count` indices in `set`) by Cholesky; z is zero
   elsewhere. Returns 0 when G_S is not positive definite. */
static int solve_on(const double *G, const double *h, const int *set, int count, int k, double *z, double *sub,
                    double *L, double *rhs)
{
    for (int a = 0; a < count; a++) {
        for (int b = 0; b < count; b++)
            sub[a * count + b] = G[set[a] * k + set[b]];
        rhs[a] = h[set[a]];
    }
    if (!cholesky(sub, L, count))
        return 0;
    cholesky_solve(L, rhs, rhs + count, count);
    for (int i = 0; i < k; i++)
        z[i] = 0.0;
    for (int a = 0; a < count; a++)
        z[set[a]] = rhs[count + a];
    return 1;
}

/* argmin over lam >= 0 of 1/2 lam^T G lam - h^T lam (G k x k positive definite): Lawson and
   Hanson's active set on the quadratic form, stopping when no gradient entry exceeds `tol`.
   Passive indices (free) in `set`; w = h - G lam the negative gradient; each outer step frees the
   index of the largest w, each inner step moves towards the passive solution until an index
   reaches zero and leaves the set. `work` holds 3 k + 2 k^2 doubles, `set` 2 k ints (zeroed).
   Returns whether it converged. */
static int active_set(const double *G, const double *h, double *lam, int k, double tol, double *work, int *set)
{
    double *z = work, *rhs = work + k, *sub = work + 3 * k, *L = sub + k * k;  /* rhs: 2 k (right side, solution) */
    int *in_set = set + k, count = 0;
    for (int i = 0; i < k; i++)
        lam[i] = 0.0;
    for (int outer = 0; outer < 3 * k + 1; outer++) {
        int best = -1;
        double largest = tol;
        for (int i = 0; i < k; i++) {
            if (in_set[i])
                continue;
            double acc = h[i];  /* the negative gradient w_i */
            for (int a = 0; a < count; a++)
                acc -= G[i * k + set[a]] * lam[set[a]];
            if (acc > largest) {
                largest = acc;
                best = i;
            }
        }
        if (best < 0)
            return 1;
        set[count++] = best;
        in_set[best] = 1;
        for (int inner = 0; inner < 3 * k + 1; inner++) {
            if (!solve_on(G, h, set, count, k, z, sub, L, rhs))
                return 0;
            double alpha = 1.0;
            for (int a = 0; a < count; a++) {
                const int i = set[a];
                if (z[i] <= 0.0)
                    alpha = fmin(alpha, lam[i] / (lam[i] - z[i]));
            }
            for (int a = 0; a < count; a++) {
                const int i = set[a];
                lam[i] += alpha * (z[i] - lam[i]);
            }
            if (alpha >= 1.0)
                break;
            double biggest = 0.0;
            for (int a = 0; a < count; a++)
                biggest = fmax(biggest, lam[set[a]]);
            int kept = 0;  /* the indices that reached zero (to rounding) leave the set */
            for (int a = 0; a < count; a++) {
                const int i = set[a];
                if (lam[i] > 1e-14 * biggest) {
                    set[kept++] = i;
                } else {
                    lam[i] = 0.0;
                    in_set[i] = 0;
                }
            }
            count = kept;
        }
    }
    return 0;
}

/* Per column j of P, the rows [low_j, high_j) outside which it is zero (a block-diagonal gain's
   block); as doubles, the cuts' own type. */
typedef struct {
    double *low, *high;
} Rows;

/* The rows of P (p x p) into `rows` (2 p doubles at `buffer`). */
static Rows rows_of(const double *P, long p, double *buffer)
{
    Rows rows = {buffer, buffer + p};
    for (long j = 0; j < p; j++) {
        long first = p, last = 0;
        for (long i = 0; i < p; i++)
            if (P[i * p + j] != 0.0) {
                if (first == p)
                    first = i;
                last = i + 1;
            }
        rows.low[j] = (double)(first < last ? first : 0);
        rows.high[j] = (double)last;
    }
    return rows;
}

static int root_of(int *parent, int i)
{
    while (parent[i] != i)
        i = parent[i] = parent[parent[i]];
    return i;
}

/* The projection x of y onto the k cuts (module comment) and its multipliers lam. Returns 1; 0
   when an active set did not converge (x is left as it was); -1 without memory (an exception set). */
static int onto_cuts(const double *P, long p, const Rows *rows, const double *cuts, long k, const double *y, double *x,
                     double *lam)
{
    const size_t m = (size_t)(k > 0 ? k : 1);
    /* PC, G, h; one component's G, h, lam; the active set's 3 m + 2 m^2; each column's rows; the cuts' scales */
    double *work = PyMem_Malloc((p * m + 2 * m * m + 3 * m + 3 * m + 2 * m * m + 3 * m) * sizeof(double));
    int *ints = PyMem_Malloc(4 * m * sizeof(int));
    if (work == NULL || ints == NULL) {
        PyMem_Free(work);
        PyMem_Free(ints);
        PyErr_NoMemory();
        return -1;
    }
    double *PC = work, *G = PC + p * m, *h = G + m * m, *Gs = h + m, *hs = Gs + m * m, *ls = hs + m;
    double *scratch = ls + m, *low = scratch + 3 * m + 2 * m * m, *high = low + m, *unit = high + m;  /* PC: p x k
        row-major; Gs, hs, ls: one component's G, h, lam; P C^T's column a is zero outside the rows [low_a, high_a) */
    int *parent = ints, *members = ints + m, *set = ints + 2 * m;
    memset(PC, 0, (size_t)(p * k) * sizeof(double));
    for (long a = 0; a < k; a++) {  /* P C^T's column a is zero outside the rows where P's columns of the span are not */
        const double *row = cuts + CUT_WIDTH * a;
        const long start = (long)row[0];
        const int width = (int)row[1];
        low[a] = rows->low[start];
        high[a] = rows->high[start];
        for (int j = 1; j < width; j++) {
            low[a] = fmin(low[a], rows->low[start + j]);
            high[a] = fmax(high[a], rows->high[start + j]);
        }
        for (long i = (long)low[a]; i < (long)high[a]; i++) {
            const double *Prow = P + i * p + start;
            double acc = 0.0;
            for (int j = 0; j < width; j++)
                acc += Prow[j] * row[3 + j];
            PC[i * k + a] = acc;
        }
    }
    double trace = 0.0, scale = 0.0;
    for (long a = 0; a < k; a++) {
        const double *row = cuts + CUT_WIDTH * a;
        const long start = (long)row[0];
        const int width = (int)row[1];
        double cy = 0.0;
        for (int j = 0; j < width; j++)
            cy += row[3 + j] * y[start + j];
        h[a] = row[2] - cy;
        for (long c = 0; c < k; c++) {
            double acc = 0.0;
            if (start < high[c] && start + width > low[c])  /* else the span of a meets no nonzero of column c */
                for (int j = 0; j < width; j++)
                    acc += row[3 + j] * PC[(start + j) * k + c];
            G[a * k + c] = acc;
        }
        trace += G[a * k + a];
    }
    /* Jacobi scaling: the dual of the cuts c_a / sqrt(G_aa) (the same halfspaces), so that G has a unit
       diagonal and the ridge and the stopping tolerance weigh every cut alike however unevenly P
       scales them (a least-squares gain spans ten decades); lam is scaled back below. */
    for (long a = 0; a < k; a++)
        unit[a] = G[a * k + a] > 1e-300 * fmax(trace, 1e-300) ? 1.0 / sqrt(G[a * k + a]) : 1.0;
    for (long a = 0; a < k; a++) {
        h[a] *= unit[a];
        scale = fmax(scale, fabs(h[a]));
        for (long c = 0; c < k; c++)
            G[a * k + c] *= unit[a] * unit[c];
        G[a * k + a] += 1e-14 * (double)k;
    }
    for (long a = 0; a < k; a++) {
        parent[a] = (int)a;
        lam[a] = 0.0;
    }
    for (long a = 0; a < k; a++)
        for (long c = a + 1; c < k; c++)
            if (G[a * k + c] != 0.0 || G[c * k + a] != 0.0)
                parent[root_of(parent, (int)a)] = root_of(parent, (int)c);
    const double tol = 1e-14 * fmax(scale, 1e-300);
    int converged = 1;
    for (long r = 0; r < k && converged; r++) {
        if (root_of(parent, (int)r) != r)
            continue;
        int size = 0;
        for (long a = 0; a < k; a++)
            if (root_of(parent, (int)a) == r)
                members[size++] = (int)a;
        for (int a = 0; a < size; a++) {
            hs[a] = h[members[a]];
            for (int c = 0; c < size; c++)
                Gs[a * size + c] = G[members[a] * k + members[c]];
        }
        memset(set, 0, 2 * (size_t)size * sizeof(int));
        converged = active_set(Gs, hs, ls, size, tol, scratch, set);
        for (int a = 0; a < size; a++)
            lam[members[a]] = ls[a] * unit[members[a]];
    }
    for (long i = 0; i < p && converged; i++) {
        double acc = y[i];
        for (long a = 0; a < k; a++)
            acc += PC[i * k + a] * lam[a];
        x[i] = acc;
    }
    PyMem_Free(work);
    PyMem_Free(ints);
    return converged;
}

/* Whether each of the k cuts spans whole entries of theta's p, at most ten; else a ValueError
   naming `who` and the cut. */
static int valid_cuts(const char *who, const double *cuts, long k, long p)
{
    for (long a = 0; a < k; a++) {
        const double start = cuts[CUT_WIDTH * a], width = cuts[CUT_WIDTH * a + 1];
        if (!(start >= 0 && width >= 1 && width <= 10 && start + width <= p && start == (long)start &&
              width == (int)width)) {
            PyErr_Format(PyExc_ValueError, "%s: cut %ld spans [%g, %g + %g) outside theta's %ld entries (or is wider "
                         "than ten)", who, a, start, start, width, p);
            return 0;
        }
    }
    return 1;
}

PyObject *kernel_cut_projection(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "cut_projection(gain, cuts, y, x, lam) takes 5 arguments");
        return NULL;
    }
    const Py_ssize_t p = PyObject_Length(args[2]), k = PyObject_Length(args[4]);
    if (p < 0 || k < 0)
        return NULL;
    Buffer b[5] = {0};
    const Py_ssize_t counts[5] = {p * p, CUT_WIDTH * k, p, p, k};
    const char *names[5] = {"gain", "cuts", "y", "x", "lam"};
    PyObject *result = NULL;
    double *buffer = NULL;
    for (int i = 0; i < 5; i++)
        if (acquire(args[i], counts[i], 'C', i >= 3, &b[i], names[i]) < 0)
            goto done;
    const double *cuts = PTR(b[1]);
    if (!valid_cuts("cut_projection", cuts, k, p))
        goto done;
    buffer = PyMem_Malloc((size_t)(2 * p > 0 ? 2 * p : 1) * sizeof(double));
    if (buffer == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    const Rows rows = rows_of(PTR(b[0]), p, buffer);
    const int converged = onto_cuts(PTR(b[0]), p, &rows, cuts, k, PTR(b[2]), PTR(b[3]), PTR(b[4]));
    if (converged >= 0)
        result = PyBool_FromLong(converged);
done:
    PyMem_Free(buffer);
    for (int i = 0; i < 5; i++)
        release(&b[i]);
    return result;
}

/* Keeps the cuts whose multiplier exceeds `active` times the largest (in their order); their number. */
static long keep_active(double *cuts, long k, const double *lam, double active)
{
    double largest = 0.0;
    for (long a = 0; a < k; a++)
        largest = fmax(largest, lam[a]);
    long kept = 0;
    for (long a = 0; a < k; a++)
        if (lam[a] > active * largest) {
            if (kept != a)
                memcpy(cuts + CUT_WIDTH * kept, cuts + CUT_WIDTH * a, CUT_WIDTH * sizeof(double));
            kept++;
        }
    return kept;
}

/* Whether y violates one of the k cuts. */
static int outside(const double *cuts, long k, const double *y)
{
    for (long a = 0; a < k; a++) {
        const double *row = cuts + CUT_WIDTH * a;
        double cy = 0.0;
        for (int j = 0; j < (int)row[1]; j++)
            cy += row[3 + j] * y[(long)row[0] + j];
        if (cy < row[2])
            return 1;
    }
    return 0;
}

PyObject *kernel_parameter_projection(PyObject *module, PyObject *const *args, Py_ssize_t nargs)
{
    long K, nj;
    double F;
    if (parameter_sizes(args, nargs, 15, "parameter_projection(bodies, joints, tolerance, near_null, active, rounds, "
                                         "y, maps, spheres, masses, upper, x, gain, kept, count)", &K, &nj, &F) < 0)
        return NULL;
    const double near = PyFloat_AsDouble(args[3]), active = PyFloat_AsDouble(args[4]);
    const long rounds = PyLong_AsLong(args[5]), count = PyLong_AsLong(args[14]);
    if (PyErr_Occurred())
        return NULL;
    const long p = 10 * K + nj, capacity = p + CUTS_PER_BODY * K + nj;
    if (count < 0 || count > p) {
        PyErr_Format(PyExc_ValueError, "parameter_projection: %ld kept cuts, at most %ld", count, p);
        return NULL;
    }
    Buffer b[8] = {0};
    double *lam = NULL;
    PyObject *result = NULL;
    if (parameter_buffers(args + 6, K, nj, p, "x", b) < 0 ||
        acquire(args[12], p * p, 'C', 0, &b[6], "gain") < 0 ||
        acquire(args[13], CUT_WIDTH * capacity, 'C', 1, &b[7], "kept") < 0)
        goto done;
    if (!valid_cuts("parameter_projection", PTR(b[7]), count, p))
        goto done;
    lam = PyMem_Malloc((size_t)(capacity + 2 * p) * sizeof(double));
    if (lam == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    const ParameterArrays set = {K, nj, F, PTR(b[1]), PTR(b[2]), PTR(b[3]), PTR(b[4])};
    const double *y = PTR(b[0]), *P = PTR(b[6]);
    double *x = PTR(b[5]), *kept = PTR(b[7]);
    const Rows rows = rows_of(P, p, lam + capacity);
    /* Cutting planes (parameters.py, `ParameterSet.project`): start from the kept cuts when y
       violates one; each round adds the cuts the current point violates and projects y onto the
       active ones. The kept cuts' number on success (the point is in Theta), -1 when the rounds end
       outside, the cuts outnumber the dimensions or an active set does not converge. */
    long n = count, found = -1;
    memcpy(x, y, (size_t)p * sizeof(double));
    int status = 1;
    if (n > 0 && outside(kept, n, y)) {
        status = onto_cuts(P, p, &rows, kept, n, y, x, lam);
        if (status == 1)
            n = keep_active(kept, n, lam, active);
    }
    for (long round = 0; round < rounds && status == 1; round++) {
        const long added = parameter_cuts_of(&set, x, near, kept + CUT_WIDTH * n);
        if (added == 0) {
            found = n;
            break;
        }
        n += added;
        if (n > p)
            break;
        status = onto_cuts(P, p, &rows, kept, n, y, x, lam);
        if (status == 1)
            n = keep_active(kept, n, lam, active);
    }
    if (status >= 0)
        result = PyLong_FromLong(found);
done:
    PyMem_Free(lam);
    for (int i = 0; i < 8; i++)
        release(&b[i]);
    return result;
}
