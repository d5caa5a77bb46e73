/*
 * controller/safety/_csafety.c - host backend of the ECU's safety logic: the board's C
 * (controller/safety/c/abs_*.c, real_t = double) as a CPython extension, selected through
 * controller.safety.backend (ABS_SAFETY_BACKEND).
 *
 * Python view of the C structs, with the attribute names of the Python reference (controller.safety):
 * ``RxChecker`` (abs_rx_checker_t), ``RxStatus`` (abs_rx_status_t), ``SafetyInputs``
 * (abs_safety_inputs_t), ``SafetyOutputs`` (abs_safety_outputs_t) and ``Supervisor`` (abs_supervisor_t)
 * own one struct each, in a private bytearray (its address never changes). Scalar fields are attributes;
 * array fields are memoryviews cast onto the struct's arrays, created once, so ``rx.wss_sna[i] = x``
 * writes straight into the struct the C reads. ``Supervisor.monitors`` / ``.dtcs`` / ``.modes`` are views
 * of the supervisor's sub-structs (the state words of Monitors, DtcMemory, ModeManager; private Python
 * names without the underscore). The per-frame and per-period entry points are one type check per
 * argument and the call into the board's C: no allocation.
 *
 * ``signals`` (the core's inputs) is read in place when it is the compiled core's ``Inputs`` (its
 * memoryviews are views of one abs_core_inputs_t, the same struct this file compiles against), and
 * copied field by field from any other object with the attributes of controller.core.types.Inputs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "../c/_pyarg.h"
#include "c/abs_dtc.h"
#include "c/abs_modes.h"
#include "c/abs_monitors.h"
#include "c/abs_rx.h"
#include "c/abs_supervisor.h"

#ifndef ABS_CSAFETY_SOURCE_HASH
#define ABS_CSAFETY_SOURCE_HASH ""
#endif
#define MODNAME "controller.safety._csafety"

#ifdef ABS_CORE_REAL_FLOAT
#error "the host safety extension is the double build (real_t = double): bit-identical to the reference"
#endif

/* ---------------------------------------------------------------------------------------------- */
/* Field tables                                                                                     */
/* ---------------------------------------------------------------------------------------------- */

typedef enum { K_REAL = 0, K_I8, K_U8, K_I16, K_I32, K_U32, K_I64, K_N_KINDS } kind_t;

static const char *const KIND_FORMATS[K_N_KINDS] = {"d", "b", "B", "h", "i", "I", "q"};
static const Py_ssize_t KIND_SIZES[K_N_KINDS] = {8, 1, 1, 2, 4, 4, 8};

_Static_assert(sizeof(real_t) == 8, "format d");
_Static_assert(sizeof(int) == 4 && sizeof(short) == 2 && sizeof(long long) == 8, "struct formats");

/* count: 1 scalar, > 1 fixed array, COUNT_SLOTS / COUNT_ENTRIES: sized by the struct's n_slots / n_entries */
#define COUNT_SLOTS (-1)
#define COUNT_ENTRIES (-2)

typedef struct {
    const char *name;
    Py_ssize_t offset;
    kind_t kind;
    Py_ssize_t count;
} field_t;

#define F(T, field, pyname, kind, count) {pyname, (Py_ssize_t)offsetof(T, field), kind, count}

static const field_t RX_FIELDS[] = {
    F(abs_rx_checker_t, timeout_ns, "timeout_ns", K_I64, COUNT_SLOTS),
    F(abs_rx_checker_t, last_ok_ns, "last_ok_ns", K_I64, COUNT_SLOTS),
    F(abs_rx_checker_t, seen, "seen", K_I8, COUNT_SLOTS),
    F(abs_rx_checker_t, sm, "sm", K_I8, COUNT_SLOTS),
    F(abs_rx_checker_t, ok_bits, "ok_bits", K_I8, COUNT_SLOTS),
    F(abs_rx_checker_t, err_bits, "err_bits", K_I8, COUNT_SLOTS),
    F(abs_rx_checker_t, bucket, "bucket", K_I8, COUNT_SLOTS),
    F(abs_rx_checker_t, accepted, "accepted", K_I64, COUNT_SLOTS),
    F(abs_rx_checker_t, rejected, "rejected", K_I64, COUNT_SLOTS),
    F(abs_rx_checker_t, crc_errors, "crc_errors", K_I64, COUNT_SLOTS),
    F(abs_rx_checker_t, dlc_errors, "dlc_errors", K_I64, COUNT_SLOTS),
    F(abs_rx_checker_t, counter_errors, "counter_errors", K_I64, COUNT_SLOTS),
    F(abs_rx_checker_t, lost, "lost", K_I64, COUNT_SLOTS),
};

static const field_t RXSTATUS_FIELDS[] = {
    F(abs_rx_status_t, wss_sna, "wss_sna", K_I8, 4), F(abs_rx_status_t, prs_sna, "prs_sna", K_I8, 4),
    F(abs_rx_status_t, acc_sna, "acc_sna", K_I8, 1), F(abs_rx_status_t, mc_sna, "mc_sna", K_I8, 1),
    F(abs_rx_status_t, amp_fault_code, "amp_fault_code", K_I8, 4),
};

static const field_t SIN_FIELDS[] = {
    F(abs_safety_inputs_t, now_ns, "now_ns", K_I64, 1), F(abs_safety_inputs_t, ready, "ready", K_U8, 1),
    F(abs_safety_inputs_t, deadline_misses, "deadline_misses", K_I64, 1),
    F(abs_safety_inputs_t, stalls, "stalls", K_I64, 1),
    F(abs_safety_inputs_t, can_state, "can_state", K_U8, 1),
    F(abs_safety_inputs_t, reset_cause, "reset_cause", K_U8, 1),
};

static const field_t SOUT_FIELDS[] = {
    F(abs_safety_outputs_t, mode, "mode", K_I32, 1), F(abs_safety_outputs_t, lamp, "lamp", K_I32, 1),
    F(abs_safety_outputs_t, discharge, "discharge", K_I32, 1),
    F(abs_safety_outputs_t, wheel_failed, "wheel_failed", K_I8, 4),
    F(abs_safety_outputs_t, accel_failed, "accel_failed", K_I32, 1),
    F(abs_safety_outputs_t, active_dtcs, "active_dtcs", K_I32, 1),
    F(abs_safety_outputs_t, last_dtc, "last_dtc", K_U32, 1),
    F(abs_safety_outputs_t, last_dtc_status, "last_dtc_status", K_I32, 1),
};

static const field_t SUP_FIELDS[] = {
    F(abs_supervisor_t, internal_error, "internal_error", K_U8, 1),
    F(abs_supervisor_t, stall_armed, "stall_armed", K_U8, 1),
};

