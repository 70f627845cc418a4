/* Connected components of an undirected graph by union-find (C).
 *
 * components(n, rows, cols, used, labels) -> count
 *     Vertices 0..n-1, edges (rows[e], cols[e]) (int64). labels (#n int64,
 *     out): the component of each vertex with used[v] != 0 (int8), numbered
 *     0..count-1 in order of their smallest used vertex; -1 for the others.
 *     Union by size with path halving: O(E alpha(n)), one thread.
 *
 * fill_signs(signs, nx, ny, nz, out[, value])
 *     signs: nx*ny*nz int8, C order, +-1 on band voxels and 0 elsewhere. out
 *     (int8, or float64 for +-value, same size): band voxels keep their sign;
 *     every 6-connected region of non-band voxels takes the sign of the sum
 *     of its band neighbours' signs over all (voxel, neighbour) contacts, +
 *     on ties and for regions touching no band (outside). The same rule as
 *     convert.pipeline._fill_signs's scipy.ndimage.label path, by runs: the
 *     free voxels of each z-row are cut into runs, runs of neighbouring rows
 *     that overlap are joined by union-find, and a run's votes are the signs
 *     at its two ends and beside it in the four neighbouring rows. Memory
 *     and union work follow the number of runs (a few per row), not the box.
 *
 * edge_groups(F, n, edges, he_edge, order) -> E
 *     F #F*3 int64 over n vertices; half-edge 3f + k runs opposite corner k.
 *     Fills edges (the first 2E of 6#F int64: each undirected edge once as
 *     (lo, hi), lexicographically sorted), he_edge (3#F: the edge of each
 *     half-edge) and order (3#F: half-edges grouped by edge, in edge order,
 *     increasing within an edge) -- diagnostics._edge_groups without sorting
 *     3#F keys: a counting sort by the smaller vertex, then each vertex's few
 *     half-edges by insertion sort.
 *
 * mesh_topology(F, n) -> (components, edges, used_vertices)
 *     F #F*3 int64 faces over n vertices: components through faces (union-
 *     find), distinct undirected edges (half-edges filed under their smaller
 *     vertex by a counting sort, then counted with a marker: no sort of keys)
 *     and the vertices some face uses -- what diagnostics.topology returns.
 *
 * within_rings(vf_ptr, vf_idx, F, f, g, rings, out, threads)
 *     out[i] = 1 when face g[i] lies within `rings` rings of face f[i] in
 *     the vertex-sharing face adjacency (ring 0: f itself; ring k+1: every
 *     face sharing a vertex with a face of rings <= k), else 0 --
 *     implicit.sheets.Sheets.within_rings's sparse-product growth, by a
 *     breadth-first search from f that stops at the ring where g appears.
 *     vf_ptr (#V+1 int64) and vf_idx (3#F int64): the faces of each vertex
 *     (CSR); F #F*3 int64; f, g #P int64; out #P int8. Consecutive pairs
 *     with the same f reuse the search so far (the callers list the pairs
 *     of one stencil or one voxel row together); pairs are split over
 *     `threads` OpenMP threads in contiguous blocks, each with its own
 *     marks (3 int32 per face, 1 per vertex).
 *
 * Why: scipy.sparse.csgraph.connected_components is as fast, but importing
 * scipy.sparse and csgraph costs more than the whole topology check of a
 * marching-cubes mesh (diagnostics.connected_components falls back
 * to scipy when this module is not built).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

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

static void unite(int64_t *parent, int64_t a, int64_t b)
{
    a = find(parent, a);
    b = find(parent, b);
    if (a < b) parent[b] = a;
    else if (b < a) parent[a] = b;
}

/* Sum of the int8 signs over [s, e) of a row. */
static inline int64_t row_sum(const int8_t *row, int32_t s, int32_t e)
{
    int64_t t = 0;
    for (int32_t k = s; k < e; k++) t += row[k];
    return t;
}

