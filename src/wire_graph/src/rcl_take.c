/* wire_graph.rcl_take: takes of serialized messages straight from rcl, the loop in C.
 *
 * rclpy's Subscription.take_message allocates a serialized-message buffer and builds a dict of
 * the message info on every take (about 2 us); a lockstep tick takes ten messages. These take
 * with rcl_take_serialized_message into one reused buffer and copy each message out as bytes:
 * the same messages, in the same order, from the same rcl subscription (``handle.pointer``). */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <rcl/error_handling.h>
#include <rcl/subscription.h>

/* Reused by every take: the GIL is held from the take to the copy out of it. */
static rcl_serialized_message_t buffer;
static int buffer_ready;

/* 1: a message in `buffer` and `info`; 0: none pending; -1: an exception set. */
static int take_one(PyObject *pointer, rmw_message_info_t *info)
{
    const rcl_subscription_t *subscription = PyLong_AsVoidPtr(pointer);
    if (subscription == NULL) {
        if (!PyErr_Occurred()) {
            PyErr_SetString(PyExc_ValueError, "rcl_take: a null subscription pointer");
        }
        return -1;
    }
    if (!buffer_ready) {
        rcutils_allocator_t allocator = rcutils_get_default_allocator();
        buffer = rmw_get_zero_initialized_serialized_message();
        if (rmw_serialized_message_init(&buffer, 1024, &allocator) != RMW_RET_OK) {
            rcl_reset_error();
            PyErr_NoMemory();
            return -1;
        }
        buffer_ready = 1;
    }
    rcl_ret_t ret = rcl_take_serialized_message(subscription, &buffer, info, NULL);
    if (ret == RCL_RET_OK) {
        return 1;
    }
    if (ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED) {
        return 0;
    }
    PyErr_Format(PyExc_RuntimeError, "rcl_take_serialized_message: %s", rcl_get_error_string().str);
    rcl_reset_error();
    return -1;
}

static PyObject *taken_bytes(void)
{
    return PyBytes_FromStringAndSize((const char *)buffer.buffer, (Py_ssize_t)buffer.buffer_length);
}

static PyObject *take(PyObject *module, PyObject *pointer)
{
    (void)module;
    rmw_message_info_t info = rmw_get_zero_initialized_message_info();
    int taken = take_one(pointer, &info);
    if (taken < 0) {
        return NULL;
    }
    if (taken == 0) {
        Py_RETURN_NONE;
    }
    return taken_bytes();
}

/* Appends `item` to `list` and releases it: 0, or -1 with an exception set. */
static int append(PyObject *list, PyObject *item)
{
    int failed = item == NULL || PyList_Append(list, item) < 0;
    Py_XDECREF(item);
    return failed ? -1 : 0;
}

/* Every message pending, in order, appended to `messages` and, when `sources` and `sequences` are
 * given, its source timestamp and publication sequence number to them: 0, or -1 with an exception set. */
static int take_pending(PyObject *pointer, PyObject *messages, PyObject *sources, PyObject *sequences)
{
    rmw_message_info_t info = rmw_get_zero_initialized_message_info();
    int taken;
    while ((taken = take_one(pointer, &info)) == 1) {
        if (append(messages, taken_bytes()) < 0 ||
            (sources != NULL && (append(sources, PyLong_FromLongLong(info.source_timestamp)) < 0 ||
                                 append(sequences, PyLong_FromUnsignedLongLong(info.publication_sequence_number)) < 0))) {
            return -1;
        }
    }
    return taken;
}

static PyObject *take_all(PyObject *module, PyObject *pointer)
{
    (void)module;
    PyObject *messages = PyList_New(0);
    if (messages == NULL || take_pending(pointer, messages, NULL, NULL) < 0) {
        Py_XDECREF(messages);
        return NULL;
    }
    return messages;
}

static PyObject *take_all_with_info(PyObject *module, PyObject *pointer)
{
    (void)module;
    PyObject *messages = PyList_New(0), *sources = PyList_New(0), *sequences = PyList_New(0);
    if (messages == NULL || sources == NULL || sequences == NULL ||
        take_pending(pointer, messages, sources, sequences) < 0) {
        Py_XDECREF(messages);
        Py_XDECREF(sources);
        Py_XDECREF(sequences);
        return NULL;
    }
    return Py_BuildValue("(NNN)", messages, sources, sequences);
}

static PyMethodDef methods[] = {
    {"take", take, METH_O,
     "take(pointer) -> bytes | None: the next serialized message of the rcl subscription at pointer."},
    {"take_all", take_all, METH_O, "take_all(pointer) -> [bytes]: every serialized message pending, in order."},
    {"take_all_with_info", take_all_with_info, METH_O,
     "take_all_with_info(pointer) -> ([bytes], [source timestamp, ns], [publication sequence number]):\n"
     "every message pending, with its source timestamp and its publisher's sequence number (0: unknown)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "rcl_take", NULL, -1, methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit_rcl_take(void)
{
    return PyModule_Create(&module);
}