#define M(field, kind, count) F(abs_monitors_t, field, #field, kind, count)
static const field_t MON_FIELDS[] = {
    M(wheel_accel_max_radps2, K_REAL, 1), M(wheel_erratic_radps2, K_REAL, 1), M(w_max_radps, K_REAL, 1),
    M(pitch_rad, K_REAL, 1),
    M(a_mod, K_REAL, 1), M(a_pt, K_REAL, 1),
    M(ws_prev, K_REAL, 4), M(ws_prev_ns, K_I64, 4), M(erratic_n, K_I8, 4), M(erratic_last_ns, K_I64, 4),
    M(erratic_hit, K_I8, 4), M(zero_since_ns, K_I64, 4), M(fast_since_ns, K_I64, 4),
    M(prs_bad_since_ns, K_I64, 4), M(p_hat, K_REAL, 4), M(p_init, K_I8, 1), M(p_cmd, K_REAL, 4),
    M(stk_ref_pa, K_REAL, 4), M(stk_lo_pa, K_REAL, 4), M(stk_hi_pa, K_REAL, 4), M(stk_since_ns, K_I64, 4),
    M(track_bad, K_I8, 4),
    M(track_fail, K_I8, 4), M(cmd_hist, K_REAL, 4 * ABS_MON_CMD_HISTORY), M(cmd_mod, K_I8, 4),
    M(cmd_idx, K_I32, 1), M(dl_prev, K_I64, 1), M(dl_run, K_I64, 1), M(stalls_prev, K_I64, 1),
};

#define D(field, kind, count) F(abs_dtc_memory_t, field, #field, kind, count)
static const field_t DTC_FIELDS[] = {
    D(n_entries, K_U8, 1), D(confirm_periods, K_I64, 1), D(kind, K_U8, COUNT_ENTRIES),
    D(index, K_I8, COUNT_ENTRIES), D(number, K_U32, COUNT_ENTRIES), D(step, K_I16, COUNT_ENTRIES),
    D(reaction, K_I8, COUNT_ENTRIES), D(latch_cfg, K_I8, COUNT_ENTRIES), D(wheel_of, K_I8, COUNT_ENTRIES),
    D(fdc, K_I16, COUNT_ENTRIES), D(status, K_U8, COUNT_ENTRIES), D(latched, K_I8, COUNT_ENTRIES),
    D(failed_periods, K_I64, COUNT_ENTRIES), D(first_failed_ns, K_I64, COUNT_ENTRIES),
    D(raw, K_I8, COUNT_ENTRIES), D(last_dtc, K_U32, 1), D(last_dtc_status, K_I32, 1), D(last_e, K_I32, 1),
    D(active_dtcs, K_I32, 1),
};

static const field_t MODES_FIELDS[] = {
    F(abs_mode_manager_t, mode, "mode", K_I32, 1),
    F(abs_mode_manager_t, failsafe_latched, "failsafe_latched", K_I32, 1),
};

/* The calibration the monitors read, in abs_safety_params_t order (controller.safety.backend builds the
 * values from ControllerParams with these names; plant fields live in ControllerParams.plant). */
static const char *const PARAM_NAMES[] = {
    "period_s", "max_pressure_pa", "max_speed_mps", "max_accel_mps2", "plant.mass_kg", "plant.l_front_m",
    "plant.l_rear_m", "plant.h_cg_m", "plant.g_mps2", "plant.wheel_radius_m", "plant.wheel_inertia_kgm2",
    "plant.brake_gain_nm_per_pa", "plant.valve_gain_pa_per_v", "plant.valve_offset_pa", "plant.eta_b",
    "plant.valve_tau_s", "wss_teeth",
};
#define N_PARAMS ((Py_ssize_t)(sizeof(PARAM_NAMES) / sizeof(PARAM_NAMES[0])))
_Static_assert(sizeof(abs_safety_params_t) == sizeof(PARAM_NAMES) / sizeof(PARAM_NAMES[0]) * sizeof(real_t),
               "PARAM_NAMES lists every field of abs_safety_params_t, in order");

#define N_OF(a) ((Py_ssize_t)(sizeof(a) / sizeof((a)[0])))
#define MAX_VIEWS 24

/* ---------------------------------------------------------------------------------------------- */
/* Scalar load / store                                                                              */
/* ---------------------------------------------------------------------------------------------- */

static PyObject *load(const char *base, const field_t *f)
{
    const char *at = base + f->offset;
    switch (f->kind) {
    case K_REAL: {
        real_t v;
        memcpy(&v, at, sizeof v);
        return PyFloat_FromDouble(v);
    }
    case K_I8: return PyLong_FromLong((long)*(const int8_t *)at);
    case K_U8: return PyLong_FromLong((long)*(const uint8_t *)at);
    case K_I16: { int16_t v; memcpy(&v, at, sizeof v); return PyLong_FromLong((long)v); }
    case K_I32: { int32_t v; memcpy(&v, at, sizeof v); return PyLong_FromLong((long)v); }
    case K_U32: { uint32_t v; memcpy(&v, at, sizeof v); return PyLong_FromUnsignedLong((unsigned long)v); }
    default: { int64_t v; memcpy(&v, at, sizeof v); return PyLong_FromLongLong((long long)v); }
    }
}

/* deliberate duplicate: CPython struct-field glue, the same in controller/core/_ccore.c and controller/safety/_csafety.c (separately built extensions share no C; one shared glue header is the follow-up) */
static int store(char *base, const field_t *f, PyObject *value)
{
    char *at = base + f->offset;
    if (value == NULL) {
        PyErr_Format(PyExc_AttributeError, "%s cannot be deleted", f->name);
        return -1;
    }
    if (f->kind == K_REAL) {
        const double d = PyFloat_AsDouble(value);
        if (d == -1.0 && PyErr_Occurred()) {
            return -1;
        }
        memcpy(at, &d, sizeof d);
        return 0;
    }
    const long long x = PyLong_AsLongLong(value);
    if (x == -1 && PyErr_Occurred()) {
        return -1;
    }
    long long lo = INT64_MIN;
    long long hi = INT64_MAX;
    switch (f->kind) {
    case K_I8: lo = INT8_MIN; hi = INT8_MAX; break;
    case K_U8: lo = 0; hi = UINT8_MAX; break;
    case K_I16: lo = INT16_MIN; hi = INT16_MAX; break;
    case K_I32: lo = INT32_MIN; hi = INT32_MAX; break;
    case K_U32: lo = 0; hi = UINT32_MAX; break;
    default: break;
    }
    if (x < lo || x > hi) {
        PyErr_Format(PyExc_OverflowError, "%s is a %s field, got %lld", f->name, KIND_FORMATS[f->kind], x);
        return -1;
    }
    switch (f->kind) {
    case K_I8: { const int8_t v = (int8_t)x; memcpy(at, &v, 1); break; }
    case K_U8: { const uint8_t v = (uint8_t)x; memcpy(at, &v, 1); break; }
    case K_I16: { const int16_t v = (int16_t)x; memcpy(at, &v, 2); break; }
    case K_I32: { const int32_t v = (int32_t)x; memcpy(at, &v, 4); break; }
    case K_U32: { const uint32_t v = (uint32_t)x; memcpy(at, &v, 4); break; }
    default: { const int64_t v = (int64_t)x; memcpy(at, &v, 8); break; }
    }
    return 0;
}

