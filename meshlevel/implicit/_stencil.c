/* Matrix-free band stencils of the Closest Point Method.
 *
 * tricubic_apply(starts, weights, u, out, channels)
 *     out[r] = sum_{a,b,c} wx[r,a] wy[r,b] wz[r,c] u[starts[r, 4a+b] + c]
 *     The closest-point extension E @ u without a sparse matrix: each row's
 *     4x4x4 stencil is 16 runs of 4 consecutive band positions (the band is
 *     sorted by flat voxel index, so voxels adjacent along the last axis are
 *     adjacent in the band). 16 int32 + 12 doubles per row instead of 64
 *     (index, value) pairs: 160 bytes read per row against 768. (The 12
 *     weights are stored, not recomputed from 3 cell fractions per row: the
 *     product is bound by arithmetic, not memory; benchmarks/README.md.)
 *     The 16 runs are summed into 4 lanes weighted by wx wy, then dotted with
 *     wz: 16 vector multiply-adds per row instead of 84 scalar ones.
 *     starts  #R by 16 int32, weights #R by 12 float64 (wx | wy | wz),
 *     u       #B by C float64, out #R by C float64 (C-contiguous).
 *
 * laplacian7(neighbors, inv_h2, u, out, channels)
 *     out[b] = sum_axis inv_h2[axis] * sum_{s=+-1} (u[nb] - u[b]) over the
 *     neighbours present: the 7-point Laplacian with no flux out of the band.
 *     neighbors #B by 6 int32 (+x, -x, +y, -y, +z, -z; -1 = missing),
 *     inv_h2 3 float64, u and out #B by C float64.
 *
 * Optional last argument rows (int32): tricubic_apply then computes only
 * those rows of E (out[r] for r in rows), chebyshev_step updates only those
 * band voxels (the closest-point series needs the extension on the stencil
 * voxels and their neighbours only, the recurrence on the stencil voxels).
 *
 * chebyshev_step(neighbors, inv_h2, w, v, vprev, out, channels, alpha, gamma, ck)
 *     One term of the Chebyshev recurrence of the stabilized closest-point
 *     heat operator B v = -(L w + gamma (w - v)), w = E v (computed before
 *     by tricubic_apply): vprev <- 2 (alpha B v - v) - vprev, out += ck vprev,
 *     in one pass (the numpy form makes six passes and four temporaries).
 *
 * tricubic_starts(pmap, dims, base, frac, starts, weights, status)
 *     The 16 run starts of each point's 4x4x4 stencil from the dense box ->
 *     band position map: starts[p, 4a+b] = pmap[flat(base + (a-1, b-1, -1))],
 *     and the cubic Lagrange weights (nodes -1..2) at the cell fractions frac
 *     (#P by 3 float64) into weights (#P by 12 float64, wx | wy | wz),
 *     status[p] = 0 when all 64 voxels are band voxels (each run's ends are 3
 *     positions apart), 1 when the stencil leaves the grid, 2 when it leaves
 *     the band. pmap: prod(dims) int32, dims: 3 int64, base: #P by 3 int64
 *     (floor of the index coordinates), starts: #P by 16 int32, status: #P int8.
 *
 * band_gradient(pmap, dims, band_index, f, g, lonely)
 *     Index-space gradient of band values f at every band voxel, per axis:
 *     central difference where both neighbours are band voxels, second-order
 *     one-sided (-3f0 + 4f1 - f2)/2 where one side has two, first order where
 *     it has one; lonely[b] |= 1 << axis where neither neighbour is a band
 *     voxel (the caller fills those from the dense volume). The formulas of
 *     band._band_normals, in one pass instead of 12 gathers and 15 selects.
 *     pmap prod(dims) int32, dims 3 int64, band_index #B int64, f #B float64,
 *     g #B by 3 float64 (out), lonely #B int8 (out).
 *
 * flat_flow_rhs(neighbors, inv_h2, u, flux, g, out, kind, param)
 *     u_t of a scalar nonlinear flow (_conductance.h: kind, param) on the flat
 *     band operator of an axis-aligned grid: forward differences
 *     J_a = (u[+a] - u) / h_a (0 where the +a neighbour is missing: no flux
 *     leaves the band), flux F = Phi(|J|^2) J (#B by 3, scratch), then
 *     out = sum_a (F[b, a] - F[-a neighbour, a]) / h_a, divided by sqrt(g) for
 *     Beltrami (g #B, scratch). The numbers of Problem.rhs on
 *     flat_discretization (tests/test_stencil.py) from the 6-neighbour table
 *     alone, both passes gathers (no scatter): 24 bytes of table per voxel
 *     instead of 128 of stencil columns and weights.
 *
 * rows_apply(cols, weights, width, dest, u, out, channels)
 *     out[dest[r]] = sum_k weights[r, k] u[cols[r, k]] for r < #R, in k order
 *     (so a CSR row's sum, padded with zero weights, is reproduced exactly):
 *     the rows of the closest-point extension that read one sheet only
 *     (sheets.SheetExtension), whose weights are not a tensor product.
 *     cols #R by width int32, weights #R by width float64, dest #R int32,
 *     u #B by C float64, out #N by C float64.
 *
 * runs_touch(starts, flags, out)
 *     out[r] = 1 when some voxel of row r's 16 runs of 4 (starts, as for
 *     tricubic_apply) has flags[p] != 0, else 0: the interpolation rows
 *     whose stencil holds an interface voxel (sheets.sheet_rows).
 *     starts #R by 16 int32, flags #B uint8, out #R uint8.
 *
 * All of them release the GIL and split rows over OpenMP threads (OMP_NUM_THREADS).
 * The Python side (closest_point.py) checks shapes and index ranges before
 * calling; these functions check only buffer sizes.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "../_buffers.h"
#include <stdint.h>

#include "../_conductance.h"

static PyObject *tricubic_apply(PyObject *self, PyObject *args)
{
    Py_buffer bs, bw, bu, bo, br = {0};
    Py_ssize_t C;
    if (!PyArg_ParseTuple(args, "y*y*y*w*n|y*", &bs, &bw, &bu, &bo, &C, &br))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t nrows = bs.len / (16 * (Py_ssize_t)sizeof(int32_t));
    const int32_t *rows = br.buf != NULL && br.len > 0 ? (const int32_t *)br.buf : NULL;
    Py_ssize_t R = rows ? br.len / 4 : nrows;
    if (C < 1) {
        PyErr_SetString(PyExc_ValueError, "channels must be >= 1");
        goto done;
    }
    if (check_len(&bw, nrows * 12 * 8, "weights") || check_len(&bo, nrows * C * 8, "out"))
        goto done;
    {
        const int32_t *starts = (const int32_t *)bs.buf;
        const double *w = (const double *)bw.buf, *u = (const double *)bu.buf;
        double *out = (double *)bo.buf;
        Py_ssize_t nu = bu.len / 8;
        int64_t maxstart = nu / C - 4;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t i = 0; i < R; i++) {
            Py_ssize_t dest = rows ? rows[i] : i;
            if (dest < 0 || dest >= nrows) { bad = 1; continue; }
            const int32_t *s = starts + 16 * dest;
            const double *wx = w + 12 * dest, *wy = wx + 4, *wz = wx + 8;
            if (C == 1) {
                double acc[4] = {0.0, 0.0, 0.0, 0.0};
                for (int a = 0; a < 4; a++) {
                    for (int b = 0; b < 4; b++) {
                        int64_t p = s[4 * a + b];
                        if (p < 0 || p > maxstart) { bad = 1; continue; }
                        const double *q = u + p;
                        double f = wx[a] * wy[b];
                        for (int c = 0; c < 4; c++) acc[c] += f * q[c];
                    }
                }
                out[dest] = wz[0] * acc[0] + wz[1] * acc[1] + wz[2] * acc[2] + wz[3] * acc[3];
            } else {
                double *o = out + dest * C;
                for (Py_ssize_t c = 0; c < C; c++) o[c] = 0.0;
                for (int a = 0; a < 4; a++) {
                    for (int b = 0; b < 4; b++) {
                        int64_t p = s[4 * a + b];
                        if (p < 0 || p > maxstart) { bad = 1; continue; }
                        double wab = wx[a] * wy[b];
                        for (int k = 0; k < 4; k++) {
                            const double *q = u + (p + k) * C;
                            double f = wab * wz[k];
                            for (Py_ssize_t c = 0; c < C; c++) o[c] += f * q[c];
                        }
                    }
                }
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "tricubic_apply: a stencil start or row is outside the data");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bs);
    PyBuffer_Release(&bw);
    PyBuffer_Release(&bu);
    PyBuffer_Release(&bo);
    if (br.buf != NULL) PyBuffer_Release(&br);
    return ret;
}

static PyObject *laplacian7(PyObject *self, PyObject *args)
{
    Py_buffer bn, bh, bu, bo;
    Py_ssize_t C;
    if (!PyArg_ParseTuple(args, "y*y*y*w*n", &bn, &bh, &bu, &bo, &C))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t B = bn.len / (6 * (Py_ssize_t)sizeof(int32_t));
    if (C < 1) {
        PyErr_SetString(PyExc_ValueError, "channels must be >= 1");
        goto done;
    }
    if (check_len(&bh, 3 * 8, "inv_h2") || check_len(&bu, B * C * 8, "u") || check_len(&bo, B * C * 8, "out"))
        goto done;
    {
        const int32_t *nb = (const int32_t *)bn.buf;
        const double *ih = (const double *)bh.buf, *u = (const double *)bu.buf;
        double *out = (double *)bo.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t b = 0; b < B; b++) {
            const int32_t *n = nb + 6 * b;
            for (Py_ssize_t c = 0; c < C; c++) {
                double ub = u[b * C + c], acc = 0.0;
                for (int j = 0; j < 6; j++) {
                    int64_t m = n[j];
                    if (m < 0) continue;
                    if (m >= B) { bad = 1; continue; }
                    acc += ih[j >> 1] * (u[m * C + c] - ub);
                }
                out[b * C + c] = acc;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "laplacian7: a neighbour index is outside the band");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bn);
    PyBuffer_Release(&bh);
    PyBuffer_Release(&bu);
    PyBuffer_Release(&bo);
    return ret;
}

static PyObject *flat_flow_rhs(PyObject *self, PyObject *args)
{
    Py_buffer bn, bh, bu, bf, bg, bo;
    int kind;
    double param;
    if (!PyArg_ParseTuple(args, "y*y*y*w*w*w*id", &bn, &bh, &bu, &bf, &bg, &bo, &kind, &param))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t B = bn.len / (6 * (Py_ssize_t)sizeof(int32_t));
    if (kind < 1 || kind > 4) {
        PyErr_SetString(PyExc_ValueError, "flat_flow_rhs: kind must be in 1..4");
        goto done;
    }
    if (check_len(&bh, 3 * 8, "inv_h2") || check_len(&bu, B * 8, "u") || check_len(&bf, B * 3 * 8, "flux") ||
        (kind == 4 && check_len(&bg, B * 8, "g")) || check_len(&bo, B * 8, "out"))
        goto done;
    {
        const int32_t *nb = (const int32_t *)bn.buf;
        const double *ih2 = (const double *)bh.buf, *u = (const double *)bu.buf;
        double *F = (double *)bf.buf, *g = (double *)bg.buf, *out = (double *)bo.buf;
        double ih[3] = {sqrt(ih2[0]), sqrt(ih2[1]), sqrt(ih2[2])};
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t b = 0; b < B; b++) {
            const int32_t *n = nb + 6 * b;
            double J[3];
            for (int a = 0; a < 3; a++) {
                int64_t m = n[2 * a];
                if (m >= B) bad = 1;
                J[a] = (m >= 0 && m < B) ? (u[m] - u[b]) * ih[a] : 0.0;
            }
            double phi = conductance(kind, param, J[0] * J[0] + J[1] * J[1] + J[2] * J[2], kind == 4 ? g + b : NULL);
            for (int a = 0; a < 3; a++) F[3 * b + a] = phi * J[a];
        }
        if (!bad) {
#pragma omp parallel for schedule(static) reduction(| : bad)
            for (Py_ssize_t b = 0; b < B; b++) {
                const int32_t *n = nb + 6 * b;
                double acc = 0.0;
                for (int a = 0; a < 3; a++) {
                    int64_t m = n[2 * a + 1];
                    if (m >= B) { bad = 1; continue; }
                    acc += ih[a] * (F[3 * b + a] - (m >= 0 ? F[3 * m + a] : 0.0));
                }
                out[b] = kind == 4 ? acc / sqrt(g[b]) : acc;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "flat_flow_rhs: a neighbour index is outside the band");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bn);
    PyBuffer_Release(&bh);
    PyBuffer_Release(&bu);
    PyBuffer_Release(&bf);
    PyBuffer_Release(&bg);
    PyBuffer_Release(&bo);
    return ret;
}

static PyObject *chebyshev_step(PyObject *self, PyObject *args)
{
    Py_buffer bn, bh, bw, bv, bp, bo, br = {0};
    Py_ssize_t C;
    double alpha, gamma, ck;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*w*nddd|y*", &bn, &bh, &bw, &bv, &bp, &bo, &C, &alpha, &gamma, &ck, &br))
        return NULL;
    const int32_t *rows = br.buf != NULL && br.len > 0 ? (const int32_t *)br.buf : NULL;
    PyObject *ret = NULL;
    Py_ssize_t B = bn.len / (6 * (Py_ssize_t)sizeof(int32_t));
    if (C < 1) {
        PyErr_SetString(PyExc_ValueError, "channels must be >= 1");
        goto done;
    }
    if (check_len(&bh, 3 * 8, "inv_h2") || check_len(&bw, B * C * 8, "w") || check_len(&bv, B * C * 8, "v") ||
        check_len(&bp, B * C * 8, "vprev") || check_len(&bo, B * C * 8, "out"))
        goto done;
    {
        const int32_t *nb = (const int32_t *)bn.buf;
        const double *ih = (const double *)bh.buf, *w = (const double *)bw.buf, *v = (const double *)bv.buf;
        double *vp = (double *)bp.buf, *out = (double *)bo.buf;
        int bad = 0;
        Py_ssize_t R = rows ? br.len / 4 : B;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t r = 0; r < R; r++) {
            Py_ssize_t b = rows ? rows[r] : r;
            if (b < 0 || b >= B) { bad = 1; continue; }
            const int32_t *n = nb + 6 * b;
            for (Py_ssize_t c = 0; c < C; c++) {
                Py_ssize_t i = b * C + c;
                double wb = w[i], lap = 0.0;
                for (int j = 0; j < 6; j++) {
                    int64_t m = n[j];
                    if (m < 0) continue;
                    if (m >= B) { bad = 1; continue; }
                    lap += ih[j >> 1] * (w[m * C + c] - wb);
                }
                double Bv = -(lap + gamma * (wb - v[i]));
                double next = 2.0 * (alpha * Bv - v[i]) - vp[i];
                vp[i] = next;
                out[i] += ck * next;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "chebyshev_step: a neighbour index is outside the band");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bn);
    PyBuffer_Release(&bh);
    PyBuffer_Release(&bw);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&bp);
    PyBuffer_Release(&bo);
    if (br.buf != NULL) PyBuffer_Release(&br);
    return ret;
}

static inline void lagrange4(double s, double *w)
{
    const double sixth = 1.0 / 6.0;
    double sp1 = s + 1.0, sm1 = s - 1.0, sm2 = s - 2.0;
    w[0] = -sixth * s * sm1 * sm2;
    w[1] = 0.5 * sp1 * sm1 * sm2;
    w[2] = -0.5 * sp1 * s * sm2;
    w[3] = sixth * sp1 * s * sm1;
}

static PyObject *tricubic_starts(PyObject *self, PyObject *args)
{
    Py_buffer bm, bd, bb, bf, bs, bw, bt;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*w*w*", &bm, &bd, &bb, &bf, &bs, &bw, &bt))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t P = bb.len / (3 * 8);
    if (check_len(&bd, 3 * 8, "dims") || check_len(&bf, P * 3 * 8, "frac") || check_len(&bs, P * 16 * 4, "starts") ||
        check_len(&bw, P * 12 * 8, "weights") || check_len(&bt, P, "status"))
        goto done;
    {
        const int32_t *pmap = (const int32_t *)bm.buf;
        const int64_t *dims = (const int64_t *)bd.buf, *base = (const int64_t *)bb.buf;
        int32_t *starts = (int32_t *)bs.buf;
        const double *frac = (const double *)bf.buf;
        double *weights = (double *)bw.buf;
        int8_t *status = (int8_t *)bt.buf;
        int64_t n0 = dims[0], n1 = dims[1], n2 = dims[2];
        if (bm.len < (Py_ssize_t)(n0 * n1 * n2 * 4)) {
            PyErr_SetString(PyExc_ValueError, "tricubic_starts: position map smaller than the box");
            goto done;
        }
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static)
        for (Py_ssize_t p = 0; p < P; p++) {
            int64_t i = base[3 * p], j = base[3 * p + 1], k = base[3 * p + 2];
            int32_t *s = starts + 16 * p;
            for (int a = 0; a < 3; a++) lagrange4(frac[3 * p + a], weights + 12 * p + 4 * a);
            if (i < 1 || j < 1 || k < 1 || i + 2 >= n0 || j + 2 >= n1 || k + 2 >= n2) {
                status[p] = 1;
                for (int q = 0; q < 16; q++) s[q] = 0;
                continue;
            }
            int8_t st = 0;
            for (int a = 0; a < 4; a++) {
                for (int b = 0; b < 4; b++) {
                    int64_t flat = ((i - 1 + a) * n1 + (j - 1 + b)) * n2 + (k - 1);
                    int32_t first = pmap[flat], last = pmap[flat + 3];
                    if (first < 0 || last != first + 3) {
                        st = 2;
                        first = 0;
                    }
                    s[4 * a + b] = first;
                }
            }
            if (st) for (int q = 0; q < 16; q++) s[q] = 0;
            status[p] = st;
        }
        Py_END_ALLOW_THREADS
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bm);
    PyBuffer_Release(&bd);
    PyBuffer_Release(&bb);
    PyBuffer_Release(&bf);
    PyBuffer_Release(&bs);
    PyBuffer_Release(&bw);
    PyBuffer_Release(&bt);
    return ret;
}

static PyObject *band_gradient(PyObject *self, PyObject *args)
{
    Py_buffer bm, bd, bi, bf, bg, bl;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*w*", &bm, &bd, &bi, &bf, &bg, &bl))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t B = bi.len / 8;
    if (check_len(&bd, 3 * 8, "dims") || check_len(&bf, B * 8, "f") || check_len(&bg, B * 3 * 8, "g") ||
        check_len(&bl, B, "lonely"))
        goto done;
    {
        const int32_t *pmap = (const int32_t *)bm.buf;
        const int64_t *dims = (const int64_t *)bd.buf, *index = (const int64_t *)bi.buf;
        const double *f = (const double *)bf.buf;
        double *g = (double *)bg.buf;
        int8_t *lonely = (int8_t *)bl.buf;
        int64_t n[3] = {dims[0], dims[1], dims[2]};
        int64_t stride[3] = {n[1] * n[2], n[2], 1};
        if (bm.len < (Py_ssize_t)(n[0] * n[1] * n[2] * 4)) {
            PyErr_SetString(PyExc_ValueError, "band_gradient: position map smaller than the box");
            goto done;
        }
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static)
        for (Py_ssize_t b = 0; b < B; b++) {
            int64_t flat = index[b];
            int64_t ijk[3] = {flat / stride[0], (flat / stride[1]) % n[1], flat % n[2]};
            double f0 = f[b];
            int8_t lone = 0;
            for (int a = 0; a < 3; a++) {
                int32_t p[5]; /* steps -2..2 */
                for (int st = -2; st <= 2; st++) {
                    int64_t c = ijk[a] + st;
                    p[st + 2] = (st == 0 || c < 0 || c >= n[a]) ? -1 : pmap[flat + st * stride[a]];
                }
                double d;
                int hm = p[1] >= 0, hp = p[3] >= 0, hm2 = p[0] >= 0, hp2 = p[4] >= 0;
                if (hp && hm) d = 0.5 * (f[p[3]] - f[p[1]]);
                else if (hp && hp2) d = 0.5 * (-3.0 * f0 + 4.0 * f[p[3]] - f[p[4]]);
                else if (hm && hm2) d = 0.5 * (3.0 * f0 - 4.0 * f[p[1]] + f[p[0]]);
                else if (hp) d = f[p[3]] - f0;
                else if (hm) d = f0 - f[p[1]];
                else { d = 0.0; lone |= (int8_t)(1 << a); }
                g[3 * b + a] = d;
            }
            lonely[b] = lone;
        }
        Py_END_ALLOW_THREADS
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bm);
    PyBuffer_Release(&bd);
    PyBuffer_Release(&bi);
    PyBuffer_Release(&bf);
    PyBuffer_Release(&bg);
    PyBuffer_Release(&bl);
    return ret;
}

