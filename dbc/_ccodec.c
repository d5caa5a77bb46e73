/*
 * dbc/_ccodec.c - compiled backend of dbc.codec (CPython extension ``dbc._ccodec``).
 *
 * Why it exists: the generated pure-Python codec is ~10x faster than cantools at packing but only
 * ~2.5x at unpacking, because a CRC and an 11-signal decode cost ~1 us in CPython however the code is
 * written. This backend runs the same algorithm as the generated Python, table-driven from the same
 * SignalSpec objects (read from cantools at start-up, nothing hand-typed), and uses the board's own E2E
 * code (dbc/c/abs_e2e.c, compiled into this module) for the CRC, counter and sequence checks -- so
 * every test of the Python process also exercises the C that goes onto the piezo driver board.
 *
 * Results are bit-identical to the Python backend (tests/test_codec_backends.py): conversions are
 * done in double with round half to even computed like CPython's float round() (round_half_even(),
 * independent of the FPU rounding mode), in the same operation order, and the module is built with
 * -ffp-contract=off so that no FMA fuses ``raw * scale + offset``.
 *
 * Hot-path functions (Engine.pack, Engine.pack_protected, Engine.unpack) call no allocating API: the
 * frame is read through the bytes/bytearray macros or the buffer protocol, values are written into
 * the caller's array('d') buffer, and the returned status / counter are small cached ints. Misuse
 * (wrong argument types, a too-short buffer) raises TypeError / ValueError / BufferError before any
 * state changes; the exception types are not the Python backend's (docs/can.md, section 6).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>

#include <math.h>
#include <stdint.h>
#include <string.h>

#include "c/abs_e2e.h"

/* SHA-256 of the C sources, set by setup.py; dbc.codec refuses a build whose hash differs from the tree. */
#ifndef ABS_CCODEC_SOURCE_HASH
#define ABS_CCODEC_SOURCE_HASH ""
#endif

#define MAX_FRAME_BYTES 8
#define E2E_SIGNALS 3 /* CRC, CNT, DataIDNib come first in every P11C message (checked in Python) */

/* ---------------------------------------------------------------------------------------------- */
/* Receiver: dbc.e2e.P11Receiver with its state in the board's abs_e2e_rx_t                        */
/* ---------------------------------------------------------------------------------------------- */

typedef struct {
    PyObject_HEAD
    abs_e2e_rx_t rx;
} ReceiverObject;

/* The member table exposes the abs_e2e_rx_t fields directly; their C types must match. */
_Static_assert(sizeof(abs_e2e_status_t) == sizeof(int), "status is read as T_INT");
#define RX_FIELD(f) (offsetof(ReceiverObject, rx) + offsetof(abs_e2e_rx_t, f))

static int check_e2e_args(long data_id, long length)
{
    if (data_id < 0 || data_id > 0xFFF) {
        PyErr_SetString(PyExc_ValueError, "P11C Data IDs are 12 bit");
        return -1;
    }
    if (length < 2 || length > MAX_FRAME_BYTES) {
        PyErr_SetString(PyExc_ValueError, "a P11C frame needs CRC and counter bytes and fits classic CAN");
        return -1;
    }
    return 0;
}

static int receiver_init(ReceiverObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"data_id", "length", "max_delta_counter", NULL};
    long data_id, length, max_delta = ABS_E2E_DEFAULT_MAX_DELTA_COUNTER;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "ll|l", kwlist, &data_id, &length, &max_delta)) {
        return -1;
    }
    if (check_e2e_args(data_id, length) < 0) {
        return -1;
    }
    if (max_delta < 1 || max_delta > (long)ABS_E2E_COUNTER_MAX) {
        PyErr_SetString(PyExc_ValueError, "MaxDeltaCounter must be 1..14 with a 15-value counter");
        return -1;
    }
    abs_e2e_rx_init(&self->rx, (uint16_t)data_id, (uint8_t)length, (uint8_t)max_delta);
    return 0;
}

static PyObject *receiver_reset(ReceiverObject *self, PyObject *Py_UNUSED(ignored))
{
    abs_e2e_rx_reset(&self->rx);
    Py_RETURN_NONE;
}

