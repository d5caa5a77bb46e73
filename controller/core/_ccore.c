/*
 * controller/core/_ccore.c - host backend of the controller core: the board's C (c/abs_core.c) as a
 * CPython extension, selected through controller.core.backend.
 *
 * Built twice by setup.py from the same sources: ``controller.core._ccore`` with real_t = double (the
 * fast path of EcuNode, abs-sim and the benchmarks, bit-identical to the Python reference) and
 * ``controller.core._ccore_f32`` with -DABS_CORE_REAL_FLOAT (real_t = float and the project's own expf:
 * the board's arithmetic, for the float32 tests and bench.c_core).
 *
 * Python view of the C structs: ``Params``, ``Inputs``, ``State`` and ``Outputs`` own one
 * abs_core_*_t each (stored in a private bytearray, so its address never changes). Scalar fields are
 * attributes; per-wheel fields are memoryviews cast onto the struct's arrays (format "d" or "f" for
 * real_t, "B" for the uint8_t flags, "I" for the uint32_t tick counters), created once, so
 * ``inputs.wheel_speed_radps[i] = x`` writes straight into the struct the step reads -- the same
 * attribute names and indexing as controller.core.types. ``step(params, state, inputs, outputs)`` is
 * then one type check per argument and the call to abs_core_step(): no allocation, no attribute lookup.
 * In the float32 build a Python float is rounded to float when stored (a finite value beyond FLT_MAX
 * becomes +-inf through an attribute; through a memoryview item it raises OverflowError).
 *
 * ``step_batch(params, states, inputs, outputs)`` steps N vehicles in one C loop over contiguous arrays
 * of the structs (any writable C-contiguous buffer whose item size is the struct size: sim.batch uses
 * numpy structured arrays laid out with ``layout()``).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "c/abs_core.h"
#ifdef ABS_CORE_REAL_FLOAT
#include "c/abs_expf.h"
#endif

/* SHA-256 of the C sources, set by setup.py; controller.core.backend refuses a build from other sources. */
#ifndef ABS_CCORE_SOURCE_HASH
#define ABS_CCORE_SOURCE_HASH ""
#endif

#ifdef ABS_CORE_REAL_FLOAT
#define CCORE_NAME "controller.core._ccore_f32"
#define CCORE_INIT PyInit__ccore_f32
#define REAL_FORMAT "f"
#define REAL_NAME "float32"
#else
#define CCORE_NAME "controller.core._ccore"
#define CCORE_INIT PyInit__ccore
#define REAL_FORMAT "d"
#define REAL_NAME "float64"
#endif

/* ---------------------------------------------------------------------------------------------- */
/* Field tables: name, offset, kind, count (1 = scalar). The order of PARAM_FIELDS is the order of   */
/* the values Params() takes (controller.core.backend.param_values builds them from ControllerParams). */
/* ---------------------------------------------------------------------------------------------- */

typedef enum { K_REAL = 0, K_U8 = 1, K_U32 = 2 } kind_t;

typedef struct {
    const char *name;
    Py_ssize_t offset;
    kind_t kind;
    Py_ssize_t count;
} field_t;

static const char KIND_CODES[] = {'r', 'B', 'I'};
static const char *const KIND_FORMATS[] = {REAL_FORMAT, "B", "I"};
static const Py_ssize_t KIND_SIZES[] = {(Py_ssize_t)sizeof(real_t), 1, 4};

#define W ((Py_ssize_t)ABS_CORE_N_WHEELS)
#define F(T, name, kind, count) {#name, (Py_ssize_t)offsetof(T, name), kind, count}
#define P(name, kind) F(abs_core_params_t, name, kind, 1)

