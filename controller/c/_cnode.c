/*
 * controller/c/_cnode.c - host backend of the ECU node: the board's C node (controller/c/abs_node.c,
 * abs_shell.c with controller/safety/c, controller/core/c and dbc/c; real_t = double) as a CPython
 * extension, selected through controller.cnode (ABS_ECU_BACKEND).
 *
 * One type, ``Node``: an abs_node_t with its const configuration and calibration table in one private
 * bytearray (``storage``; its address never changes, so the node's pointers to its config stay valid).
 * The methods are the node's entry points, one argument check each and the call into the C: on_frame,
 * cycle, heartbeat, encode_safe, can_status, on_error_frame, on_unknown, and the shell's own (refresh,
 * encode_cmd / encode_status / encode_dtc / encode_diag) for the shell-level tests. Everything else --
 * the shell's receive records, the supervisor, the core's inputs / state / outputs, the counters -- is
 * read and written by controller.cnode through views of ``storage`` at the offsets of ``layout()``
 * (the safety structs as controller.safety._csafety objects, the core's with controller.core._ccore's
 * field table): one struct, no copies.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "_pyarg.h"
#include "abs_node.h"

#ifndef ABS_CNODE_SOURCE_HASH
#define ABS_CNODE_SOURCE_HASH ""
#endif
/* Built twice by setup.py, as the core's extension: real_t = double (the default node, bit-identical to the
 * Python node) and real_t = float (-DABS_CORE_REAL_FLOAT -DABS_CODEC_REAL_FLOAT: the board's arithmetic). */
#ifdef ABS_CORE_REAL_FLOAT
#define MODNAME "controller._cnode_f32"
#define CNODE_INIT PyInit__cnode_f32
#define REAL_NAME "float32"
#define REAL_FORMAT "f"
#else
#define MODNAME "controller._cnode"
#define CNODE_INIT PyInit__cnode
#define REAL_NAME "float64"
#define REAL_FORMAT "d"
#endif

/* The node and what it points to, in one allocation. */
typedef struct {
    abs_node_t node;
    abs_node_config_t config;
    abs_node_calibration_t calibration[ABS_NODE_N_ROADS][2];
} host_node_t;

typedef struct {
    PyObject_HEAD
    PyObject *storage; /* bytearray(sizeof(host_node_t)) */
    host_node_t *h;    /* its buffer (NULL until __init__ succeeded) */
} NodeObject;

#define NODE(self) (&((NodeObject *)(self))->h->node)

static int ready(PyObject *self)
{
    if (((NodeObject *)self)->h == NULL) {
        PyErr_SetString(PyExc_RuntimeError, MODNAME ".Node is not initialised");
        return 0;
    }
    return 1;
}

static int nargs_is(Py_ssize_t nargs, Py_ssize_t want, const char *fn)
{
    if (nargs != want) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd arguments, got %zd", fn, want, nargs);
        return 0;
    }
    return 1;
}

/* ---------------------------------------------------------------------------------------------- */
/* Construction                                                                                     */
/* ---------------------------------------------------------------------------------------------- */

static PyObject *node_new(PyTypeObject *type, PyObject *Py_UNUSED(args), PyObject *Py_UNUSED(kwds))
{
    NodeObject *self = (NodeObject *)type->tp_alloc(type, 0);
    if (self == NULL) {
        return NULL;
    }
    self->storage = PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)sizeof(host_node_t));
    if (self->storage == NULL) {
        Py_DECREF(self);
        return NULL;
    }
    memset(PyByteArray_AS_STRING(self->storage), 0, sizeof(host_node_t));
    if (((uintptr_t)PyByteArray_AS_STRING(self->storage) % sizeof(double)) != 0u) {
        Py_DECREF(self);
        PyErr_SetString(PyExc_SystemError, "bytearray storage is not aligned for real_t");
        return NULL;
    }
    self->h = NULL;
    return (PyObject *)self;
}

/*
 * Node(calibration, road, sensing, paper_target, max_step_v, limit_v, div_status, div_diag, timeouts_ns,
 *      reset_cause=0):
 * calibration = the bytes of abs_node_calibration_t[ABS_NODE_N_ROADS][2] (controller.cnode packs them from
 * ControllerParams with layout()); timeouts_ns = one int per receive slot.
 */