static PyObject *receiver_reject(ReceiverObject *self, PyObject *arg)
{
    long status = PyLong_AsLong(arg);
    if (status == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (status < 0 || status > 0xFF) {
        PyErr_SetString(PyExc_ValueError, "an E2E status is one byte (dbc.e2e.E2EStatus)");
        return NULL;
    }
    self->rx.status = (abs_e2e_status_t)status;
    return PyLong_FromLong(status);
}

static PyObject *receiver_no_new_data(ReceiverObject *self, PyObject *Py_UNUSED(ignored))
{
    abs_e2e_no_new_data(&self->rx);
    return PyLong_FromLong((long)self->rx.status);
}

static PyObject *receiver_check_sequence(ReceiverObject *self, PyObject *arg)
{
    long counter = PyLong_AsLong(arg);
    if (counter == -1 && PyErr_Occurred()) {
        return NULL;
    }
    if (counter < 0) {
        PyErr_SetString(PyExc_ValueError, "an alive counter is not negative");
        return NULL;
    }
    /* Anything above 14 is INVALID_COUNTER, as in dbc.e2e.P11Receiver. */
    abs_e2e_check_sequence(&self->rx, (uint8_t)(counter > 0xF ? 0xF : counter));
    return PyLong_FromLong((long)self->rx.status);
}

/* Frame bytes of a bytes / bytearray / buffer object, zero-padded to MAX_FRAME_BYTES. Like the Python
 * backend's int.from_bytes(), bytes beyond the frame are ignored and missing bytes read as 0. */
static int read_frame(PyObject *data, uint8_t frame[MAX_FRAME_BYTES])
{
    const char *p;
    Py_ssize_t n;
    Py_buffer view;
    memset(frame, 0, MAX_FRAME_BYTES);
    if (PyBytes_CheckExact(data)) {
        p = PyBytes_AS_STRING(data);
        n = PyBytes_GET_SIZE(data);
    } else if (PyByteArray_CheckExact(data)) {
        p = PyByteArray_AS_STRING(data);
        n = PyByteArray_GET_SIZE(data);
    } else {
        if (PyObject_GetBuffer(data, &view, PyBUF_SIMPLE) < 0) {
            return -1;
        }
        n = view.len < MAX_FRAME_BYTES ? view.len : MAX_FRAME_BYTES;
        memcpy(frame, view.buf, (size_t)n);
        PyBuffer_Release(&view);
        return 0;
    }
    if (n > MAX_FRAME_BYTES) {
        n = MAX_FRAME_BYTES;
    }
    memcpy(frame, p, (size_t)n);
    return 0;
}

/* A DLC argument; an int too large for Py_ssize_t is simply "not this message's DLC" (-1). */
static int frame_length(PyObject *arg, Py_ssize_t *length)
{
    *length = PyLong_AsSsize_t(arg);
    if (*length == -1 && PyErr_Occurred()) {
        if (!PyErr_ExceptionMatches(PyExc_OverflowError)) {
            return -1;
        }
        PyErr_Clear();
        *length = -1;
    }
    return 0;
}

static PyObject *receiver_check(ReceiverObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    uint8_t frame[MAX_FRAME_BYTES];
    Py_ssize_t length;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "check(data, length) takes 2 arguments");
        return NULL;
    }
    if (frame_length(args[1], &length) < 0) {
        return NULL;
    }
    if (read_frame(args[0], frame) < 0) {
        return NULL;
    }
    /* Out-of-range DLCs cannot equal rx.length, so they report WRONG_DLC like any other mismatch. */
    abs_e2e_p11_check(&self->rx, frame, (length < 0 || length > MAX_FRAME_BYTES) ? (size_t)0xFF : (size_t)length);
    return PyLong_FromLong((long)self->rx.status);
}

static PyMethodDef receiver_methods[] = {
    {"reset", (PyCFunction)receiver_reset, METH_NOARGS, "Forget the counter: the next good frame is INITIAL."},
    {"reject", (PyCFunction)receiver_reject, METH_O, "Record a rejection found outside and return it."},
    {"no_new_data", (PyCFunction)receiver_no_new_data, METH_NOARGS, "A cycle without a frame: NO_NEW_DATA."},
    {"check_sequence", (PyCFunction)receiver_check_sequence, METH_O,
     "Counter check of a frame whose CRC passed; returns the E2EStatus value."},
    {"check", (PyCFunction)(void (*)(void))receiver_check, METH_FASTCALL,
     "Full P11C check of data[:length] (DLC, CRC + nibble, counter 0xF, sequence)."},
    {NULL, NULL, 0, NULL}};

