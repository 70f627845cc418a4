/* Matrix-free band stencils of the Closest Point Method.
 *
 * tricubic_apply(starts, weights, u, out, channels)
 *     out[r] = sum_{a,b,c} wx[r,a] wy[r,b] wz[r,c] u[starts[r, 4a+b] + c]
 *     The closest-point extension E @ u without a sparse matrix: each row's
 *     4x4x4 stencil is 16 runs of 4 consecutive band positions (the band is
 *     sorted by flat voxel index, so voxels adjacent along the last axis are
 *     adjacent in the band). 16 int32 + 12 doubles per row instead of 64
 *     (index, value) pairs: 160 bytes read per row against 768.
 *     starts  #R by 16 int32, weights #R by 12 float64 (wx | wy | wz),
 *     u       #B by C float64, out #R by C float64 (C-contiguous).
 *
 * laplacian7(neighbors, inv_h2, u, out, channels)
 *     out[b] = sum_axis inv_h2[axis] * sum_{s=+-1} (u[nb] - u[b]) over the
 *     neighbours present: the 7-point Laplacian with no flux out of the band.
 *     neighbors #B by 6 int32 (+x, -x, +y, -y, +z, -z; -1 = missing),
 *     inv_h2 3 float64, u and out #B by C float64.
 *
 * chebyshev_step(neighbors, inv_h2, w, v, vprev, out, channels, alpha, gamma, ck)
 *     One term of the Chebyshev recurrence of the stabilized closest-point
 *     heat operator B v = -(L w + gamma (w - v)), w = E v (computed before
 *     by tricubic_apply): vprev <- 2 (alpha B v - v) - vprev, out += ck vprev,
 *     in one pass (the numpy form makes six passes and four temporaries).
 *
 * All three release the GIL and split rows over OpenMP threads (OMP_NUM_THREADS).
 * The Python side (closest_point.py) checks shapes and index ranges before
 * calling; these functions check only buffer sizes.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>

static int check_len(Py_buffer *b, Py_ssize_t n, const char *what)
{
    if (b->len < n) {
        PyErr_Format(PyExc_ValueError, "%s: buffer of %zd bytes, need %zd", what, b->len, n);
        return -1;
    }
    return 0;
}

static PyObject *tricubic_apply(PyObject *self, PyObject *args)
{
    Py_buffer bs, bw, bu, bo;
    Py_ssize_t C;
    if (!PyArg_ParseTuple(args, "y*y*y*w*n", &bs, &bw, &bu, &bo, &C))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t R = bs.len / (16 * (Py_ssize_t)sizeof(int32_t));
    if (C < 1) {
        PyErr_SetString(PyExc_ValueError, "channels must be >= 1");
        goto done;
    }
    if (check_len(&bw, R * 12 * 8, "weights") || check_len(&bo, R * C * 8, "out"))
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
        for (Py_ssize_t r = 0; r < R; r++) {
            const int32_t *s = starts + 16 * r;
            const double *wx = w + 12 * r, *wy = wx + 4, *wz = wx + 8;
            if (C == 1) {
                double acc = 0.0;
                for (int a = 0; a < 4; a++) {
                    double ya = 0.0;
                    for (int b = 0; b < 4; b++) {
                        int64_t p = s[4 * a + b];
                        if (p < 0 || p > maxstart) { bad = 1; continue; }
                        const double *q = u + p;
                        ya += wy[b] * (wz[0] * q[0] + wz[1] * q[1] + wz[2] * q[2] + wz[3] * q[3]);
                    }
                    acc += wx[a] * ya;
                }
                out[r] = acc;
            } else {
                double *o = out + r * C;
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
            PyErr_SetString(PyExc_IndexError, "tricubic_apply: a stencil start is outside the data");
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

static PyObject *chebyshev_step(PyObject *self, PyObject *args)
{
    Py_buffer bn, bh, bw, bv, bp, bo;
    Py_ssize_t C;
    double alpha, gamma, ck;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*w*nddd", &bn, &bh, &bw, &bv, &bp, &bo, &C, &alpha, &gamma, &ck))
        return NULL;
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
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t b = 0; b < B; b++) {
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
    return ret;
}

static PyMethodDef methods[] = {
    {"tricubic_apply", tricubic_apply, METH_VARARGS,
     "tricubic_apply(starts, weights, u, out, channels): out = E u, matrix-free (see the file header)."},
    {"laplacian7", laplacian7, METH_VARARGS,
     "laplacian7(neighbors, inv_h2, u, out, channels): 7-point Laplacian on the band, no flux out."},
    {"chebyshev_step", chebyshev_step, METH_VARARGS,
     "chebyshev_step(neighbors, inv_h2, w, v, vprev, out, channels, alpha, gamma, ck): one fused Chebyshev term."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_stencil", "Matrix-free band stencils (C, OpenMP).", -1, methods};

PyMODINIT_FUNC PyInit__stencil(void) { return PyModule_Create(&module); }
