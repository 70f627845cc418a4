/* The gradient D and weak divergence D^T W of meshlevel.discretization, matrix-free.
 *
 * gradient(cols, grad, u, out, K, C)
 *     out[q, d, c] = sum_k grad[q, d, k] u[cols[q, k], c]
 *     cols #Q by K int64, grad #Q by 3 by K float64, u #N by C float64,
 *     out #Q by 3 by C float64. Rows split over OpenMP threads. Faster than
 *     the CSR product for C = 1 (three sums in registers); for C > 1 the CSR
 *     product is faster and is used (benchmarks/README.md).
 * divergence(cols, grad, weights, flux, out, K, C)
 *     out[n, c] = sum over (q, k) with cols[q, k] = n of
 *                 sum_d grad[q, d, k] weights[q] flux[q, d, c]
 *     (out is overwritten). A scatter: one thread, in quadrature order, so
 *     the sums are deterministic.
 * flow_rhs(cols, grad, weights, mass, u, scratch, g, out, K, kind, param, at_nodes)
 *     The whole right-hand side u_t = -psi * D^T W Phi D u / mass of a scalar
 *     (C = 1) nonlinear flow in one call: per quadrature point the gradient J,
 *     s2 = |J|^2 and the conductance Phi(s2) (kind 1 tv: 1/sqrt(param + s2),
 *     param = eps^2; 2 Perona-Malik exp(-s2 param), 3 its rational form
 *     1/(1 + s2 param), param = 1/K^2; 4 Beltrami 1/sqrt(g), g = 1 + param s2,
 *     param = beta^2, g stored), scratch #Q by 3 receives Phi J (threads),
 *     then the scatter of divergence (one thread), then out = -out / mass, and
 *     for Beltrami with at_nodes (quadrature points are the nodes, avg None)
 *     out /= sqrt(g). With at_nodes = 0 the caller applies the prefactor
 *     through its own average of g. The same arithmetic as
 *     Flow.flux between gradient and divergence, without the three #Q by 3
 *     temporaries numpy makes (tests/test_kernels.py).
 * gershgorin_rows(cols, grad, weights, s, out, K)
 *     out[n] = sum over (q, k) with cols[q, k] = n of
 *              weights[q] sum_l |grad_q[:, k] . grad_q[:, l]| s[cols[q, l]]
 *     (out overwritten): the row sums of |M^-1/2 K M^-1/2| before the outer
 *     scaling, for Discretization.lambda_max_bound, without the #Q by K by K
 *     local stiffnesses (#Q K^2 doubles). One thread.
 * csr_matvec(indptr, cols, vals, x, out, C)
 *     out[i, c] = sum_{p in indptr[i]..indptr[i+1]} vals[p] x[cols[p], c]: the
 *     products of Discretization's numpy-only COO stiffness (CooOperator),
 *     rows split over threads. indptr #N+1 int64, cols int64, vals float64.
 *     The Chebyshev heat series makes one per term: np.bincount's scatter
 *     would dominate it, and there is no scipy.sparse import.
 *
 * csr_chebyshev_step(indptr, cols, vals, denom, v, vprev, out, C, alpha, ck)
 *     One term of the Chebyshev heat series (integrate.chebyshev_exp) with
 *     B v = (A v) / denom (A the CSR matrix, denom #N: the mass for K/m, -1
 *     for B = -A), in one pass over the rows (threads):
 *         w = 2 (alpha (B v)_i - v_i) - vprev_i;  vprev_i = w;  out_i += ck w
 *     for every channel, in the numpy expressions' order of operations (their
 *     numbers but where a -march=native build contracts to FMA: the last bits,
 *     tests/test_kernels.py), without their four #N by C temporaries a term.
 *     vprev is overwritten row by row (row i of it is read only for row i).
 *     Threads take chunks of rows; each chunk runs an AVX2 build of the row
 *     loop where the CPU has AVX2 (chebyshev_rows: the same numbers).
 *
 * The same numbers as the CSR products of Discretization.D and its
 * transpose (tests/test_stencil.py), without the 3#Q by #N matrix: the CSR
 * form reads an index per nonzero and the transposed product scatters
 * through a CSC view; these kernels read the stencils once, in place.
 * The callers check shapes and index ranges; these functions check buffer
 * sizes and that indices are below #N.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "_conductance.h"

/* The gradient at one quadrature point of scalar data: three running sums in registers; 1 when a
 * stencil column is outside the nodes (that column is skipped). */
