/* Exact distance from points to the nearest of many triangles: a bounding-volume hierarchy of
 * the triangles (median splits along the widest axis of their centroids), searched nearest box
 * first and pruned by the best distance so far, with Ericson's closest point on a triangle
 * (Real-Time Collision Detection, 5.1.5). Each query starts from the previous point's triangle:
 * neighbouring samples of a curve are near the same triangle, so the bound is tight at once.
 *
 * nearest(points, triangles, out): points a buffer of p*3 doubles, triangles t*9 doubles
 * (corners a, b, c), out p doubles receiving the distances.
 * tree(triangles) -> a capsule holding a copy of the triangles and their hierarchy, and
 * query(tree, points, out): the same distances, for a surface searched many times.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define LEAF 4

typedef struct {
    double lo[3], hi[3];
    Py_ssize_t start, count; /* count > 0: a leaf over order[start .. start+count) */
    Py_ssize_t left, right;
} Node;

typedef struct {
    const double *tri;
    const double *centroid;
    Py_ssize_t *order;
    Node *nodes;
    Py_ssize_t used;
} Tree;

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* squared distance from p to triangle (a, b, c) */
static double triangle_distance2(const double *p, const double *t) {
    const double *a = t, *b = t + 3, *c = t + 6;
    double ab[3], ac[3], ap[3], bp[3], cp[3], q[3];
    for (int k = 0; k < 3; k++) {
        ab[k] = b[k] - a[k];
        ac[k] = c[k] - a[k];
        ap[k] = p[k] - a[k];
        bp[k] = p[k] - b[k];
        cp[k] = p[k] - c[k];
    }
    double d1 = dot3(ab, ap), d2 = dot3(ac, ap);
    double d3 = dot3(ab, bp), d4 = dot3(ac, bp);
    double d5 = dot3(ab, cp), d6 = dot3(ac, cp);
    double va = d3 * d6 - d5 * d4, vb = d5 * d2 - d1 * d6, vc = d1 * d4 - d3 * d2;
    if (d1 <= 0 && d2 <= 0) {
        memcpy(q, a, sizeof q);
    } else if (d3 >= 0 && d4 <= d3) {
        memcpy(q, b, sizeof q);
    } else if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        double e = d1 - d3, v = e != 0 ? d1 / e : 0.0;
        for (int k = 0; k < 3; k++) q[k] = a[k] + v * ab[k];
    } else if (d6 >= 0 && d5 <= d6) {
        memcpy(q, c, sizeof q);
    } else if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        double e = d2 - d6, w = e != 0 ? d2 / e : 0.0;
        for (int k = 0; k < 3; k++) q[k] = a[k] + w * ac[k];
    } else if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        double e = (d4 - d3) + (d5 - d6), w = e != 0 ? (d4 - d3) / e : 0.0;
        for (int k = 0; k < 3; k++) q[k] = b[k] + w * (c[k] - b[k]);
    } else {
        double denom = va + vb + vc;
        double v = denom != 0 ? vb / denom : 0.0, w = denom != 0 ? vc / denom : 0.0;
        for (int k = 0; k < 3; k++) q[k] = a[k] + ab[k] * v + ac[k] * w;
    }
    double d[3] = {p[0] - q[0], p[1] - q[1], p[2] - q[2]};
    return dot3(d, d);
}

static double box_distance2(const Node *n, const double *p) {
    double s = 0.0;
    for (int k = 0; k < 3; k++) {
        double e = 0.0;
        if (p[k] < n->lo[k]) e = n->lo[k] - p[k];
        else if (p[k] > n->hi[k]) e = p[k] - n->hi[k];
        s += e * e;
    }
    return s;
}

/* partial sort of order[lo..hi) by centroid coordinate `axis` so that the element at mid is in place */
static void select_median(Tree *tr, Py_ssize_t lo, Py_ssize_t hi, Py_ssize_t mid, int axis) {
    Py_ssize_t *o = tr->order;
    const double *c = tr->centroid;
    while (hi - lo > 1) {
        double pivot = c[3 * o[lo + (hi - lo) / 2] + axis];
        Py_ssize_t i = lo, j = hi - 1;
        while (i <= j) {
            while (c[3 * o[i] + axis] < pivot) i++;
            while (c[3 * o[j] + axis] > pivot) j--;
            if (i <= j) {
                Py_ssize_t s = o[i];
                o[i] = o[j];
                o[j] = s;
                i++;
                j--;
            }
        }
        if (mid <= j) hi = j + 1;
        else if (mid >= i) lo = i;
        else return;
    }
}

