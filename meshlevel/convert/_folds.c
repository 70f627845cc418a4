/* Fold voxels of a level set built from a mesh (convert.folds.count_folds), compiled.
 *
 * fold_pairs(forward, face, bary, V, F, normals, spacing, fold) -> (n_pairs, narrowest)
 *     forward  #B by 3 int32: the band position of each voxel's +x, +y, +z
 *              neighbour, -1 where it is not a band voxel
 *     face     #B int64 closest triangle, bary #B by 3 float64 its barycentric
 *              coordinates (the level set's closest-triangle table)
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
    Py_buffer bn, bf, bb, bv, bF, bN, bs, bo;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*y*w*", &bn, &bf, &bb, &bv, &bF, &bN, &bs, &bo)) return NULL;
    PyObject *ret = NULL;
    Py_ssize_t B = bf.len / 8, nV = bv.len / 24, nF = bF.len / 24;
    if (check_len(&bn, B * 3 * 4, "forward") || check_len(&bb, B * 3 * 8, "bary") ||
        check_len(&bN, nF * 3 * 8, "normals") || check_len(&bs, 3 * 8, "spacing") || check_len(&bo, B, "fold"))
        goto done;
    {
        const int32_t *fw = (const int32_t *)bn.buf;
        const int64_t *face = (const int64_t *)bf.buf, *F = (const int64_t *)bF.buf;
        const double *bary = (const double *)bb.buf, *V = (const double *)bv.buf, *N = (const double *)bN.buf;
        const double *sp = (const double *)bs.buf;
        uint8_t *fold = (uint8_t *)bo.buf;
        long pairs = 0;
        double narrowest = INFINITY;
        int bad = 0;
        for (Py_ssize_t t = 0; t < 3 * nF; t++)
            if (F[t] < 0 || F[t] >= nV) bad = 1;
        Py_BEGIN_ALLOW_THREADS
        memset(fold, 0, (size_t)B);
        for (Py_ssize_t i = 0; i < B && !bad; i++) {
            int64_t fi = face[i];
            if (fi < 0 || fi >= nF) { bad = 1; break; }
            for (int a = 0; a < 3; a++) {
                int64_t j = fw[3 * i + a];
                if (j < 0) continue;
                if (j >= B) { bad = 1; break; }
                int64_t fj = face[j];
                if (fj == fi) continue;
                if (fj < 0 || fj >= nF) { bad = 1; break; }
                const double *ni = N + 3 * fi, *nj = N + 3 * fj;
                if (ni[0] * nj[0] + ni[1] * nj[1] + ni[2] * nj[2] >= 0) continue;
                double ci[3], cj[3];
                closest_point(V, F, fi, bary + 3 * i, ci);
                closest_point(V, F, fj, bary + 3 * j, cj);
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
        if (bad) {
            PyErr_SetString(PyExc_IndexError, "fold_pairs: an index is out of range");
            goto done;
        }
        ret = Py_BuildValue("ld", pairs, narrowest);
    }
done:
    PyBuffer_Release(&bn);
    PyBuffer_Release(&bf);
    PyBuffer_Release(&bb);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&bF);
    PyBuffer_Release(&bN);
    PyBuffer_Release(&bs);
    PyBuffer_Release(&bo);
    return ret;
}

static PyMethodDef methods[] = {
    {"fold_pairs", fold_pairs, METH_VARARGS,
     "fold_pairs(forward, face, bary, V, F, normals, spacing, fold) -> (n_pairs, narrowest) (see the header)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_folds", "Fold voxels of a level set (C).", -1, methods};

PyMODINIT_FUNC PyInit__folds(void) { return PyModule_Create(&module); }
