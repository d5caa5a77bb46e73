/*
 * piezo_amp/_camp.c - the amplifier node's C safety logic (piezo_amp/c/amp_safety.c, double build) as a
 * CPython extension, for the parity tests against piezo_amp/safety.py (tests/test_amp_safety.py).
 *
 * AmpSafety(command_timeout_us, status_timeout_cmds=30) holds one amp_safety_params_t / _state_t / _inputs_t / _outputs_t and
 * exposes the C functions one to one; snapshot() returns every state and output field in the order of
 * piezo_amp.backend.SNAPSHOT_FIELDS, so a test compares the two backends with one ==. Arguments are
 * checked (ranges of the C types) before any state changes.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stdint.h>
#include <string.h>

#include "c/amp_safety.h"

#ifndef ABS_CAMP_SOURCE_HASH
#define ABS_CAMP_SOURCE_HASH ""
#endif

#define N AMP_SAFETY_N_CHANNELS

typedef struct {
    PyObject_HEAD
    amp_safety_params_t params;
    amp_safety_state_t state;
    amp_safety_inputs_t inputs;
    amp_safety_outputs_t outputs;
} AmpSafetyObject;

static int as_u32(PyObject *o, uint32_t *out, const char *what)
{
    unsigned long long v = PyLong_AsUnsignedLongLong(o);
    if (v == (unsigned long long)-1 && PyErr_Occurred()) {
        PyErr_Format(PyExc_ValueError, "%s must be an integer in 0..2**32-1", what);
        return -1;
    }
    if (v > 0xFFFFFFFFull) {
        PyErr_Format(PyExc_ValueError, "%s must be an integer in 0..2**32-1", what);
        return -1;
    }
    *out = (uint32_t)v;
    return 0;
}

/* The sequence as a fast sequence of exactly 4 items (FL, FR, RL, RR), or NULL with the error set. */
static PyObject *four_items(PyObject *seq, const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast != NULL && PySequence_Fast_GET_SIZE(fast) != (Py_ssize_t)N) {
        Py_DECREF(fast);
        PyErr_Format(PyExc_ValueError, "%s must have 4 items (FL, FR, RL, RR)", what);
        return NULL;
    }
    return fast;
}

