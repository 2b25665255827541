/* The module `robot_containment.kernel._kernel`: its types, `layout()` and the constants of the
   kernel (limits, modes, acceleration kinds, status bits, DIVERGED, CYCLE_MIN_STEP), which binding.py
   re-exports. */
#include "kernel.h"

static PyMethodDef module_methods[] = {
    {"layout", (PyCFunction)(void (*)(void))kernel_layout, METH_FASTCALL,
     "layout(dof, task_dim, frames) -> the output fields, buffer sizes and log names"},
    {"parameter_check", (PyCFunction)(void (*)(void))kernel_parameter_check, METH_FASTCALL,
     "parameter_check(bodies, joints, tolerance, theta, maps, spheres, masses, upper, found) -> violated constraints"},
    {"parameter_cuts", (PyCFunction)(void (*)(void))kernel_parameter_cuts, METH_FASTCALL,
     "parameter_cuts(bodies, joints, tolerance, near_null, theta, maps, spheres, masses, upper, cuts) -> cuts written"},
    {"cut_projection", (PyCFunction)(void (*)(void))kernel_cut_projection, METH_FASTCALL,
     "cut_projection(gain, cuts, y, x, lam) -> converged: the gain-metric projection of y onto the cuts"},
    {"parameter_projection", (PyCFunction)(void (*)(void))kernel_parameter_projection, METH_FASTCALL,
     "parameter_projection(bodies, joints, tolerance, near_null, active, rounds, y, maps, spheres, masses, upper, x, "
     "gain, kept, count) -> the kept cuts' number, or -1: the projection onto the parameter set by cutting planes"},
    {"least_squares_step", (PyCFunction)(void (*)(void))kernel_least_squares_step, METH_FASTCALL,
     "least_squares_step(gain, theta, row, target, noise): the recursive least-squares step, in place"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef kernel_module = {
    PyModuleDef_HEAD_INIT, "_kernel", "The compiled law and team integrator of robot_containment.", -1,
    module_methods,
};

static const struct {
    const char *name;
    long value;
} INT_CONSTANTS[] = {
    {"STATUS_DAMPED", STATUS_DAMPED},
    {"STATUS_NONFINITE", STATUS_NONFINITE},
    {"STATUS_SINGULAR", STATUS_SINGULAR},
    {"STATUS_LIMIT", STATUS_LIMIT},
    {"STATUS_CALLBACK", STATUS_CALLBACK},
    {"STATUS_SPEED", STATUS_SPEED},
    {"MODE_CONTINUOUS", MODE_CONTINUOUS},
    {"MODE_CONTROL", MODE_CONTROL},
    {"MODE_HOLD", MODE_HOLD},
    {"ACCELERATION_MODEL", ACCELERATION_MODEL},
    {"ACCELERATION_OMIT", ACCELERATION_OMIT},
    {"ACCELERATION_ESTIMATED", ACCELERATION_ESTIMATED},
    {"MAX_FRAMES", MAX_FRAMES},
    {"MAX_TASK", MAX_TASK},
    {"MAX_MEMBERS", MAX_MEMBERS},
    {"MAX_NEIGHBOURS", MAX_NEIGHBOURS},
    {"MAX_STAGES", MAX_STAGES},
    {"CUT_WIDTH", CUT_WIDTH},
    {"CUTS_PER_BODY", CUTS_PER_BODY},
};

static const struct {
    const char *name;
    double value;
} FLOAT_CONSTANTS[] = {
    {"DIVERGED", DIVERGED},
    {"CYCLE_MIN_STEP", CYCLE_MIN_STEP},
};

static int add_constants(PyObject *module)
{
    for (size_t k = 0; k < sizeof(INT_CONSTANTS) / sizeof(INT_CONSTANTS[0]); k++)
        if (PyModule_AddIntConstant(module, INT_CONSTANTS[k].name, INT_CONSTANTS[k].value) < 0)
            return -1;
    for (size_t k = 0; k < sizeof(FLOAT_CONSTANTS) / sizeof(FLOAT_CONSTANTS[0]); k++) {
        PyObject *value = PyFloat_FromDouble(FLOAT_CONSTANTS[k].value);
        if (value == NULL || PyModule_AddObject(module, FLOAT_CONSTANTS[k].name, value) < 0) {
            Py_XDECREF(value);
            return -1;
        }
    }
    return 0;
}

PyMODINIT_FUNC PyInit__kernel(void)
{
    if (PyType_Ready(&LawType) < 0 || PyType_Ready(&StepperType) < 0 || PyType_Ready(&TaskMapKernelType) < 0)
        return NULL;
    PyObject *module = PyModule_Create(&kernel_module);
    if (module == NULL)
        return NULL;
    Py_INCREF(&LawType);
    Py_INCREF(&StepperType);
    Py_INCREF(&TaskMapKernelType);
    if (PyModule_AddObject(module, "TaskMapKernel", (PyObject *)&TaskMapKernelType) < 0 ||
        PyModule_AddObject(module, "Law", (PyObject *)&LawType) < 0 ||
        PyModule_AddObject(module, "Stepper", (PyObject *)&StepperType) < 0 || add_constants(module) < 0) {
        Py_DECREF(module);
        return NULL;
    }
    return module;
}