static PyMemberDef receiver_members[] = {
    {"counter", T_BYTE, RX_FIELD(counter), READONLY, "last accepted counter (-1: none)"},
    {"status", T_INT, RX_FIELD(status), READONLY, "last E2EStatus value"},
    {"lost", T_UBYTE, RX_FIELD(lost), READONLY, "frames lost before the last OK_SOME_LOST"},
    {"max_delta_counter", T_UBYTE, RX_FIELD(max_delta), READONLY, "MaxDeltaCounter"},
    {"data_id", T_USHORT, RX_FIELD(data_id), READONLY, "12-bit E2E Data ID"},
    {"length", T_UBYTE, RX_FIELD(length), READONLY, "expected DLC"},
    {NULL, 0, 0, 0, NULL}};

static PyTypeObject ReceiverType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "dbc._ccodec.Receiver",
    .tp_doc = PyDoc_STR("P11C receiver state (same API as dbc.e2e.P11Receiver), backed by abs_e2e_rx_t."),
    .tp_basicsize = sizeof(ReceiverObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)receiver_init,
    .tp_methods = receiver_methods,
    .tp_members = receiver_members,
};

/* ---------------------------------------------------------------------------------------------- */
/* Sender: dbc.e2e.P11Sender                                                                        */
/* ---------------------------------------------------------------------------------------------- */

typedef struct {
    PyObject_HEAD
    unsigned short data_id;
    unsigned char length;
    unsigned char counter; /* next counter to send, 0..14 */
} SenderObject;

static int sender_init(SenderObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"data_id", "length", NULL};
    long data_id, length;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "ll", kwlist, &data_id, &length)) {
        return -1;
    }
    if (check_e2e_args(data_id, length) < 0) {
        return -1;
    }
    self->data_id = (unsigned short)data_id;
    self->length = (unsigned char)length;
    self->counter = 0u;
    return 0;
}

/* Writable contiguous bytes of an output frame buffer (bytearray fast path). */
static int frame_buffer(PyObject *buf, Py_buffer *view, uint8_t **out, Py_ssize_t need)
{
    Py_ssize_t n;
    view->obj = NULL;
    if (PyByteArray_CheckExact(buf)) {
        *out = (uint8_t *)PyByteArray_AS_STRING(buf);
        n = PyByteArray_GET_SIZE(buf);
    } else {
        if (PyObject_GetBuffer(buf, view, PyBUF_WRITABLE) < 0) {
            return -1;
        }
        *out = (uint8_t *)view->buf;
        n = view->len;
    }
    if (n < need) {
        if (view->obj != NULL) {
            PyBuffer_Release(view);
        }
        PyErr_SetString(PyExc_ValueError, "frame buffer is shorter than the message");
        return -1;
    }
    return 0;
}

static PyObject *sender_protect(SenderObject *self, PyObject *buf)
{
    Py_buffer view;
    uint8_t *frame;
    uint8_t counter = self->counter;
    if (self->length < 2u) {
        PyErr_SetString(PyExc_RuntimeError, "Sender is not initialised");
        return NULL;
    }
    if (frame_buffer(buf, &view, &frame, self->length) < 0) {
        return NULL;
    }
    abs_e2e_p11_protect(frame, self->length, self->data_id, counter);
    if (view.obj != NULL) {
        PyBuffer_Release(&view);
    }
    self->counter = abs_e2e_next_counter(counter);
    return PyLong_FromLong((long)counter);
}

static PyObject *sender_reset(SenderObject *self, PyObject *Py_UNUSED(ignored))
{
    self->counter = 0u;
    Py_RETURN_NONE;
}

static PyMethodDef sender_methods[] = {
    {"protect", (PyCFunction)sender_protect, METH_O,
     "Protect a packed frame in place with the next counter; returns the counter written."},
    {"reset", (PyCFunction)sender_reset, METH_NOARGS, "Restart the counter at 0."},
    {NULL, NULL, 0, NULL}};

