/*
 * controller/c/_pyarg.h - CPython argument glue shared by the host extensions of the ECU's C
 * (controller/c/_cnode.c, controller/safety/_csafety.c): a Python int as int64_t, a Python float as double,
 * with CPython's own error (TypeError / OverflowError) left set on failure. Host only (needs Python.h
 * first); not board code.
 */
#ifndef ABS_PYARG_H
#define ABS_PYARG_H

#include <stdint.h>

/* *out = the int obj; 0, or -1 with the Python error set. */
static inline int pyarg_i64(PyObject *obj, int64_t *out)
{
    const long long x = PyLong_AsLongLong(obj);
    if (x == -1 && PyErr_Occurred()) {
        return -1;
    }
    *out = (int64_t)x;
    return 0;
}

/* *out = the float obj (any object with __float__ / __index__); 0, or -1 with the Python error set. */
static inline int pyarg_double(PyObject *obj, double *out)
{
    const double d = PyFloat_AsDouble(obj);
    if (d == -1.0 && PyErr_Occurred()) {
        return -1;
    }
    *out = d;
    return 0;
}

#endif /* ABS_PYARG_H */
