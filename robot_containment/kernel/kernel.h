/*
 * The internal header of the compiled core of robot_containment (one extension module,
 * `robot_containment.kernel._kernel`, built from the files of this folder):
 *
 *   buffers.c   acquiring float64 buffers and reading spec dictionaries
 *   layout.c    the law's output vector, its work vector and the log table
 *   taskmap.c   the task map X, J, Jdot and its Python type `TaskMapKernel`
 *   algebra.c   small dense algebra (Cholesky, determinants, Gaussian elimination)
 *   law.c       the control law (5)-(8) with the saturation (2) and the joint-limit guard
 *   law_type.c  the Python type `Law`
 *   stepper.c   the team integrator's members, blocks and tableau, and the Python type `Stepper`
 *   stepping.c  one evaluation and one step of the team integrator
 *   cycle.c     the damped semi-smooth Newton solve of a cyclic block's accelerations
 *   logs.c      the integrator's log arrays
 *   estimates.c the adaptive law's parameter set test, its cuts and the least-squares step
 *   projection.c the projection of the estimates onto the parameter set (cutting planes)
 *   module.c    the module, its functions and constants
 *
 * These files are the only place that reads raw memory. They never call Pinocchio: Python calls
 * crba, computeGeneralizedGravity, computeCoriolisMatrix and aba, and this code reads the
 * buffers those algorithms fill (data.M, data.C, data.g, data.J, data.dJ, data.oMi[...],
 * data.ddq), which `binding.py` checks to be the live ones. Every buffer is acquired through
 * the buffer protocol (format 'd', contiguity and length checked) and held until the object
 * is destroyed, so no pointer outlives its array.
 *
 * Memory layouts: Pinocchio's matrices are column-major (M[i + n j]); the kernel's own work
 * matrices are row-major (A[i m + k]).
 */
#ifndef ROBOT_CONTAINMENT_KERNEL_H
#define ROBOT_CONTAINMENT_KERNEL_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* Only PyInit__kernel leaves the shared object. */
#pragma GCC visibility push(hidden)

/* ------------------------------------------------------------------ limits and constants
   Exported to Python by module.c (and re-exported by binding.py), their single source. */

#define MAX_FRAMES 16    /* task frames of one robot */
#define MAX_TASK 16      /* task rows of one robot */
#define MAX_MEMBERS 64   /* robots of one team */
#define MAX_NEIGHBOURS 64
#define MAX_STAGES 8     /* stages of an explicit Runge-Kutta tableau */
#define CUT_WIDTH 13     /* a cut of the parameter set (estimates.c): start, width, d, ten coefficients */
#define CUTS_PER_BODY 18 /* at most per body: four directions, twelve pair cuts, the sphere, a mass bound */
#define DIVERGED 1e12    /* a state entry this large [rad, rad/s, J] means the integration diverged */
#define CYCLE_MIN_STEP 1e-6 /* a cycle's line search stalls when its Newton step fraction falls below this */

enum {
    STATUS_DAMPED = 1,    /* below the manipulability threshold: damped least squares */
    STATUS_NONFINITE = 2, /* an input or output is not finite */
    STATUS_SINGULAR = 4,  /* Jr Jr^T not positive definite (no damping): refused */
    STATUS_LIMIT = 8,     /* a joint-limit guard row is active */
    STATUS_CALLBACK = 16, /* a Python callback raised */
    STATUS_SPEED = 32,    /* a velocity-guard row is active */
};

/* Modes of `Stepper.laws`. */
enum {
    MODE_CONTINUOUS = 0, /* continuous control: the applied torque goes to the plant */
    MODE_CONTROL = 1,    /* a control instant of sample-and-hold: latch the new torques */
    MODE_HOLD = 2,       /* between control instants: evaluate for the log, the held torques go to the plant */
};

/* What a follower uses for its neighbours' task accelerations. */
enum {
    ACCELERATION_MODEL = 0,     /* J qdd + Jdot qd, qdd from the plant's aba */
    ACCELERATION_OMIT = 1,      /* Jdot qd alone */
    ACCELERATION_ESTIMATED = 2, /* the neighbour's `estimate` buffer */
};

/* ------------------------------------------------------------------ buffers (buffers.c) */

typedef struct {
    Py_buffer view;
    int held;
} Buffer;

#define PTR(b) ((double *)(b).view.buf)

/* Acquire `obj` as a float64 buffer of `count` entries; `order` is 'C', 'F' or 'A'. */
int acquire(PyObject *obj, Py_ssize_t count, char order, int writable, Buffer *buf, const char *name);
void release(Buffer *buf);
/* The value of `key` in `dict` (borrowed), or NULL with a KeyError set. */
PyObject *item(PyObject *dict, const char *key);
int get_int(PyObject *dict, const char *key, long *out);
int get_double(PyObject *dict, const char *key, double *out);

