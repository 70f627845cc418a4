/* Connected components of an undirected graph by union-find (C).
 *
 * components(n, rows, cols, used, labels) -> count
 *     Vertices 0..n-1, edges (rows[e], cols[e]) (int64). labels (#n int64,
 *     out): the component of each vertex with used[v] != 0 (int8), numbered
 *     0..count-1 in order of their smallest used vertex; -1 for the others.
 *     Union by size with path halving: O(E alpha(n)), one thread.
 *
 * fill_signs(signs, nx, ny, nz, out)
 *     signs: nx*ny*nz int8, C order, +-1 on band voxels and 0 elsewhere. out
 *     (int8, same size): band voxels keep their sign; every 6-connected
 *     region of non-band voxels takes the sign of the sum of its band
 *     neighbours' signs over all (voxel, neighbour) contacts, + on ties and
 *     for regions touching no band (outside). The same rule as
 *     convert.pipeline._fill_signs's scipy.ndimage.label path, in one pass
 *     of union-find (int32: boxes below 2^31 voxels) and one of votes.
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

static int32_t find32(int32_t *parent, int32_t v)
{
    while (parent[v] != v) {
        parent[v] = parent[parent[v]];
        v = parent[v];
    }
    return v;
}

static PyObject *fill_signs(PyObject *self, PyObject *args)
{
    Py_buffer bs, bo;
    Py_ssize_t nx, ny, nz;
    if (!PyArg_ParseTuple(args, "y*nnnw*", &bs, &nx, &ny, &nz, &bo)) return NULL;
    PyObject *ret = NULL;
    Py_ssize_t N = nx * ny * nz;
    if (nx < 1 || ny < 1 || nz < 1 || N >= INT32_MAX || bs.len < N || bo.len < N) {
        PyErr_SetString(PyExc_ValueError, "fill_signs: need int8 volumes of nx*ny*nz < 2^31 voxels");
        goto done;
    }
    {
        const int8_t *sg = (const int8_t *)bs.buf;
        int8_t *out = (int8_t *)bo.buf;
        int32_t *parent = malloc(N * sizeof(int32_t)), *votes = calloc(N, sizeof(int32_t));
        if (!parent || !votes) {
            free(parent);
            free(votes);
            PyErr_NoMemory();
            goto done;
        }
        Py_BEGIN_ALLOW_THREADS
        Py_ssize_t sy = nz, sx = ny * nz;
        /* unions with the -z, -y, -x neighbours; the -y / -x one is skipped when both voxels' -z
         * neighbours are free too (then they are joined already through those): most of the box */
        for (Py_ssize_t i = 0; i < nx; i++)
            for (Py_ssize_t j = 0; j < ny; j++)
                for (Py_ssize_t k = 0; k < nz; k++) {
                    Py_ssize_t v = i * sx + j * sy + k;
                    if (sg[v]) { parent[v] = -1; continue; }
                    parent[v] = (int32_t)v;
                    int left = k > 0 && !sg[v - 1];
                    if (left) parent[v] = find32(parent, (int32_t)(v - 1));
                    Py_ssize_t nb[2] = {j > 0 ? v - sy : -1, i > 0 ? v - sx : -1};
                    for (int a = 0; a < 2; a++) {
                        Py_ssize_t u = nb[a];
                        if (u < 0 || sg[u]) continue;
                        if (left && !sg[u - 1]) continue;
                        int32_t r1 = find32(parent, (int32_t)v), r2 = find32(parent, (int32_t)u);
                        if (r1 != r2) {
                            /* the smaller index is the root: roots stay earliest in scan order */
                            if (r1 < r2) parent[r2] = r1;
                            else parent[r1] = r2;
                        }
                    }
                }
        for (Py_ssize_t v = 0; v < N; v++)
            if (!sg[v]) parent[v] = find32(parent, (int32_t)v);
        /* each (free voxel, band neighbour) contact votes once: walk the band voxels' neighbours */
        for (Py_ssize_t i = 0; i < nx; i++)
            for (Py_ssize_t j = 0; j < ny; j++)
                for (Py_ssize_t k = 0; k < nz; k++) {
                    Py_ssize_t v = i * sx + j * sy + k;
                    int s = sg[v];
                    if (!s) continue;
                    if (k > 0 && !sg[v - 1]) votes[parent[v - 1]] += s;
                    if (k + 1 < nz && !sg[v + 1]) votes[parent[v + 1]] += s;
                    if (j > 0 && !sg[v - sy]) votes[parent[v - sy]] += s;
                    if (j + 1 < ny && !sg[v + sy]) votes[parent[v + sy]] += s;
                    if (i > 0 && !sg[v - sx]) votes[parent[v - sx]] += s;
                    if (i + 1 < nx && !sg[v + sx]) votes[parent[v + sx]] += s;
                }
        for (Py_ssize_t v = 0; v < N; v++) out[v] = sg[v] ? sg[v] : (votes[parent[v]] >= 0 ? 1 : -1);
        Py_END_ALLOW_THREADS
        free(parent);
        free(votes);
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bs);
    PyBuffer_Release(&bo);
    return ret;
}

static PyMethodDef methods[] = {
    {"components", components, METH_VARARGS,
     "components(n, rows, cols, used, labels) -> count: connected components by union-find."},
    {"fill_signs", fill_signs, METH_VARARGS,
     "fill_signs(signs, nx, ny, nz, out): signs of the regions the band separates (see the file header)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_graph", "Union-find connected components (C).", -1, methods};

PyMODINIT_FUNC PyInit__graph(void) { return PyModule_Create(&module); }