static const field_t PARAM_FIELDS[] = {
    P(period_s, K_REAL), P(c_lambda_per_s, K_REAL), P(k_lambda_per_s2, K_REAL), P(boundary_layer_per_s, K_REAL),
    P(boundary_layer_knee_mps, K_REAL), P(boundary_layer_max_factor, K_REAL), P(voltage_min_v, K_REAL),
    P(voltage_max_v, K_REAL), P(brake_on_pressure_pa, K_REAL), P(abs_on_speed_mps, K_REAL),
    P(abs_off_speed_mps, K_REAL), P(underbrake_slip_ratio, K_REAL), P(max_pressure_pa, K_REAL),
    P(max_accel_mps2, K_REAL), P(max_speed_mps, K_REAL), P(min_model_speed_mps, K_REAL),
    P(valve_error_max_pa, K_REAL), P(search_initial_slip, K_REAL), P(search_min_slip, K_REAL),
    P(search_max_slip, K_REAL), P(search_drop_ratio, K_REAL), P(search_drop_min, K_REAL),
    P(search_track_ratio, K_REAL), P(search_mu_min, K_REAL), P(search_min_speed_mps, K_REAL),
    P(release_slip_margin, K_REAL), P(search_jump_ratio, K_REAL), P(search_jump_min, K_REAL),
    P(adaptive_on_speed_mps, K_REAL), P(lowspeed_max_speed_mps, K_REAL), P(lowspeed_reapply_ratio, K_REAL),
    P(lowspeed_floor_ratio, K_REAL), P(lowspeed_pressure_gain, K_REAL), P(lowspeed_entry_ratio, K_REAL), P(ideal_sensing, K_U8), P(rear_select_low, K_U8),
    P(road.target_slip, K_REAL), P(road.c1, K_REAL), P(road.c2, K_REAL), P(road.c3, K_REAL),
    P(plant.wheel_radius_m, K_REAL), P(plant.g_mps2, K_REAL), P(plant.l_front_m, K_REAL),
    P(plant.l_rear_m, K_REAL), P(plant.h_cg_m, K_REAL), P(plant.brake_gain_nm_per_pa, K_REAL),
    P(plant.valve_gain_pa_per_v, K_REAL), P(plant.valve_offset_pa, K_REAL), P(plant.eta_b, K_REAL),
    P(derived.load_k, K_REAL), P(derived.gain_num, K_REAL), P(derived.f_pressure, K_REAL),
    P(derived.f_load, K_REAL), P(derived.reach_scale, K_REAL), P(derived.max_step_v, K_REAL),
    P(derived.w_max_radps, K_REAL), P(derived.decay, K_REAL), P(derived.inv_one_minus_decay, K_REAL),
    P(derived.valve_k, K_REAL), P(derived.ref_k, K_REAL), P(derived.obs_l1, K_REAL), P(derived.obs_l2_i, K_REAL),
    P(derived.inv_inertia, K_REAL), P(derived.age_angle_rad, K_REAL), P(derived.underbrake_timeout_ticks, K_U32),
    P(derived.adaptive, K_U8), P(derived.mu_k, K_REAL), P(derived.search_k, K_REAL),
    P(derived.search_hold_ticks, K_U32), P(derived.inv_road_mu_peak, K_REAL), P(derived.lowspeed_ramp_k, K_REAL),
    P(derived.pitch_rad, K_REAL), P(derived.now_max_radps, K_REAL), P(derived.now_max_ticks, K_U32),
    P(derived.now_bound_tol_s, K_REAL), P(derived.now_res_radps, K_REAL), P(derived.now_torque_k, K_REAL),
    P(derived.now_on, K_U8),
};

static const field_t INPUT_FIELDS[] = {
    F(abs_core_inputs_t, wheel_speed_radps, K_REAL, W), F(abs_core_inputs_t, brake_pressure_pa, K_REAL, W),
    F(abs_core_inputs_t, stack_voltage_v, K_REAL, W), F(abs_core_inputs_t, true_slip_rate_per_s, K_REAL, W),
    F(abs_core_inputs_t, accel_mps2, K_REAL, 1), F(abs_core_inputs_t, master_pressure_pa, K_REAL, 1),
    F(abs_core_inputs_t, true_speed_mps, K_REAL, 1), F(abs_core_inputs_t, wheel_speed_valid, K_U8, W),
    F(abs_core_inputs_t, pressure_valid, K_U8, W), F(abs_core_inputs_t, accel_valid, K_U8, 1),
    F(abs_core_inputs_t, master_valid, K_U8, 1), F(abs_core_inputs_t, pedal_pressed, K_U8, 1),
    F(abs_core_inputs_t, truth_valid, K_U8, 1),
};

