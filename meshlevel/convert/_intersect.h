#ifndef MESHLEVEL_INTERSECT_H
#define MESHLEVEL_INTERSECT_H
/* Face pairs of a triangle mesh that may intersect: what libigl's exact self-intersection test
 * (igl.copyleft.cgal.remesh_self_intersections, detect_only) needs to be asked about at all.
 * Included by _pointtri.c (after its helpers dmin, dmax and spread10); its function is
 * _pointtri.undecided_pairs.
 *
 * undecided_pairs(V, F, threads) -> (pairs, n_candidates)
 *     V #V*3 float64, F #F*3 int64 (indices checked here). pairs: bytes of k*2 int64, rows (f, g)
 *     with f < g in no particular order, the pairs of faces whose bounding boxes overlap (closed
 *     boxes) and that floating-point arithmetic with a certified error bound cannot prove free of
 *     an intersection in libigl's sense; n_candidates the box-overlapping pairs looked at.
 *
 * libigl's rules, which every certificate below follows (one certificate per case, anything else
 * undecided):
 *   - a face whose corners are collinear (exactly) takes part in no pair: certified non-degenerate
 *     when one component of its normal is certainly nonzero, else its pairs are undecided;
 *   - corners shared by index or at exactly the same position count as shared; faces with three
 *     shared corners (duplicates) are never reported: certain;
 *   - two shared corners (an edge): reported only when the faces are coplanar; certified when the
 *     fourth corner is certainly off the first face's plane;
 *   - one shared corner: reported when the edge of either face opposite the shared corner meets the
 *     other face (closed); certified when neither does, certainly;
 *   - none: reported when the faces meet (closed); certified when the corners of one lie certainly
 *     strictly on one side of the other's plane, or when no edge of either meets the other, certainly
 *     (two faces not in one plane meet only where an edge of one meets the other).
 * A segment PQ meets no point of triangle T certainly when P and Q lie certainly strictly on one
 * side of T's plane, or on opposite sides with the line PQ certainly passing outside T (the three
 * orientations of PQ with T's edges not all of one sign).
 *
 * Orientations are the 3x3 determinant of Shewchuk's orient3d, evaluated in double precision with
 * its a-priori error bound (7 + 56 eps) eps times the permanent, widened 8 times: a sign is certain
 * when |det| exceeds the bound (and the numbers are finite and not tiny), uncertain otherwise, so
 * every certificate holds in exact arithmetic. The caller asks libigl about the faces of the
 * undecided pairs only (meshlevel.convert.sign), so the answer is libigl's, exactly.
 *
 * Broad phase: cells of twice the mean face-box extent (at most 1024 along an axis) over the
 * mesh's box; the faces in the Morton order of their boxes' lower cells, each filed in every cell
 * its box (float, rounded outwards) overlaps, the entries sorted by cell; a pair is looked at in
 * the cell holding the lower corner of the intersection of the two boxes only, so once. Cells split
 * over threads.
 *
 * References: J. R. Shewchuk, "Adaptive precision floating-point arithmetic and fast robust
 * geometric predicates", Discrete Comput. Geom. 18 (1997) 305-363 (the orient3d and orient2d error
 * bounds).
 */
#include <float.h>
#ifdef _OPENMP
#include <omp.h>
#else
static int omp_get_thread_num(void) { return 0; }
#endif

#define EPS (DBL_EPSILON / 2.0)
/* Shewchuk's a-priori bounds of the first, floating-point stage, widened eightfold */
#define O3D_BOUND (8.0 * (7.0 + 56.0 * EPS) * EPS)
#define O2D_BOUND (8.0 * (3.0 + 16.0 * EPS) * EPS)
/* below this permanent, underflow could exceed the relative bound: uncertain */
#define TINY 1e-290

/* Sign of orient3d(a, b, c, d) = det[a - d; b - d; c - d]: +1, -1, or 0 when not certain. */
static inline int orient3d(const double *a, const double *b, const double *c, const double *d)
{
    const double adx = a[0] - d[0], ady = a[1] - d[1], adz = a[2] - d[2];
    const double bdx = b[0] - d[0], bdy = b[1] - d[1], bdz = b[2] - d[2];
    const double cdx = c[0] - d[0], cdy = c[1] - d[1], cdz = c[2] - d[2];
    const double bdxcdy = bdx * cdy, cdxbdy = cdx * bdy;
    const double cdxady = cdx * ady, adxcdy = adx * cdy;
    const double adxbdy = adx * bdy, bdxady = bdx * ady;
    const double det = adz * (bdxcdy - cdxbdy) + bdz * (cdxady - adxcdy) + cdz * (adxbdy - bdxady);
    const double perm = (fabs(bdxcdy) + fabs(cdxbdy)) * fabs(adz) + (fabs(cdxady) + fabs(adxcdy)) * fabs(bdz) +
                        (fabs(adxbdy) + fabs(bdxady)) * fabs(cdz);
    if (!(perm >= TINY) || !(perm < INFINITY)) return 0;
    const double err = O3D_BOUND * perm;
    if (det > err) return 1;
    if (-det > err) return -1;
    return 0;
}