static inline int scalar_gradient(const int64_t *cq, const double *gq, Py_ssize_t K, const double *u,
                                  Py_ssize_t N, double out[3])
{
    double a0 = 0.0, a1 = 0.0, a2 = 0.0;
    int bad = 0;
    for (Py_ssize_t k = 0; k < K; k++) {
        int64_t n = cq[k];
        if (n < 0 || n >= N) { bad = 1; continue; }
        double un = u[n];
        a0 += gq[k] * un;
        a1 += gq[K + k] * un;
        a2 += gq[2 * K + k] * un;
    }
    out[0] = a0;
    out[1] = a1;
    out[2] = a2;
    return bad;
}

static PyObject *gradient(PyObject *self, PyObject *args)
{
    Py_buffer bc, bg, bu, bo;
    Py_ssize_t K, C;
    if (!PyArg_ParseTuple(args, "y*y*y*w*nn", &bc, &bg, &bu, &bo, &K, &C))
        return NULL;
    PyObject *ret = NULL;
    if (K < 1 || C < 1) {
        PyErr_SetString(PyExc_ValueError, "K and C must be >= 1");
        goto done;
    }
    Py_ssize_t Q = bc.len / (K * 8), N = bu.len / (C * 8);
    if (check_len(&bg, Q * 3 * K * 8, "grad") || check_len(&bo, Q * 3 * C * 8, "out"))
        goto done;
    {
        const int64_t *cols = (const int64_t *)bc.buf;
        const double *g = (const double *)bg.buf, *u = (const double *)bu.buf;
        double *out = (double *)bo.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t q = 0; q < Q; q++) {
            const int64_t *cq = cols + q * K;
            const double *gq = g + q * 3 * K;
            double *oq = out + q * 3 * C;
            if (C == 1) {
                bad |= scalar_gradient(cq, gq, K, u, N, oq);
                continue;
            }
            /* several channels: Discretization.gradient uses the CSR product for them (faster) */
            for (Py_ssize_t i = 0; i < 3 * C; i++) oq[i] = 0.0;
            for (Py_ssize_t k = 0; k < K; k++) {
                int64_t n = cq[k];
                if (n < 0 || n >= N) { bad = 1; continue; }
                const double *un = u + n * C;
                for (int d = 0; d < 3; d++) {
                    double w = gq[d * K + k];
                    for (Py_ssize_t c = 0; c < C; c++) oq[d * C + c] += w * un[c];
                }
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "gradient: a stencil column is outside the nodes");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bc);
    PyBuffer_Release(&bg);
    PyBuffer_Release(&bu);
    PyBuffer_Release(&bo);
    return ret;
}

static PyObject *divergence(PyObject *self, PyObject *args)
{
    Py_buffer bc, bg, bw, bf, bo;
    Py_ssize_t K, C;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*nn", &bc, &bg, &bw, &bf, &bo, &K, &C))
        return NULL;
    PyObject *ret = NULL;
    if (K < 1 || C < 1) {
        PyErr_SetString(PyExc_ValueError, "K and C must be >= 1");
        goto done;
    }
    Py_ssize_t Q = bc.len / (K * 8), N = bo.len / (C * 8);
    if (check_len(&bg, Q * 3 * K * 8, "grad") || check_len(&bw, Q * 8, "weights") ||
        check_len(&bf, Q * 3 * C * 8, "flux"))
        goto done;
    {
        const int64_t *cols = (const int64_t *)bc.buf;
        const double *g = (const double *)bg.buf, *w = (const double *)bw.buf, *f = (const double *)bf.buf;
        double *out = (double *)bo.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < N * C; i++) out[i] = 0.0;
        for (Py_ssize_t q = 0; q < Q; q++) {
            const int64_t *cq = cols + q * K;
            const double *gq = g + q * 3 * K, *fq = f + q * 3 * C;
            double wq = w[q];
            for (Py_ssize_t k = 0; k < K; k++) {
                int64_t n = cq[k];
                if (n < 0 || n >= N) { bad = 1; continue; }
                double *on = out + n * C;
                for (Py_ssize_t c = 0; c < C; c++) {
                    double s = gq[k] * fq[c] + gq[K + k] * fq[C + c] + gq[2 * K + k] * fq[2 * C + c];
                    on[c] += wq * s;
                }
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "divergence: a stencil column is outside the nodes");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bc);
    PyBuffer_Release(&bg);
    PyBuffer_Release(&bw);
    PyBuffer_Release(&bf);
    PyBuffer_Release(&bo);
    return ret;
}