static const field_t STATE_FIELDS[] = {
    F(abs_core_state_t, speed_ref_mps, K_REAL, 1), F(abs_core_state_t, fastest_filt_mps, K_REAL, 1),
    F(abs_core_state_t, master_prev_pa, K_REAL, 1), F(abs_core_state_t, omega_hat_radps, K_REAL, W),
    F(abs_core_state_t, torque_hat_nm, K_REAL, W), F(abs_core_state_t, voltage_v, K_REAL, W),
    F(abs_core_state_t, valve_error_pa, K_REAL, W), F(abs_core_state_t, pressure_prev_pa, K_REAL, W),
    F(abs_core_state_t, force_omega_hat_radps, K_REAL, W), F(abs_core_state_t, force_torque_hat_nm, K_REAL, W),
    F(abs_core_state_t, target_slip, K_REAL, W), F(abs_core_state_t, search_dir, K_REAL, W),
    F(abs_core_state_t, mu_filt, K_REAL, W), F(abs_core_state_t, mu_max, K_REAL, W),
    F(abs_core_state_t, mu_ref, K_REAL, W),
    F(abs_core_state_t, peak_slip, K_REAL, W), F(abs_core_state_t, nominal_slip_scale, K_REAL, W),
    F(abs_core_state_t, nominal_mu_scale, K_REAL, W), F(abs_core_state_t, search_hold_ticks, K_U32, W),
    F(abs_core_state_t, underbrake_ticks, K_U32, W), F(abs_core_state_t, initialised, K_U8, 1),
    F(abs_core_state_t, braking, K_U8, 1), F(abs_core_state_t, armed, K_U8, 1),
    F(abs_core_state_t, handed_back, K_U8, W), F(abs_core_state_t, abs_active, K_U8, W),
    F(abs_core_state_t, modulated_prev, K_U8, W), F(abs_core_state_t, wss_prev_radps, K_REAL, W),
    F(abs_core_state_t, wss_falling, K_U8, W), F(abs_core_state_t, release_hold, K_U8, W),
    F(abs_core_state_t, lock_pressure_pa, K_REAL, W), F(abs_core_state_t, apply_pressure_pa, K_REAL, W),
    F(abs_core_state_t, releasing, K_U8, W), F(abs_core_state_t, lowspeed_entered, K_U8, W),
    F(abs_core_state_t, wss_now_radps, K_REAL, W),
    F(abs_core_state_t, wss_angle_rad, K_REAL, W), F(abs_core_state_t, wss_edge_offset_s, K_REAL, W),
    F(abs_core_state_t, wss_torque_nm, K_REAL, W), F(abs_core_state_t, wss_edge_ticks, K_U32, W),
    F(abs_core_state_t, wss_edge_state, K_U8, W),
};

static const field_t OUTPUT_FIELDS[] = {
    F(abs_core_outputs_t, voltage_v, K_REAL, W), F(abs_core_outputs_t, speed_estimate_mps, K_REAL, 1),
    F(abs_core_outputs_t, slip, K_REAL, W), F(abs_core_outputs_t, slip_rate_per_s, K_REAL, W),
    F(abs_core_outputs_t, sliding_surface, K_REAL, W), F(abs_core_outputs_t, mu_estimate, K_REAL, W),
    F(abs_core_outputs_t, peak_slip_estimate, K_REAL, W), F(abs_core_outputs_t, target_slip, K_REAL, W),
    F(abs_core_outputs_t, modulate, K_U8, W),
    F(abs_core_outputs_t, abs_active, K_U8, W),
};

#define N_OF(a) ((Py_ssize_t)(sizeof(a) / sizeof((a)[0])))
#define MAX_ARRAYS 40

_Static_assert(sizeof(uint32_t) == 4, "ticks are exposed with format I");
_Static_assert(sizeof(unsigned int) == 4, "format I is a 4-byte unsigned int here");

/* ---------------------------------------------------------------------------------------------- */
/* Scalar load/store shared by the attribute accessors and Params                                  */
/* ---------------------------------------------------------------------------------------------- */

static PyObject *load(const char *base, const field_t *f)
{
    const char *at = base + f->offset;
    if (f->kind == K_REAL) {
        real_t v;
        memcpy(&v, at, sizeof v);
        return PyFloat_FromDouble((double)v);
    }
    if (f->kind == K_U8) {
        return PyLong_FromLong((long)*(const uint8_t *)at);
    }
    uint32_t u;
    memcpy(&u, at, sizeof u);
    return PyLong_FromUnsignedLong((unsigned long)u);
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
        const real_t v = (real_t)d;
        memcpy(at, &v, sizeof v);
        return 0;
    }
    const long long x = PyLong_AsLongLong(value);
    if (x == -1 && PyErr_Occurred()) {
        return -1;
    }
    if (f->kind == K_U8) {
        if (x < 0 || x > 0xFF) {
            PyErr_Format(PyExc_OverflowError, "%s is a uint8_t flag, got %lld", f->name, x);
            return -1;
        }
        *(uint8_t *)at = (uint8_t)x;
        return 0;
    }
    if (x < 0 || x > (long long)UINT32_MAX) {
        PyErr_Format(PyExc_OverflowError, "%s is a uint32_t, got %lld", f->name, x);
        return -1;
    }
    const uint32_t u = (uint32_t)x;
    memcpy(at, &u, sizeof u);
    return 0;
}

