/* Fold voxels of a level set built from a mesh (convert.folds.count_folds), compiled.
 *
 * fold_pairs(index, shape, face, bary, V, F, normals, spacing, fold) -> (n_pairs, narrowest)
 *     index    #B int64: the band's flat C-order voxel indices, strictly
 *              increasing; shape 3 int64 the grid. Each voxel's +x, +y, +z
 *              neighbour is found by one merge per axis (the neighbours'
 *              indices increase with the voxel's), not by a table
 *     face     #B int64 closest triangle, bary #B by 3 float64 its barycentric
 *              coordinates (the level set's closest-triangle table), or #B
 *              by 2: the weights (v, w) of its second and third corners, the
 *              first max(1 - v - w, 0) (LevelSet.closest_vw)
 *     V #V by 3 float64, F #F by 3 int64: the mesh; normals #F by 3 float64
 *              (unnormalized face normals: only signs of dot products matter)
 *     spacing  3 float64: the voxel step along each axis (world units)
 *     fold     #B uint8 (out, overwritten): 1 for a fold voxel
 *     A neighbour pair is a fold when the normals of the two closest
 *     triangles point against each other and the two closest points are
 *     more than a voxel step apart; n_pairs counts them, narrowest is the
 *     smallest such separation (inf when there is none). One thread: most
 *     pairs end at the first comparison (the same closest triangle).
 *
 * The same arithmetic as the numpy path of count_folds (which stays as the
 * fallback and the tests' reference).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "../_buffers.h"
#include <math.h>
#include <stdint.h>
#include <string.h>

static void closest_point(const double *V, const int64_t *F, int64_t f, const double *w, double out[3])
{
    const double *a = V + 3 * F[3 * f], *b = V + 3 * F[3 * f + 1], *c = V + 3 * F[3 * f + 2];
    for (int d = 0; d < 3; d++) out[d] = w[0] * a[d] + w[1] * b[d] + w[2] * c[d];
}

static PyObject *fold_pairs(PyObject *self, PyObject *args)
{
    Py_buffer bi, bsh, bf, bb, bv, bF, bN, bs, bo;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*y*w*", &bi, &bsh, &bf, &bb, &bv, &bF, &bN, &bs, &bo)) return NULL;
    PyObject *ret = NULL;
    Py_ssize_t B = bf.len / 8, nV = bv.len / 24, nF = bF.len / 24;
    if (check_len(&bi, B * 8, "index") || check_len(&bsh, 3 * 8, "shape") || (bb.len != B * 16 && check_len(&bb, B * 3 * 8, "bary")) ||
        check_len(&bN, nF * 3 * 8, "normals") || check_len(&bs, 3 * 8, "spacing") || check_len(&bo, B, "fold"))
        goto done;
    {
        const int64_t *idx = (const int64_t *)bi.buf, *shape = (const int64_t *)bsh.buf;
        const int64_t *face = (const int64_t *)bf.buf, *F = (const int64_t *)bF.buf;
        const double *bary = (const double *)bb.buf, *V = (const double *)bv.buf, *N = (const double *)bN.buf;
        const double *sp = (const double *)bs.buf;
        const int vw = bb.len == B * 16 && B > 0; /* (v, w) only: u = max(1 - v - w, 0), as LevelSet.closest_bary */
        uint8_t *fold = (uint8_t *)bo.buf;
        long pairs = 0;
        double narrowest = INFINITY;
        int bad = 0;
        for (Py_ssize_t t = 0; t < 3 * nF; t++)
            if (F[t] < 0 || F[t] >= nV) bad = 1;
        for (Py_ssize_t i = 0; i < B; i++)
            if (face[i] < 0 || face[i] >= nF || (i > 0 && idx[i] <= idx[i - 1])) bad = 1;
        if (bad) {
            PyErr_SetString(PyExc_ValueError, "fold_pairs: a face index is out of range or the band is not sorted");
            goto done;
        }
        const int64_t stride[3] = {shape[1] * shape[2], shape[2], 1};
        Py_BEGIN_ALLOW_THREADS
        memset(fold, 0, (size_t)B);
        for (int a = 0; a < 3; a++) {
            Py_ssize_t j = 0;
            for (Py_ssize_t i = 0; i < B; i++) {
                if ((idx[i] / stride[a]) % shape[a] == shape[a] - 1) continue;   /* no + neighbour in the grid */
                const int64_t target = idx[i] + stride[a];
                while (j < B && idx[j] < target) j++;
                if (j == B) break;
                if (idx[j] != target) continue;
                int64_t fi = face[i], fj = face[j];
                if (fj == fi) continue;
                const double *ni = N + 3 * fi, *nj = N + 3 * fj;
                if (ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2] >= 0) continue;
                double ci[3], cj[3], bi3[3], bj3[3];
                const double *pi = bary + 3 * i, *pj = bary + 3 * j;
                if (vw) {
                    bi3[1] = bary[2 * i], bi3[2] = bary[2 * i + 1], bj3[1] = bary[2 * j], bj3[2] = bary[2 * j + 1];
                    bi3[0] = 1.0 - bi3[1];
                    bi3[0] -= bi3[2];
                    bi3[0] = bi3[0] > 0.0 ? bi3[0] : 0.0;
                    bj3[0] = 1.0 - bj3[1];
                    bj3[0] -= bj3[2];
                    bj3[0] = bj3[0] > 0.0 ? bj3[0] : 0.0;
                    pi = bi3, pj = bj3;
                }
                closest_point(V, F, fi, pi, ci);
                closest_point(V, F, fj, pj, cj);
                double dx = ci[0] - cj[0], dy = ci[1] - cj[1], dz = ci[2] - cj[2];
                double sep = sqrt(dx * dx + dy * dy + dz * dz);
                if (sep > sp[a]) {
                    fold[i] = fold[j] = 1;
                    pairs++;
                    if (sep < narrowest) narrowest = sep;
                }
            }
        }
        Py_END_ALLOW_THREADS
        ret = Py_BuildValue("ld", pairs, narrowest);
    }
done:
    release_buffers(9, &bi, &bsh, &bf, &bb, &bv, &bF, &bN, &bs, &bo);
    return ret;
}

static PyMethodDef methods[] = {
    {"fold_pairs", fold_pairs, METH_VARARGS,
     "fold_pairs(index, shape, face, bary, V, F, normals, spacing, fold) -> (n_pairs, narrowest) (see the header)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_folds", "Fold voxels of a level set (C).", -1, methods};

PyMODINIT_FUNC PyInit__folds(void) { return PyModule_Create(&module); }