static PyObject *rows_apply(PyObject *self, PyObject *args)
{
    Py_buffer bc, bw, bd, bu, bo;
    Py_ssize_t K, C;
    if (!PyArg_ParseTuple(args, "y*y*ny*y*w*n", &bc, &bw, &K, &bd, &bu, &bo, &C))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t R = bd.len / 4;
    if (K < 1 || C < 1) {
        PyErr_SetString(PyExc_ValueError, "rows_apply: width and channels must be >= 1");
        goto done;
    }
    if (check_len(&bc, R * K * 4, "cols") || check_len(&bw, R * K * 8, "weights"))
        goto done;
    {
        const int32_t *cols = (const int32_t *)bc.buf, *dest = (const int32_t *)bd.buf;
        const double *w = (const double *)bw.buf, *u = (const double *)bu.buf;
        double *out = (double *)bo.buf;
        Py_ssize_t nu = bu.len / (8 * C), no = bo.len / (8 * C);
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t r = 0; r < R; r++) {
            const int32_t *cr = cols + r * K;
            const double *wr = w + r * K;
            if (dest[r] < 0 || dest[r] >= no) { bad = 1; continue; }
            int ok = 1;
            for (Py_ssize_t k = 0; k < K; k++) ok &= cr[k] >= 0 && cr[k] < nu;
            if (!ok) { bad = 1; continue; }
            double *o = out + (Py_ssize_t)dest[r] * C;
            for (Py_ssize_t c = 0; c < C; c++) {
                double acc = 0.0;
                for (Py_ssize_t k = 0; k < K; k++) acc += wr[k] * u[(Py_ssize_t)cr[k] * C + c];
                o[c] = acc;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "rows_apply: a column or destination row is outside the data");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    release_buffers(5, &bc, &bw, &bd, &bu, &bo);
    return ret;
}

static PyObject *runs_touch(PyObject *self, PyObject *args)
{
    Py_buffer bs, bf, bo;
    if (!PyArg_ParseTuple(args, "y*y*w*", &bs, &bf, &bo))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t R = bs.len / (16 * 4), nb = bf.len;
    if (check_len(&bo, R, "out"))
        goto done;
    {
        const int32_t *starts = (const int32_t *)bs.buf;
        const uint8_t *flags = (const uint8_t *)bf.buf;
        uint8_t *out = (uint8_t *)bo.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t r = 0; r < R; r++) {
            const int32_t *s = starts + 16 * r;
            uint8_t any = 0;
            for (int k = 0; k < 16; k++) {
                if (s[k] < 0 || (Py_ssize_t)s[k] + 4 > nb) { bad = 1; break; }
                const uint8_t *q = flags + s[k];
                any |= q[0] | q[1] | q[2] | q[3];
            }
            out[r] = any != 0;
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "runs_touch: a run leaves the band");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    release_buffers(3, &bs, &bf, &bo);
    return ret;
}

static PyMethodDef methods[] = {
    {"tricubic_apply", tricubic_apply, METH_VARARGS,
     "tricubic_apply(starts, weights, u, out, channels): out = E u, matrix-free (see the file header)."},
    {"laplacian7", laplacian7, METH_VARARGS,
     "laplacian7(neighbors, inv_h2, u, out, channels): 7-point Laplacian on the band, no flux out."},
    {"chebyshev_step", chebyshev_step, METH_VARARGS,
     "chebyshev_step(neighbors, inv_h2, w, v, vprev, out, channels, alpha, gamma, ck): one fused Chebyshev term."},
    {"tricubic_starts", tricubic_starts, METH_VARARGS,
     "tricubic_starts(pmap, dims, base, frac, starts, weights, status): run starts and weights of 4x4x4 stencils."},
    {"band_gradient", band_gradient, METH_VARARGS,
     "band_gradient(pmap, dims, band_index, f, g, lonely): index-space gradient of band values."},
    {"flat_flow_rhs", flat_flow_rhs, METH_VARARGS,
     "flat_flow_rhs(neighbors, inv_h2, u, flux, g, out, kind, param): scalar flow on the flat band (header)."},
    {"rows_apply", rows_apply, METH_VARARGS,
     "rows_apply(cols, weights, width, dest, u, out, channels): out[dest] = rows of fixed width (see the header)."},
    {"runs_touch", runs_touch, METH_VARARGS,
     "runs_touch(starts, flags, out): rows whose 16 runs of 4 hold a flagged voxel (see the header)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_stencil", "Matrix-free band stencils (C, OpenMP).", -1, methods};

PyMODINIT_FUNC PyInit__stencil(void) { return PyModule_Create(&module); }