/* ------------------------------------------------------------------ layout (layout.c) */

enum { SIZE_N, SIZE_M, SIZE_1 }; /* per joint, per task row, scalar */

/* Signals of the law's output vector, in order. */
enum {
    OUT_TAU_CMD, OUT_TAU_APPLIED, OUT_E, OUT_EDOT, OUT_ZETA, OUT_ZETADOT, OUT_PHI, OUT_DELTA, OUT_PSI, OUT_X,
    OUT_LIMIT_ACTIVE, OUT_MANIPULABILITY, OUT_DAMPING, OUT_DISSIPATION, OUT_STORAGE_RATE, OUT_UPSILON,
    OUT_KINETIC, OUT_POTENTIAL, OUT_JUMP, OUT_STATUS, N_OUTPUTS
};
#define FIRST_SCALAR OUT_MANIPULABILITY /* the scalars end the output vector */
/* The size of each output (their names are layout.c's OUTPUT_NAMES). A table of this header, so
   that the compiler folds out_offset into constants. */
static const int OUTPUT_SIZES[N_OUTPUTS] = {
    [OUT_TAU_CMD] = SIZE_N,
    [OUT_TAU_APPLIED] = SIZE_N,
    [OUT_E] = SIZE_M,
    [OUT_EDOT] = SIZE_M,
    [OUT_ZETA] = SIZE_N,
    [OUT_ZETADOT] = SIZE_N,
    [OUT_PHI] = SIZE_N,
    [OUT_DELTA] = SIZE_N,
    [OUT_PSI] = SIZE_N,
    [OUT_X] = SIZE_M,
    [OUT_LIMIT_ACTIVE] = SIZE_N,
    [OUT_MANIPULABILITY] = SIZE_1, /* sqrt(det(Jr Jr^T)) [m^eps] */
    [OUT_DAMPING] = SIZE_1,        /* mu^2 added to Jr Jr^T */
    [OUT_DISSIPATION] = SIZE_1,    /* e^T dP Phi P + edot^T Lambda edot (-dV/dt, eq. 15), limit rows included */
    [OUT_STORAGE_RATE] = SIZE_1,   /* dW/dt = -phi^T (tau_applied - Delta) (integrand of (11), corrected) */
    [OUT_UPSILON] = SIZE_1,        /* max_i |(M zetadot + C zeta - J^T Lambda edot)_i| (Theorem 1, corrected) */
    [OUT_KINETIC] = SIZE_1,        /* 1/2 phi^T M phi */
    [OUT_POTENTIAL] = SIZE_1,      /* 1/2 P^T Phi P + 1/2 e^T Lambda e, limit rows included */
    [OUT_JUMP] = SIZE_1,           /* V(new active set) - V(previous active set) at a guard switch, else 0 */
    [OUT_STATUS] = SIZE_1,         /* bit field, see STATUS_* */
};
/* Index of a scalar among the scalars. */
enum {
    SC_MANIP = OUT_MANIPULABILITY - FIRST_SCALAR, SC_DAMPING = OUT_DAMPING - FIRST_SCALAR,
    SC_DISSIPATION = OUT_DISSIPATION - FIRST_SCALAR, SC_STORAGE_RATE = OUT_STORAGE_RATE - FIRST_SCALAR,
    SC_UPSILON = OUT_UPSILON - FIRST_SCALAR, SC_KINETIC = OUT_KINETIC - FIRST_SCALAR,
    SC_POTENTIAL = OUT_POTENTIAL - FIRST_SCALAR, SC_JUMP = OUT_JUMP - FIRST_SCALAR,
    SC_STATUS = OUT_STATUS - FIRST_SCALAR
};
extern const char *const OUTPUT_NAMES[N_OUTPUTS];

/* A member's log arrays (names and sizes in layout.c), one row per logged instant. */
enum { LOG_Q, LOG_QD, LOG_X, LOG_XREF, LOG_E, LOG_EDOT, LOG_TAU_CMD, LOG_TAU_APPLIED, LOG_KINETIC, LOG_POTENTIAL,
       LOG_W, LOG_D, LOG_UPSILON, LOG_MANIP, LOG_DAMPING, LOG_ACTIVE, LOG_JUMP, LOG_STATUS, N_LOGS };
extern const char *const LOG_NAMES[N_LOGS];
extern const int LOG_SIZES[N_LOGS];

/* The entries of a field of `size` for n joints and m task rows. */
static inline int field_width(int size, int n, int m) { return size == SIZE_N ? n : size == SIZE_M ? m : 1; }

/* The offset of output `index` in the output vector. */
static inline int out_offset(int index, int n, int m)
{
    int offset = 0;
    for (int k = 0; k < index; k++)
        offset += field_width(OUTPUT_SIZES[k], n, m);
    return offset;
}