/* ---------------------------------------------------------------------------------------------- */
/* Struct objects: one struct (or a sub-struct of another object's storage), views created once     */
/* ---------------------------------------------------------------------------------------------- */

typedef struct {
    const char *name;
    size_t size;
    const field_t *fields;
    Py_ssize_t n_fields;
} spec_t;

typedef struct {
    PyObject_HEAD
    PyObject *storage; /* bytearray holding the struct (or the owner's whole struct) */
    char *base;        /* this object's struct inside storage */
    const spec_t *spec;
    int ready;         /* initialised: the C may run on it */
    PyObject *views[MAX_VIEWS];
    PyObject *sub[3];  /* Supervisor: its monitors, dtcs and modes views */
} StructObject;

static const spec_t RX_SPEC = {"RxChecker", sizeof(abs_rx_checker_t), RX_FIELDS, N_OF(RX_FIELDS)};
static const spec_t RXSTATUS_SPEC = {"RxStatus", sizeof(abs_rx_status_t), RXSTATUS_FIELDS, N_OF(RXSTATUS_FIELDS)};
static const spec_t SIN_SPEC = {"SafetyInputs", sizeof(abs_safety_inputs_t), SIN_FIELDS, N_OF(SIN_FIELDS)};
static const spec_t SOUT_SPEC = {"SafetyOutputs", sizeof(abs_safety_outputs_t), SOUT_FIELDS, N_OF(SOUT_FIELDS)};
static const spec_t SUP_SPEC = {"Supervisor", sizeof(abs_supervisor_t), SUP_FIELDS, N_OF(SUP_FIELDS)};
static const spec_t MON_SPEC = {"Monitors", sizeof(abs_monitors_t), MON_FIELDS, N_OF(MON_FIELDS)};
static const spec_t DTC_SPEC = {"DtcMemory", sizeof(abs_dtc_memory_t), DTC_FIELDS, N_OF(DTC_FIELDS)};
static const spec_t MODES_SPEC = {"ModeManager", sizeof(abs_mode_manager_t), MODES_FIELDS, N_OF(MODES_FIELDS)};

static PyTypeObject RxCheckerType, RxStatusType, SafetyInputsType, SafetyOutputsType, SupervisorType,
    MonitorsType, DtcMemoryType, ModeManagerType;

static const spec_t *spec_of(PyTypeObject *type)
{
    if (PyType_IsSubtype(type, &RxCheckerType)) return &RX_SPEC;
    if (PyType_IsSubtype(type, &RxStatusType)) return &RXSTATUS_SPEC;
    if (PyType_IsSubtype(type, &SafetyInputsType)) return &SIN_SPEC;
    if (PyType_IsSubtype(type, &SafetyOutputsType)) return &SOUT_SPEC;
    if (PyType_IsSubtype(type, &SupervisorType)) return &SUP_SPEC;
    if (PyType_IsSubtype(type, &MonitorsType)) return &MON_SPEC;
    if (PyType_IsSubtype(type, &DtcMemoryType)) return &DTC_SPEC;
    return &MODES_SPEC;
}

static void clear_views(StructObject *self)
{
    for (int k = 0; k < MAX_VIEWS; k++) {
        Py_CLEAR(self->views[k]);
    }
}

/* (Re)build the memoryviews of the array fields; counts from the struct (n_slots / n_entries). */
static int make_views(StructObject *self)
{
    const spec_t *spec = self->spec;
    clear_views(self);
    PyObject *whole = PyMemoryView_FromObject(self->storage);
    if (whole == NULL) {
        return -1;
    }
    const Py_ssize_t at = self->base - PyByteArray_AS_STRING(self->storage);
    int k = 0;
    for (Py_ssize_t i = 0; i < spec->n_fields; i++) {
        const field_t *f = &spec->fields[i];
        Py_ssize_t n = f->count;
        if (n == 1) {
            continue;
        }
        if (n == COUNT_SLOTS) {
            n = (Py_ssize_t)((const abs_rx_checker_t *)(const void *)self->base)->n_slots;
        } else if (n == COUNT_ENTRIES) {
            n = (Py_ssize_t)((const abs_dtc_memory_t *)(const void *)self->base)->n_entries;
        }
        const Py_ssize_t start = at + f->offset;
        PyObject *part = PySequence_GetSlice(whole, start, start + n * KIND_SIZES[f->kind]);
        PyObject *view = part == NULL ? NULL : PyObject_CallMethod(part, "cast", "s", KIND_FORMATS[f->kind]);
        Py_XDECREF(part);
        if (view == NULL) {
            Py_DECREF(whole);
            return -1;
        }
        self->views[k++] = view;
    }
    Py_DECREF(whole);
    return 0;
}

static StructObject *alloc_struct(PyTypeObject *type, PyObject *storage, char *base)
{
    StructObject *self = (StructObject *)type->tp_alloc(type, 0);
    if (self == NULL) {
        return NULL;
    }
    self->spec = spec_of(type);
    if (storage == NULL) {
        self->storage = PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)self->spec->size);
        if (self->storage == NULL) {
            Py_DECREF(self);
            return NULL;
        }
        self->base = PyByteArray_AS_STRING(self->storage);
        memset(self->base, 0, self->spec->size);
    } else {
        self->storage = Py_NewRef(storage);
        self->base = base;
    }
    if (((uintptr_t)self->base % sizeof(double)) != 0u) {
        Py_DECREF(self);
        PyErr_SetString(PyExc_SystemError, "bytearray storage is not aligned for real_t");
        return NULL;
    }
    return self;
}

/* RxStatus(), SafetyInputs(), SafetyOutputs(): no arguments, start-up values. */
static PyObject *plain_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    const spec_t *spec = spec_of(type);
    if (PyTuple_GET_SIZE(args) != 0 || (kwds != NULL && PyDict_GET_SIZE(kwds) != 0)) {
        PyErr_Format(PyExc_TypeError, "%s() takes no arguments", spec->name);
        return NULL;
    }
    StructObject *self = alloc_struct(type, NULL, NULL);
    if (self == NULL) {
        return NULL;
    }
    if (spec == &RXSTATUS_SPEC) {
        abs_rx_status_init((abs_rx_status_t *)(void *)self->base);
    } else if (spec == &SIN_SPEC) {
        abs_safety_inputs_init((abs_safety_inputs_t *)(void *)self->base);
    } else {
        abs_safety_outputs_init((abs_safety_outputs_t *)(void *)self->base);
    }
    self->ready = 1;
    if (make_views(self) < 0) {
        Py_DECREF(self);
        return NULL;
    }
    return (PyObject *)self;
}