/* Sign of orient2d in the plane of the coordinates other than ``drop``: det[a - c; b - c] of the
 * projections, +1, -1, or 0 when not certain. */
static inline int orient2d(const double *a, const double *b, const double *c, int drop)
{
    const int x = (drop + 1) % 3, y = (drop + 2) % 3;
    const double l = (a[x] - c[x]) * (b[y] - c[y]), r = (a[y] - c[y]) * (b[x] - c[x]);
    const double perm = fabs(l) + fabs(r);
    if (!(perm >= TINY) || !(perm < INFINITY)) return 0;
    const double det = l - r, err = O2D_BOUND * perm;
    if (det > err) return 1;
    if (-det > err) return -1;
    return 0;
}

/* 1 + the axis along which triangle (a, b, c) projects to a certainly non-degenerate triangle (a
 * component of its normal certainly nonzero), or 0: not certainly non-degenerate. */
static int certainly_nondegenerate(const double *a, const double *b, const double *c)
{
    for (int k = 0; k < 3; k++)
        if (orient2d(a, b, c, k) != 0) return 1 + k;
    return 0;
}

/* Segment pq against triangle t: 1 when certainly disjoint (no common point), 0 otherwise. sp, sq
 * are the orientations of p and q against t's plane (orient3d(t0, t1, t2, .)). */
static int seg_tri_disjoint(const double *p, const double *q, const double *const t[3], int sp, int sq)
{
    if (sp == 0 || sq == 0) return 0;
    if (sp == sq) return 1;
    int pos = 0, neg = 0;
    for (int i = 0; i < 3; i++) {
        const int s = orient3d(p, q, t[i], t[(i + 1) % 3]);
        if (s == 0) return 0;
        pos += s > 0;
        neg += s < 0;
    }
    return pos && neg;
}

static inline int same_point(const double *a, const double *b)
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/* 1 when the pair (fa, fb) is certainly not reported by libigl, 0 when undecided. */
static int certainly_apart(const double *V, const int64_t *F, const uint8_t *nondeg, int64_t fa, int64_t fb)
{
    if (!nondeg[fa] || !nondeg[fb]) return 0;
    const double *A[3] = {V + 3 * F[3 * fa], V + 3 * F[3 * fa + 1], V + 3 * F[3 * fa + 2]};
    const double *B[3] = {V + 3 * F[3 * fb], V + 3 * F[3 * fb + 1], V + 3 * F[3 * fb + 2]};
    int shared = 0, sa = -1, sb = -1, comb = 0;
    int a_used[3] = {0, 0, 0}, b_used[3] = {0, 0, 0};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            const int byindex = F[3 * fa + i] == F[3 * fb + j];
            if (byindex || same_point(A[i], B[j])) {
                shared++;
                comb += byindex;
                a_used[i] = b_used[j] = 1;
                sa = i;
                sb = j;
            }
        }
    if (comb == 3 || shared == 3) return 1;   /* duplicates: never reported */
    if (shared > 3) return 0;
    if (shared == 2) {                        /* an edge: reported only if coplanar and overlapping */
        const int k = b_used[0] ? (b_used[1] ? 2 : 1) : 0, o = a_used[0] ? (a_used[1] ? 2 : 1) : 0;
        if (orient3d(A[0], A[1], A[2], B[k]) != 0) return 1;
        /* in one plane, or not and then apart anyway: apart when the corners off the edge lie certainly
         * on opposite sides of it, seen along an axis A's plane is not parallel to (the projection
         * keeps the sides of points in that plane) */
        const int drop = nondeg[fa] - 1, e0 = (o + 1) % 3, e1 = (o + 2) % 3;
        const int sa_ = orient2d(A[e0], A[e1], A[o], drop), sb_ = orient2d(A[e0], A[e1], B[k], drop);
        return sa_ != 0 && sb_ != 0 && sa_ != sb_;
    }
    if (shared == 1) {                        /* a corner: the opposite edges against the other face */
        const int a1 = (sa + 1) % 3, a2 = (sa + 2) % 3, b1 = (sb + 1) % 3, b2 = (sb + 2) % 3;
        return seg_tri_disjoint(A[a1], A[a2], B, orient3d(B[0], B[1], B[2], A[a1]), orient3d(B[0], B[1], B[2], A[a2])) &&
               seg_tri_disjoint(B[b1], B[b2], A, orient3d(A[0], A[1], A[2], B[b1]), orient3d(A[0], A[1], A[2], B[b2]));
    }
    int oB[3], oA[3];
    for (int i = 0; i < 3; i++) oB[i] = orient3d(A[0], A[1], A[2], B[i]);
    if (oB[0] != 0 && oB[0] == oB[1] && oB[1] == oB[2]) return 1;
    for (int i = 0; i < 3; i++) oA[i] = orient3d(B[0], B[1], B[2], A[i]);
    if (oA[0] != 0 && oA[0] == oA[1] && oA[1] == oA[2]) return 1;
    for (int i = 0; i < 3; i++) {
        const int j = (i + 1) % 3;
        if (!seg_tri_disjoint(A[i], A[j], B, oA[i], oA[j])) return 0;
        if (!seg_tri_disjoint(B[i], B[j], A, oB[i], oB[j])) return 0;
    }
    return 1;
}