static PyObject *fill_signs(PyObject *self, PyObject *args)
{
    Py_buffer bs, bo;
    Py_ssize_t nx, ny, nz;
    double value = 1.0;
    if (!PyArg_ParseTuple(args, "y*nnnw*|d", &bs, &nx, &ny, &nz, &bo, &value)) return NULL;
    PyObject *ret = NULL;
    Py_ssize_t N = nx * ny * nz;
    int as_double = bo.len >= 8 * N && bo.len != N;
    if (nx < 1 || ny < 1 || nz < 1 || nz >= INT32_MAX || bs.len < N || bo.len < N) {
        PyErr_SetString(PyExc_ValueError, "fill_signs: need an int8 signs volume and an int8 or float64 output");
        goto done;
    }
    {
        const int8_t *sg = (const int8_t *)bs.buf;
        const Py_ssize_t rows = nx * ny;
        int64_t *row_ptr = malloc((rows + 1) * sizeof(int64_t));
        int32_t *run_s = NULL, *run_e = NULL;
        int64_t *parent = NULL, *votes = NULL;
        int oom = !row_ptr;
        Py_BEGIN_ALLOW_THREADS
        /* runs of free (non-band) voxels along z, row by row */
        if (!oom) {
#pragma omp parallel for schedule(static)
            for (Py_ssize_t r = 0; r < rows; r++) {
                const int8_t *row = sg + r * nz;
                int64_t n = 0;
                for (Py_ssize_t k = 0; k < nz; k++) n += !row[k] && (k == 0 || row[k - 1]);
                row_ptr[r + 1] = n;
            }
            row_ptr[0] = 0;
            for (Py_ssize_t r = 0; r < rows; r++) row_ptr[r + 1] += row_ptr[r];
            int64_t nr = row_ptr[rows];
            run_s = malloc((nr ? nr : 1) * sizeof(int32_t));
            run_e = malloc((nr ? nr : 1) * sizeof(int32_t));
            parent = malloc((nr ? nr : 1) * sizeof(int64_t));
            votes = calloc(nr ? nr : 1, sizeof(int64_t));
            oom = !run_s || !run_e || !parent || !votes;
        }
        if (!oom) {
#pragma omp parallel for schedule(static)
            for (Py_ssize_t r = 0; r < rows; r++) {
                const int8_t *row = sg + r * nz;
                int64_t o = row_ptr[r];
                for (Py_ssize_t k = 0; k < nz; k++) {
                    if (row[k]) continue;
                    Py_ssize_t e = k;
                    while (e < nz && !row[e]) e++;
                    run_s[o] = (int32_t)k;
                    run_e[o] = (int32_t)e;
                    parent[o] = o;
                    o++;
                    k = e;
                }
            }
            /* join overlapping runs of the rows -y and -x of each row: 6-connectivity */
            for (Py_ssize_t i = 0; i < nx; i++)
                for (Py_ssize_t j = 0; j < ny; j++) {
                    Py_ssize_t r = i * ny + j;
                    Py_ssize_t nbr[2] = {j > 0 ? r - 1 : -1, i > 0 ? r - ny : -1};
                    for (int a = 0; a < 2; a++) {
                        if (nbr[a] < 0) continue;
                        int64_t p = row_ptr[r], pe = row_ptr[r + 1], q = row_ptr[nbr[a]], qe = row_ptr[nbr[a] + 1];
                        while (p < pe && q < qe) {
                            if (run_s[p] < run_e[q] && run_s[q] < run_e[p]) unite(parent, p, q);
                            if (run_e[p] < run_e[q]) p++;
                            else q++;
                        }
                    }
                }
            /* votes: each (free voxel, band neighbour) contact once -- the run's two ends along z and
             * the band voxels beside it in the four neighbouring rows (free voxels there add 0) */
#pragma omp parallel for schedule(static)
            for (Py_ssize_t r = 0; r < rows; r++) {
                const Py_ssize_t i = r / ny, j = r % ny;
                const int8_t *row = sg + r * nz;
                const int8_t *nb[4] = {j > 0 ? row - nz : NULL, j + 1 < ny ? row + nz : NULL,
                                       i > 0 ? row - ny * nz : NULL, i + 1 < nx ? row + ny * nz : NULL};
                for (int64_t o = row_ptr[r]; o < row_ptr[r + 1]; o++) {
                    int32_t s = run_s[o], e = run_e[o];
                    int64_t v = (s > 0 ? row[s - 1] : 0) + (e < nz ? row[e] : 0);
                    for (int a = 0; a < 4; a++)
                        if (nb[a]) v += row_sum(nb[a], s, e);
                    votes[o] = v;
                }
            }
            int64_t nr = row_ptr[rows];
            for (int64_t o = 0; o < nr; o++) {
                int64_t root = find(parent, o);
                parent[o] = root;
                if (root != o) votes[root] += votes[o];
            }
            /* out: band voxels their sign, each run its region's (times value for float64) */
#pragma omp parallel for schedule(static)
            for (Py_ssize_t r = 0; r < rows; r++) {
                const int8_t *row = sg + r * nz;
                int64_t o = row_ptr[r], oe = row_ptr[r + 1];
                if (as_double) {
                    double *out = (double *)bo.buf + r * nz;
                    for (Py_ssize_t k = 0; k < nz; k++) out[k] = row[k] * value;
                    for (; o < oe; o++) {
                        double x = votes[parent[o]] >= 0 ? value : -value;
                        for (int32_t k = run_s[o]; k < run_e[o]; k++) out[k] = x;
                    }
                } else {
                    int8_t *out = (int8_t *)bo.buf + r * nz;
                    memcpy(out, row, (size_t)nz);
                    for (; o < oe; o++)
                        memset(out + run_s[o], votes[parent[o]] >= 0 ? 1 : -1, (size_t)(run_e[o] - run_s[o]));
                }
            }
        }
        Py_END_ALLOW_THREADS
        free(row_ptr);
        free(run_s);
        free(run_e);
        free(parent);
        free(votes);
        if (oom) {
            PyErr_NoMemory();
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bs);
    PyBuffer_Release(&bo);
    return ret;
}

/* -1 with an IndexError set when a face index of F (#F*3) is outside 0..n-1, else 0. */
static int check_faces(const int64_t *F, Py_ssize_t m, Py_ssize_t n, const char *what)
{
    for (Py_ssize_t t = 0; t < 3 * m; t++)
        if (F[t] < 0 || F[t] >= n) {
            PyErr_Format(PyExc_IndexError, "%s: a face index is outside the vertices", what);
            return -1;
        }
    return 0;
}

/* Half-edge 3t + k (opposite corner k) filed under its smaller vertex by a stable counting sort:
 * lo, hi (3#F) its ends, smaller first; start (n + 2, zeroed by the caller) ends up with bucket u
 * in order[start[u] .. start[u + 1]), half-edges in increasing order within a bucket. */
static void file_half_edges(const int64_t *F, Py_ssize_t m, Py_ssize_t n, int64_t *lo, int64_t *hi, int64_t *start,
                            int64_t *order)
{
    const Py_ssize_t H = 3 * m;
    for (Py_ssize_t t = 0; t < m; t++)
        for (int k = 0; k < 3; k++) {
            int64_t a = F[3 * t + (k + 1) % 3], b = F[3 * t + (k + 2) % 3];
            lo[3 * t + k] = a < b ? a : b;
            hi[3 * t + k] = a < b ? b : a;
        }
    for (Py_ssize_t h = 0; h < H; h++) start[lo[h] + 2]++;
    for (Py_ssize_t v = 0; v < n; v++) start[v + 2] += start[v + 1];
    for (Py_ssize_t h = 0; h < H; h++) order[start[lo[h] + 1]++] = h;
}

/* Components (through faces), distinct undirected edges and used vertices of a triangle mesh. */
static PyObject *mesh_topology(PyObject *self, PyObject *args)
{
    Py_buffer bf;
    Py_ssize_t n;
    if (!PyArg_ParseTuple(args, "y*n", &bf, &n)) return NULL;
    PyObject *ret = NULL;
    Py_ssize_t m = bf.len / 24, H = 3 * m;
    const int64_t *F = bf.buf;
    int64_t *parent = NULL, *start = NULL, *mark = NULL, *lo = NULL, *hi = NULL, *order = NULL;
    if (n < 0) {
        PyErr_SetString(PyExc_ValueError, "mesh_topology: negative vertex count");
        goto done;
    }
    if (check_faces(F, m, n, "mesh_topology")) goto done;
    parent = malloc((n ? n : 1) * sizeof(int64_t));
    start = calloc(n + 2, sizeof(int64_t));
    mark = malloc((n ? n : 1) * sizeof(int64_t));
    lo = malloc((H ? H : 1) * sizeof(int64_t));
    hi = malloc((H ? H : 1) * sizeof(int64_t));
    order = malloc((H ? H : 1) * sizeof(int64_t));
    if (!parent || !start || !mark || !lo || !hi || !order) { PyErr_NoMemory(); goto done; }
    {
        int64_t components = 0, edges = 0, used = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t v = 0; v < n; v++) { parent[v] = -1; mark[v] = -1; }
        for (Py_ssize_t t = 0; t < H; t++) parent[F[t]] = F[t];       /* used vertices are their own roots */
        for (Py_ssize_t t = 0; t < m; t++) {
            unite(parent, F[3 * t], F[3 * t + 1]);
            unite(parent, F[3 * t], F[3 * t + 2]);
        }
        for (Py_ssize_t v = 0; v < n; v++) {
            if (parent[v] < 0) continue;
            used++;
            components += find(parent, v) == v;
        }
        /* the distinct larger ends of each vertex's half-edges, counted with a marker: the edges
         * without sorting 3#F keys */
        file_half_edges(F, m, n, lo, hi, start, order);
        for (Py_ssize_t u = 0; u < n; u++)
            for (int64_t e = start[u]; e < start[u + 1]; e++)
                if (mark[hi[order[e]]] != u) {
                    mark[hi[order[e]]] = u;
                    edges++;
                }
        Py_END_ALLOW_THREADS
        ret = Py_BuildValue("LLL", (long long)components, (long long)edges, (long long)used);
    }
done:
    free(parent);
    free(start);
    free(mark);
    free(lo);
    free(hi);
    free(order);
    PyBuffer_Release(&bf);
    return ret;
}