static PyObject *flow_rhs(PyObject *self, PyObject *args)
{
    Py_buffer bc, bg, bw, bm, bu, bs, bq, bo;
    Py_ssize_t K;
    int kind, at_nodes;
    double param;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*w*w*w*nidi", &bc, &bg, &bw, &bm, &bu, &bs, &bq, &bo, &K, &kind, &param,
                          &at_nodes))
        return NULL;
    PyObject *ret = NULL;
    if (K < 1 || kind < 1 || kind > 4) {
        PyErr_SetString(PyExc_ValueError, "flow_rhs: K must be >= 1 and kind in 1..4");
        goto done;
    }
    Py_ssize_t Q = bc.len / (K * 8), N = bo.len / 8;
    if (check_len(&bg, Q * 3 * K * 8, "grad") || check_len(&bw, Q * 8, "weights") || check_len(&bm, N * 8, "mass") ||
        check_len(&bu, N * 8, "u") || check_len(&bs, Q * 3 * 8, "scratch") ||
        (kind == 4 && check_len(&bq, Q * 8, "g")) || (kind == 4 && at_nodes && Q != N))
        goto done;
    {
        const int64_t *cols = (const int64_t *)bc.buf;
        const double *g = (const double *)bg.buf, *w = (const double *)bw.buf, *m = (const double *)bm.buf;
        const double *u = (const double *)bu.buf;
        double *f = (double *)bs.buf, *gq_out = (double *)bq.buf, *out = (double *)bo.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t q = 0; q < Q; q++) {
            const int64_t *cq = cols + q * K;
            const double *gq = g + q * 3 * K;
            double J[3];
            bad |= scalar_gradient(cq, gq, K, u, N, J);
            double a0 = J[0], a1 = J[1], a2 = J[2], s2 = a0 * a0 + a1 * a1 + a2 * a2;
            double phi = conductance(kind, param, s2, kind == 4 ? gq_out + q : NULL);
            f[3 * q] = a0 * phi;
            f[3 * q + 1] = a1 * phi;
            f[3 * q + 2] = a2 * phi;
        }
        if (!bad) {
            for (Py_ssize_t i = 0; i < N; i++) out[i] = 0.0;
            for (Py_ssize_t q = 0; q < Q; q++) {
                const int64_t *cq = cols + q * K;
                const double *gq = g + q * 3 * K, *fq = f + 3 * q;
                double wq = w[q];
                for (Py_ssize_t k = 0; k < K; k++)
                    out[cq[k]] += wq * (gq[k] * fq[0] + gq[K + k] * fq[1] + gq[2 * K + k] * fq[2]);
            }
#pragma omp parallel for schedule(static)
            for (Py_ssize_t i = 0; i < N; i++) {
                double v = -out[i] / m[i];
                if (kind == 4 && at_nodes) v /= sqrt(gq_out[i]);
                out[i] = v;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "flow_rhs: a stencil column is outside the nodes");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bc);
    PyBuffer_Release(&bg);
    PyBuffer_Release(&bw);
    PyBuffer_Release(&bm);
    PyBuffer_Release(&bu);
    PyBuffer_Release(&bs);
    PyBuffer_Release(&bq);
    PyBuffer_Release(&bo);
    return ret;
}

static PyObject *gershgorin_rows(PyObject *self, PyObject *args)
{
    Py_buffer bc, bg, bw, bs, bo;
    Py_ssize_t K;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*n", &bc, &bg, &bw, &bs, &bo, &K))
        return NULL;
    PyObject *ret = NULL;
    if (K < 1 || K > 64) {
        PyErr_SetString(PyExc_ValueError, "gershgorin_rows: K must be in 1..64");
        goto done;
    }
    Py_ssize_t Q = bc.len / (K * 8), N = bo.len / 8;
    if (check_len(&bg, Q * 3 * K * 8, "grad") || check_len(&bw, Q * 8, "weights") || check_len(&bs, N * 8, "s"))
        goto done;
    {
        const int64_t *cols = (const int64_t *)bc.buf;
        const double *g = (const double *)bg.buf, *w = (const double *)bw.buf, *sc = (const double *)bs.buf;
        double *out = (double *)bo.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t i = 0; i < N; i++) out[i] = 0.0;
        for (Py_ssize_t q = 0; q < Q && !bad; q++) {
            const int64_t *cq = cols + q * K;
            const double *gq = g + q * 3 * K;
            for (Py_ssize_t k = 0; k < K; k++)
                if (cq[k] < 0 || cq[k] >= N) bad = 1;
            if (bad) break;
            for (Py_ssize_t k = 0; k < K; k++) {
                double acc = 0.0;
                for (Py_ssize_t l = 0; l < K; l++) {
                    double e = gq[k] * gq[l] + gq[K + k] * gq[K + l] + gq[2 * K + k] * gq[2 * K + l];
                    acc += fabs(e) * sc[cq[l]];
                }
                out[cq[k]] += w[q] * acc;
            }
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "gershgorin_rows: a stencil column is outside the nodes");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bc);
    PyBuffer_Release(&bg);
    PyBuffer_Release(&bw);
    PyBuffer_Release(&bs);
    PyBuffer_Release(&bo);
    return ret;
}

