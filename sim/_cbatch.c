/*
 * sim/_cbatch.c - host backend of the Monte Carlo batch: the C period loop (sim/c/abs_batch_loop.c) over
 * N vehicles as a CPython extension, selected by sim.batch (ABS_BATCH_BACKEND, sim.batch.BACKEND).
 *
 * Built by setup.py from this file, sim/c/abs_batch_loop.c (the port of sim.batch's period),
 * plant_sim/c/abs_batch_plant.c (the port of plant_sim/batch.py) and controller/core/c/abs_core.c (the
 * board's control law, real_t = double), with the SHA-256 of those sources compiled in (SOURCE_HASH).
 *
 * All structs live in numpy structured arrays laid out with layout() (any writable, C-contiguous, aligned
 * buffer whose item size is the struct's): the parameter structs as one-element arrays, the per-vehicle
 * ones (abs_batch_vehicle_t, abs_batch_figures_t and the core's state / inputs / outputs) as N-element
 * arrays. Python runs once per block of periods: run_block() runs every vehicle that has not stopped
 * through the block with the GIL released (Dask threads, or anything else, run meanwhile).
 *
 * plant_step() is one plant period for every running vehicle (the parity tests of the plant alone).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stddef.h>
#include <stdint.h>

#include "sim/c/abs_batch_loop.h"
#include "sim/c/abs_batch_noise.h"

#ifndef ABS_CBATCH_SOURCE_HASH
#define ABS_CBATCH_SOURCE_HASH ""
#endif

/* Field tables: name, offset, kind ('d' double, 'B' uint8_t, 'I' uint32_t), count. */
typedef struct {
    const char *name;
    Py_ssize_t offset;
    char kind;
    Py_ssize_t count;
} field_t;

#define NW ((Py_ssize_t)ABS_BATCH_N_WHEELS)
#define F(T, name, kind, count) {#name, (Py_ssize_t)offsetof(T, name), kind, count}
#define PP(name) F(abs_batch_plant_params_t, name, 'd', 1)
#define LP(name) F(abs_batch_loop_params_t, name, 'd', 1)

static const field_t PLANT_PARAM_FIELDS[] = {
    PP(period_s), PP(h_s), F(abs_batch_plant_params_t, substeps, 'I', 1), PP(voltage_min_v), PP(voltage_max_v),
    PP(lag_alpha), PP(max_dv_v), PP(eta_b), PP(decay_pass_through), PP(wheel_radius_m), PP(wheel_inertia_kgm2),
    PP(brake_gain_nm_per_pa), PP(c2), PP(g_mps2), PP(drag_n_per_mps2), PP(master_pressure_pa), PP(onset_s),
    PP(rise_time_s), PP(slip_speed_eps_mps), PP(stop_speed_mps),
};

static const field_t LOOP_PARAM_FIELDS[] = {
    LP(target_slip), LP(window_start_s), LP(window_min_speed_mps), LP(c_lambda_per_s), LP(eta_per_s2),
    LP(k_eff_per_s2), LP(pedal_on_pa), LP(wheel_noise_radps), LP(pressure_noise_pa), LP(accel_noise_mps2),
};

#define VF(name, count) F(abs_batch_vehicle_t, name, 'd', count)
static const field_t VEHICLE_FIELDS[] = {
    VF(mass_kg, 1), VF(h_cg_m, 1), VF(l_front_m, 1), VF(l_rear_m, 1), VF(wheelbase_m, 1), VF(c1, 1), VF(c3, 1),
    VF(c1c2, 1), VF(decay_modulate, 1),
    VF(speed_mps, 1), VF(distance_m, 1), VF(ax_mps2, 1), VF(stop_time_s, 1), VF(stop_distance_m, 1),
    VF(wheel_speed_radps, NW), VF(brake_pressure_pa, NW), VF(stack_voltage_v, NW), VF(wheel_accel_radps2, NW),
    VF(valve_gain_pa_per_v, NW), VF(offset_pa, NW), F(abs_batch_vehicle_t, stopped, 'B', 1),
};

#define GF(name, count) F(abs_batch_figures_t, name, 'd', count)
static const field_t FIGURE_FIELDS[] = {
    GF(sq_err, NW), GF(count, 1), GF(margin_per_s2, 1), GF(peak_voltage_v, 1), GF(lock_run, NW),
    GF(lock_max, NW), GF(dg, NW), GF(df_v, NW), GF(inv_1_dg, NW), GF(noise_scale, 1),
    F(abs_batch_figures_t, noise_key, 'I', 2), F(abs_batch_figures_t, modulated, 'B', 1),
};