/* ---------------------------------------------------------------------------------------------- */
/* Inputs / State / Outputs: one struct each, scalars as attributes, arrays as cached memoryviews   */
/* ---------------------------------------------------------------------------------------------- */

typedef struct {
    PyObject_HEAD
    PyObject *storage; /* bytearray holding the struct; exported, so it can never be resized or moved */
    char *base;
    PyObject *views[MAX_ARRAYS];
} StructObject;

typedef struct {
    const char *name;
    size_t size;
    const field_t *fields;
    Py_ssize_t n_fields;
} spec_t;

static const spec_t INPUT_SPEC = {"Inputs", sizeof(abs_core_inputs_t), INPUT_FIELDS, N_OF(INPUT_FIELDS)};
static const spec_t STATE_SPEC = {"State", sizeof(abs_core_state_t), STATE_FIELDS, N_OF(STATE_FIELDS)};
static const spec_t OUTPUT_SPEC = {"Outputs", sizeof(abs_core_outputs_t), OUTPUT_FIELDS, N_OF(OUTPUT_FIELDS)};

static PyTypeObject InputsType;
static PyTypeObject StateType;
static PyTypeObject OutputsType;

static const spec_t *spec_of(PyTypeObject *type)
{
    if (type == &InputsType) {
        return &INPUT_SPEC;
    }
    if (type == &StateType) {
        return &STATE_SPEC;
    }
    return &OUTPUT_SPEC;
}

static PyObject *struct_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    const spec_t *spec = spec_of(type);
    if (PyTuple_GET_SIZE(args) != 0 || (kwds != NULL && PyDict_GET_SIZE(kwds) != 0)) {
        PyErr_Format(PyExc_TypeError, "%s() takes no arguments", spec->name);
        return NULL;
    }
    StructObject *self = (StructObject *)type->tp_alloc(type, 0);
    if (self == NULL) {
        return NULL;
    }
    self->storage = PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)spec->size);
    if (self->storage == NULL) {
        Py_DECREF(self);
        return NULL;
    }
    self->base = PyByteArray_AS_STRING(self->storage);
    if (((uintptr_t)self->base % sizeof(double)) != 0u) {
        Py_DECREF(self);
        PyErr_SetString(PyExc_SystemError, "bytearray storage is not aligned for real_t");
        return NULL;
    }
    memset(self->base, 0, spec->size);
    if (type == &StateType) {
        abs_core_init((abs_core_state_t *)(void *)self->base);
    }
    PyObject *whole = PyMemoryView_FromObject(self->storage);
    if (whole == NULL) {
        Py_DECREF(self);
        return NULL;
    }
    int k = 0;
    for (Py_ssize_t i = 0; i < spec->n_fields; i++) {
        const field_t *f = &spec->fields[i];
        if (f->count == 1) {
            continue;
        }
        if (k >= MAX_ARRAYS) { /* a struct grew past the view table: raise MAX_ARRAYS */
            PyErr_SetString(PyExc_SystemError, "more per-wheel arrays than MAX_ARRAYS");
            Py_DECREF(whole);
            Py_DECREF(self);
            return NULL;
        }
        PyObject *part = PySequence_GetSlice(whole, f->offset, f->offset + f->count * KIND_SIZES[f->kind]);
        PyObject *view = part == NULL ? NULL : PyObject_CallMethod(part, "cast", "s", KIND_FORMATS[f->kind]);
        Py_XDECREF(part);
        if (view == NULL) {
            Py_DECREF(whole);
            Py_DECREF(self);
            return NULL;
        }
        self->views[k++] = view;
    }
    Py_DECREF(whole);
    return (PyObject *)self;
}