/* Four floats of a sequence; out is written only when all four convert. */
static int read4_doubles(PyObject *seq, double out[N], const char *what)
{
    double tmp[N];
    Py_ssize_t i;
    PyObject *fast = four_items(seq, what);
    if (fast == NULL) {
        return -1;
    }
    for (i = 0; i < (Py_ssize_t)N; i++) {
        tmp[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(fast, i));
        if (tmp[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    memcpy(out, tmp, sizeof(tmp));
    return 0;
}

/* Four integers in lo..hi; out is written only when all four convert. */
static int read4_ints(PyObject *seq, long out[N], long lo, long hi, const char *what)
{
    long tmp[N];
    Py_ssize_t i;
    PyObject *fast = four_items(seq, what);
    if (fast == NULL) {
        return -1;
    }
    for (i = 0; i < (Py_ssize_t)N; i++) {
        tmp[i] = PyLong_AsLong(PySequence_Fast_GET_ITEM(fast, i));
        if ((tmp[i] == -1 && PyErr_Occurred()) || tmp[i] < lo || tmp[i] > hi) {
            if (!PyErr_Occurred()) {
                PyErr_Format(PyExc_ValueError, "%s items must be in %ld..%ld", what, lo, hi);
            }
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    memcpy(out, tmp, sizeof(tmp));
    return 0;
}

static int amp_init(AmpSafetyObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"command_timeout_us", "status_timeout_cmds", NULL};
    PyObject *timeout;
    PyObject *status_timeout = NULL;
    uint32_t t;
    uint32_t st = 30u;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O|O", kwlist, &timeout, &status_timeout)) {
        return -1;
    }
    if (as_u32(timeout, &t, "command_timeout_us") < 0) {
        return -1;
    }
    if (t == 0u || t >= 0x80000000u) {
        PyErr_SetString(PyExc_ValueError, "command_timeout_us must be an integer in 1..2147483647 us");
        return -1;
    }
    if (status_timeout != NULL && (!PyLong_Check(status_timeout) ||
                                   as_u32(status_timeout, &st, "status_timeout_cmds") < 0 || st == 0u ||
                                   st > 0xFFFFu)) {
        PyErr_Clear();
        PyErr_SetString(PyExc_ValueError, "status_timeout_cmds must be an integer in 1..65535");
        return -1;
    }
    memset(&self->state, 0, sizeof(self->state));
    memset(&self->inputs, 0, sizeof(self->inputs));
    memset(&self->outputs, 0, sizeof(self->outputs));
    self->params.command_timeout_us = t;
    self->params.status_timeout_cmds = st;
    amp_safety_init(&self->state, 0u);
    return 0;
}

static PyObject *amp_reset(AmpSafetyObject *self, PyObject *arg)
{
    uint32_t now;
    if (as_u32(arg, &now, "now_us") < 0) {
        return NULL;
    }
    amp_safety_init(&self->state, now);
    Py_RETURN_NONE;
}

static PyObject *amp_on_command(AmpSafetyObject *self, PyObject *args)
{
    PyObject *status_o, *volt_o, *mode_o, *now_o;
    long status;
    double volts[N];
    long modes[N];
    amp_real_t v[N];
    bool m[N];
    uint32_t now, i;
    if (!PyArg_ParseTuple(args, "OOOO", &status_o, &volt_o, &mode_o, &now_o)) {
        return NULL;
    }
    status = PyLong_AsLong(status_o);
    if (status == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (status < 0 || status > 0xFF) {
        PyErr_SetString(PyExc_ValueError, "an E2E status is one byte (dbc.e2e.E2EStatus)");
        return NULL;
    }
    if (read4_doubles(volt_o, volts, "voltage_v") < 0 || read4_ints(mode_o, modes, 0, 1, "modulate") < 0 ||
        as_u32(now_o, &now, "now_us") < 0) {
        return NULL;
    }
    for (i = 0u; i < N; i++) {
        v[i] = volts[i];
        m[i] = modes[i] != 0;
    }
    return PyBool_FromLong(
        amp_safety_on_command(&self->params, &self->state, (abs_e2e_status_t)status, v, m, now) ? 1 : 0);
}

static PyObject *amp_on_status(AmpSafetyObject *self, PyObject *args)
{
    PyObject *status_o, *req_o;
    long status, req;
    if (!PyArg_ParseTuple(args, "OO", &status_o, &req_o)) {
        return NULL;
    }
    status = PyLong_AsLong(status_o);
    if (status == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (status < 0 || status > 0xFF) {
        PyErr_SetString(PyExc_ValueError, "an E2E status is one byte (dbc.e2e.E2EStatus)");
        return NULL;
    }
    req = PyLong_AsLong(req_o);
    if ((req == -1 && PyErr_Occurred()) || req < 0 || req > 1) {
        PyErr_Clear();
        PyErr_SetString(PyExc_ValueError, "discharge_request must be 0 or 1");
        return NULL;
    }
    return PyBool_FromLong(amp_safety_on_status(&self->state, (abs_e2e_status_t)status, req != 0) ? 1 : 0);
}

static PyObject *amp_step(AmpSafetyObject *self, PyObject *args)
{
    PyObject *now_o, *fault_o, *limit_o;
    long faults[N];
    double limits[N];
    uint32_t now, i;
    if (!PyArg_ParseTuple(args, "OOO", &now_o, &fault_o, &limit_o)) {
        return NULL;
    }
    if (as_u32(now_o, &now, "now_us") < 0 || read4_ints(fault_o, faults, 0, 15, "stage_fault") < 0 ||
        read4_doubles(limit_o, limits, "stage_limit_v") < 0) {
        return NULL;
    }
    self->inputs.now_us = now;
    for (i = 0u; i < N; i++) {
        self->inputs.stage_fault[i] = (uint8_t)faults[i];
        self->inputs.stage_limit_v[i] = limits[i];
    }
    amp_safety_step(&self->params, &self->state, &self->inputs, &self->outputs);
    Py_RETURN_NONE;
}

/* (last_command_us, timed_out, voltage_v, modulate, accepted, rejected, discharge_requested,
 *  cmds_since_status, status_lost, discharge,
 *  out.enable, out.discharge, out.voltage_v, out.modulate, out.amp_state, out.fault, out.timed_out) */
static PyObject *amp_snapshot(AmpSafetyObject *self, PyObject *Py_UNUSED(ignored))
{
    const amp_safety_state_t *s = &self->state;
    const amp_safety_outputs_t *o = &self->outputs;
    return Py_BuildValue(
        "(kN(dddd)(NNNN)kkNiNNNN(dddd)(NNNN)i(iiii)N)", (unsigned long)s->last_command_us,
        PyBool_FromLong(s->timed_out), s->voltage_v[0], s->voltage_v[1], s->voltage_v[2], s->voltage_v[3],
        PyBool_FromLong(s->modulate[0]), PyBool_FromLong(s->modulate[1]), PyBool_FromLong(s->modulate[2]),
        PyBool_FromLong(s->modulate[3]), (unsigned long)s->accepted, (unsigned long)s->rejected,
        PyBool_FromLong(s->discharge_requested), (int)s->cmds_since_status, PyBool_FromLong(s->status_lost),
        PyBool_FromLong(s->discharge), PyBool_FromLong(o->enable), PyBool_FromLong(o->discharge), o->voltage_v[0],
        o->voltage_v[1], o->voltage_v[2], o->voltage_v[3], PyBool_FromLong(o->modulate[0]),
        PyBool_FromLong(o->modulate[1]), PyBool_FromLong(o->modulate[2]), PyBool_FromLong(o->modulate[3]),
        (int)o->amp_state, (int)o->fault[0], (int)o->fault[1], (int)o->fault[2], (int)o->fault[3],
        PyBool_FromLong(o->timed_out));
}

static PyMethodDef amp_methods[] = {
    {"init", (PyCFunction)amp_reset, METH_O, "amp_safety_init(state, now_us)"},
    {"on_command", (PyCFunction)amp_on_command, METH_VARARGS,
     "on_command(status, voltage_v, modulate, now_us) -> accepted (amp_safety_on_command)"},
    {"on_status", (PyCFunction)amp_on_status, METH_VARARGS,
     "on_status(status, discharge_request) -> accepted (amp_safety_on_status)"},
    {"step", (PyCFunction)amp_step, METH_VARARGS, "step(now_us, stage_fault, stage_limit_v) (amp_safety_step)"},
    {"snapshot", (PyCFunction)amp_snapshot, METH_NOARGS, "every state and output field (SNAPSHOT_FIELDS)"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject AmpSafetyType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "piezo_amp._camp.AmpSafety",
    .tp_doc = PyDoc_STR("amp_safety_t state, inputs and outputs of one amplifier node (C, double)"),
    .tp_basicsize = sizeof(AmpSafetyObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)amp_init,
    .tp_methods = amp_methods,
};

static PyObject *limit_command(PyObject *Py_UNUSED(module), PyObject *args)
{
    double cmd, held, lo, hi, lim;
    if (!PyArg_ParseTuple(args, "ddddd", &cmd, &held, &lo, &hi, &lim)) {
        return NULL;
    }
    return PyFloat_FromDouble(amp_safety_limit_command(cmd, held, lo, hi, lim));
}

static PyMethodDef module_methods[] = {
    {"limit_command", limit_command, METH_VARARGS,
     "limit_command(cmd_v, held_v, voltage_min_v, voltage_max_v, limit_v) (amp_safety_limit_command)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef camp_module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "piezo_amp._camp",
    .m_doc = "The amplifier node's safety logic in C (amp_safety.c).",
    .m_size = -1,
    .m_methods = module_methods,
};

PyMODINIT_FUNC PyInit__camp(void)
{
    PyObject *m;
    if (PyType_Ready(&AmpSafetyType) < 0) {
        return NULL;
    }
    m = PyModule_Create(&camp_module);
    if (m == NULL) {
        return NULL;
    }
    if (PyModule_AddObjectRef(m, "AmpSafety", (PyObject *)&AmpSafetyType) < 0 ||
        PyModule_AddStringConstant(m, "SOURCE_HASH", ABS_CAMP_SOURCE_HASH) < 0 ||
        PyModule_AddStringConstant(m, "REAL", "float64") < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