typedef struct {
    int64_t *v;
    int64_t n, cap;
} Pairs;

static int pairs_push(Pairs *p, int64_t a, int64_t b)
{
    if (p->n + 2 > p->cap) {
        int64_t cap = p->cap ? 2 * p->cap : 1024;
        int64_t *nv = realloc(p->v, (size_t)cap * sizeof(int64_t));
        if (!nv) return -1;
        p->v = nv;
        p->cap = cap;
    }
    p->v[p->n++] = a;
    p->v[p->n++] = b;
    return 0;
}

/* (key, value) pairs sorted by their 30-bit keys, stably (three counting passes of 10 bits), into
 * tk, tv (arrays of n; key and val are overwritten). */
static void radix30(uint32_t *key, uint32_t *val, uint32_t *tk, uint32_t *tv, int64_t n)
{
    int64_t cnt[1025];
    for (int pass = 0; pass < 3; pass++) {
        const int sh = 10 * pass;
        memset(cnt, 0, sizeof(cnt));
        for (int64_t i = 0; i < n; i++) cnt[((key[i] >> sh) & 1023) + 1]++;
        for (int b = 0; b < 1024; b++) cnt[b + 1] += cnt[b];
        for (int64_t i = 0; i < n; i++) {
            const int64_t o = cnt[(key[i] >> sh) & 1023]++;
            tk[o] = key[i];
            tv[o] = val[i];
        }
        uint32_t *x = key;
        key = tk;
        tk = x;
        x = val;
        val = tv;
        tv = x;
    }
    /* three passes (odd): the last one wrote into the arrays given as tk, tv */
}

/* The cell range of a box along each axis (cells of edge ``cell`` from ``lo``, dims of them). */
static inline void cell_range(const float *bx, const double *lo, double cell, const int64_t *dims, int64_t c0[3],
                              int64_t c1[3])
{
    for (int k = 0; k < 3; k++) {
        int64_t a = (int64_t)dmax(0.0, ((double)bx[k] - lo[k]) / cell);
        int64_t b = (int64_t)dmax(0.0, ((double)bx[3 + k] - lo[k]) / cell);
        c0[k] = a < dims[k] - 1 ? a : dims[k] - 1;
        c1[k] = b < dims[k] - 1 ? b : dims[k] - 1;
    }
}