static void struct_dealloc(StructObject *self)
{
    for (int k = 0; k < MAX_ARRAYS; k++) {
        /* deliberate duplicate: CPython struct-field glue, the same in controller/core/_ccore.c and controller/safety/_csafety.c (separately built extensions share no C; one shared glue header is the follow-up) */
        Py_CLEAR(self->views[k]);
    }
    Py_CLEAR(self->storage);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* closure: the field_t of the attribute */
static PyObject *struct_get(StructObject *self, void *closure)
{
    const field_t *f = (const field_t *)closure;
    if (f->count == 1) {
        return load(self->base, f);
    }
    const spec_t *spec = spec_of(Py_TYPE(self));
    int k = 0;
    for (Py_ssize_t i = 0; i < spec->n_fields && &spec->fields[i] != f; i++) {
        k += spec->fields[i].count != 1;
    }
    /* deliberate duplicate: CPython struct-field glue, the same in controller/core/_ccore.c and controller/safety/_csafety.c (separately built extensions share no C; one shared glue header is the follow-up) */
    return Py_NewRef(self->views[k]);
}

static int struct_set(StructObject *self, PyObject *value, void *closure)
{
    const field_t *f = (const field_t *)closure;
    if (f->count != 1) {
        /* the view is bound to the struct: rebinding the attribute would silently detach the caller */
        PyErr_Format(PyExc_AttributeError, "%s is a per-wheel array: assign its items (%s[i] = x)", f->name, f->name);
        return -1;
    }
    return store(self->base, f, value);
}

#define GS(table, i) {(char *)table[i].name, (getter)struct_get, (setter)struct_set, NULL, (void *)&table[i]}

static PyGetSetDef inputs_getset[] = {
    GS(INPUT_FIELDS, 0), GS(INPUT_FIELDS, 1), GS(INPUT_FIELDS, 2), GS(INPUT_FIELDS, 3), GS(INPUT_FIELDS, 4),
    GS(INPUT_FIELDS, 5), GS(INPUT_FIELDS, 6), GS(INPUT_FIELDS, 7), GS(INPUT_FIELDS, 8), GS(INPUT_FIELDS, 9),
    GS(INPUT_FIELDS, 10), GS(INPUT_FIELDS, 11), GS(INPUT_FIELDS, 12), {NULL, NULL, NULL, NULL, NULL},
};
_Static_assert(sizeof(INPUT_FIELDS) / sizeof(INPUT_FIELDS[0]) == 13, "inputs_getset lists every field");

static PyGetSetDef state_getset[] = {
    GS(STATE_FIELDS, 0), GS(STATE_FIELDS, 1), GS(STATE_FIELDS, 2), GS(STATE_FIELDS, 3), GS(STATE_FIELDS, 4),
    GS(STATE_FIELDS, 5), GS(STATE_FIELDS, 6), GS(STATE_FIELDS, 7), GS(STATE_FIELDS, 8), GS(STATE_FIELDS, 9),
    GS(STATE_FIELDS, 10), GS(STATE_FIELDS, 11), GS(STATE_FIELDS, 12), GS(STATE_FIELDS, 13),
    GS(STATE_FIELDS, 14), GS(STATE_FIELDS, 15), GS(STATE_FIELDS, 16), GS(STATE_FIELDS, 17),
    GS(STATE_FIELDS, 18), GS(STATE_FIELDS, 19), GS(STATE_FIELDS, 20), GS(STATE_FIELDS, 21),
    GS(STATE_FIELDS, 22), GS(STATE_FIELDS, 23), GS(STATE_FIELDS, 24), GS(STATE_FIELDS, 25),
    GS(STATE_FIELDS, 26), GS(STATE_FIELDS, 27), GS(STATE_FIELDS, 28), GS(STATE_FIELDS, 29),
    GS(STATE_FIELDS, 30), GS(STATE_FIELDS, 31), GS(STATE_FIELDS, 32), GS(STATE_FIELDS, 33),
    GS(STATE_FIELDS, 34), GS(STATE_FIELDS, 35), GS(STATE_FIELDS, 36), GS(STATE_FIELDS, 37),
    GS(STATE_FIELDS, 38),
    {NULL, NULL, NULL, NULL, NULL},
};
_Static_assert(sizeof(STATE_FIELDS) / sizeof(STATE_FIELDS[0]) == 39, "state_getset lists every field");

static PyGetSetDef outputs_getset[] = {
    GS(OUTPUT_FIELDS, 0), GS(OUTPUT_FIELDS, 1), GS(OUTPUT_FIELDS, 2), GS(OUTPUT_FIELDS, 3),
    GS(OUTPUT_FIELDS, 4), GS(OUTPUT_FIELDS, 5), GS(OUTPUT_FIELDS, 6), GS(OUTPUT_FIELDS, 7),
    GS(OUTPUT_FIELDS, 8), GS(OUTPUT_FIELDS, 9), {NULL, NULL, NULL, NULL, NULL},
};
_Static_assert(sizeof(OUTPUT_FIELDS) / sizeof(OUTPUT_FIELDS[0]) == 10, "outputs_getset lists every field");

#define STRUCT_TYPE(var, pyname, getset, doc)                                                                \
    static PyTypeObject var = {                                                                              \
        PyVarObject_HEAD_INIT(NULL, 0).tp_name = CCORE_NAME "." pyname,                                      \
        .tp_basicsize = sizeof(StructObject),                                                                \
        .tp_dealloc = (destructor)struct_dealloc,                                                            \
        .tp_flags = Py_TPFLAGS_DEFAULT,                                                                      \
        .tp_doc = doc,                                                                                       \
        .tp_getset = getset,                                                                                 \
        .tp_new = struct_new,                                                                                \
    }

STRUCT_TYPE(InputsType, "Inputs", inputs_getset, "abs_core_inputs_t (same fields as controller.core.types.Inputs).");
STRUCT_TYPE(StateType, "State", state_getset, "abs_core_state_t (same fields as controller.core.types.State).");
STRUCT_TYPE(OutputsType, "Outputs", outputs_getset,
            "abs_core_outputs_t (same fields as controller.core.types.Outputs).");

/* ---------------------------------------------------------------------------------------------- */
/* Params                                                                                           */
/* ---------------------------------------------------------------------------------------------- */

typedef struct {
    PyObject_HEAD
    abs_core_params_t p;
    int ready; /* set by a successful __init__: an unfilled calibration is never stepped */
} ParamsObject;

static PyTypeObject ParamsType;

/* deliberate duplicate: CPython struct-field glue, the same in controller/core/_ccore.c and controller/safety/_csafety.c (separately built extensions share no C; one shared glue header is the follow-up) */
static int params_init(ParamsObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"values", NULL};
    PyObject *values;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "O", kwlist, &values)) {
        return -1;
    }
    PyObject *seq = PySequence_Fast(values, "Params() takes the sequence controller.core.backend.param_values()");
    if (seq == NULL) {
        return -1;
    }
    if (PySequence_Fast_GET_SIZE(seq) != N_OF(PARAM_FIELDS)) {
        PyErr_Format(PyExc_ValueError, "Params() takes %zd values (PARAM_FIELDS), got %zd", N_OF(PARAM_FIELDS),
                     PySequence_Fast_GET_SIZE(seq));
        Py_DECREF(seq);
        return -1;
    }
    abs_core_params_t p;
    memset(&p, 0, sizeof p);
    for (Py_ssize_t i = 0; i < N_OF(PARAM_FIELDS); i++) {
        if (store((char *)&p, &PARAM_FIELDS[i], PySequence_Fast_GET_ITEM(seq, i)) < 0) {
            Py_DECREF(seq);
            return -1;
        }
    }
    Py_DECREF(seq);
    self->p = p;
    self->ready = 1;
    return 0;
}