/* RxChecker / Supervisor: allocated by tp_new, filled by __init__. */
static PyObject *owner_new(PyTypeObject *type, PyObject *Py_UNUSED(args), PyObject *Py_UNUSED(kwds))
{
    return (PyObject *)alloc_struct(type, NULL, NULL);
}

static void struct_dealloc(StructObject *self)
{
    clear_views(self);
    for (int k = 0; k < 3; k++) {
        /* deliberate duplicate: CPython struct-field glue, the same in controller/core/_ccore.c and controller/safety/_csafety.c (separately built extensions share no C; one shared glue header is the follow-up) */
        Py_CLEAR(self->sub[k]);
    }
    Py_CLEAR(self->storage);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *struct_get(StructObject *self, void *closure)
{
    const field_t *f = (const field_t *)closure;
    if (f->count == 1) {
        return load(self->base, f);
    }
    const spec_t *spec = self->spec;
    int k = 0;
    for (Py_ssize_t i = 0; i < spec->n_fields && &spec->fields[i] != f; i++) {
        k += spec->fields[i].count != 1;
    }
    if (self->views[k] == NULL) {
        PyErr_Format(PyExc_RuntimeError, "%s is not initialised", spec->name);
        return NULL;
    }
    /* deliberate duplicate: CPython struct-field glue, the same in controller/core/_ccore.c and controller/safety/_csafety.c (separately built extensions share no C; one shared glue header is the follow-up) */
    return Py_NewRef(self->views[k]);
}

static int struct_set(StructObject *self, PyObject *value, void *closure)
{
    const field_t *f = (const field_t *)closure;
    if (f->count != 1) {
        PyErr_Format(PyExc_AttributeError, "%s is an array: assign its items (%s[i] = x)", f->name, f->name);
        return -1;
    }
    return store(self->base, f, value);
}

/* Getset tables are built at module init from the field tables (one entry per field + sentinel). */
static PyGetSetDef RX_GS[N_OF(RX_FIELDS) + 1];
static PyGetSetDef RXSTATUS_GS[N_OF(RXSTATUS_FIELDS) + 1];
static PyGetSetDef SIN_GS[N_OF(SIN_FIELDS) + 1];
static PyGetSetDef SOUT_GS[N_OF(SOUT_FIELDS) + 1];
static PyGetSetDef SUP_GS[N_OF(SUP_FIELDS) + 4];
static PyGetSetDef MON_GS[N_OF(MON_FIELDS) + 1];
static PyGetSetDef DTC_GS[N_OF(DTC_FIELDS) + 1];
static PyGetSetDef MODES_GS[N_OF(MODES_FIELDS) + 1];

static void fill_getset(PyGetSetDef *gs, const field_t *fields, Py_ssize_t n, int read_only)
{
    for (Py_ssize_t i = 0; i < n; i++) {
        gs[i].name = fields[i].name;
        gs[i].get = (getter)struct_get;
        gs[i].set = read_only ? NULL : (setter)struct_set;
        gs[i].doc = NULL;
        gs[i].closure = (void *)&fields[i];
    }
}

/* ---------------------------------------------------------------------------------------------- */
/* Argument helpers                                                                                 */
/* ---------------------------------------------------------------------------------------------- */

static void *struct_arg(PyObject *obj, PyTypeObject *type, const char *what)
{
    if (!PyObject_TypeCheck(obj, type) || !((StructObject *)obj)->ready) {
        PyErr_Format(PyExc_TypeError, "%s must be an initialised " MODNAME ".%s, got %.100s", what,
                     spec_of(type)->name, Py_TYPE(obj)->tp_name);
        return NULL;
    }
    return ((StructObject *)obj)->base;
}

static int index_arg(PyObject *obj, Py_ssize_t n, const char *what, uint32_t *out)
{
    const Py_ssize_t i = PyNumber_AsSsize_t(obj, PyExc_IndexError);
    if (i == -1 && PyErr_Occurred()) {
        return -1;
    }
    if (i < 0 || i >= n) {
        PyErr_Format(PyExc_IndexError, "%s %zd out of range 0..%zd", what, i, n - 1);
        return -1;
    }
    *out = (uint32_t)i;
    return 0;
}


/* n values of format fmt (itemsize bytes) from a buffer, else from a sequence of numbers. */
static int read_items(PyObject *obj, Py_ssize_t n, char fmt, void *out)
{
    Py_buffer b;
    const Py_ssize_t size = fmt == 'd' ? 8 : 1;
    if (PyObject_CheckBuffer(obj) && PyObject_GetBuffer(obj, &b, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) == 0) {
        const char *f = b.format != NULL ? b.format : "B";
        if (f[0] == '@' || f[0] == '=') {
            f++;
        }
        const int ok = b.itemsize == size && b.len >= n * size &&
                       (fmt == 'd' ? strcmp(f, "d") == 0 : (strcmp(f, "b") == 0 || strcmp(f, "B") == 0));
        if (ok) {
            memcpy(out, b.buf, (size_t)(n * size));
        }
        PyBuffer_Release(&b);
        if (ok) {
            return 0;
        }
    }
    PyErr_Clear();
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *item = PySequence_GetItem(obj, i);
        if (item == NULL) {
            return -1;
        }
        if (fmt == 'd') {
            const double d = PyFloat_AsDouble(item);
            Py_DECREF(item);
            if (d == -1.0 && PyErr_Occurred()) {
                return -1;
            }
            ((real_t *)out)[i] = d;
        } else {
            const long x = PyLong_AsLong(item);
            Py_DECREF(item);
            if (x == -1 && PyErr_Occurred()) {
                return -1;
            }
            if (x < INT8_MIN || x > UINT8_MAX) {
                PyErr_Format(PyExc_OverflowError, "item %zd out of range of a byte: %ld", i, x);
                return -1;
            }
            ((int8_t *)out)[i] = (int8_t)x;
        }
    }
    return 0;
}

/* The compiled core's Inputs in place (its memoryviews are views of one abs_core_inputs_t), else NULL. */
static abs_core_inputs_t *core_inputs_in_place(PyObject *ws)
{
    if (!PyMemoryView_Check(ws)) {
        return NULL;
    }
    const Py_buffer *b = PyMemoryView_GET_BUFFER(ws);
    PyObject *owner = b->obj;
    if (owner == NULL || !PyByteArray_CheckExact(owner) ||
        PyByteArray_GET_SIZE(owner) != (Py_ssize_t)sizeof(abs_core_inputs_t) || b->readonly) {
        return NULL;
    }
    char *base = PyByteArray_AS_STRING(owner);
    if ((char *)b->buf != base + offsetof(abs_core_inputs_t, wheel_speed_radps) || b->itemsize != 8 ||
        b->format == NULL || strcmp(b->format, "d") != 0) {
        return NULL;
    }
    return (abs_core_inputs_t *)(void *)base;
}