static inline int out_size(int n, int m) { return out_offset(N_OUTPUTS, n, m); }
int work_size(int n, int m, int frames);
PyObject *kernel_layout(PyObject *module, PyObject *const *args, Py_ssize_t nargs);

/* ------------------------------------------------------------------ task map (taskmap.c) */

typedef struct {
    int n, frames, axes;
    int axis[3];
    Buffer J, dJ, offsets, support;
    Buffer R[MAX_FRAMES], t[MAX_FRAMES];
} TaskMap;

int taskmap_init(TaskMap *tm, PyObject *spec, int n);
void taskmap_release(TaskMap *tm);
int taskmap_dim(const TaskMap *tm);
/* X (m), J and Jd (m x n, row-major); `scratch` holds 6 doubles per frame. */
void taskmap_eval(const TaskMap *tm, const double *qd, double *X, double *J, double *Jd, double *scratch);
extern PyTypeObject TaskMapKernelType;

/* ------------------------------------------------------------------ dense algebra (algebra.c) */

int cholesky(const double *A, double *L, int m);
void cholesky_solve(const double *L, const double *rhs, double *x, int m);
double determinant(const double *A, double *U, int m);
double determinant_rate(const double *A, const double *Adot, double *B, double *U, int m);
/* Solves A x = b, overwriting A and b; returns the sign of det(A) (0: singular, x not written). */
int gauss_solve(double *A, double *b, double *x, int m);

/* ------------------------------------------------------------------ the law (law.c, law_type.c) */

typedef struct {
    PyObject_HEAD
    int n, m, frames;
    TaskMap tm;
    Buffer M, C, g;                    /* Pinocchio: crba (upper), computeCoriolisMatrix, gravity */
    Buffer friction;                   /* (3, n) b, c, v_c: F(zeta) = b zeta + c tanh(zeta / v_c) added to G in
                                          Delta (the adaptive law's estimated friction, evaluated at zeta) */
    Buffer phi, lam, b, sigma, limits; /* gains and B */
    Buffer H, c;                       /* quadratic sub-task: k grad f = H q - c */
    Buffer psi_extra;                  /* (2, n): Psi and Psi_dot of the Python sub-tasks */
    Buffer guard_lower, guard_upper;   /* limit-guard boundaries b_j (-inf/+inf: no guard) */
    Buffer guard_gain;                 /* limit-row gain, its Phi and its Lambda */
    Buffer guard_speed;                /* velocity-guard bounds on |zeta_j| (+inf: no guard) */
    Buffer user_e, user_p;             /* custom nonlinearity: e in, (P, dP) out */
    Buffer out, work;
    Buffer in_q, in_qd, in_ref;        /* the user path's own copies of its inputs */
    PyObject *nonlinearity;            /* callable() reading user_e, writing user_p; or NULL */
    double mu_max2, det_threshold;
    int guard_on, speed_on, status;
} Law;

/* Work areas of one law evaluation (views into `work`; J and Jd come first). */
typedef struct {
    double *J, *Jd, *Jr, *Jdr;                                 /* m x n */
    double *psi, *psid, *psir, *psird, *zS, *zSd;              /* n */
    double *e, *edot, *w, *wdot, *v, *vdot, *s, *sd, *rhs, *f; /* m */
    double *A, *Adot, *L, *U, *B;                              /* m x m */
    double *frame_scratch;                                     /* 6 per frame */
    double *zeta_free, *guard_zone, *previous;                 /* n */
} Work;

/* The signals of `out` of a law. */
typedef struct {
    double *tau, *applied, *e, *edot, *zeta, *zetadot, *phi, *delta, *psi, *X, *active;
    double *scalars;
} Outputs;

void work_views(Law *self, Work *W);
void output_views(Law *self, Outputs *o);
/* The law at (q, qd) for ref = (X_ref, Xd_ref, Xdd_ref); see law.c. Returns the status bits, or -1
   with a Python exception set when a callback raised. */
int law_eval(Law *self, const double *q, const double *qd, const double *ref, int decide, const double *held);
extern PyTypeObject LawType;

/* ------------------------------------------------------------------ the team integrator (stepper.c, stepping.c, cycle.c, logs.c) */