#define NL ((Py_ssize_t)ABS_BATCH_NOISE_LAYERS)
static const field_t NOISE_TABLE_FIELDS[] = {
    F(abs_batch_noise_tables_t, ki, 'I', NL), F(abs_batch_noise_tables_t, wi, 'd', NL),
    F(abs_batch_noise_tables_t, fi, 'd', NL), F(abs_batch_noise_tables_t, r, 'd', 1),
    F(abs_batch_noise_tables_t, inv_r, 'd', 1),
};

#define N_OF(a) ((Py_ssize_t)(sizeof(a) / sizeof((a)[0])))

/* deliberate duplicate: controller/core/_ccore.c publishes its struct layouts with the same helper (the extensions are built separately and share no C) */
static PyObject *fields_tuple(const field_t *fields, Py_ssize_t n)
{
    /* deliberate duplicate: controller/core/_ccore.c publishes its struct layouts with the same helper (the extensions are built separately and share no C) */
    PyObject *out = PyTuple_New(n);
    if (out == NULL) {
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        /* deliberate duplicate: the same loop in controller/core/_ccore.c */
        const field_t *f = &fields[i];
        PyObject *row = Py_BuildValue("(snCn)", f->name, f->offset, (int)f->kind, f->count);
        if (row == NULL) {
            Py_DECREF(out);
            return NULL;
        }
        PyTuple_SET_ITEM(out, i, row);
    }
    return out;
}

static PyObject *cbatch_layout(PyObject *Py_UNUSED(module), PyObject *Py_UNUSED(ignored))
{
    return Py_BuildValue(
        "{s(nN)s(nN)s(nN)s(nN)s(nN)s{snsnsnsn}}", "plant_params", (Py_ssize_t)sizeof(abs_batch_plant_params_t),
        fields_tuple(PLANT_PARAM_FIELDS, N_OF(PLANT_PARAM_FIELDS)), "loop_params",
        (Py_ssize_t)sizeof(abs_batch_loop_params_t), fields_tuple(LOOP_PARAM_FIELDS, N_OF(LOOP_PARAM_FIELDS)),
        "vehicle", (Py_ssize_t)sizeof(abs_batch_vehicle_t), fields_tuple(VEHICLE_FIELDS, N_OF(VEHICLE_FIELDS)),
        "figures", (Py_ssize_t)sizeof(abs_batch_figures_t), fields_tuple(FIGURE_FIELDS, N_OF(FIGURE_FIELDS)),
        "noise_tables", (Py_ssize_t)sizeof(abs_batch_noise_tables_t),
        fields_tuple(NOISE_TABLE_FIELDS, N_OF(NOISE_TABLE_FIELDS)),
        "core_sizes", "params", (Py_ssize_t)sizeof(abs_core_params_t), "state", (Py_ssize_t)sizeof(abs_core_state_t),
        "inputs", (Py_ssize_t)sizeof(abs_core_inputs_t), "outputs", (Py_ssize_t)sizeof(abs_core_outputs_t));
}