/* Row i of A x for a CSR matrix (C channels) into acc[0..C): 0, or 1 for a row pointer or a column out of
 * range (that entry is skipped). The one row product of csr_matvec and csr_chebyshev_step. */
static inline int csr_row(const int64_t *ip, const int64_t *cols, const double *vals, Py_ssize_t nnz,
                          const double *x, Py_ssize_t NX, Py_ssize_t C, Py_ssize_t i, double *acc)
{
    int64_t a = ip[i], b = ip[i + 1];
    for (Py_ssize_t c = 0; c < C; c++) acc[c] = 0.0;
    if (a < 0 || b < a || b > nnz) return 1;
    int bad = 0;
    for (int64_t p = a; p < b; p++) {
        int64_t j = cols[p];
        if (j < 0 || j >= NX) { bad = 1; continue; }
        const double w = vals[p], *xj = x + j * C;
        for (Py_ssize_t c = 0; c < C; c++) acc[c] += w * xj[c];
    }
    return bad;
}

static PyObject *csr_matvec(PyObject *self, PyObject *args)
{
    Py_buffer bp, bc, bv, bx, bo;
    Py_ssize_t C;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*n", &bp, &bc, &bv, &bx, &bo, &C)) return NULL;
    PyObject *ret = NULL;
    Py_ssize_t N = bp.len / 8 - 1, nnz = bc.len / 8, NX = bx.len / (8 * (C > 0 ? C : 1));
    if (C < 1 || N < 0 || check_len(&bv, nnz * 8, "vals") || check_len(&bo, N * C * 8, "out")) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "csr_matvec: C must be >= 1");
        goto done;
    }
    {
        const int64_t *ip = (const int64_t *)bp.buf, *cols = (const int64_t *)bc.buf;
        const double *v = (const double *)bv.buf, *x = (const double *)bx.buf;
        double *out = (double *)bo.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) reduction(| : bad)
        for (Py_ssize_t i = 0; i < N; i++) bad |= csr_row(ip, cols, v, nnz, x, NX, C, i, out + i * C);
        Py_END_ALLOW_THREADS
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "csr_matvec: a row pointer or column is out of range");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bp);
    PyBuffer_Release(&bc);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&bx);
    PyBuffer_Release(&bo);
    return ret;
}

/* Rows [i0, i1) of one fused Chebyshev term (csr_chebyshev_step); 0, or 1 for an index out of range. Compiled
 * twice, for AVX2 and for the baseline instruction set, and picked when the module loads (GCC's ifunc): the
 * same operations in the same order in both (AVX2 without FMA contracts nothing), only wider registers. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
__attribute__((target_clones("avx2", "default")))
#endif
static int chebyshev_rows(const int64_t *ip, const int64_t *cols, const double *vals, Py_ssize_t nnz,
                          const double *den, const double *x, double *q, double *out, Py_ssize_t N, Py_ssize_t C,
                          double alpha, double ck, Py_ssize_t i0, Py_ssize_t i1, double *acc)
{
    int bad = 0;
    for (Py_ssize_t i = i0; i < i1; i++) {
        bad |= csr_row(ip, cols, vals, nnz, x, N, C, i, acc);
        const double d = den[i];
        const double *xi = x + i * C;
        double *qi = q + i * C, *oi = out + i * C;
        for (Py_ssize_t c = 0; c < C; c++) {
            double y = alpha * (acc[c] / d) - xi[c];
            double w = 2.0 * y - qi[c];
            qi[c] = w;
            oi[c] = oi[c] + ck * w;
        }
    }
    return bad;
}

#define CHEBYSHEV_ROW_CHUNK 128 /* rows a thread takes at a time */