static int node_init(NodeObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"calibration", "road", "sensing", "paper_target", "max_step_v", "limit_v",
                             "div_status", "div_diag", "timeouts_ns", "reset_cause", NULL};
    Py_buffer cal;
    int road;
    int sensing;
    int paper;
    double max_step_v;
    double limit_v;
    unsigned int div_status;
    unsigned int div_diag;
    PyObject *timeouts;
    unsigned char reset_cause = 0u;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "y*iipddIIO|b", kwlist, &cal, &road, &sensing, &paper,
                                     &max_step_v, &limit_v, &div_status, &div_diag, &timeouts, &reset_cause)) {
        return -1;
    }
    host_node_t *h = (host_node_t *)(void *)PyByteArray_AS_STRING(self->storage);
    self->h = NULL;
    if (cal.len != (Py_ssize_t)sizeof h->calibration) {
        PyErr_Format(PyExc_ValueError, "calibration must be %zu bytes, got %zd", sizeof h->calibration, cal.len);
        PyBuffer_Release(&cal);
        return -1;
    }
    memcpy(h->calibration, cal.buf, sizeof h->calibration);
    PyBuffer_Release(&cal);
    PyObject *seq = PySequence_Fast(timeouts, "timeouts_ns must be a sequence of ints");
    if (seq == NULL) {
        return -1;
    }
    if (PySequence_Fast_GET_SIZE(seq) != (Py_ssize_t)ABS_SHELL_N_RX) {
        PyErr_Format(PyExc_ValueError, "timeouts_ns needs %u values, got %zd", ABS_SHELL_N_RX,
                     PySequence_Fast_GET_SIZE(seq));
        Py_DECREF(seq);
        return -1;
    }
    for (Py_ssize_t i = 0; i < (Py_ssize_t)ABS_SHELL_N_RX; i++) {
        if (pyarg_i64(PySequence_Fast_GET_ITEM(seq, i), &h->config.rx_timeout_ns[i]) < 0) {
            Py_DECREF(seq);
            return -1;
        }
    }
    Py_DECREF(seq);
    for (uint32_t r = 0u; r < ABS_NODE_N_ROADS; r++) {
        h->config.calibration[r][0] = &h->calibration[r][0];
        h->config.calibration[r][1] = &h->calibration[r][1];
    }
    h->config.road = (int32_t)road;
    h->config.sensing = (int32_t)sensing;
    h->config.paper_target = paper ? 1u : 0u;
    h->config.max_step_v = (real_t)max_step_v;
    h->config.limit_v = (real_t)limit_v;
    h->config.div_status = (uint32_t)div_status;
    h->config.div_diag = (uint32_t)div_diag;
    h->config.reset_cause = (uint8_t)reset_cause;
    if (abs_node_setup(&h->node, &h->config) != 0) {
        PyErr_SetString(PyExc_ValueError,
                        "abs_node_setup refused the configuration (road / sensing / dividers / reset cause)");
        return -1;
    }
    self->h = h;
    return 0;
}