static PyMemberDef sender_members[] = {
    {"counter", T_UBYTE, offsetof(SenderObject, counter), READONLY, "next alive counter, 0..14"},
    {"data_id", T_USHORT, offsetof(SenderObject, data_id), READONLY, "12-bit E2E Data ID"},
    {"length", T_UBYTE, offsetof(SenderObject, length), READONLY, "DLC"},
    {NULL, 0, 0, 0, NULL}};

static PyTypeObject SenderType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "dbc._ccodec.Sender",
    .tp_doc = PyDoc_STR("P11C sender state (same API as dbc.e2e.P11Sender)."),
    .tp_basicsize = sizeof(SenderObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)sender_init,
    .tp_methods = sender_methods,
    .tp_members = sender_members,
};

/* ---------------------------------------------------------------------------------------------- */
/* Engine: pack / pack_protected / unpack of one message                                            */
/* ---------------------------------------------------------------------------------------------- */

/* How a raw code becomes physical (and back); mirrors the three cases of the generated Python so the
 * results are bit-identical (e.g. no ``+ 0.0`` that would turn -0.0 into 0.0). */
enum { PHYS_IDENTITY = 0, PHYS_SCALE = 1, PHYS_AFFINE = 2 };

typedef struct {
    unsigned start;
    int is_signed;
    int kind;
    int has_sna;
    uint64_t mask;
    uint64_t sign;     /* 1 << (length - 1) */
    uint64_t sna_bits; /* SNA raw code, masked */
    double scale, offset, minimum, maximum;
    uint64_t min_bits, max_bits, nan_bits; /* raw codes (masked) written for < min, > max, NaN */
} signal_t;

typedef struct {
    PyObject_HEAD
    Py_ssize_t n_signals;
    Py_ssize_t length;
    signal_t *sig;
    PyObject *rx_obj; /* ReceiverObject or NULL (unprotected message) */
    PyObject *tx_obj; /* SenderObject or NULL */
    PyObject *sna_obj;
    Py_buffer sna; /* writable view of the MessageCodec.sna array('b'), held for the engine's life */
} EngineObject;

/* One row of the signal table: (start, length, signed, kind, scale, offset, minimum, maximum,
 * (min_bits, max_bits, nan_bits), sna_bits or None) -- built by dbc.codec.SignalSpec.c_layout(). */
static int parse_signal(PyObject *row, Py_ssize_t i, Py_ssize_t length, signal_t *s)
{
    Py_ssize_t start, bits;
    int is_signed, kind;
    unsigned long long min_bits, max_bits, nan_bits;
    PyObject *sna_raw;
    if (!PyTuple_Check(row)) {
        PyErr_Format(PyExc_TypeError, "signal %zd: the layout row must be a tuple", i);
        return -1;
    }
    if (!PyArg_ParseTuple(row, "nnpidddd(KKK)O", &start, &bits, &is_signed, &kind, &s->scale, &s->offset,
                          &s->minimum, &s->maximum, &min_bits, &max_bits, &nan_bits, &sna_raw)) {
        return -1;
    }
    if (bits < 1 || bits > 64 || start < 0 || start > 8 * length - bits || kind < PHYS_IDENTITY ||
        kind > PHYS_AFFINE) {
        PyErr_Format(PyExc_ValueError, "signal %zd: bad layout (start %zd, length %zd, kind %d)", i, start, bits,
                     kind);
        return -1;
    }
    s->start = (unsigned)start;
    s->is_signed = is_signed;
    s->kind = kind;
    s->mask = bits == 64 ? ~(uint64_t)0 : (((uint64_t)1 << bits) - 1u);
    s->sign = (uint64_t)1 << (bits - 1);
    s->min_bits = (uint64_t)min_bits & s->mask;
    s->max_bits = (uint64_t)max_bits & s->mask;
    s->nan_bits = (uint64_t)nan_bits & s->mask;
    s->has_sna = sna_raw != Py_None;
    s->sna_bits = 0u;
    if (s->has_sna) {
        unsigned long long v = PyLong_AsUnsignedLongLongMask(sna_raw);
        if (v == (unsigned long long)-1 && PyErr_Occurred()) {
            return -1;
        }
        s->sna_bits = (uint64_t)v & s->mask;
    }
    return 0;
}

/* Everything is validated into locals first and committed only on success: a failed __init__ leaves
 * the object unusable (methods raise) and holds no buffer export or reference. */