/* Attribute names of the core's inputs, interned once at import: a lookup with a fresh str per call would
 * leave those strs in CPython's type attribute cache (memory the node's no-growth test counts). */
enum { N_WSR, N_BPP, N_SVV, N_ACC, N_MPP, N_WSV, N_PV, N_AV, N_MV, N_NAMES };
static const char *const NAME_TEXT[N_NAMES] = {
    "wheel_speed_radps", "brake_pressure_pa", "stack_voltage_v", "accel_mps2", "master_pressure_pa",
    "wheel_speed_valid", "pressure_valid", "accel_valid", "master_valid",
};
static PyObject *NAMES[N_NAMES];
static const int FLAG_ARRAYS[] = {N_WSV, N_PV};
static const int FLAG_SCALARS[] = {N_AV, N_MV};

/* Copy what the supervisor reads (and apply_decision changes) from any Inputs-like object. */
static int copy_inputs(PyObject *obj, abs_core_inputs_t *in, int with_flags)
{
    PyObject *a;
    memset(in, 0, sizeof *in);
    static const int reals[] = {N_WSR, N_BPP, N_SVV};
    real_t *dst[] = {in->wheel_speed_radps, in->brake_pressure_pa, in->stack_voltage_v};
    for (int k = 0; k < 3; k++) {
        a = PyObject_GetAttr(obj, NAMES[reals[k]]);
        if (a == NULL || read_items(a, 4, 'd', dst[k]) < 0) {
            Py_XDECREF(a);
            return -1;
        }
        Py_DECREF(a);
    }
    static const int scalars[] = {N_ACC, N_MPP};
    real_t *sdst[] = {&in->accel_mps2, &in->master_pressure_pa};
    for (int k = 0; k < 2; k++) {
        a = PyObject_GetAttr(obj, NAMES[scalars[k]]);
        if (a == NULL || pyarg_double(a, sdst[k]) < 0) {
            Py_XDECREF(a);
            return -1;
        }
        Py_DECREF(a);
    }
    if (with_flags) {
        uint8_t *fdst[] = {in->wheel_speed_valid, in->pressure_valid};
        uint8_t *sfl[] = {&in->accel_valid, &in->master_valid};
        for (int k = 0; k < 2; k++) {
            a = PyObject_GetAttr(obj, NAMES[FLAG_ARRAYS[k]]);
            if (a == NULL || read_items(a, 4, 'b', fdst[k]) < 0) {
                Py_XDECREF(a);
                return -1;
            }
            Py_DECREF(a);
            a = PyObject_GetAttr(obj, NAMES[FLAG_SCALARS[k]]);
            const long x = a == NULL ? -1 : PyLong_AsLong(a);
            Py_XDECREF(a);
            if (x == -1 && PyErr_Occurred()) {
                return -1;
            }
            *sfl[k] = (uint8_t)(x != 0);
        }
    }
    return 0;
}

/* Write the validity flags back into an Inputs-like object (only those apply_decision cleared). */
static int write_flags(PyObject *obj, const abs_core_inputs_t *before, const abs_core_inputs_t *after)
{
    const uint8_t *b_arr[] = {before->wheel_speed_valid, before->pressure_valid};
    const uint8_t *a_arr[] = {after->wheel_speed_valid, after->pressure_valid};
    const uint8_t b_sc[] = {before->accel_valid, before->master_valid};
    const uint8_t a_sc[] = {after->accel_valid, after->master_valid};
    PyObject *zero = PyLong_FromLong(0);
    if (zero == NULL) {
        return -1;
    }
    int rc = 0;
    for (int k = 0; k < 2 && rc == 0; k++) {
        PyObject *arr = PyObject_GetAttr(obj, NAMES[FLAG_ARRAYS[k]]);
        if (arr == NULL) {
            rc = -1;
            break;
        }
        for (Py_ssize_t i = 0; i < 4 && rc == 0; i++) {
            if (a_arr[k][i] != b_arr[k][i]) {
                rc = PySequence_SetItem(arr, i, zero);
            }
        }
        Py_DECREF(arr);
        if (rc == 0 && a_sc[k] != b_sc[k]) {
            rc = PyObject_SetAttr(obj, NAMES[FLAG_SCALARS[k]], zero);
        }
    }
    Py_DECREF(zero);
    return rc;
}

/* ---------------------------------------------------------------------------------------------- */
/* RxChecker                                                                                        */
/* ---------------------------------------------------------------------------------------------- */

/* deliberate duplicate: CPython struct-field glue, the same in controller/core/_ccore.c and controller/safety/_csafety.c (separately built extensions share no C; one shared glue header is the follow-up) */
static int rx_init(StructObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"timeouts_s", NULL};
    PyObject *values;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O", kwlist, &values)) {
        return -1;
    }
    PyObject *seq = PySequence_Fast(values, "RxChecker() takes the timeouts in s of the slots");
    if (seq == NULL) {
        return -1;
    }
    const Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    if (n > (Py_ssize_t)ABS_RX_MAX_SLOTS) {
        Py_DECREF(seq);
        PyErr_Format(PyExc_ValueError, "at most %u receive slots (ABS_RX_MAX_SLOTS), got %zd", ABS_RX_MAX_SLOTS, n);
        return -1;
    }
    int64_t timeout_ns[ABS_RX_MAX_SLOTS] = {0};
    for (Py_ssize_t i = 0; i < n; i++) {
        const double t = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, i));
        if (t == -1.0 && PyErr_Occurred()) {
            Py_DECREF(seq);
            return -1;
        }
        /* Python's round(t * 1e9): half to even, which nearbyint() is in the default rounding mode */
        const double ns = nearbyint(t * 1e9);
        if (!(fabs(ns) < 9.2e18)) {
            Py_DECREF(seq);
            PyErr_Format(PyExc_ValueError, "timeout of slot %zd is not a finite time in s: %R", i,
                         PySequence_Fast_GET_ITEM(seq, i));
            return -1;
        }
        timeout_ns[i] = (int64_t)ns;
    }
    Py_DECREF(seq);
    (void)abs_rx_check_init((abs_rx_checker_t *)(void *)self->base, timeout_ns, (uint32_t)n);
    self->ready = 1;
    return make_views(self);
}

#define RX(self) ((abs_rx_checker_t *)(void *)((StructObject *)(self))->base)

static int rx_slot_time(PyObject *self, PyObject *const *args, Py_ssize_t nargs, Py_ssize_t want,
                        const char *name, uint32_t *slot, int64_t *now_ns)
{
    if (!((StructObject *)self)->ready) {
        PyErr_SetString(PyExc_RuntimeError, "RxChecker is not initialised");
        return -1;
    }
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "%s() takes %zd arguments, got %zd", name, want, nargs);
        return -1;
    }
    if (index_arg(args[0], (Py_ssize_t)RX(self)->n_slots, "slot", slot) < 0) {
        return -1;
    }
    return pyarg_i64(args[nargs - 1], now_ns);
}