/* Unique edges of a triangle mesh and its half-edges grouped by edge (diagnostics._edge_groups). */
static PyObject *edge_groups(PyObject *self, PyObject *args)
{
    Py_buffer bf, be, bh, bo;
    Py_ssize_t n;
    if (!PyArg_ParseTuple(args, "y*nw*w*w*", &bf, &n, &be, &bh, &bo)) return NULL;
    PyObject *ret = NULL;
    Py_ssize_t m = bf.len / 24, H = 3 * m;
    int64_t *start = NULL, *lo = NULL, *hi = NULL;
    if (n < 0 || be.len < H * 16 || bh.len < H * 8 || bo.len < H * 8) {
        PyErr_SetString(PyExc_ValueError, "edge_groups: need edges 3#F*2, he_edge 3#F, order 3#F int64 buffers");
        goto done;
    }
    const int64_t *F = bf.buf;
    if (check_faces(F, m, n, "edge_groups")) goto done;
    start = calloc(n + 2, sizeof(int64_t));
    lo = malloc((H ? H : 1) * sizeof(int64_t));
    hi = malloc((H ? H : 1) * sizeof(int64_t));
    if (!start || !lo || !hi) { PyErr_NoMemory(); goto done; }
    {
        int64_t *edges = be.buf, *he = bh.buf, *order = bo.buf, E = 0;
        Py_BEGIN_ALLOW_THREADS
        /* each vertex's few half-edges sorted by their larger end (insertion sort, stable): the
         * order of the keys lo n + hi */
        file_half_edges(F, m, n, lo, hi, start, order);
        for (Py_ssize_t u = 0; u < n; u++) {
            for (int64_t e = start[u] + 1; e < start[u + 1]; e++) {
                int64_t h = order[e], key = hi[h], j = e - 1;
                while (j >= start[u] && hi[order[j]] > key) {
                    order[j + 1] = order[j];
                    j--;
                }
                order[j + 1] = h;
            }
            int64_t last = -1;
            for (int64_t e = start[u]; e < start[u + 1]; e++) {
                int64_t x = hi[order[e]];
                if (x != last) {
                    edges[2 * E] = u;
                    edges[2 * E + 1] = x;
                    E++;
                    last = x;
                }
                he[order[e]] = E - 1;
            }
        }
        Py_END_ALLOW_THREADS
        ret = PyLong_FromLongLong((long long)E);
    }
done:
    free(start);
    free(lo);
    free(hi);
    release_buffers(4, &bf, &be, &bh, &bo);
    return ret;
}