static Py_ssize_t build(Tree *tr, Py_ssize_t start, Py_ssize_t count) {
    Py_ssize_t id = tr->used++;
    Node *n = &tr->nodes[id];
    for (int k = 0; k < 3; k++) {
        n->lo[k] = INFINITY;
        n->hi[k] = -INFINITY;
    }
    double clo[3] = {INFINITY, INFINITY, INFINITY}, chi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (Py_ssize_t i = start; i < start + count; i++) {
        const double *t = tr->tri + 9 * tr->order[i];
        const double *c = tr->centroid + 3 * tr->order[i];
        for (int v = 0; v < 3; v++)
            for (int k = 0; k < 3; k++) {
                if (t[3 * v + k] < n->lo[k]) n->lo[k] = t[3 * v + k];
                if (t[3 * v + k] > n->hi[k]) n->hi[k] = t[3 * v + k];
            }
        for (int k = 0; k < 3; k++) {
            if (c[k] < clo[k]) clo[k] = c[k];
            if (c[k] > chi[k]) chi[k] = c[k];
        }
    }
    n->start = start;
    n->count = count;
    n->left = n->right = -1;
    if (count <= LEAF) return id;
    int axis = 0;
    for (int k = 1; k < 3; k++)
        if (chi[k] - clo[k] > chi[axis] - clo[axis]) axis = k;
    Py_ssize_t half = count / 2;
    select_median(tr, start, start + count, start + half, axis);
    n->count = 0;
    Py_ssize_t left = build(tr, start, half);
    Py_ssize_t right = build(tr, start + half, count - half);
    tr->nodes[id].left = left; /* preallocated: ids stay valid */
    tr->nodes[id].right = right;
    return id;
}

typedef struct {
    Tree tr;
    double *tri;      /* owned copy of the triangles, t*9 */
    double *centroid; /* t*3 */
    Py_ssize_t nt;
} Owned;

static void owned_free(Owned *o) {
    if (!o) return;
    free(o->tri);
    free(o->centroid);
    free(o->tr.order);
    free(o->tr.nodes);
    free(o);
}

/* a hierarchy over a copy of nt triangles; NULL when out of memory (nothing left allocated) */
static Owned *owned_build(const double *tri, Py_ssize_t nt) {
    Owned *o = calloc(1, sizeof(Owned));
    if (!o) return NULL;
    o->nt = nt;
    o->tri = malloc(sizeof(double) * 9 * nt);
    o->centroid = malloc(sizeof(double) * 3 * nt);
    o->tr.order = malloc(sizeof(Py_ssize_t) * nt);
    o->tr.nodes = malloc(sizeof(Node) * 2 * nt);
    if (!o->tri || !o->centroid || !o->tr.order || !o->tr.nodes) {
        owned_free(o);
        return NULL;
    }
    memcpy(o->tri, tri, sizeof(double) * 9 * nt);
    for (Py_ssize_t i = 0; i < nt; i++) {
        const double *t = o->tri + 9 * i;
        for (int k = 0; k < 3; k++) o->centroid[3 * i + k] = (t[k] + t[3 + k] + t[6 + k]) / 3.0;
        o->tr.order[i] = i;
    }
    o->tr.tri = o->tri;
    o->tr.centroid = o->centroid;
    o->tr.used = 0;
    build(&o->tr, 0, nt);
    return o;
}

/* distances of np_ points to the tree's triangles into out; stack holds 2*nt node ids */
static void search(const Owned *o, const double *pts, Py_ssize_t np_, double *out, Py_ssize_t *stack) {
    const Tree *tr = &o->tr;
    Py_ssize_t last = 0;
    for (Py_ssize_t i = 0; i < np_; i++) {
        const double *p = pts + 3 * i;
        double best = triangle_distance2(p, tr->tri + 9 * last);
        Py_ssize_t top = 0;
        stack[top++] = 0;
        while (top) {
            const Node *n = &tr->nodes[stack[--top]];
            if (box_distance2(n, p) >= best) continue;
            if (n->count) {
                for (Py_ssize_t k = n->start; k < n->start + n->count; k++) {
                    double d = triangle_distance2(p, tr->tri + 9 * tr->order[k]);
                    if (d < best) {
                        best = d;
                        last = tr->order[k];
                    }
                }
                continue;
            }
            /* nearer child last, so it is searched first */
            double dl = box_distance2(&tr->nodes[n->left], p), dr = box_distance2(&tr->nodes[n->right], p);
            if (dl < dr) {
                if (dr < best) stack[top++] = n->right;
                if (dl < best) stack[top++] = n->left;
            } else {
                if (dl < best) stack[top++] = n->left;
                if (dr < best) stack[top++] = n->right;
            }
        }
        out[i] = sqrt(best);
    }
}