/* A C-contiguous, aligned buffer of `item`-byte records; *n gets the record count (-1: any). */
static int get_records(PyObject *obj, Py_buffer *view, size_t item, int writable, const char *fn, const char *what,
                       Py_ssize_t want)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0)) < 0) {
        return -1;
    }
    const Py_ssize_t n = view->len / (Py_ssize_t)item;
    if (view->len % (Py_ssize_t)item != 0 || ((uintptr_t)view->buf % sizeof(double)) != 0u ||
        (view->itemsize != (Py_ssize_t)item && !(view->itemsize == 1 && item == 1u)) ||
        (want >= 0 && n != want)) {
        PyErr_Format(PyExc_ValueError,
                     "%s: %s must be a C-contiguous, aligned array of %zd %zu-byte records (see layout()), "
                     "got %zd bytes in items of %zd",
                     fn, what, want, item, view->len, view->itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

#define MAX_VIEWS 9

static void release_all(Py_buffer *views, int n)
{
    for (int i = 0; i < n; i++) {
        PyBuffer_Release(&views[i]);
    }
}

/* run_block(loop_params, plant_params, core_params, vehicles, figures, states, inputs, outputs, noise_tables,
 *           k0, periods, t0_s) -> number of vehicles that stopped in the block.
 * noise_tables: None (noise-free) or the one-element abs_batch_noise_tables_t record; k0: the batch's period
 * index at the block's start (the noise's counter). */
static PyObject *cbatch_run_block(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    static const char fn[] = "run_block";
    if (nargs != 12) {
        PyErr_Format(PyExc_TypeError, "%s takes 12 arguments, got %zd", fn, nargs);
        return NULL;
    }
    const unsigned long k0_l = PyLong_AsUnsignedLong(args[9]);
    if (k0_l == (unsigned long)-1 && PyErr_Occurred()) {
        return NULL;
    }
    const unsigned long periods_l = PyLong_AsUnsignedLong(args[10]);
    if (periods_l == (unsigned long)-1 && PyErr_Occurred()) {
        return NULL;
    }
    if (periods_l > UINT32_MAX || k0_l > UINT32_MAX - periods_l) {
        PyErr_Format(PyExc_OverflowError, "%s: k0 + periods must fit uint32_t", fn);
        return NULL;
    }
    const double t0 = PyFloat_AsDouble(args[11]);
    if (t0 == -1.0 && PyErr_Occurred()) {
        return NULL;
    }
    Py_buffer v[MAX_VIEWS];
    int got = 0;
    static const size_t sizes[8] = {sizeof(abs_batch_loop_params_t), sizeof(abs_batch_plant_params_t),
                                    sizeof(abs_core_params_t), sizeof(abs_batch_vehicle_t),
                                    sizeof(abs_batch_figures_t), sizeof(abs_core_state_t),
                                    sizeof(abs_core_inputs_t), sizeof(abs_core_outputs_t)};
    static const char *const names[8] = {"loop_params", "plant_params", "core_params", "vehicles",
                                         "figures", "states", "inputs", "outputs"};
    Py_ssize_t n = -1;
    for (int i = 0; i < 8; i++) {
        const Py_ssize_t want = (i < 3) ? 1 : n;
        if (get_records(args[i], &v[got], sizes[i], i >= 3, fn, names[i], want) < 0) {
            release_all(v, got);
            return NULL;
        }
        if (i == 3) {
            n = v[got].len / (Py_ssize_t)sizes[i];
        }
        got++;
    }
    const abs_batch_noise_tables_t *noise = NULL;
    if (args[8] != Py_None) {
        if (get_records(args[8], &v[got], sizeof(abs_batch_noise_tables_t), 0, fn, "noise_tables", 1) < 0) {
            release_all(v, got);
            return NULL;
        }
        noise = (const abs_batch_noise_tables_t *)v[got].buf;
        got++;
    }
    const abs_batch_loop_params_t *lp = (const abs_batch_loop_params_t *)v[0].buf;
    const abs_batch_plant_params_t *pp = (const abs_batch_plant_params_t *)v[1].buf;
    const abs_core_params_t *cp = (const abs_core_params_t *)v[2].buf;
    abs_batch_vehicle_t *veh = (abs_batch_vehicle_t *)v[3].buf;
    abs_batch_figures_t *fig = (abs_batch_figures_t *)v[4].buf;
    abs_core_state_t *st = (abs_core_state_t *)v[5].buf;
    abs_core_inputs_t *in = (abs_core_inputs_t *)v[6].buf;
    abs_core_outputs_t *out = (abs_core_outputs_t *)v[7].buf;
    const uint32_t periods = (uint32_t)periods_l;
    const uint32_t k0 = (uint32_t)k0_l;
    Py_ssize_t stopped = 0;
    Py_BEGIN_ALLOW_THREADS
    /* the running vehicles in groups of ABS_BATCH_LANES, in order */
    abs_batch_vehicle_t *gv[ABS_BATCH_LANES];
    abs_batch_figures_t *gf[ABS_BATCH_LANES];
    abs_core_state_t *gs[ABS_BATCH_LANES];
    abs_core_inputs_t *gi[ABS_BATCH_LANES];
    abs_core_outputs_t *go[ABS_BATCH_LANES];
    uint32_t m = 0u;
    for (Py_ssize_t j = 0; j < n; j++) {
        if (veh[j].stopped == 0u) {
            gv[m] = &veh[j];
            gf[m] = &fig[j];
            gs[m] = &st[j];
            gi[m] = &in[j];
            go[m] = &out[j];
            m++;
        }
        if (m == (uint32_t)ABS_BATCH_LANES || (j == n - 1 && m > 0u)) {
            (void)abs_batch_loop_run(lp, pp, cp, gv, gf, gs, gi, go, m, noise, k0, periods, t0);
            for (uint32_t l = 0u; l < m; l++) {
                stopped += (gv[l]->stopped != 0u) ? 1 : 0;
            }
            m = 0u;
        }
    }
    Py_END_ALLOW_THREADS
    release_all(v, got);
    return PyLong_FromSsize_t(stopped);
}

/* plant_step(plant_params, vehicles, voltage_v (N x 4 float64), modulate (N x 4 uint8), t0_s) -> time after
 * the period; one plant period for every vehicle that has not stopped. */
static PyObject *cbatch_plant_step(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    static const char fn[] = "plant_step";
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "%s takes 5 arguments, got %zd", fn, nargs);
        return NULL;
    }
    const double t0 = PyFloat_AsDouble(args[4]);
    if (t0 == -1.0 && PyErr_Occurred()) {
        return NULL;
    }
    Py_buffer v[4];
    if (get_records(args[0], &v[0], sizeof(abs_batch_plant_params_t), 0, fn, "plant_params", 1) < 0) {
        return NULL;
    }
    if (get_records(args[1], &v[1], sizeof(abs_batch_vehicle_t), 1, fn, "vehicles", -1) < 0) {
        release_all(v, 1);
        return NULL;
    }
    const Py_ssize_t n = v[1].len / (Py_ssize_t)sizeof(abs_batch_vehicle_t);
    if (get_records(args[2], &v[2], sizeof(double), 0, fn, "voltage_v", n * NW) < 0) {
        release_all(v, 2);
        return NULL;
    }
    if (get_records(args[3], &v[3], 1u, 0, fn, "modulate", n * NW) < 0) {
        release_all(v, 3);
        return NULL;
    }
    const abs_batch_plant_params_t *pp = (const abs_batch_plant_params_t *)v[0].buf;
    abs_batch_vehicle_t *veh = (abs_batch_vehicle_t *)v[1].buf;
    const double *volts = (const double *)v[2].buf;
    const uint8_t *mod = (const uint8_t *)v[3].buf;
    double t = t0;
    for (Py_ssize_t j = 0; j < n; j++) {
        if (veh[j].stopped == 0u) {
            uint8_t newly = 0u;
            t = abs_batch_plant_step(pp, &veh[j], t0, &volts[j * NW], &mod[j * NW], &newly);
        }
    }
    release_all(v, 4);
    return PyFloat_FromDouble(t);
}