static int engine_init(EngineObject *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"length", "signals", "sna", "rx", "tx", NULL};
    Py_ssize_t length, i, n;
    PyObject *signals, *sna, *rx = Py_None, *tx = Py_None;
    signal_t *sig;
    Py_buffer view;
    if (self->sig != NULL) {
        PyErr_SetString(PyExc_RuntimeError, "Engine is already initialised");
        return -1;
    }
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "nO!O|OO", kwlist, &length, &PyTuple_Type, &signals, &sna,
                                     &rx, &tx)) {
        return -1;
    }
    if (length < 1 || length > MAX_FRAME_BYTES) {
        PyErr_SetString(PyExc_ValueError, "length must be 1..8 bytes (classic CAN)");
        return -1;
    }
    if ((rx == Py_None) != (tx == Py_None) || (rx != Py_None && (!PyObject_TypeCheck(rx, &ReceiverType) ||
                                                                 !PyObject_TypeCheck(tx, &SenderType)))) {
        PyErr_SetString(PyExc_TypeError, "rx and tx must both be None or a Receiver and a Sender");
        return -1;
    }
    if (rx != Py_None &&
        (((ReceiverObject *)rx)->rx.length != length || ((SenderObject *)tx)->length != length)) {
        PyErr_SetString(PyExc_ValueError, "rx / tx length differs from the message length");
        return -1;
    }
    n = PyTuple_GET_SIZE(signals);
    if (rx != Py_None && n < E2E_SIGNALS) {
        PyErr_SetString(PyExc_ValueError, "a protected message starts with its 3 E2E signals");
        return -1;
    }
    sig = PyMem_Calloc((size_t)(n > 0 ? n : 1), sizeof(signal_t));
    if (sig == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    for (i = 0; i < n; i++) {
        if (parse_signal(PyTuple_GET_ITEM(signals, i), i, length, &sig[i]) < 0) {
            PyMem_Free(sig);
            return -1;
        }
    }
    if (PyObject_GetBuffer(sna, &view, PyBUF_WRITABLE) < 0) {
        PyMem_Free(sig);
        return -1;
    }
    if (view.len < n) {
        PyBuffer_Release(&view);
        PyMem_Free(sig);
        PyErr_SetString(PyExc_ValueError, "sna buffer is shorter than the signal list");
        return -1;
    }
    self->sna = view;
    self->sna_obj = Py_NewRef(sna);
    if (rx != Py_None) {
        self->rx_obj = Py_NewRef(rx);
        self->tx_obj = Py_NewRef(tx);
    }
    self->n_signals = n;
    self->length = length;
    self->sig = sig;
    return 0;
}

