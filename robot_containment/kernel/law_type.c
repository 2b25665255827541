/* The Python type `Law`: one robot's law over its Pinocchio data and the controller's constants (the spec binding.py builds). */
#include "kernel.h"

static int Law_init(Law *self, PyObject *args, PyObject *kwds)
{
    PyObject *spec;
    long n, m;
    if (!PyArg_ParseTuple(args, "O!", &PyDict_Type, &spec))
        return -1;
    if (get_int(spec, "dof", &n) < 0 || get_int(spec, "task_dim", &m) < 0)
        return -1;
    if (n < 1 || m < 1 || m > n || m > MAX_TASK) {
        PyErr_SetString(PyExc_ValueError, "kernel: need 1 <= task_dim <= dof and task_dim <= 16");
        return -1;
    }
    self->n = (int)n;
    self->m = (int)m;
    PyObject *task = item(spec, "task");
    if (task == NULL || !PyDict_Check(task)) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_TypeError, "kernel: 'task' must be a dict");
        return -1;
    }
    if (taskmap_init(&self->tm, task, (int)n) < 0)
        return -1;
    if (taskmap_dim(&self->tm) != m) {
        PyErr_SetString(PyExc_ValueError, "kernel: task map dimension differs from task_dim");
        return -1;
    }
    self->frames = self->tm.frames;
    if (acquire(item(spec, "M"), n * n, 'F', 0, &self->M, "M") < 0 ||
        acquire(item(spec, "C"), n * n, 'F', 0, &self->C, "C") < 0 ||
        acquire(item(spec, "g"), n, 'C', 0, &self->g, "g") < 0 ||
        acquire(item(spec, "friction"), 3 * n, 'C', 0, &self->friction, "friction") < 0 ||
        acquire(item(spec, "phi"), m, 'C', 0, &self->phi, "phi") < 0 ||
        acquire(item(spec, "lam"), m, 'C', 0, &self->lam, "lam") < 0 ||
        acquire(item(spec, "b"), m, 'C', 0, &self->b, "b") < 0 ||
        acquire(item(spec, "sigma"), n, 'C', 0, &self->sigma, "sigma") < 0 ||
        acquire(item(spec, "limits"), n, 'C', 0, &self->limits, "limits") < 0 ||
        acquire(item(spec, "H"), n * n, 'C', 0, &self->H, "H") < 0 ||
        acquire(item(spec, "c"), n, 'C', 0, &self->c, "c") < 0 ||
        acquire(item(spec, "psi_extra"), 2 * n, 'C', 0, &self->psi_extra, "psi_extra") < 0 ||
        acquire(item(spec, "guard_lower"), n, 'C', 0, &self->guard_lower, "guard_lower") < 0 ||
        acquire(item(spec, "guard_upper"), n, 'C', 0, &self->guard_upper, "guard_upper") < 0 ||
        acquire(item(spec, "guard_gain"), n, 'C', 0, &self->guard_gain, "guard_gain") < 0 ||
        acquire(item(spec, "guard_speed"), n, 'C', 0, &self->guard_speed, "guard_speed") < 0 ||
        acquire(item(spec, "user_e"), m, 'C', 1, &self->user_e, "user_e") < 0 ||
        acquire(item(spec, "user_p"), 2 * m, 'C', 0, &self->user_p, "user_p") < 0 ||
        acquire(item(spec, "out"), out_size((int)n, (int)m), 'C', 1, &self->out, "out") < 0 ||
        acquire(item(spec, "work"), work_size((int)n, (int)m, self->frames), 'C', 1, &self->work, "work") < 0 ||
        acquire(item(spec, "in_q"), n, 'C', 1, &self->in_q, "in_q") < 0 ||
        acquire(item(spec, "in_qd"), n, 'C', 1, &self->in_qd, "in_qd") < 0 ||
        acquire(item(spec, "in_ref"), 3 * m, 'C', 1, &self->in_ref, "in_ref") < 0)
        return -1;
    if (get_double(spec, "mu_max2", &self->mu_max2) < 0 || get_double(spec, "det_threshold", &self->det_threshold) < 0)
        return -1;
    PyObject *callback = item(spec, "nonlinearity");
    if (callback == NULL)
        return -1;
    if (callback != Py_None) {
        if (!PyCallable_Check(callback)) {
            PyErr_SetString(PyExc_TypeError, "kernel: 'nonlinearity' must be callable or None");
            return -1;
        }
        Py_INCREF(callback);
        self->nonlinearity = callback;
    }
    const double *lo = PTR(self->guard_lower), *hi = PTR(self->guard_upper);
    self->guard_on = 0;
    for (int j = 0; j < n; j++)
        if (isfinite(lo[j]) || isfinite(hi[j]))
            self->guard_on = 1;
    self->speed_on = 0;
    for (int j = 0; j < n; j++)
        if (isfinite(PTR(self->guard_speed)[j]))
            self->speed_on = 1;
    return 0;
}