static PyObject *rx_on_status(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    uint32_t slot;
    int64_t now_ns;
    if (rx_slot_time(self, args, nargs, 3, "on_status", &slot, &now_ns) < 0) {
        return NULL;
    }
    const long status = PyLong_AsLong(args[1]);
    if (status == -1 && PyErr_Occurred()) {
        return NULL;
    }
    return PyBool_FromLong(abs_rx_check_on_status(RX(self), slot, (int32_t)status, now_ns));
}

static PyObject *rx_fresh(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    uint32_t slot;
    int64_t now_ns;
    if (rx_slot_time(self, args, nargs, 2, "fresh", &slot, &now_ns) < 0) {
        return NULL;
    }
    return PyBool_FromLong(abs_rx_check_fresh(RX(self), slot, now_ns));
}

static PyObject *rx_usable(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    uint32_t slot;
    int64_t now_ns;
    if (rx_slot_time(self, args, nargs, 2, "usable", &slot, &now_ns) < 0) {
        return NULL;
    }
    return PyBool_FromLong(abs_rx_check_usable(RX(self), slot, now_ns));
}

/* deliberate duplicate: a METH_FASTCALL method table, the same shape in every extension and object type */
static PyMethodDef rx_methods[] = {
    {"on_status", (PyCFunction)(void (*)(void))rx_on_status, METH_FASTCALL,
     "on_status(slot, status, now_ns): account one E2E check result; True when the data may be stored."},
    {"fresh", (PyCFunction)(void (*)(void))rx_fresh, METH_FASTCALL,
     "fresh(slot, now_ns): an accepted frame within the slot's timeout."},
    {"usable", (PyCFunction)(void (*)(void))rx_usable, METH_FASTCALL,
     "usable(slot, now_ns): fresh, E2E_SM VALID and counters within tolerance."},
    {NULL, NULL, 0, NULL},
};

/* ---------------------------------------------------------------------------------------------- */
/* Monitors (view of a supervisor's abs_monitors_t): the per-frame entry points                    */
/* ---------------------------------------------------------------------------------------------- */

#define MON(self) ((abs_monitors_t *)(void *)((StructObject *)(self))->base)

static PyObject *mon_wheel_sample(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    uint32_t wheel;
    real_t w;
    int64_t now_ns;
    if (nargs != 3) {
        PyErr_Format(PyExc_TypeError, "wheel_sample() takes 3 arguments, got %zd", nargs);
        return NULL;
    }
    if (index_arg(args[0], 4, "wheel", &wheel) < 0 || pyarg_double(args[1], &w) < 0 || pyarg_i64(args[2], &now_ns) < 0) {
        return NULL;
    }
    abs_monitors_wheel_sample(MON(self), wheel, w, now_ns);
    Py_RETURN_NONE;
}

static PyObject *mon_amp_sample(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    uint32_t wheel;
    real_t v;
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "amp_sample() takes 2 arguments, got %zd", nargs);
        return NULL;
    }
    if (index_arg(args[0], 4, "wheel", &wheel) < 0 || pyarg_double(args[1], &v) < 0) {
        return NULL;
    }
    abs_monitors_amp_sample(MON(self), wheel, v);
    Py_RETURN_NONE;
}

static PyObject *mon_command_sent(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    real_t v[4];
    int8_t mod[4];
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "command_sent() takes 2 arguments, got %zd", nargs);
        return NULL;
    }
    if (read_items(args[0], 4, 'd', v) < 0 || read_items(args[1], 4, 'b', mod) < 0) {
        return NULL;
    }
    abs_monitors_command_sent(MON(self), v, mod);
    Py_RETURN_NONE;
}

/* deliberate duplicate: a METH_FASTCALL method table, the same shape in every extension and object type */
static PyMethodDef mon_methods[] = {
    {"wheel_sample", (PyCFunction)(void (*)(void))mon_wheel_sample, METH_FASTCALL,
     "wheel_sample(wheel, w_radps, now_ns): a new accepted, non-SNA wheel-speed sample (jump check)."},
    {"amp_sample", (PyCFunction)(void (*)(void))mon_amp_sample, METH_FASTCALL,
     "amp_sample(wheel, meas_v): a new measured stack voltage against the recent commands."},
    {"command_sent", (PyCFunction)(void (*)(void))mon_command_sent, METH_FASTCALL,
     "command_sent(voltage_v, modulate): the command that went out this period."},
    {NULL, NULL, 0, NULL},
};

/* ---------------------------------------------------------------------------------------------- */
/* Supervisor                                                                                       */
/* ---------------------------------------------------------------------------------------------- */

#define SUP(self) ((abs_supervisor_t *)(void *)((StructObject *)(self))->base)

static int params_arg(PyObject *values, abs_safety_params_t *p)
{
    PyObject *seq = PySequence_Fast(values, "the calibration values (controller.safety.backend.param_values)");
    if (seq == NULL) {
        return -1;
    }
    if (PySequence_Fast_GET_SIZE(seq) != N_PARAMS) {
        PyErr_Format(PyExc_ValueError, "the calibration has %zd values (PARAM_FIELDS), got %zd", N_PARAMS,
                     PySequence_Fast_GET_SIZE(seq));
        Py_DECREF(seq);
        return -1;
    }
    real_t v[N_PARAMS];
    for (Py_ssize_t i = 0; i < N_PARAMS; i++) {
        if (pyarg_double(PySequence_Fast_GET_ITEM(seq, i), &v[i]) < 0) {
            Py_DECREF(seq);
            return -1;
        }
    }
    Py_DECREF(seq);
    memcpy(p, v, sizeof *p);
    if (!(p->period_s > 0.0)) {
        PyErr_SetString(PyExc_ValueError, "period_s must be > 0");
        return -1;
    }
    return 0;
}

/* The views of a supervisor's monitors, DTC memory and mode manager (sub-structs of its storage). */
static int make_subs(StructObject *self)
{
    abs_supervisor_t *sup = SUP(self);
    PyTypeObject *types[3] = {&MonitorsType, &DtcMemoryType, &ModeManagerType};
    char *bases[3] = {(char *)&sup->monitors, (char *)&sup->dtcs, (char *)&sup->modes};
    for (int k = 0; k < 3; k++) {
        Py_CLEAR(self->sub[k]);
        StructObject *v = alloc_struct(types[k], self->storage, bases[k]);
        if (v == NULL) {
            return -1;
        }
        v->ready = 1;
        self->sub[k] = (PyObject *)v;
        if (make_views(v) < 0) {
            return -1;
        }
    }
    return 0;
}