static void engine_dealloc(EngineObject *self)
{
    if (self->sna_obj != NULL) {
        PyBuffer_Release(&self->sna);
        Py_CLEAR(self->sna_obj);
    }
    Py_CLEAR(self->rx_obj);
    Py_CLEAR(self->tx_obj);
    PyMem_Free(self->sig);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* Python's round() of a float: half to even, independent of the FPU rounding mode (rint is not). */
static inline double round_half_even(double x)
{
    double r = round(x);
    if (fabs(x - r) == 0.5) {
        r = 2.0 * round(x / 2.0);
    }
    return r;
}

/* Two's-complement low 64 bits of an integer-valued double, as Python's ``int(r) & mask`` sees them.
 * Values a DBC's limits allow beyond +-2^63 are reduced exactly (fmod of an integer is exact). */
static inline uint64_t integral_bits(double r)
{
    uint64_t u;
    if (r > -9223372036854775808.0 && r < 9223372036854775808.0) {
        return (uint64_t)(int64_t)r;
    }
    u = (uint64_t)fmod(fabs(r), 18446744073709551616.0);
    return r < 0.0 ? (uint64_t)0 - u : u;
}

/* Physical -> raw code (masked), as the generated Python: NaN -> SNA/initial, clamp, round half even. */
static inline uint64_t encode_signal(const signal_t *s, double x)
{
    double r;
    if (x != x) {
        return s->nan_bits;
    }
    if (x < s->minimum) {
        return s->min_bits;
    }
    if (x > s->maximum) {
        return s->max_bits;
    }
    /* deliberate duplicate: the same three conversion cases as the board codec (dbc/c/abs_codec.c), in
     * double on tables built at import; sharing one source is open (docs/porting.md section 4) */
    if (s->kind == PHYS_IDENTITY) {
        r = round_half_even(x);
    } else if (s->kind == PHYS_SCALE) {
        r = round_half_even(x / s->scale);
    } else {
        r = round_half_even((x - s->offset) / s->scale);
    }
    return integral_bits(r) & s->mask;
}

/* Values array('d') of at least n doubles; writable for unpack. */
static int values_buffer(PyObject *values, Py_buffer *view, Py_ssize_t n, int writable)
{
    if (PyObject_GetBuffer(values, view, (writable ? PyBUF_WRITABLE : 0) | PyBUF_FORMAT) < 0) {
        return -1;
    }
    if (view->itemsize != (Py_ssize_t)sizeof(double) || view->format == NULL || view->format[0] != 'd' ||
        view->format[1] != '\0' || view->len < n * (Py_ssize_t)sizeof(double)) {
        PyBuffer_Release(view);
        PyErr_SetString(PyExc_TypeError, "values must be an array('d') with one item per signal");
        return -1;
    }
    return 0;
}

static PyObject *not_initialised(void)
{
    PyErr_SetString(PyExc_RuntimeError, "Engine is not initialised (build it through dbc.codec.MessageCodec)");
    return NULL;
}

static void store_frame(uint8_t *frame, Py_ssize_t length, uint64_t u)
{
    Py_ssize_t k;
    for (k = 0; k < length; k++) {
        frame[k] = (uint8_t)(u >> (8 * k));
    }
}

static uint64_t encode_signals(const EngineObject *self, const double *v, Py_ssize_t first)
{
    uint64_t u = 0u;
    Py_ssize_t i;
    for (i = first; i < self->n_signals; i++) {
        const signal_t *s = &self->sig[i];
        u |= encode_signal(s, v[i]) << s->start;
    }
    return u;
}

static PyObject *engine_pack(EngineObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer vview, bview;
    uint8_t *frame;
    if (self->sig == NULL) {
        return not_initialised();
    }
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "pack(values, buf) takes 2 arguments");
        return NULL;
    }
    if (values_buffer(args[0], &vview, self->n_signals, 0) < 0) {
        return NULL;
    }
    if (frame_buffer(args[1], &bview, &frame, self->length) < 0) {
        PyBuffer_Release(&vview);
        return NULL;
    }
    store_frame(frame, self->length, encode_signals(self, (const double *)vview.buf, 0));
    if (bview.obj != NULL) {
        PyBuffer_Release(&bview);
    }
    PyBuffer_Release(&vview);
    Py_RETURN_NONE;
}

static PyObject *engine_pack_protected(EngineObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Py_buffer vview, bview;
    uint8_t *frame;
    SenderObject *tx = (SenderObject *)self->tx_obj;
    uint8_t counter;
    if (self->sig == NULL) {
        return not_initialised();
    }
    if (tx == NULL) {
        PyErr_SetString(PyExc_TypeError, "message is not E2E protected");
        return NULL;
    }
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "pack_protected(values, buf) takes 2 arguments");
        return NULL;
    }
    if (values_buffer(args[0], &vview, self->n_signals, 0) < 0) {
        return NULL;
    }
    if (frame_buffer(args[1], &bview, &frame, self->length) < 0) {
        PyBuffer_Release(&vview);
        return NULL;
    }
    counter = tx->counter;
    store_frame(frame, self->length, encode_signals(self, (const double *)vview.buf, E2E_SIGNALS));
    abs_e2e_p11_protect(frame, (size_t)self->length, tx->data_id, counter);
    tx->counter = abs_e2e_next_counter(counter);
    if (bview.obj != NULL) {
        PyBuffer_Release(&bview);
    }
    PyBuffer_Release(&vview);
    return PyLong_FromLong((long)counter);
}