/* noise_period(noise_tables, key, period) -> the ABS_BATCH_NOISE_ROWS normals (abs_batch_noise_period);
 * noise_normal(noise_tables, key, period, row, word) -> one normal, slow path included; splitmix64(seed, i).
 * For the parity tests of sim.batch_noise. */
static int noise_args(PyObject *const *args, Py_ssize_t nargs, Py_ssize_t want, const char *fn, Py_buffer *view,
                      unsigned long long *ints)
{
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd arguments, got %zd", fn, want, nargs);
        return -1;
    }
    for (Py_ssize_t i = 1; i < want; i++) {
        ints[i - 1] = PyLong_AsUnsignedLongLong(args[i]);
        if (ints[i - 1] == (unsigned long long)-1 && PyErr_Occurred()) {
            return -1;
        }
        if (i >= 2 && ints[i - 1] > UINT32_MAX) {
            PyErr_Format(PyExc_OverflowError, "%s: argument %zd must fit uint32_t", fn, i + 1);
            return -1;
        }
    }
    return get_records(args[0], view, sizeof(abs_batch_noise_tables_t), 0, fn, "noise_tables", 1);
}

static PyObject *cbatch_noise_period(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer view;
    unsigned long long a[2];
    if (noise_args(args, nargs, 3, "noise_period", &view, a) < 0) {
        return NULL;
    }
    double out[ABS_BATCH_NOISE_ROWS];
    abs_batch_noise_period((const abs_batch_noise_tables_t *)view.buf, (uint64_t)a[0], (uint32_t)a[1], out);
    PyBuffer_Release(&view);
    PyObject *res = PyTuple_New(ABS_BATCH_NOISE_ROWS);
    for (Py_ssize_t i = 0; res != NULL && i < ABS_BATCH_NOISE_ROWS; i++) {
        PyObject *x = PyFloat_FromDouble(out[i]);
        if (x == NULL) {
            Py_CLEAR(res);
            break;
        }
        PyTuple_SET_ITEM(res, i, x);
    }
    return res;
}