static int sup_init(StructObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"values", "n_slots", NULL};
    PyObject *values;
    Py_ssize_t n_slots = (Py_ssize_t)ABS_RX_MAX_SLOTS;
    abs_safety_params_t p;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O|n", kwlist, &values, &n_slots)) {
        return -1;
    }
    if (n_slots < 0 || n_slots > (Py_ssize_t)ABS_RX_MAX_SLOTS) {
        PyErr_Format(PyExc_ValueError, "n_slots must be 0..%u, got %zd", ABS_RX_MAX_SLOTS, n_slots);
        return -1;
    }
    if (params_arg(values, &p) < 0) {
        return -1;
    }
    (void)abs_supervisor_init(SUP(self), &p, (uint32_t)n_slots);
    if (make_subs(self) < 0) {
        return -1;
    }
    self->ready = 1;
    return 0;
}

static PyObject *sup_get_sub(StructObject *self, void *closure)
{
    const int k = (int)(intptr_t)closure;
    if (self->sub[k] == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "Supervisor is not initialised");
        return NULL;
    }
    return Py_NewRef(self->sub[k]);
}

static PyObject *sup_set_params(PyObject *self, PyObject *values)
{
    abs_safety_params_t p;
    if (!((StructObject *)self)->ready) {
        PyErr_SetString(PyExc_RuntimeError, "Supervisor is not initialised");
        return NULL;
    }
    if (params_arg(values, &p) < 0) {
        return NULL;
    }
    abs_supervisor_set_params(SUP(self), &p);
    Py_RETURN_NONE;
}

static PyObject *sup_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "step(inp, checker, rx, signals, out) takes 5 arguments, got %zd", nargs);
        return NULL;
    }
    if (!((StructObject *)self)->ready) {
        PyErr_SetString(PyExc_RuntimeError, "Supervisor is not initialised");
        return NULL;
    }
    const abs_safety_inputs_t *inp = struct_arg(args[0], &SafetyInputsType, "inp");
    const abs_rx_checker_t *chk = inp == NULL ? NULL : struct_arg(args[1], &RxCheckerType, "checker");
    const abs_rx_status_t *rx = chk == NULL ? NULL : struct_arg(args[2], &RxStatusType, "rx");
    abs_safety_outputs_t *out = rx == NULL ? NULL : struct_arg(args[4], &SafetyOutputsType, "out");
    if (out == NULL) {
        return NULL;
    }
    PyObject *ws = PyObject_GetAttr(args[3], NAMES[N_WSR]);
    if (ws == NULL) {
        return NULL;
    }
    abs_core_inputs_t scratch;
    const abs_core_inputs_t *sig = core_inputs_in_place(ws);
    Py_DECREF(ws);
    if (sig == NULL) {
        if (copy_inputs(args[3], &scratch, 0) < 0) {
            return NULL;
        }
        sig = &scratch;
    }
    return PyLong_FromLong((long)abs_supervisor_step(SUP(self), inp, chk, rx, sig, out));
}

static PyMethodDef sup_methods[] = {
    {"step", (PyCFunction)(void (*)(void))sup_step, METH_FASTCALL,
     "step(inp, checker, rx, signals, out): one period (abs_supervisor_step); returns the mode."},
    {"set_params", (PyCFunction)sup_set_params, METH_O,
     "set_params(values): the node switched its calibration (controller.safety.backend.param_values)."},
    {NULL, NULL, 0, NULL},
};

/* ---------------------------------------------------------------------------------------------- */
/* apply_decision                                                                                   */
/* ---------------------------------------------------------------------------------------------- */

static PyObject *py_apply_decision(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "apply_decision(out, inp) takes 2 arguments, got %zd", nargs);
        return NULL;
    }
    const abs_safety_outputs_t *out = struct_arg(args[0], &SafetyOutputsType, "out");
    if (out == NULL) {
        return NULL;
    }
    PyObject *ws = PyObject_GetAttr(args[1], NAMES[N_WSR]);
    if (ws == NULL) {
        return NULL;
    }
    abs_core_inputs_t *in = core_inputs_in_place(ws);
    Py_DECREF(ws);
    if (in != NULL) {
        abs_modes_apply_decision(out, in);
        Py_RETURN_NONE;
    }
    abs_core_inputs_t before;
    abs_core_inputs_t after;
    if (copy_inputs(args[1], &before, 1) < 0) {
        return NULL;
    }
    after = before;
    abs_modes_apply_decision(out, &after);
    if (write_flags(args[1], &before, &after) < 0) {
        return NULL;
    }
    Py_RETURN_NONE;
}

/* _view(type, storage, offset): an object of type (RxChecker, RxStatus, SafetyInputs, SafetyOutputs,
 * Supervisor, DtcMemory, ModeManager, or a Python subclass of one) over the struct at offset in the
 * bytearray storage, which its owner already initialised (controller._cnode's node holds these structs inside
 * abs_node_t): no copy, no initialisation; the view keeps storage alive. DtcMemory, ModeManager, RxChecker,
 * RxStatus, SafetyInputs and SafetyOutputs hold no real_t, so they view the float build's structs too. */
static PyObject *py_view(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 3) {
        PyErr_Format(PyExc_TypeError, "_view(type, storage, offset) takes 3 arguments, got %zd", nargs);
        return NULL;
    }
    if (!PyType_Check(args[0]) || !(PyType_IsSubtype((PyTypeObject *)args[0], &RxCheckerType) ||
                                    PyType_IsSubtype((PyTypeObject *)args[0], &RxStatusType) ||
                                    PyType_IsSubtype((PyTypeObject *)args[0], &SafetyInputsType) ||
                                    PyType_IsSubtype((PyTypeObject *)args[0], &SafetyOutputsType) ||
                                    PyType_IsSubtype((PyTypeObject *)args[0], &SupervisorType) ||
                                    PyType_IsSubtype((PyTypeObject *)args[0], &DtcMemoryType) ||
                                    PyType_IsSubtype((PyTypeObject *)args[0], &ModeManagerType))) {
        PyErr_SetString(PyExc_TypeError, "_view: type must be a struct type of " MODNAME " (not Monitors)");
        return NULL;
    }
    if (!PyByteArray_CheckExact(args[1])) {
        PyErr_SetString(PyExc_TypeError, "_view: storage must be a bytearray");
        return NULL;
    }
    PyTypeObject *type = (PyTypeObject *)args[0];
    const Py_ssize_t offset = PyNumber_AsSsize_t(args[2], PyExc_OverflowError);
    if (offset == -1 && PyErr_Occurred()) {
        return NULL;
    }
    const spec_t *spec = spec_of(type);
    if (offset < 0 || offset + (Py_ssize_t)spec->size > PyByteArray_GET_SIZE(args[1])) {
        PyErr_Format(PyExc_ValueError, "_view: a %s at %zd does not fit in %zd bytes", spec->name, offset,
                     PyByteArray_GET_SIZE(args[1]));
        return NULL;
    }
    StructObject *self = alloc_struct(type, args[1], PyByteArray_AS_STRING(args[1]) + offset);
    if (self == NULL) {
        return NULL;
    }
    if (make_views(self) < 0 || (spec == &SUP_SPEC && make_subs(self) < 0)) {
        Py_DECREF(self);
        return NULL;
    }
    self->ready = 1;
    return (PyObject *)self;
}