static PyObject *engine_unpack(EngineObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    uint8_t frame[MAX_FRAME_BYTES];
    Py_buffer vview;
    Py_ssize_t length, i, k;
    uint64_t u = 0u;
    double *v;
    signed char *sna;
    ReceiverObject *rx = (ReceiverObject *)self->rx_obj;
    abs_e2e_status_t status = ABS_E2E_OK;
    if (self->sig == NULL) {
        return not_initialised();
    }
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "unpack(data, length, values) takes 3 arguments");
        return NULL;
    }
    /* All argument checks come before the receiver state changes: misuse raises and changes nothing. */
    if (frame_length(args[1], &length) < 0 || read_frame(args[0], frame) < 0) {
        return NULL;
    }
    if (values_buffer(args[2], &vview, self->n_signals, 1) < 0) {
        return NULL;
    }
    if (length != self->length) {
        if (rx != NULL) {
            rx->rx.status = ABS_E2E_WRONG_DLC;
        }
        PyBuffer_Release(&vview);
        return PyLong_FromLong((long)ABS_E2E_WRONG_DLC);
    }
    if (rx != NULL) {
        status = abs_e2e_p11_check(&rx->rx, frame, (size_t)length);
        if (!abs_e2e_accepted(status)) {
            PyBuffer_Release(&vview);
            return PyLong_FromLong((long)status);
        }
    }
    for (k = length - 1; k >= 0; k--) {
        u = (u << 8) | frame[k];
    }
    v = (double *)vview.buf;
    sna = (signed char *)self->sna.buf;
    for (i = 0; i < self->n_signals; i++) {
        const signal_t *s = &self->sig[i];
        uint64_t bits = (u >> s->start) & s->mask;
        double raw;
        if (s->has_sna && bits == s->sna_bits) {
            v[i] = Py_NAN;
            sna[i] = 1;
            continue;
        }
        if (s->has_sna) {
            sna[i] = 0;
        }
        raw = s->is_signed ? (double)(int64_t)((bits ^ s->sign) - s->sign) : (double)bits;
        if (s->kind == PHYS_IDENTITY) {
            v[i] = raw;
        } else if (s->kind == PHYS_SCALE) {
            v[i] = raw * s->scale;
        } else {
            v[i] = raw * s->scale + s->offset;
        }
    }
    PyBuffer_Release(&vview);
    return PyLong_FromLong((long)status);
}

/* deliberate duplicate: a METH_FASTCALL method table, the same shape in every extension and object type */
static PyMethodDef engine_methods[] = {
    {"pack", (PyCFunction)(void (*)(void))engine_pack, METH_FASTCALL,
     "pack(values, buf): every signal from values (clamped; NaN -> SNA or initial)."},
    {"pack_protected", (PyCFunction)(void (*)(void))engine_pack_protected, METH_FASTCALL,
     "pack_protected(values, buf) -> counter: payload, next counter, Data-ID nibble, CRC."},
    {"unpack", (PyCFunction)(void (*)(void))engine_unpack, METH_FASTCALL,
     "unpack(data, length, values) -> E2EStatus value; values written only if accepted."},
    {NULL, NULL, 0, NULL}};

static PyTypeObject EngineType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "dbc._ccodec.Engine",
    .tp_doc = PyDoc_STR("Table-driven codec of one message; build through dbc.codec.MessageCodec."),
    .tp_basicsize = sizeof(EngineObject),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)engine_init,
    .tp_dealloc = (destructor)engine_dealloc,
    .tp_methods = engine_methods,
};

/* ---------------------------------------------------------------------------------------------- */

static struct PyModuleDef ccodec_module = {
    PyModuleDef_HEAD_INIT, .m_name = "dbc._ccodec",
    .m_doc = PyDoc_STR("Compiled backend of dbc.codec (see dbc/_ccodec.c)."), .m_size = -1};

PyMODINIT_FUNC PyInit__ccodec(void)
{
    PyObject *m;
    if (PyType_Ready(&ReceiverType) < 0 || PyType_Ready(&SenderType) < 0 || PyType_Ready(&EngineType) < 0) {
        return NULL;
    }
    m = PyModule_Create(&ccodec_module);
    if (m == NULL) {
        return NULL;
    }
    if (PyModule_AddObjectRef(m, "Receiver", (PyObject *)&ReceiverType) < 0 ||
        PyModule_AddObjectRef(m, "Sender", (PyObject *)&SenderType) < 0 ||
        PyModule_AddObjectRef(m, "Engine", (PyObject *)&EngineType) < 0 ||
        PyModule_AddStringConstant(m, "SOURCE_HASH", ABS_CCODEC_SOURCE_HASH) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