static void Law_dealloc(Law *self)
{
    taskmap_release(&self->tm);
    Buffer *buffers[] = {&self->M, &self->C, &self->g, &self->friction, &self->phi, &self->lam, &self->b, &self->sigma,
                         &self->limits, &self->H, &self->c, &self->psi_extra, &self->guard_lower,
                         &self->guard_upper, &self->guard_gain, &self->guard_speed, &self->user_e, &self->user_p,
                         &self->out, &self->work, &self->in_q, &self->in_qd, &self->in_ref};
    for (size_t k = 0; k < sizeof(buffers) / sizeof(buffers[0]); k++)
        release(buffers[k]);
    Py_XDECREF(self->nonlinearity);
    Py_TYPE(self)->tp_free((PyObject *)self);
}


static PyObject *Law_bind(Law *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 5) {
        PyErr_SetString(PyExc_TypeError, "bind(q, qd, x_ref, xd_ref, xdd_ref)");
        return NULL;
    }
    double *targets[5] = {PTR(self->in_q), PTR(self->in_qd), PTR(self->in_ref), PTR(self->in_ref) + self->m,
                          PTR(self->in_ref) + 2 * self->m};
    const Py_ssize_t sizes[5] = {self->n, self->n, self->m, self->m, self->m};
    for (int k = 0; k < 5; k++) {
        Py_buffer view;
        if (PyObject_GetBuffer(args[k], &view, PyBUF_FORMAT | PyBUF_C_CONTIGUOUS) < 0) {
            PyErr_Clear();
            return PyLong_FromLong(k + 1);
        }
        const char *f = view.format;
        const int ok = f != NULL && (strcmp(f, "d") == 0 || strcmp(f, "<d") == 0 || strcmp(f, "=d") == 0) &&
                       view.ndim == 1 && view.len == sizes[k] * 8;
        if (ok)
            memcpy(targets[k], view.buf, view.len);
        PyBuffer_Release(&view);
        if (!ok)
            return PyLong_FromLong(k + 1);
    }
    return PyLong_FromLong(0);
}

/* Law.evaluate() -> status bits: the law at the bound inputs (the user path). */
static PyObject *Law_evaluate(Law *self, PyObject *Py_UNUSED(ignored))
{
    const int status = law_eval(self, PTR(self->in_q), PTR(self->in_qd), PTR(self->in_ref), 1, NULL);
    if (status < 0)
        return NULL;
    return PyLong_FromLong(status);
}

static PyMethodDef Law_methods[] = {
    {"bind", (PyCFunction)(void (*)(void))Law_bind, METH_FASTCALL, "Copy the inputs into the law's buffers."},
    {"evaluate", (PyCFunction)Law_evaluate, METH_NOARGS, "Evaluate the law at the bound inputs."},
    {NULL, NULL, 0, NULL},
};

PyTypeObject LawType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "robot_containment.kernel._kernel.Law",
    .tp_basicsize = sizeof(Law),
    .tp_dealloc = (destructor)Law_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "The control law of one robot over Pinocchio's live buffers (see binding.py).",
    .tp_methods = Law_methods,
    .tp_init = (initproc)Law_init,
    .tp_new = PyType_GenericNew,
};