/* One thread's breadth-first search state (within_rings). */
typedef struct {
    int32_t *fstamp, *vstamp, *queue;
    uint8_t *level;
    int32_t stamp;        /* marks of the current source */
    int64_t source;       /* -1: none yet */
    int64_t qlen, lstart; /* queue length; start of the deepest level enqueued */
    int depth;            /* the deepest level enqueued */
} Search;

static void search_start(Search *S, int64_t source)
{
    S->stamp++;
    S->source = source;
    S->queue[0] = (int32_t)source;
    S->fstamp[source] = S->stamp;
    S->level[source] = 0;
    S->qlen = 1;
    S->lstart = 0;
    S->depth = 0;
}

/* Enqueue the next ring; 0 when it is empty (the search has reached everything). */
static int search_grow(Search *S, const int64_t *vf_ptr, const int64_t *vf_idx, const int64_t *F)
{
    int64_t end = S->qlen;
    int next = S->depth + 1;
    for (int64_t q = S->lstart; q < end; q++) {
        const int64_t *tri = F + 3 * (int64_t)S->queue[q];
        for (int k = 0; k < 3; k++) {
            int64_t v = tri[k];
            if (S->vstamp[v] == S->stamp) continue;
            S->vstamp[v] = S->stamp;
            for (int64_t e = vf_ptr[v]; e < vf_ptr[v + 1]; e++) {
                int64_t h = vf_idx[e];
                if (S->fstamp[h] == S->stamp) continue;
                S->fstamp[h] = S->stamp;
                S->level[h] = (uint8_t)next;
                S->queue[S->qlen++] = (int32_t)h;
            }
        }
    }
    S->lstart = end;
    S->depth = next;
    return S->qlen > end;
}