static PyObject *params_values(ParamsObject *self, PyObject *Py_UNUSED(ignored))
{
    PyObject *out = PyTuple_New(N_OF(PARAM_FIELDS));
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t i = 0; i < N_OF(PARAM_FIELDS); i++) {
        PyObject *v = load((const char *)&self->p, &PARAM_FIELDS[i]);
        if (v == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyTuple_SET_ITEM(out, i, v);
    }
    return out;
}

static PyMethodDef params_methods[] = {
    {"values", (PyCFunction)params_values, METH_NOARGS,
     "The stored values in PARAM_FIELDS order (as real_t holds them: rounded to float in the float32 build)."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject ParamsType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = CCORE_NAME ".Params",
    .tp_basicsize = sizeof(ParamsObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "abs_core_params_t, filled from controller.core.backend.param_values(ControllerParams).",
    .tp_methods = params_methods,
    .tp_init = (initproc)params_init,
    .tp_new = PyType_GenericNew,
};

/* ---------------------------------------------------------------------------------------------- */
/* step, step_batch                                                                                 */
/* ---------------------------------------------------------------------------------------------- */

static int check_args(PyObject *const *args, Py_ssize_t nargs, const char *fn)
{
    if (nargs != 4) {
        PyErr_Format(PyExc_TypeError, "%s(params, state, inputs, outputs) takes 4 arguments, got %zd", fn, nargs);
        return -1;
    }
    if (!Py_IS_TYPE(args[0], &ParamsType)) {
        PyErr_Format(PyExc_TypeError, "%s: params must be %s.Params (controller.core.backend builds it)", fn,
                     CCORE_NAME);
        return -1;
    }
    if (!((ParamsObject *)args[0])->ready) {
        PyErr_Format(PyExc_ValueError, "%s: params were never filled (Params.__init__ did not run or failed)", fn);
        return -1;
    }
    return 0;
}

static PyObject *ccore_step(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    if (check_args(args, nargs, "step") < 0) {
        return NULL;
    }
    if (!Py_IS_TYPE(args[1], &StateType) || !Py_IS_TYPE(args[2], &InputsType) || !Py_IS_TYPE(args[3], &OutputsType)) {
        PyErr_SetString(PyExc_TypeError, "step: state, inputs and outputs must be this module's State, Inputs, "
                                         "Outputs (controller.core.backend gives the matching set)");
        return NULL;
    }
    abs_core_step(&((ParamsObject *)args[0])->p, (abs_core_state_t *)(void *)((StructObject *)args[1])->base,
                  (const abs_core_inputs_t *)(const void *)((StructObject *)args[2])->base,
                  (abs_core_outputs_t *)(void *)((StructObject *)args[3])->base);
    Py_RETURN_NONE;
}

static int get_array(PyObject *obj, Py_buffer *view, size_t item, int writable, const char *what)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0) {
        return -1;
    }
    if (view->itemsize != (Py_ssize_t)item || view->len % (Py_ssize_t)item != 0 ||
        ((uintptr_t)view->buf % sizeof(double)) != 0u) {
        PyErr_Format(PyExc_ValueError, "step_batch: %s must be a C-contiguous, aligned array of %zu-byte structs "
                     "(see layout()), got item size %zd", what, item, view->itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static PyObject *ccore_step_batch(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    if (check_args(args, nargs, "step_batch") < 0) {
        return NULL;
    }
    Py_buffer st, in, out;
    if (get_array(args[1], &st, sizeof(abs_core_state_t), 1, "states") < 0) {
        return NULL;
    }
    if (get_array(args[2], &in, sizeof(abs_core_inputs_t), 0, "inputs") < 0) {
        PyBuffer_Release(&st);
        return NULL;
    }
    if (get_array(args[3], &out, sizeof(abs_core_outputs_t), 1, "outputs") < 0) {
        PyBuffer_Release(&st);
        PyBuffer_Release(&in);
        return NULL;
    }
    const Py_ssize_t n = st.len / (Py_ssize_t)sizeof(abs_core_state_t);
    if (in.len / (Py_ssize_t)sizeof(abs_core_inputs_t) != n || out.len / (Py_ssize_t)sizeof(abs_core_outputs_t) != n) {
        PyErr_SetString(PyExc_ValueError, "step_batch: states, inputs and outputs must have the same length");
    } else {
        const abs_core_params_t *p = &((ParamsObject *)args[0])->p;
        abs_core_state_t *s = (abs_core_state_t *)st.buf;
        const abs_core_inputs_t *x = (const abs_core_inputs_t *)in.buf;
        abs_core_outputs_t *y = (abs_core_outputs_t *)out.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t j = 0; j < n; j++) {
            abs_core_step(p, &s[j], &x[j], &y[j]);
        }
        Py_END_ALLOW_THREADS
    }
    PyBuffer_Release(&st);
    PyBuffer_Release(&in);
    PyBuffer_Release(&out);
    if (PyErr_Occurred()) {
        return NULL;
    }
    Py_RETURN_NONE;
}

/* deliberate duplicate: sim/_cbatch.c publishes its struct layouts with the same helper (the extensions are built separately and share no C) */
static PyObject *fields_tuple(const field_t *fields, Py_ssize_t n)
{
    /* deliberate duplicate: sim/_cbatch.c publishes its struct layouts with the same helper (the extensions are built separately and share no C) */
    PyObject *out = PyTuple_New(n);
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        /* deliberate duplicate: the same loop in sim/_cbatch.c */
        const field_t *f = &fields[i];
        PyObject *row = Py_BuildValue("(snCn)", f->name, f->offset, (int)KIND_CODES[f->kind], f->count);
        if (row == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyTuple_SET_ITEM(out, i, row);
    }
    return out;
}

static PyObject *ccore_layout(PyObject *Py_UNUSED(module), PyObject *Py_UNUSED(ignored))
{
    return Py_BuildValue("{s(nN)s(nN)s(nN)s(nN)}", "params", (Py_ssize_t)sizeof(abs_core_params_t),
                         fields_tuple(PARAM_FIELDS, N_OF(PARAM_FIELDS)), "inputs", (Py_ssize_t)sizeof(abs_core_inputs_t),
                         fields_tuple(INPUT_FIELDS, N_OF(INPUT_FIELDS)), "state", (Py_ssize_t)sizeof(abs_core_state_t),
                         fields_tuple(STATE_FIELDS, N_OF(STATE_FIELDS)), "outputs",
                         (Py_ssize_t)sizeof(abs_core_outputs_t), fields_tuple(OUTPUT_FIELDS, N_OF(OUTPUT_FIELDS)));
}

#ifdef ABS_CORE_REAL_FLOAT
static PyObject *ccore_expf(PyObject *Py_UNUSED(module), PyObject *arg)
{
    const double d = PyFloat_AsDouble(arg);
    if (d == -1.0 && PyErr_Occurred()) {
        return NULL;
    }
    return PyFloat_FromDouble((double)abs_core_expf((float)d));
}
#endif

/* deliberate duplicate: sim/_cbatch.c's method table has the same shape (METH_FASTCALL entries) */
static PyMethodDef ccore_methods[] = {
    {"step", (PyCFunction)(void (*)(void))ccore_step, METH_FASTCALL,
     "step(params, state, inputs, outputs): one control period, abs_core_step()."},
    /* deliberate duplicate: the same table shape in sim/_cbatch.c */
    {"step_batch", (PyCFunction)(void (*)(void))ccore_step_batch, METH_FASTCALL,
     "step_batch(params, states, inputs, outputs): abs_core_step() for each of N structs (one C loop)."},
    {"layout", (PyCFunction)ccore_layout, METH_NOARGS,
     "{'params'|'inputs'|'state'|'outputs': (sizeof, ((name, offset, kind, count), ...))}; kind 'r' = real_t, "
     "'B' = uint8_t, 'I' = uint32_t."},
#ifdef ABS_CORE_REAL_FLOAT
    {"expf", (PyCFunction)ccore_expf, METH_O, "abs_core_expf(x): the project's float exp (abs_expf.c)."},
#endif
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef ccore_module = {
    PyModuleDef_HEAD_INIT, .m_name = CCORE_NAME,
    .m_doc = "The controller core's C (controller/core/c/abs_core.c) for the host; use controller.core.backend.",
    .m_size = -1, .m_methods = ccore_methods,
};

PyMODINIT_FUNC CCORE_INIT(void)
{
    if (PyType_Ready(&ParamsType) < 0 || PyType_Ready(&InputsType) < 0 || PyType_Ready(&StateType) < 0 ||
        PyType_Ready(&OutputsType) < 0) {
        return NULL;
    }
    PyObject *m = PyModule_Create(&ccore_module);
    if (m == NULL) {
        return NULL;
    }
    PyObject *names = PyTuple_New(N_OF(PARAM_FIELDS));
    if (names == NULL) {
        Py_DECREF(m);
        return NULL;
    }
    for (Py_ssize_t i = 0; i < N_OF(PARAM_FIELDS); i++) {
        PyTuple_SET_ITEM(names, i, PyUnicode_FromString(PARAM_FIELDS[i].name));
    }
    if (PyModule_AddObjectRef(m, "Params", (PyObject *)&ParamsType) < 0 ||
        PyModule_AddObjectRef(m, "Inputs", (PyObject *)&InputsType) < 0 ||
        PyModule_AddObjectRef(m, "State", (PyObject *)&StateType) < 0 ||
        PyModule_AddObjectRef(m, "Outputs", (PyObject *)&OutputsType) < 0 ||
        PyModule_AddObject(m, "PARAM_FIELDS", names) < 0 ||
        PyModule_AddStringConstant(m, "SOURCE_HASH", ABS_CCORE_SOURCE_HASH) < 0 ||
        PyModule_AddStringConstant(m, "REAL", REAL_NAME) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