typedef struct {
    Law *law;
    int n, m, offset;               /* state: q at offset, qd at offset + n */
    Buffer tau_plant, ddq;          /* the plant's input torque and its aba output */
    Buffer viscous, coulomb;        /* friction of the plant [N m s/rad], [N m] */
    Buffer ref;                     /* (3, m): X_ref, Xd_ref, Xdd_ref */
    Buffer harmonic;                /* (4, m): offset, amplitude, rate, phase; or none */
    int has_harmonic;
    int neighbours;                 /* followers: count of neighbours (0: a leader) */
    int nb[MAX_NEIGHBOURS];         /* neighbour member indices */
    Buffer weights;                 /* (3, neighbours): a, a_dot, a_ddot */
    int acceleration;               /* ACCELERATION_* */
    Buffer held_cmd, held_applied;  /* sample-and-hold torques (n each), shared with Python */
    Buffer task_velocity, estimate; /* this member's J qd (written by laws) and estimated task acceleration (m) */
    Buffer logs[N_LOGS];
    int log_width[N_LOGS];
    double *guess;                  /* cycles: the guessed task acceleration (m) */
    double *base, *step, *picard;   /* cycles: the last accepted guess y, its Newton step, Phi(y) (m each) */
    double *xdd;                    /* this member's task acceleration J qdd + Jdot qd (m) */
} Member;

typedef struct {
    PyObject_HEAD
    int K, S, rows, stages, semi_implicit;
    double a[MAX_STAGES][MAX_STAGES], weights[MAX_STAGES];
    Member mem[MAX_MEMBERS];
    PyObject *laws;                 /* tuple keeping the Law objects alive */
    Buffer x, xs, k;                /* state, stage state, stage derivatives (stages, S) */
    int storage_offset;             /* W_1..W_K then D_1..D_K in the state */
    double t, dt, coulomb_velocity;
    int stage;
    int blocks;
    int block_start[MAX_MEMBERS + 1], block_members[MAX_MEMBERS], block_cyclic[MAX_MEMBERS];
    int mode;                       /* the MODE_* of the last `laws` call */
    double cycle_merit, cycle_alpha; /* cycles: |R|^2 at the accepted guess, the Newton step fraction tried */
    int cycle_trial;                /* cycles: 0 the Newton step, 1 the Picard step, 2 a fraction of the first */
    int cycle_sign;                 /* cycles: sign of det(dR/dy) at the accepted guess */
    double *scratch;                /* cycles: Newton system and the members' gains (see cycle.c) */
} Stepper;

/* logs.c: acquire a member's log arrays of `rows` rows from the tuple `logs`; release them. */
int member_logs_init(Member *mb, PyObject *logs, int rows);
void member_logs_release(Member *mb);
PyObject *Stepper_log(Stepper *self, PyObject *const *args, Py_ssize_t nargs);

/* stepping.c: the methods of one evaluation and one step. */
PyObject *Stepper_stage(Stepper *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *Stepper_laws(Stepper *self, PyObject *const *args, Py_ssize_t nargs);
PyObject *Stepper_derivative(Stepper *self, PyObject *arg);
PyObject *Stepper_advance(Stepper *self, PyObject *Py_UNUSED(ignored));
/* Task velocity J qd and acceleration Jdot qd (+ J qdd when qdd is not NULL) of member mb, from its
   law's last evaluation. */
void member_task_motion(Member *mb, const double *qd, const double *qdd, double *xd, double *xdd);

/* cycle.c: the Newton solve of a cyclic block; the size of `scratch` it needs. */
PyObject *Stepper_cycle(Stepper *self, PyObject *const *args, Py_ssize_t nargs);
size_t cycle_scratch_size(const Stepper *self, int max_m);
extern PyTypeObject StepperType;

/* ------------------------------------------------------------------ the adaptive law's estimates (estimates.c) */

/* A parameter set Theta's arrays (estimates.c's comment): K bodies, nj joint terms, the relative
   tolerance F. */
typedef struct {
    long K, nj;
    double F;
    const double *maps, *spheres, *masses, *upper;
} ParameterArrays;

/* The cuts of the constraints theta violates, into `cuts` (rows of CUT_WIDTH); their number. */
long parameter_cuts_of(const ParameterArrays *set, const double *theta, double near_null, double *cuts);
/* The arguments K, joints, tolerance of a call with `expected` arguments, and its buffers theta,
   maps, spheres, masses, upper and a writable `last`: 0, or -1 with an exception set. */
int parameter_sizes(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t expected, const char *usage, long *K,
                    long *nj, double *F);
int parameter_buffers(PyObject *const *arrays, long K, long nj, Py_ssize_t last, const char *last_name, Buffer b[6]);
PyObject *kernel_parameter_check(PyObject *module, PyObject *const *args, Py_ssize_t nargs);
PyObject *kernel_parameter_cuts(PyObject *module, PyObject *const *args, Py_ssize_t nargs);
PyObject *kernel_least_squares_step(PyObject *module, PyObject *const *args, Py_ssize_t nargs);

/* projection.c: the gain-metric projection onto cuts, and onto Theta by cutting planes. */
PyObject *kernel_cut_projection(PyObject *module, PyObject *const *args, Py_ssize_t nargs);
PyObject *kernel_parameter_projection(PyObject *module, PyObject *const *args, Py_ssize_t nargs);

#pragma GCC visibility pop

#endif