static void node_dealloc(NodeObject *self)
{
    Py_CLEAR(self->storage);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* ---------------------------------------------------------------------------------------------- */
/* Entry points                                                                                     */
/* ---------------------------------------------------------------------------------------------- */

/* on_frame(frame_id, data, dlc, now_ns) -> slot (-1: not ours). data: any bytes-like object; bytes beyond
 * 8 are ignored and missing ones read as 0 (the Python codec's int.from_bytes of a short frame). */
static PyObject *node_on_frame(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (!nargs_is(nargs, 4, "on_frame(frame_id, data, dlc, now_ns)") || !ready(self)) {
        return NULL;
    }
    const unsigned long fid = PyLong_AsUnsignedLongMask(args[0]);
    const long dlc = PyLong_AsLong(args[2]);
    int64_t now_ns;
    if (PyErr_Occurred() || pyarg_i64(args[3], &now_ns) < 0) {
        return NULL;
    }
    uint8_t data[ABS_SHELL_FRAME_BYTES] = {0};
    Py_buffer b;
    if (PyObject_GetBuffer(args[1], &b, PyBUF_SIMPLE) < 0) {
        return NULL;
    }
    memcpy(data, b.buf, (size_t)(b.len < (Py_ssize_t)sizeof data ? b.len : (Py_ssize_t)sizeof data));
    PyBuffer_Release(&b);
    const uint32_t d = (dlc < 0 || dlc > 64) ? 64u : (uint32_t)dlc; /* any out-of-range DLC is wrong */
    return PyLong_FromLong((long)abs_node_on_frame(NODE(self), (uint32_t)fid, data, d, now_ns));
}

/* cycle(now_ns, stopping) -> n_tx, or ABS_NODE_ERR_CALIBRATION_REFUSED (< 0). */
static PyObject *node_cycle(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t now_ns;
    if (!nargs_is(nargs, 2, "cycle(now_ns, stopping)") || !ready(self) || pyarg_i64(args[0], &now_ns) < 0) {
        return NULL;
    }
    const int stopping = PyObject_IsTrue(args[1]);
    if (stopping < 0) {
        return NULL;
    }
    return PyLong_FromLong((long)abs_node_cycle(NODE(self), now_ns, stopping ? 1u : 0u));
}

static PyObject *node_heartbeat(PyObject *self, PyObject *Py_UNUSED(ignored))
{
    if (!ready(self)) {
        return NULL;
    }
    return PyLong_FromUnsignedLong((unsigned long)abs_node_heartbeat(NODE(self)));
}

static PyObject *node_encode_safe(PyObject *self, PyObject *Py_UNUSED(ignored))
{
    if (!ready(self)) {
        return NULL;
    }
    abs_node_encode_safe(NODE(self));
    Py_RETURN_NONE;
}

static PyObject *node_on_error_frame(PyObject *self, PyObject *Py_UNUSED(ignored))
{
    if (!ready(self)) {
        return NULL;
    }
    abs_node_on_error_frame(NODE(self));
    Py_RETURN_NONE;
}

static PyObject *node_on_unknown(PyObject *self, PyObject *Py_UNUSED(ignored))
{
    if (!ready(self)) {
        return NULL;
    }
    abs_node_on_unknown(NODE(self));
    Py_RETURN_NONE;
}

/* can_status(state, now_ns) -> True when the board should start bus-off recovery now. */
static PyObject *node_can_status(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t now_ns;
    if (!nargs_is(nargs, 2, "can_status(state, now_ns)") || !ready(self) || pyarg_i64(args[1], &now_ns) < 0) {
        return NULL;
    }
    const long state = PyLong_AsLong(args[0]);
    if (state == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (state < ABS_NODE_CAN_ACTIVE || state > ABS_NODE_CAN_RECOVERING) {
        PyErr_Format(PyExc_ValueError, "CAN state must be 0..4 (abs_hal_can_state_t), got %ld", state);
        return NULL;
    }
    return PyBool_FromLong((long)(abs_node_can_status(NODE(self), (int32_t)state, now_ns) & ABS_NODE_CAN_RECOVER));
}

/* The shell's own entry points (EcuShell.refresh / encode_*), for the shell-level tests. */
static PyObject *node_refresh(PyObject *self, PyObject *arg)
{
    int64_t now_ns;
    if (!ready(self) || pyarg_i64(arg, &now_ns) < 0) {
        return NULL;
    }
    return PyBool_FromLong((long)abs_shell_refresh(&NODE(self)->shell, now_ns));
}

static PyObject *node_encode_cmd(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double max_step_v;
    double limit_v;
    if (!nargs_is(nargs, 3, "encode_cmd(safe, max_step_v, limit_v)") || !ready(self) ||
        pyarg_double(args[1], &max_step_v) < 0 || pyarg_double(args[2], &limit_v) < 0) {
        return NULL;
    }
    const int safe = PyObject_IsTrue(args[0]);
    if (safe < 0) {
        return NULL;
    }
    abs_node_t *n = NODE(self);
    abs_shell_encode_cmd(&n->shell, &n->safety.monitors, &n->out, safe ? 1u : 0u, (real_t)max_step_v,
                         (real_t)limit_v);
    Py_RETURN_NONE;
}

static PyObject *node_encode_status(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    int64_t v[5];
    if (!nargs_is(nargs, 5, "encode_status(mode, discharge, deadline_misses, overruns, lamp)") || !ready(self)) {
        return NULL;
    }
    for (int k = 0; k < 5; k++) {
        if (k == 1) {
            const int t = PyObject_IsTrue(args[1]);
            if (t < 0) {
                return NULL;
            }
            v[1] = t;
        } else if (pyarg_i64(args[k], &v[k]) < 0) {
            return NULL;
        }
    }
    abs_node_t *n = NODE(self);
    abs_shell_encode_status(&n->shell, (int32_t)v[0], &n->out, v[1] ? 1u : 0u, v[2], v[3], (int32_t)v[4]);
    Py_RETURN_NONE;
}

static PyObject *node_encode_dtc(PyObject *self, PyObject *Py_UNUSED(ignored))
{
    if (!ready(self)) {
        return NULL;
    }
    abs_shell_encode_dtc(&NODE(self)->shell, &NODE(self)->safety_out);
    Py_RETURN_NONE;
}

static PyObject *node_encode_diag(PyObject *self, PyObject *arg)
{
    const int valid = PyObject_IsTrue(arg);
    if (!ready(self) || valid < 0) {
        return NULL;
    }
    abs_shell_encode_diag(&NODE(self)->shell, &NODE(self)->out, valid ? 1u : 0u);
    Py_RETURN_NONE;
}

static PyObject *node_get_storage(NodeObject *self, void *Py_UNUSED(closure))
{
    return Py_NewRef(self->storage);
}

/* deliberate duplicate: a METH_FASTCALL method table, the same shape in every extension and object type */
static PyMethodDef node_methods[] = {
    /* deliberate duplicate: one entry per entry point, the same shape by nature */
    {"on_frame", (PyCFunction)(void (*)(void))node_on_frame, METH_FASTCALL,
     "on_frame(frame_id, data, dlc, now_ns): one received frame (abs_node_on_frame); returns its slot."},
    {"cycle", (PyCFunction)(void (*)(void))node_cycle, METH_FASTCALL,
     "cycle(now_ns, stopping): one period (abs_node_cycle); n_tx, or < 0 for a refused calibration."},
    {"heartbeat", (PyCFunction)node_heartbeat, METH_NOARGS, "ABS_Status outside the cycle; returns its tx index."},
    {"encode_safe", (PyCFunction)node_encode_safe, METH_NOARGS, "The safe command alone into tx[0]."},
    {"on_error_frame", (PyCFunction)node_on_error_frame, METH_NOARGS, "An error / remote frame: counted."},
    {"on_unknown", (PyCFunction)node_on_unknown, METH_NOARGS, "A frame this ECU does not read: counted."},
    /* deliberate duplicate: one entry per entry point, the same shape by nature */
    {"can_status", (PyCFunction)(void (*)(void))node_can_status, METH_FASTCALL,
     "can_status(state, now_ns): the CAN controller's state; True = start bus-off recovery now."},
    {"refresh", (PyCFunction)node_refresh, METH_O, "refresh(now_ns): the shell's *_valid flags (abs_shell_refresh)."},
    {"encode_cmd", (PyCFunction)(void (*)(void))node_encode_cmd, METH_FASTCALL,
     "encode_cmd(safe, max_step_v, limit_v): ABS_PiezoCmd from the node's outputs (abs_shell_encode_cmd)."},
    {"encode_status", (PyCFunction)(void (*)(void))node_encode_status, METH_FASTCALL,
     "encode_status(mode, discharge, deadline_misses, overruns, lamp): ABS_Status (abs_shell_encode_status)."},
    {"encode_dtc", (PyCFunction)node_encode_dtc, METH_NOARGS, "ABS_StatusDtc from the node's safety outputs."},
    {"encode_diag", (PyCFunction)node_encode_diag, METH_O, "encode_diag(valid): ABS_Diag from the node's outputs."},
    {NULL, NULL, 0, NULL},
};

static PyGetSetDef node_getset[] = {
    {"storage", (getter)node_get_storage, NULL, "The bytearray holding the node (layout()).", NULL},
    {NULL, NULL, NULL, NULL, NULL},
};

static PyTypeObject NodeType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = MODNAME ".Node",
    .tp_basicsize = sizeof(NodeObject),
    .tp_dealloc = (destructor)node_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_BASETYPE,
    .tp_doc = "abs_node_t with its configuration (controller/c/abs_node.h); controller.cnode wraps it as an EcuNode.",
    .tp_methods = node_methods,
    .tp_getset = node_getset,
    .tp_new = node_new,
    .tp_init = (initproc)node_init,
};

/* ---------------------------------------------------------------------------------------------- */
/* layout(): where everything is in ``storage``                                                     */
/* ---------------------------------------------------------------------------------------------- */

#define NODE_AT(field) ((Py_ssize_t)(offsetof(host_node_t, node) + offsetof(abs_node_t, field)))
#define SHELL_AT(field) (NODE_AT(shell) + (Py_ssize_t)offsetof(abs_shell_t, field))

typedef struct {
    const char *name;
    Py_ssize_t offset;
    const char *format; /* struct module / memoryview format of one item */
    Py_ssize_t count;
} item_t;

/* Scalars and arrays of the node and its shell that controller.cnode exposes (attribute name, offset). */
static const item_t ITEMS[] = {
    {"k", NODE_AT(k), "q", 1},
    {"deadline_misses", NODE_AT(deadline_misses), "q", 1},
    {"overruns", NODE_AT(overruns), "q", 1},
    {"stalls", NODE_AT(stalls), "q", 1},
    {"bus_off_count", NODE_AT(bus_off_count), "q", 1},
    {"bus_off_since_ns", NODE_AT(bus_off_since_ns), "q", 1},
    {"mode", NODE_AT(mode), "i", 1},
    {"can_state", NODE_AT(can_state), "i", 1},
    {"key_road", NODE_AT(key_road), "i", 1},
    {"key_sensing", NODE_AT(key_sensing), "i", 1},
    {"n_tx", NODE_AT(n_tx), "I", 1},
    {"tx", NODE_AT(tx), "I", ABS_SHELL_N_TX},
    {"started", NODE_AT(started), "B", 1},
    {"safe", NODE_AT(safe), "B", 1},
    {"discharge", NODE_AT(discharge), "B", 1},
    {"safety.internal_error", NODE_AT(safety) + (Py_ssize_t)offsetof(abs_supervisor_t, internal_error), "B", 1},
    {"shell.sent_v", SHELL_AT(sent_v), REAL_FORMAT, 4},
    {"shell.sent_mod", SHELL_AT(sent_mod), "b", 4},
    {"shell.pedal_pressed", SHELL_AT(pedal_pressed), "B", 1},
    {"shell.sim_road", SHELL_AT(sim_road), "i", 1},
    {"shell.sim_sensing", SHELL_AT(sim_sensing), "i", 1},
    {"shell.sim_run_state", SHELL_AT(sim_run_state), "i", 1},
    {"shell.alive_counter", SHELL_AT(alive_counter), "I", 1},
    {"shell.frames_rejected", SHELL_AT(frames_rejected), "q", 1},
    {"shell.frames_unknown", SHELL_AT(frames_unknown), "q", 1},
    {"shell.error_frames", SHELL_AT(error_frames), "q", 1},
    {"shell.tx_counter", SHELL_AT(tx_counter), "B", ABS_SHELL_N_TX},
    {"shell.frame", SHELL_AT(frame), "B", ABS_SHELL_N_TX * ABS_SHELL_FRAME_BYTES},
};

/* Sub-structs viewed through the other extensions' types / field tables. */
static const item_t STRUCTS[] = {
    {"inputs", SHELL_AT(inputs), "abs_core_inputs_t", (Py_ssize_t)sizeof(abs_core_inputs_t)},
    {"rx_check", SHELL_AT(rx_check), "abs_rx_checker_t", (Py_ssize_t)sizeof(abs_rx_checker_t)},
    {"rx", SHELL_AT(rx), "abs_rx_status_t", (Py_ssize_t)sizeof(abs_rx_status_t)},
    {"safety", NODE_AT(safety), "abs_supervisor_t", (Py_ssize_t)sizeof(abs_supervisor_t)},
    {"safety.dtcs", NODE_AT(safety) + (Py_ssize_t)offsetof(abs_supervisor_t, dtcs), "abs_dtc_memory_t",
     (Py_ssize_t)sizeof(abs_dtc_memory_t)},
    {"safety.modes", NODE_AT(safety) + (Py_ssize_t)offsetof(abs_supervisor_t, modes), "abs_mode_manager_t",
     (Py_ssize_t)sizeof(abs_mode_manager_t)},
    {"safety_in", NODE_AT(safety_in), "abs_safety_inputs_t", (Py_ssize_t)sizeof(abs_safety_inputs_t)},
    {"safety_out", NODE_AT(safety_out), "abs_safety_outputs_t", (Py_ssize_t)sizeof(abs_safety_outputs_t)},
    {"state", NODE_AT(state), "abs_core_state_t", (Py_ssize_t)sizeof(abs_core_state_t)},
    {"out", NODE_AT(out), "abs_core_outputs_t", (Py_ssize_t)sizeof(abs_core_outputs_t)},
};

static PyObject *items_dict(const item_t *items, size_t n)
{
    PyObject *d = PyDict_New();
    for (size_t i = 0; d != NULL && i < n; i++) {
        PyObject *v = Py_BuildValue("(nsn)", items[i].offset, items[i].format, items[i].count);
        if (v == NULL || PyDict_SetItemString(d, items[i].name, v) < 0) {
            Py_XDECREF(v);
            Py_CLEAR(d);
            break;
        }
        Py_DECREF(v);
    }
    return d;
}

/* layout() -> {"size", "items": {name: (offset, format, count)}, "structs": {name: (offset, C type, size)},
 *              "calibration": (sizeof abs_node_calibration_t, offset of core, offset of safety, n_roads)} */
static PyObject *cnode_layout(PyObject *Py_UNUSED(module), PyObject *Py_UNUSED(ignored))
{
    PyObject *items = items_dict(ITEMS, sizeof ITEMS / sizeof ITEMS[0]);
    PyObject *structs = items == NULL ? NULL : items_dict(STRUCTS, sizeof STRUCTS / sizeof STRUCTS[0]);
    if (structs == NULL) {
        Py_XDECREF(items);
        return NULL;
    }
    return Py_BuildValue("{snsNsNs(nnnnn)}", "size", (Py_ssize_t)sizeof(host_node_t), "items", items, "structs",
                         structs, "calibration", (Py_ssize_t)sizeof(abs_node_calibration_t),
                         (Py_ssize_t)offsetof(abs_node_calibration_t, core),
                         (Py_ssize_t)offsetof(abs_node_calibration_t, safety),
                         (Py_ssize_t)sizeof(abs_safety_params_t), (Py_ssize_t)ABS_NODE_N_ROADS);
}

static PyMethodDef module_methods[] = {
    {"layout", (PyCFunction)cnode_layout, METH_NOARGS, "Offsets of the node's parts in Node.storage."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT, MODNAME,
    "The ECU node in the board's C (controller/c/abs_node.c), real_t = " REAL_NAME "; see controller.cnode.",
    -1, module_methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC CNODE_INIT(void)
{
    if (PyType_Ready(&NodeType) < 0) {
        return NULL;
    }
    PyObject *m = PyModule_Create(&module_def);
    if (m == NULL) {
        return NULL;
    }
    if (PyModule_AddObjectRef(m, "Node", (PyObject *)&NodeType) < 0 ||
        PyModule_AddStringConstant(m, "SOURCE_HASH", ABS_CNODE_SOURCE_HASH) < 0 ||
        PyModule_AddStringConstant(m, "REAL", REAL_NAME) < 0 ||
        PyModule_AddIntConstant(m, "ERR_CALIBRATION_REFUSED", (long)ABS_NODE_ERR_CALIBRATION_REFUSED) < 0 ||
        PyModule_AddIntConstant(m, "N_RX", (long)ABS_SHELL_N_RX) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