static PyObject *undecided_pairs(PyObject *self, PyObject *args)
{
    Py_buffer bv, bf;
    int threads;
    if (!PyArg_ParseTuple(args, "y*y*i", &bv, &bf, &threads)) return NULL;
    PyObject *ret = NULL;
    const Py_ssize_t nV = bv.len / 24, m = bf.len / 24;
    const double *V = bv.buf;
    const int64_t *F = bf.buf;
    float *box = NULL, *sbox = NULL;
    uint8_t *nondeg = NULL;
    uint32_t *key = NULL, *pos = NULL, *tk = NULL, *tv = NULL, *ek = NULL, *ev = NULL, *order = NULL;
    int64_t *offset = NULL, *group = NULL;
    Pairs *found = NULL;
    if (threads < 1) threads = 1;
    for (Py_ssize_t t = 0; t < 3 * m; t++)
        if (F[t] < 0 || F[t] >= nV) {
            PyErr_SetString(PyExc_IndexError, "undecided_pairs: a face index is outside the vertices");
            goto done;
        }
    if (m >= INT32_MAX) {
        PyErr_SetString(PyExc_ValueError, "undecided_pairs: too many faces for 32-bit face numbers");
        goto done;
    }
    int oom = 0;
    int64_t n_cand = 0, n_group = 0;
    const size_t mm = (size_t)(m ? m : 1);
    box = malloc(mm * 6 * sizeof(float));
    nondeg = malloc(mm);
    key = malloc(mm * sizeof(uint32_t));
    pos = malloc(mm * sizeof(uint32_t));
    tk = malloc(mm * sizeof(uint32_t));
    tv = malloc(mm * sizeof(uint32_t));
    offset = malloc((mm + 1) * sizeof(int64_t));
    found = calloc((size_t)threads, sizeof(Pairs));
    if (!box || !nondeg || !key || !pos || !tk || !tv || !offset || !found) {
        PyErr_NoMemory();
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    /* face boxes in float, rounded outwards (a superset of the double boxes: no overlapping pair is
     * lost), their mean extent, the mesh's box */
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY}, ext = 0.0;
#pragma omp parallel num_threads(threads) reduction(+ : ext)
    {
        double llo[3] = {INFINITY, INFINITY, INFINITY}, lhi[3] = {-INFINITY, -INFINITY, -INFINITY};
#pragma omp for schedule(static)
        for (Py_ssize_t t = 0; t < m; t++) {
            const double *a = V + 3 * F[3 * t], *b = V + 3 * F[3 * t + 1], *c = V + 3 * F[3 * t + 2];
            nondeg[t] = (uint8_t)certainly_nondegenerate(a, b, c);
            double e = 0.0;
            for (int k = 0; k < 3; k++) {
                double l = dmin(dmin(a[k], b[k]), c[k]), h = dmax(dmax(a[k], b[k]), c[k]);
                box[6 * t + k] = nextafterf((float)l, -INFINITY);
                box[6 * t + 3 + k] = nextafterf((float)h, INFINITY);
                llo[k] = dmin(llo[k], l);
                lhi[k] = dmax(lhi[k], h);
                e = dmax(e, h - l);
            }
            ext += e;
        }
#pragma omp critical
        for (int k = 0; k < 3; k++) {
            lo[k] = dmin(lo[k], llo[k]);
            hi[k] = dmax(hi[k], lhi[k]);
        }
    }
    for (int k = 0; k < 3; k++) {   /* the float boxes reach a little beyond the double ones */
        lo[k] = (double)nextafterf((float)lo[k], -INFINITY);
        hi[k] = (double)nextafterf((float)hi[k], INFINITY);
    }
    /* cells of twice the mean face extent, at most 1024 along an axis (30-bit cell keys) */
    const double span = dmax(dmax(hi[0] - lo[0], hi[1] - lo[1]), dmax(hi[2] - lo[2], 0.0));
    double cell = m ? 2.0 * ext / (double)m : 1.0;
    if (!(cell >= span / 1000.0)) cell = span / 1000.0;
    if (!(cell > 0) || !(cell < INFINITY)) cell = 1.0;
    int64_t dims[3];
    for (int k = 0; k < 3; k++) {
        dims[k] = (int64_t)((hi[k] - lo[k]) / cell) + 1;
        if (dims[k] > 1024) dims[k] = 1024;
    }
    /* the faces along a Morton curve of their boxes' lower cells: neighbours in a cell lie close in
     * memory; sbox holds the boxes in that order */
    for (Py_ssize_t t = 0; t < m; t++) {
        int64_t c0[3], c1[3];
        cell_range(box + 6 * t, lo, cell, dims, c0, c1);
        key[t] = spread10((uint32_t)c0[0]) | spread10((uint32_t)c0[1]) << 1 | spread10((uint32_t)c0[2]) << 2;
        pos[t] = (uint32_t)t;
    }
    radix30(key, pos, tk, tv, m);
    order = tv;   /* the faces in Morton order */
    tv = NULL;
    free(key);
    free(pos);
    free(tk);
    key = pos = tk = NULL;
    sbox = malloc(mm * 6 * sizeof(float));
    if (!sbox) oom = 1;
    else {
#pragma omp parallel for schedule(static) num_threads(threads)
        for (Py_ssize_t i = 0; i < m; i++) memcpy(sbox + 6 * i, box + 6 * (int64_t)order[i], 6 * sizeof(float));
    }
    free(box);
    box = NULL;
    /* one entry (cell key, position in the order) per cell each box overlaps, sorted by cell */
    int64_t ne = 0;
    if (!oom) {
        offset[0] = 0;
#pragma omp parallel for schedule(static) num_threads(threads)
        for (Py_ssize_t i = 0; i < m; i++) {
            int64_t c0[3], c1[3];
            cell_range(sbox + 6 * i, lo, cell, dims, c0, c1);
            offset[i + 1] = (c1[0] - c0[0] + 1) * (c1[1] - c0[1] + 1) * (c1[2] - c0[2] + 1);
        }
        for (Py_ssize_t i = 0; i < m; i++) offset[i + 1] += offset[i];
        ne = offset[m];
        const size_t nn = (size_t)(ne ? ne : 1) * sizeof(uint32_t);
        ek = malloc(nn);
        ev = malloc(nn);
        tk = malloc(nn);
        tv = malloc(nn);
        if (!ek || !ev || !tk || !tv) oom = 1;
    }
    if (!oom) {
#pragma omp parallel for schedule(static) num_threads(threads)
        for (Py_ssize_t i = 0; i < m; i++) {
            int64_t c0[3], c1[3], o = offset[i];
            cell_range(sbox + 6 * i, lo, cell, dims, c0, c1);
            for (int64_t x = c0[0]; x <= c1[0]; x++)
                for (int64_t y = c0[1]; y <= c1[1]; y++)
                    for (int64_t z = c0[2]; z <= c1[2]; z++) {
                        ek[o] = spread10((uint32_t)x) | spread10((uint32_t)y) << 1 | spread10((uint32_t)z) << 2;
                        ev[o++] = (uint32_t)i;
                    }
        }
        radix30(ek, ev, tk, tv, ne);   /* into tk, tv: by cell, positions increasing within each */
        free(ek);
        free(ev);
        ek = ev = NULL;
        group = malloc((size_t)(ne + 1) * sizeof(int64_t));
        if (!group) oom = 1;
        else {
            for (int64_t e = 0; e < ne; e++)
                if (e == 0 || tk[e] != tk[e - 1]) group[n_group++] = e;
            group[n_group] = ne;
        }
    }
    if (!oom) {
#pragma omp parallel num_threads(threads) reduction(+ : n_cand) reduction(| : oom)
        {
            Pairs *mine = found + omp_get_thread_num();
#pragma omp for schedule(dynamic, 64)
            for (int64_t gi = 0; gi < n_group; gi++) {
                const uint32_t here = tk[group[gi]];
                for (int64_t e = group[gi]; e < group[gi + 1]; e++) {
                    const float *ba = sbox + 6 * (int64_t)tv[e];
                    for (int64_t g = e + 1; g < group[gi + 1]; g++) {
                        const float *bb = sbox + 6 * (int64_t)tv[g];
                        if (ba[0] > bb[3] || bb[0] > ba[3] || ba[1] > bb[4] || bb[1] > ba[4] || ba[2] > bb[5] ||
                            bb[2] > ba[5])
                            continue;
                        /* once: in the cell of the lower corner of the two boxes' intersection */
                        float corner[6];
                        for (int k = 0; k < 3; k++) corner[k] = corner[3 + k] = ba[k] > bb[k] ? ba[k] : bb[k];
                        int64_t c0[3], c1[3];
                        cell_range(corner, lo, cell, dims, c0, c1);
                        if ((spread10((uint32_t)c0[0]) | spread10((uint32_t)c0[1]) << 1 |
                             spread10((uint32_t)c0[2]) << 2) != here)
                            continue;
                        n_cand++;
                        const int64_t fa = order[tv[e]], fb = order[tv[g]];
                        const int64_t a = fa < fb ? fa : fb, b = fa < fb ? fb : fa;
                        if (!certainly_apart(V, F, nondeg, a, b) && pairs_push(mine, a, b)) oom = 1;
                    }
                }
            }
        }
    }
    Py_END_ALLOW_THREADS
    if (oom) {
        PyErr_NoMemory();
        goto done;
    }
    {
        int64_t total = 0;
        for (int i = 0; i < threads; i++) total += found[i].n;
        PyObject *bytes = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)(total * (int64_t)sizeof(int64_t)));
        if (!bytes) goto done;
        char *out = PyBytes_AS_STRING(bytes);
        for (int i = 0; i < threads; i++) {
            memcpy(out, found[i].v, (size_t)found[i].n * sizeof(int64_t));
            out += found[i].n * sizeof(int64_t);
        }
        ret = Py_BuildValue("(NL)", bytes, (long long)n_cand);
    }
done:
    if (found)
        for (int i = 0; i < threads; i++) free(found[i].v);
    free(found);
    free(box);
    free(sbox);
    free(nondeg);
    free(key);
    free(pos);
    free(tk);
    free(tv);
    free(ek);
    free(ev);
    free(offset);
    free(group);
    free(order);
    release_buffers(2, &bv, &bf);
    return ret;
}

#endif