static int search_into(const Owned *o, Py_buffer *pb, Py_buffer *ob) {
    Py_ssize_t np_ = pb->len / (3 * (Py_ssize_t)sizeof(double));
    if (ob->len < np_ * (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError, "nearest: output too short");
        return -1;
    }
    Py_ssize_t *stack = malloc(sizeof(Py_ssize_t) * 2 * o->nt);
    if (!stack) {
        PyErr_NoMemory();
        return -1;
    }
    Py_BEGIN_ALLOW_THREADS
    search(o, (const double *)pb->buf, np_, (double *)ob->buf, stack);
    Py_END_ALLOW_THREADS
    free(stack);
    return 0;
}

static PyObject *nearest(PyObject *self, PyObject *args) {
    Py_buffer pb, tb, ob;
    if (!PyArg_ParseTuple(args, "y*y*w*", &pb, &tb, &ob)) return NULL;
    Py_ssize_t nt = tb.len / (9 * (Py_ssize_t)sizeof(double));
    PyObject *result = NULL;
    if (nt == 0) {
        PyErr_SetString(PyExc_ValueError, "nearest: no triangles");
        goto done;
    }
    Owned *o;
    Py_BEGIN_ALLOW_THREADS
    o = owned_build((const double *)tb.buf, nt);
    Py_END_ALLOW_THREADS
    if (!o) {
        PyErr_NoMemory();
        goto done;
    }
    if (search_into(o, &pb, &ob) == 0) {
        result = Py_None;
        Py_INCREF(result);
    }
    owned_free(o);
done:
    PyBuffer_Release(&pb);
    PyBuffer_Release(&tb);
    PyBuffer_Release(&ob);
    return result;
}

static void capsule_free(PyObject *capsule) { owned_free(PyCapsule_GetPointer(capsule, "flatten_cli._nearest.tree")); }

static PyObject *tree(PyObject *self, PyObject *args) {
    Py_buffer tb;
    if (!PyArg_ParseTuple(args, "y*", &tb)) return NULL;
    Py_ssize_t nt = tb.len / (9 * (Py_ssize_t)sizeof(double));
    PyObject *result = NULL;
    if (nt == 0) {
        PyErr_SetString(PyExc_ValueError, "tree: no triangles");
    } else {
        Owned *o;
        Py_BEGIN_ALLOW_THREADS
        o = owned_build((const double *)tb.buf, nt);
        Py_END_ALLOW_THREADS
        if (!o) PyErr_NoMemory();
        else if (!(result = PyCapsule_New(o, "flatten_cli._nearest.tree", capsule_free))) owned_free(o);
    }
    PyBuffer_Release(&tb);
    return result;
}

static PyObject *query(PyObject *self, PyObject *args) {
    PyObject *capsule;
    Py_buffer pb, ob;
    if (!PyArg_ParseTuple(args, "Oy*w*", &capsule, &pb, &ob)) return NULL;
    PyObject *result = NULL;
    Owned *o = PyCapsule_GetPointer(capsule, "flatten_cli._nearest.tree");
    if (o && search_into(o, &pb, &ob) == 0) {
        result = Py_None;
        Py_INCREF(result);
    }
    PyBuffer_Release(&pb);
    PyBuffer_Release(&ob);
    return result;
}

static PyMethodDef methods[] = {
    {"nearest", nearest, METH_VARARGS, "nearest(points, triangles, out): exact nearest-triangle distances"},
    {"tree", tree, METH_VARARGS, "tree(triangles) -> the triangles' hierarchy, for query"},
    {"query", query, METH_VARARGS, "query(tree, points, out): exact nearest-triangle distances"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_nearest", NULL, -1, methods};

PyMODINIT_FUNC PyInit__nearest(void) { return PyModule_Create(&module); }
