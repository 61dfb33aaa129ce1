/* Where each record of a PLY element starts, and the lengths of its lists.
 *
 * A record's size depends on the list lengths stored inside it, so finding record k needs every
 * record before it: a walk that NumPy cannot vectorise when lengths vary from face to face (a
 * mesh of alternating triangles and quads). This does the walk; the values are then gathered
 * with NumPy.
 *
 * walk(body, ascii, at, n, layout, big_endian, starts, lengths) -> (records walked, status)
 *   body     the binary body (bytes) or, with ascii=1, the ascii values as float64
 *   at       offset of the element's first record (bytes, or values for ascii)
 *   layout   per property three bytes: kind (0 scalar, 1 list), size (bytes of a scalar or a list
 *            item; 1 for ascii), count type ('b','B','h','H','i','I'; 0 for a scalar)
 *   starts   int64 buffer of n + 1: the start of every record, then the end of the last
 *   lengths  int64 buffer of n * (number of lists)
 * status: 0 all n records read; 1 record `walked` runs past the end (truncated);
 *         2 record `walked` holds a list length that is negative, not a whole number or too long.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

static int count_size(char code) {
    switch (code) {
    case 'b': case 'B': return 1;
    case 'h': case 'H': return 2;
    case 'i': case 'I': return 4;
    default: return 0;
    }
}

/* the list length stored at p; -1 when negative */
static long long read_count(const unsigned char *p, char code, int big_endian) {
    int size = count_size(code);
    unsigned char b[4] = {0, 0, 0, 0};
    for (int k = 0; k < size; k++) b[k] = big_endian ? p[size - 1 - k] : p[k];
    uint32_t u = (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
    switch (code) {
    case 'b': return (int8_t)u;
    case 'h': return (int16_t)u;
    case 'i': return (int32_t)u;
    default: return (long long)u;
    }
}

static PyObject *walk(PyObject *self, PyObject *args) {
    Py_buffer body, layout, starts, lengths;
    int ascii, big_endian;
    Py_ssize_t at, n;
    if (!PyArg_ParseTuple(args, "y*pnny*pw*w*", &body, &ascii, &at, &n, &layout, &big_endian, &starts, &lengths))
        return NULL;
    Py_ssize_t props = layout.len / 3, lists = 0;
    const unsigned char *lay = (const unsigned char *)layout.buf;
    for (Py_ssize_t j = 0; j < props; j++) lists += lay[3 * j] == 1;
    PyObject *result = NULL;
    if (starts.len < (n + 1) * (Py_ssize_t)sizeof(int64_t) || lengths.len < n * lists * (Py_ssize_t)sizeof(int64_t)) {
        PyErr_SetString(PyExc_ValueError, "walk: output buffers too short");
        goto done;
    }
    int64_t *start = (int64_t *)starts.buf, *length = (int64_t *)lengths.buf;
    const unsigned char *bytes = (const unsigned char *)body.buf;
    const double *values = (const double *)body.buf;
    Py_ssize_t end = ascii ? body.len / (Py_ssize_t)sizeof(double) : body.len;
    Py_ssize_t pos = at, r = 0;
    int status = 0;
    Py_BEGIN_ALLOW_THREADS
    for (; r < n && !status; r++) {
        start[r] = pos;
        Py_ssize_t list = 0;
        for (Py_ssize_t j = 0; j < props && !status; j++) {
            unsigned char kind = lay[3 * j], size = lay[3 * j + 1];
            char code = (char)lay[3 * j + 2];
            if (kind == 0) {
                pos += ascii ? 1 : size;
                continue;
            }
            int csize = ascii ? 1 : count_size(code);
            if (pos + csize > end) {
                status = 1;
                break;
            }
            long long k;
            if (ascii) {
                double v = values[pos];
                if (!(v >= 0 && v == floor(v) && v <= (double)end)) {
                    status = 2;
                    break;
                }
                k = (long long)v;
            } else {
                k = read_count(bytes + pos, code, big_endian);
                if (k < 0) {
                    status = 2;
                    break;
                }
            }
            length[r * lists + list++] = k;
            pos += csize;
            if (k > (end - pos) / (ascii ? 1 : (size ? size : 1))) {
                status = 1;
                break;
            }
            pos += k * (ascii ? 1 : size);
        }
        if (!status && pos > end) status = 1;
    }
    if (status) r--;
    else start[n] = pos;
    Py_END_ALLOW_THREADS
    result = Py_BuildValue("ni", r, status);
done:
    PyBuffer_Release(&body);
    PyBuffer_Release(&layout);
    PyBuffer_Release(&starts);
    PyBuffer_Release(&lengths);
    return result;
}

static PyMethodDef methods[] = {
    {"walk", walk, METH_VARARGS, "walk(body, ascii, at, n, layout, big_endian, starts, lengths) -> (walked, status)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_ply_records", NULL, -1, methods};

PyMODINIT_FUNC PyInit__ply_records(void) { return PyModule_Create(&module); }