static PyObject *cbatch_noise_normal(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer view;
    unsigned long long a[4];
    if (noise_args(args, nargs, 5, "noise_normal", &view, a) < 0) {
        return NULL;
    }
    const double x = abs_batch_noise_normal((const abs_batch_noise_tables_t *)view.buf, (uint64_t)a[0],
                                            (uint32_t)a[1], (uint32_t)a[2], (uint32_t)a[3]);
    PyBuffer_Release(&view);
    return PyFloat_FromDouble(x);
}

static PyObject *cbatch_splitmix64(PyObject *Py_UNUSED(module), PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 2) {
        PyErr_Format(PyExc_TypeError, "splitmix64 takes 2 arguments, got %zd", nargs);
        return NULL;
    }
    const unsigned long long seed = PyLong_AsUnsignedLongLong(args[0]);
    if (seed == (unsigned long long)-1 && PyErr_Occurred()) {
        return NULL;
    }
    const unsigned long long i = PyLong_AsUnsignedLongLong(args[1]);
    if (i == (unsigned long long)-1 && PyErr_Occurred()) {
        return NULL;
    }
    return PyLong_FromUnsignedLongLong(abs_batch_noise_splitmix64((uint64_t)seed, (uint64_t)i));
}

/* deliberate duplicate: controller/core/_ccore.c's method table has the same shape (METH_FASTCALL entries) */
static PyMethodDef cbatch_methods[] = {
    {"run_block", (PyCFunction)(void (*)(void))cbatch_run_block, METH_FASTCALL,
     "run_block(loop_params, plant_params, core_params, vehicles, figures, states, inputs, outputs, noise, "
    /* deliberate duplicate: the same table shape in controller/core/_ccore.c */
     "k0, periods, t0_s) -> vehicles stopped: the closed loop over a block of periods (GIL released)."},
    /* deliberate duplicate: entries of one method table have one shape (and _ccore.c's table too) */
    {"noise_period", (PyCFunction)(void (*)(void))cbatch_noise_period, METH_FASTCALL,
     "noise_period(noise_tables, key, period) -> the 10 normals of one vehicle and period (sim.batch_noise)."},
    {"noise_normal", (PyCFunction)(void (*)(void))cbatch_noise_normal, METH_FASTCALL,
     "noise_normal(noise_tables, key, period, row, word) -> one normal, slow path included."},
    /* deliberate duplicate: entries of one method table have one shape (and _ccore.c's table too) */
    {"splitmix64", (PyCFunction)(void (*)(void))cbatch_splitmix64, METH_FASTCALL,
     "splitmix64(seed, i) -> output i of SplitMix64 seeded with seed."},
    {"plant_step", (PyCFunction)(void (*)(void))cbatch_plant_step, METH_FASTCALL,
     "plant_step(plant_params, vehicles, voltage_v, modulate, t0_s) -> t: one plant period (running vehicles)."},
    {"layout", (PyCFunction)cbatch_layout, METH_NOARGS,
     "{'plant_params'|'loop_params'|'vehicle'|'figures': (sizeof, ((name, offset, kind, count), ...)), "
     "'core_sizes': {...}}; kind 'd' = double, 'B' = uint8_t, 'I' = uint32_t."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef cbatch_module = {
    PyModuleDef_HEAD_INIT, .m_name = "sim._cbatch",
    .m_doc = "The Monte Carlo batch loop in C (sim/c/abs_batch_loop.c); use sim.batch.",
    .m_size = -1, .m_methods = cbatch_methods,
};

PyMODINIT_FUNC PyInit__cbatch(void)
{
    PyObject *m = PyModule_Create(&cbatch_module);
    if (m == NULL) {
        return NULL;
    }
    if (PyModule_AddStringConstant(m, "SOURCE_HASH", ABS_CBATCH_SOURCE_HASH) < 0 ||
        PyModule_AddIntConstant(m, "NOISE_ROWS", ABS_BATCH_NOISE_ROWS) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