static PyMethodDef module_methods[] = {
    {"apply_decision", (PyCFunction)(void (*)(void))py_apply_decision, METH_FASTCALL,
     "apply_decision(out, inp): faulty wheels and safe modes -> the core's *_valid flags cleared."},
    {"_view", (PyCFunction)(void (*)(void))py_view, METH_FASTCALL,
     "_view(type, storage, offset): a view of a struct another extension owns (controller._cnode)."},
    {NULL, NULL, 0, NULL},
};

/* ---------------------------------------------------------------------------------------------- */
/* Types and module                                                                                 */
/* ---------------------------------------------------------------------------------------------- */

#define TYPE(var, pyname, gs, methods, newf, initf, flags, doc)                                              \
    static PyTypeObject var = {                                                                              \
        PyVarObject_HEAD_INIT(NULL, 0).tp_name = MODNAME "." pyname,                                         \
        .tp_basicsize = sizeof(StructObject),                                                                \
        .tp_dealloc = (destructor)struct_dealloc,                                                            \
        .tp_flags = Py_TPFLAGS_DEFAULT | (flags),                                                            \
        .tp_doc = doc,                                                                                       \
        .tp_getset = gs,                                                                                     \
        .tp_methods = methods,                                                                               \
        .tp_new = newf,                                                                                      \
        .tp_init = (initproc)(initf),                                                                        \
    }

TYPE(RxCheckerType, "RxChecker", RX_GS, rx_methods, owner_new, rx_init, 0,
     "abs_rx_checker_t: RxChecker(timeouts_s), as controller.safety.rx.RxChecker.");
TYPE(RxStatusType, "RxStatus", RXSTATUS_GS, NULL, plain_new, NULL, 0,
     "abs_rx_status_t, as controller.safety.rx.RxStatus.");
TYPE(SafetyInputsType, "SafetyInputs", SIN_GS, NULL, plain_new, NULL, 0,
     "abs_safety_inputs_t, as controller.safety.supervisor.SafetyInputs.");
TYPE(SafetyOutputsType, "SafetyOutputs", SOUT_GS, NULL, plain_new, NULL, 0,
     "abs_safety_outputs_t, as controller.safety.modes.SafetyOutputs.");
TYPE(SupervisorType, "Supervisor", SUP_GS, sup_methods, owner_new, sup_init, Py_TPFLAGS_BASETYPE,
     "abs_supervisor_t: Supervisor(values, n_slots=9); controller.safety.backend wraps it with the "
     "diagnostics of controller.safety.supervisor.Supervisor.");
TYPE(MonitorsType, "Monitors", MON_GS, mon_methods, NULL, NULL, 0, "View of a supervisor's abs_monitors_t.");
TYPE(DtcMemoryType, "DtcMemory", DTC_GS, NULL, NULL, NULL, 0, "View of a supervisor's abs_dtc_memory_t.");
TYPE(ModeManagerType, "ModeManager", MODES_GS, NULL, NULL, NULL, 0, "View of a supervisor's abs_mode_manager_t.");

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, MODNAME,
    "The ECU's safety logic in the board's C (controller/safety/c), real_t = double; see controller.safety.backend.",
    -1, module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__csafety(void)
{
    for (int k = 0; k < N_NAMES; k++) {
        if (NAMES[k] == NULL && (NAMES[k] = PyUnicode_InternFromString(NAME_TEXT[k])) == NULL) {
            return NULL;
        }
    }
    fill_getset(RX_GS, RX_FIELDS, N_OF(RX_FIELDS), 1);
    fill_getset(RXSTATUS_GS, RXSTATUS_FIELDS, N_OF(RXSTATUS_FIELDS), 0);
    fill_getset(SIN_GS, SIN_FIELDS, N_OF(SIN_FIELDS), 0);
    fill_getset(SOUT_GS, SOUT_FIELDS, N_OF(SOUT_FIELDS), 0);
    fill_getset(SUP_GS, SUP_FIELDS, N_OF(SUP_FIELDS), 0);
    static const char *const sub_names[3] = {"monitors", "dtcs", "modes"};
    for (int k = 0; k < 3; k++) {
        PyGetSetDef *g = &SUP_GS[N_OF(SUP_FIELDS) + k];
        g->name = sub_names[k];
        g->get = (getter)sup_get_sub;
        g->set = NULL;
        g->doc = NULL;
        g->closure = (void *)(intptr_t)k;
    }
    fill_getset(MON_GS, MON_FIELDS, N_OF(MON_FIELDS), 0);
    fill_getset(DTC_GS, DTC_FIELDS, N_OF(DTC_FIELDS), 0);
    fill_getset(MODES_GS, MODES_FIELDS, N_OF(MODES_FIELDS), 0);

    PyObject *m = PyModule_Create(&module_def);
    if (m == NULL) {
        return NULL;
    }
    PyTypeObject *types[] = {&RxCheckerType, &RxStatusType, &SafetyInputsType, &SafetyOutputsType,
                             &SupervisorType, &MonitorsType, &DtcMemoryType, &ModeManagerType};
    for (size_t k = 0; k < sizeof types / sizeof types[0]; k++) {
        if (PyType_Ready(types[k]) < 0 || PyModule_AddObjectRef(m, strrchr(types[k]->tp_name, '.') + 1,
                                                                (PyObject *)types[k]) < 0) {
            Py_DECREF(m);
            return NULL;
        }
    }
    PyObject *names = PyTuple_New(N_PARAMS);
    if (names == NULL) {
        Py_DECREF(m);
        return NULL;
    }
    for (Py_ssize_t i = 0; i < N_PARAMS; i++) {
        PyObject *s = PyUnicode_FromString(PARAM_NAMES[i]);
        if (s == NULL) {
            Py_DECREF(names);
            Py_DECREF(m);
            return NULL;
        }
        PyTuple_SET_ITEM(names, i, s);
    }
    if (PyModule_AddObject(m, "PARAM_FIELDS", names) < 0) {
        Py_DECREF(names);
        Py_DECREF(m);
        return NULL;
    }
    if (PyModule_AddStringConstant(m, "SOURCE_HASH", ABS_CSAFETY_SOURCE_HASH) < 0 ||
        PyModule_AddStringConstant(m, "REAL", "float64") < 0 ||
        PyModule_AddIntConstant(m, "MAX_SLOTS", (long)ABS_RX_MAX_SLOTS) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