static PyObject *csr_chebyshev_step(PyObject *self, PyObject *args)
{
    Py_buffer bp, bc, bv, bd, bx, bq, bo;
    Py_ssize_t C;
    double alpha, ck;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*w*w*ndd", &bp, &bc, &bv, &bd, &bx, &bq, &bo, &C, &alpha, &ck))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t N = bp.len / 8 - 1, nnz = bc.len / 8;
    if (C < 1 || N < 0 || check_len(&bv, nnz * 8, "vals") || check_len(&bd, N * 8, "denom") ||
        check_len(&bx, N * C * 8, "v") || check_len(&bq, N * C * 8, "vprev") || check_len(&bo, N * C * 8, "out")) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "csr_chebyshev_step: C must be >= 1");
        goto done;
    }
    {
        const int64_t *ip = (const int64_t *)bp.buf, *cols = (const int64_t *)bc.buf;
        const double *vals = (const double *)bv.buf, *den = (const double *)bd.buf, *x = (const double *)bx.buf;
        double *q = (double *)bq.buf, *out = (double *)bo.buf;
        int bad = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel reduction(| : bad)
        {
            double *acc = (double *)malloc((size_t)C * sizeof(double));
            if (acc == NULL) bad = 2;
            const Py_ssize_t chunks = (N + CHEBYSHEV_ROW_CHUNK - 1) / CHEBYSHEV_ROW_CHUNK;
#pragma omp for schedule(static)
            for (Py_ssize_t b = 0; b < chunks; b++) {
                if (acc == NULL) continue;
                const Py_ssize_t i0 = b * CHEBYSHEV_ROW_CHUNK;
                const Py_ssize_t i1 = i0 + CHEBYSHEV_ROW_CHUNK < N ? i0 + CHEBYSHEV_ROW_CHUNK : N;
                bad |= chebyshev_rows(ip, cols, vals, nnz, den, x, q, out, N, C, alpha, ck, i0, i1, acc);
            }
            free(acc);
        }
        Py_END_ALLOW_THREADS
        if (bad) {
            if (bad & 2) PyErr_NoMemory();
            else PyErr_SetString(PyExc_IndexError, "csr_chebyshev_step: a row pointer or column is out of range");
            goto done;
        }
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    PyBuffer_Release(&bp);
    PyBuffer_Release(&bc);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&bd);
    PyBuffer_Release(&bx);
    PyBuffer_Release(&bq);
    PyBuffer_Release(&bo);
    return ret;
}

static PyMethodDef methods[] = {
    {"gradient", gradient, METH_VARARGS, "gradient(cols, grad, u, out, K, C): out = D u (see the file header)."},
    {"divergence", divergence, METH_VARARGS,
     "divergence(cols, grad, weights, flux, out, K, C): out = D^T (weights * flux) (see the file header)."},
    {"flow_rhs", flow_rhs, METH_VARARGS,
     "flow_rhs(cols, grad, weights, mass, u, scratch, g, out, K, kind, param, at_nodes): scalar flow u_t (header)."},
    {"gershgorin_rows", gershgorin_rows, METH_VARARGS,
     "gershgorin_rows(cols, grad, weights, s, out, K): Gershgorin row sums (see the file header)."},
    {"csr_matvec", csr_matvec, METH_VARARGS,
     "csr_matvec(indptr, cols, vals, x, out, C): out = A x for a CSR matrix (see the file header)."},
    {"csr_chebyshev_step", csr_chebyshev_step, METH_VARARGS,
     "csr_chebyshev_step(indptr, cols, vals, denom, v, vprev, out, C, alpha, ck): one fused Chebyshev term."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_gradient", "Matrix-free D and D^T W (C, OpenMP).", -1, methods};

PyMODINIT_FUNC PyInit__gradient(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m == NULL || PyModule_AddIntConstant(m, "CONDUCTANCE_TV", MESHLEVEL_CONDUCTANCE_TV) < 0
        || PyModule_AddIntConstant(m, "CONDUCTANCE_PM_EXP", MESHLEVEL_CONDUCTANCE_PM_EXP) < 0
        || PyModule_AddIntConstant(m, "CONDUCTANCE_PM_RATIONAL", MESHLEVEL_CONDUCTANCE_PM_RATIONAL) < 0
        || PyModule_AddIntConstant(m, "CONDUCTANCE_BELTRAMI", MESHLEVEL_CONDUCTANCE_BELTRAMI) < 0) {
        Py_XDECREF(m);
        return NULL;
    }
    return m;
}