static PyObject *within_rings(PyObject *self, PyObject *args)
{
    Py_buffer bp, bi, bF, bf, bg, bo;
    int rings, threads;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*iw*i", &bp, &bi, &bF, &bf, &bg, &rings, &bo, &threads))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t nV = bp.len / 8 - 1, nF = bF.len / 24, P = bf.len / 8;
    if (nV < 0 || rings < 0 || rings > 255 || nF >= INT32_MAX) {
        PyErr_SetString(PyExc_ValueError, "within_rings: bad vertex table, ring count or face count");
        goto done;
    }
    if (check_len(&bi, 3 * nF * 8, "vf_idx") || check_len(&bg, P * 8, "g") || check_len(&bo, P, "out"))
        goto done;
    {
        const int64_t *vf_ptr = (const int64_t *)bp.buf, *vf_idx = (const int64_t *)bi.buf;
        const int64_t *F = (const int64_t *)bF.buf, *f = (const int64_t *)bf.buf, *g = (const int64_t *)bg.buf;
        int8_t *out = (int8_t *)bo.buf;
        int bad = 0, oom = 0;
        /* index checks first: the search trusts every face and vertex it meets */
        for (Py_ssize_t i = 0; i < 3 * nF && !bad; i++) bad = F[i] < 0 || F[i] >= nV;
        for (Py_ssize_t v = 0; v <= nV && !bad; v++) bad = vf_ptr[v] < 0 || vf_ptr[v] > 3 * nF || (v && vf_ptr[v] < vf_ptr[v - 1]);
        for (Py_ssize_t e = 0; e < 3 * nF && !bad; e++) bad = vf_idx[e] < 0 || vf_idx[e] >= nF;
        for (Py_ssize_t i = 0; i < P && !bad; i++) bad = f[i] < 0 || f[i] >= nF || g[i] < 0 || g[i] >= nF;
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "within_rings: a face or vertex index is out of range");
            goto done;
        }
        if (threads < 1) threads = 1;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel num_threads(threads) reduction(| : oom) if (P > 4096)
        {
            Search S = {0};
            S.fstamp = calloc((size_t)nF, sizeof(int32_t));
            S.vstamp = calloc((size_t)nV + 1, sizeof(int32_t));
            S.queue = malloc((size_t)nF * sizeof(int32_t) + 4);
            S.level = malloc((size_t)nF + 1);
            S.source = -1;
            if (!S.fstamp || !S.vstamp || !S.queue || !S.level) oom = 1;
#pragma omp for schedule(static)
            for (Py_ssize_t i = 0; i < P; i++) {
                if (oom) continue;
                if (f[i] == g[i]) { out[i] = 1; continue; }
                if (f[i] != S.source) {
                    if (S.stamp == INT32_MAX) { /* marks wrap: clear them */
                        memset(S.fstamp, 0, (size_t)nF * sizeof(int32_t));
                        memset(S.vstamp, 0, ((size_t)nV + 1) * sizeof(int32_t));
                        S.stamp = 0;
                    }
                    search_start(&S, f[i]);
                }
                int64_t t = g[i];
                while (S.fstamp[t] != S.stamp && S.depth < rings && search_grow(&S, vf_ptr, vf_idx, F)) {}
                out[i] = S.fstamp[t] == S.stamp && S.level[t] <= rings;
            }
            free(S.fstamp); free(S.vstamp); free(S.queue); free(S.level);
        }
        Py_END_ALLOW_THREADS
        if (oom) {
            PyErr_NoMemory();
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    release_buffers(6, &bp, &bi, &bF, &bf, &bg, &bo);
    return ret;
}

static PyMethodDef methods[] = {
    {"components", components, METH_VARARGS,
     "components(n, rows, cols, used, labels) -> count: connected components by union-find."},
    {"edge_groups", edge_groups, METH_VARARGS,
     "edge_groups(F, n, edges, he_edge, order) -> #E: unique edges and half-edges grouped by edge (see the header)."},
    {"mesh_topology", mesh_topology, METH_VARARGS,
     "mesh_topology(F, n) -> (components, edges, used_vertices) of a triangle mesh (F #F*3 int64)."},
    {"fill_signs", fill_signs, METH_VARARGS,
     "fill_signs(signs, nx, ny, nz, out): signs of the regions the band separates (see the file header)."},
    {"within_rings", within_rings, METH_VARARGS,
     "within_rings(vf_ptr, vf_idx, F, f, g, rings, out, threads): face g[i] within rings of f[i] (see the header)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_graph", "Union-find connected components (C).", -1, methods};

PyMODINIT_FUNC PyInit__graph(void) { return PyModule_Create(&module); }
