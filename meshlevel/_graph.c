/* Connected components of an undirected graph by union-find (C).
 *
 * components(n, rows, cols, used, labels) -> count
 *     Vertices 0..n-1, edges (rows[e], cols[e]) (int64). labels (#n int64,
 *     out): the component of each vertex with used[v] != 0 (int8), numbered
 *     0..count-1 in order of their smallest used vertex; -1 for the others.
 *     Union by size with path halving: O(E alpha(n)), one thread.
 *
 * Why: scipy.sparse.csgraph.connected_components is as fast, but importing
 * scipy.sparse and csgraph costs 0.25-0.5 s, more than the whole topology
 * check of a marching-cubes mesh (diagnostics.connected_components falls back
 * to scipy when this module is not built).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>

static int64_t find(int64_t *parent, int64_t v)
{
    while (parent[v] != v) {
        parent[v] = parent[parent[v]];
        v = parent[v];
    }
    return v;
}

static PyObject *components(PyObject *self, PyObject *args)
{
    Py_ssize_t n;
    Py_buffer br, bc, bu, bl;
    if (!PyArg_ParseTuple(args, "ny*y*y*w*", &n, &br, &bc, &bu, &bl))
        return NULL;
    PyObject *ret = NULL;
    int64_t *parent = NULL, *size = NULL;
    Py_ssize_t E = br.len / 8;
    if (bc.len / 8 != E || bu.len < n || bl.len < n * 8) {
        PyErr_SetString(PyExc_ValueError, "components: buffer sizes do not match");
        goto done;
    }
    parent = (int64_t *)malloc((size_t)(n > 0 ? n : 1) * sizeof(int64_t));
    size = (int64_t *)malloc((size_t)(n > 0 ? n : 1) * sizeof(int64_t));
    if (!parent || !size) {
        PyErr_NoMemory();
        goto done;
    }
    {
        const int64_t *rows = (const int64_t *)br.buf, *cols = (const int64_t *)bc.buf;
        const int8_t *used = (const int8_t *)bu.buf;
        int64_t *labels = (int64_t *)bl.buf;
        int bad = 0;
        int64_t count = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t v = 0; v < n; v++) { parent[v] = v; size[v] = 1; }
        for (Py_ssize_t e = 0; e < E; e++) {
            int64_t a = rows[e], b = cols[e];
            if (a < 0 || b < 0 || a >= n || b >= n) { bad = 1; break; }
            a = find(parent, a);
            b = find(parent, b);
            if (a == b) continue;
            if (size[a] < size[b]) { int64_t t = a; a = b; b = t; }
            parent[b] = a;
            size[a] += size[b];
        }
        if (!bad) {
            /* reuse size[] as the root -> label table */
            for (Py_ssize_t v = 0; v < n; v++) size[v] = -1;
            for (Py_ssize_t v = 0; v < n; v++) {
                if (!used[v]) { labels[v] = -1; continue; }
                int64_t r = find(parent, v);
                if (size[r] < 0) size[r] = count++;
                labels[v] = size[r];
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "components: an edge refers to a vertex outside 0..n-1");
            goto done;
        }
        ret = PyLong_FromLongLong(count);
    }
done:
    free(parent);
    free(size);
    PyBuffer_Release(&br);
    PyBuffer_Release(&bc);
    PyBuffer_Release(&bu);
    PyBuffer_Release(&bl);
    return ret;
}

static PyMethodDef methods[] = {
    {"components", components, METH_VARARGS,
     "components(n, rows, cols, used, labels) -> count: connected components by union-find."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_graph", "Union-find connected components (C).", -1, methods};

PyMODINIT_FUNC PyInit__graph(void) { return PyModule_Create(&module); }
