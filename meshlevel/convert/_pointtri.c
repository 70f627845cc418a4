/* Exact point-triangle distances of a narrow band: the scatter of
 * meshlevel.convert.distance ("octree" engine), compiled.
 *
 * scatter(V, F, lin, org, inv, shape, r, deg_rel, planes, threads[, face_edges, n_edges, want_u])
 *     -> (result, n_band, n_pairs, n_within, n_slabs, n_skipped, at_faces, at_edges, at_vertices)
 *     V   #V*3 float64, F #F*3 int64 (validated by the caller),
 *     lin 9 float64 (row-major: lin[3c + a] = world step along axis a, coord c),
 *     org 3 float64, inv 12 float64 (rows of the world -> index affine),
 *     shape 3 int64, r the band half-width (world), deg_rel the degeneracy
 *     threshold, planes the slab thickness, threads the OpenMP team size.
 *     Every triangle visits the voxels of its index-space box dilated by r,
 *     column by column along the grid axis closest to its normal, each column
 *     cut to the slab |n . (x - a)| <= r and to the ball of radius R + r
 *     around the centroid (R its farthest corner);
 *     the exact squared distance of each (triangle, voxel) pair goes into a
 *     per-thread dense buffer of ``planes`` grid planes along axis 0.  Work is
 *     split into those slabs of planes (dynamic schedule): a thread owns all
 *     the voxels of its slab, so there are no races and no atomics, and a
 *     triangle spanning several slabs is visited once per slab.  A slab's
 *     triangles come in the Morton order of their boxes, bit-reversed within
 *     blocks of SCRAMBLE (see radix_order); a triangle's constants are set up
 *     where it is visited (no #F table of them).  A slab's band voxels
 *     (d2 <= r^2) are kept in flat C order, so the slabs concatenated are the
 *     sorted band.  Ties: the smallest face index wins.
 *     A pair whose lower bound (plane distance, then plane and in-plane
 *     distance to the triangle's disc: see pair's comment) exceeds the
 *     voxel's best is skipped, counted in n_skipped: it could neither win
 *     nor tie, so the result does not depend on it (nor on the order).
 *     ``result`` is a capsule holding the band until gather: each slab's
 *     voxels in a block of their own (Chunk). Without face_edges a block holds
 *     the voxels' indices and closest faces; with face_edges (#F*3 int64, the
 *     edge opposite each corner, n_edges of them) the slab's voxels are also
 *     signed, in the same pass, by the angle-weighted pseudonormals
 *     (pseudonormal_signs' rule), and a block holds what the level set keeps:
 *     index, psi = sign * distance, the int32 face and the weights (v, w), and
 *     u with want_u; at_faces .. at_vertices count the features then.
 *
 * gather(result, V, F, index, dist, face, bary, closest, threads)
 *     For a scatter without face_edges: fills the caller's buffers (n_band
 *     int64, float64, int64, n_band*3 float64, n_band*3 float64) with the band
 *     voxels, their distance, closest face, barycentric coordinates and
 *     closest point, recomputed at the voxel centre origin + i a0 + j a1 +
 *     k a2 (Grid.index_to_world's arithmetic).
 *
 * gather_signed(result, index, psi, face, vw, u, threads)
 *     For a scatter given face_edges: copies the blocks into the caller's
 *     buffers (n_band int64, float64, int32, n_band*2 float64, and n_band
 *     float64 or None), giving each block's memory back as soon as it is
 *     copied: the band is never held twice.
 *
 * near_distance(V, F, P, ub, R, deg_rel, d2, threads) -> n_far
 *     Exact squared distances d2 (#P float64, out) from points P (#P*3) to
 *     the mesh, for points known to lie within ub[i] <= R of it (upper
 *     bounds the caller has, e.g. through a nearby band voxel): the points
 *     are sorted into cells (edge >= R) by columns along z; each triangle
 *     visits the points of the columns its box dilated by R covers (box
 *     distance first), its constants computed once; each point keeps the
 *     minimum over the triangles within its bound. Exact: a triangle within
 *     ub[i] of the point is visited, and the smallest squared distance is
 *     one number whatever the order. Triangles split into slabs of
 *     NEAR_SLAB cell planes along x over threads; a point lies in one slab,
 *     whose thread alone updates it. Points farther than their bound from
 *     every triangle get +inf and are counted in n_far (the caller falls
 *     back to a tree for them).
 *
 * pseudonormal_signs(V, F, face_edges, n_edges, index, face, bary, closest, lin, org, shape, out,
 *                    threads) -> (at_faces, at_edges, at_vertices)
 *     Inside (-1) / outside (+1) of band voxels (flat indices index, #B) by
 *     the sign of (p - closest) . N, N the angle-weighted pseudonormal of the
 *     feature holding the closest point, chosen by the exact zeros of bary:
 *     the face's unit normal, the sum of the unit normals of the edge's
 *     faces (face_edges #F*3: the edge opposite each corner, as
 *     diagnostics.edges_unique numbers them), or the angle-weighted vertex
 *     normal. p is the voxel centre (Grid.points' arithmetic); out #B int8.
 *     The same rule as sign._pseudonormal_signs with tol = 0.
 *
 * band_bounds(P, psi, shape, inv, affine, limit, scale, ub, threads[, index]) -> (status, top)
 *     For points P (#P*3) and a level set psi, dense or (with index, the band's
 *     sorted flat indices) the band's values (shape, world -> index
 *     rows inv 12, index -> world rows affine 12): ub[i] = (|p - v| + |psi(v)|)
 *     (1 + 1e-9) + 1e-12 scale, v the nearest voxel centre, an upper bound of
 *     p's distance to the surface when |psi(v)| <= limit (an exact band
 *     value); top the largest. status -1 when a point's voxel is outside the
 *     grid, -2 when some |psi(v)| > limit (the bound is then unknown), else 0.
 *
 * band_trilinear(index, psi, shape, ijk, out, threads) -> n_missing
 *     Trilinear interpolation of the band values psi at index coordinates
 *     ijk (#P*3), transfer._trilinear's arithmetic; the corners found in the
 *     band by rows (no box-sized array); n_missing points with a corner
 *     outside the band get NaN.
 *
 * undecided_pairs(V, F, threads) -> (pairs, n_candidates)
 *     The face pairs libigl's exact self-intersection test must be asked
 *     about (_intersect.h).
 *
 * The arithmetic of closest_tri / closest_seg is, operation for operation,
 * that of distance._closest_core / _segment and of the constants of
 * distance._Triangles, so (compiled without floating-point contraction) both
 * paths give bit-identical numbers for the same face.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "../_buffers.h"
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    double a[3], ab[3], ac[3];
    double aa, bc, cc, ee, D;
    int deg;
} Tri;

/* Scatter-only data of a triangle. */
typedef struct {
    double g[3], c0, cen[3], rho2, rad;
    int64_t lo[3], hi[3];
    int axis, empty;
} Box;


/* The band voxels of one slab, in flat order: their indices and closest faces, and in the signed
 * layouts also psi, the weights (v, w) and (layout 2) u. One block per slab, mapped for it alone,
 * so that its memory goes back to the system as soon as gather has copied it: the band then never
 * exists twice over (the slabs' blocks shrink as the caller's arrays fill). */
typedef struct {
    int64_t n;
    void *block;
    size_t bytes;
    int64_t *idx;
    int32_t *face;
    double *psi, *vw, *u;
} Chunk;

/* Layouts of a scatter's chunks: what gather can give back without recomputing. */
#define LAYOUT_FACES 0      /* index and face: gather recomputes distances and closest points */
#define LAYOUT_SIGNED 1     /* index, face, psi (signed by pseudonormals), (v, w) */
#define LAYOUT_SIGNED_U 2   /* the same and u */

typedef struct {
    Py_ssize_t m;
    double deg_rel;         /* from the vertices and faces, the same operations, hence the same bits */
    double lin[9], org[3];
    int64_t shape[3];
    Py_ssize_t nslab, total;
    int layout;
    Chunk *chunk;
} Result;

#if defined(__unix__) || defined(__APPLE__)
#include <sys/mman.h>
static void *block_alloc(size_t bytes)
{
    void *p = mmap(NULL, bytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    return p == MAP_FAILED ? NULL : p;
}
static void block_free(void *p, size_t bytes)
{
    if (p) munmap(p, bytes);
}
#else
static void *block_alloc(size_t bytes) { return malloc(bytes); }
static void block_free(void *p, size_t bytes)
{
    (void)bytes;
    free(p);
}
#endif

static size_t chunk_item_bytes(int layout)
{
    return 8 + 4 + (layout >= LAYOUT_SIGNED ? 24 : 0) + (layout == LAYOUT_SIGNED_U ? 8 : 0);
}

/* Room for n voxels in layout ``layout``; 0, or -1 when out of memory. */
static int chunk_alloc(Chunk *c, int64_t n, int layout)
{
    memset(c, 0, sizeof(Chunk));
    c->n = n;
    if (n == 0) return 0;
    c->bytes = (size_t)n * chunk_item_bytes(layout);
    char *p = block_alloc(c->bytes);
    if (!p) return -1;
    c->block = p;
    c->idx = (int64_t *)p;
    p += 8 * (size_t)n;
    if (layout >= LAYOUT_SIGNED) {
        c->psi = (double *)p;
        p += 8 * (size_t)n;
        c->vw = (double *)p;
        p += 16 * (size_t)n;
        if (layout == LAYOUT_SIGNED_U) {
            c->u = (double *)p;
            p += 8 * (size_t)n;
        }
    }
    c->face = (int32_t *)p;
    return 0;
}

static void chunk_free(Chunk *c)
{
    block_free(c->block, c->bytes);
    c->block = NULL;
    c->bytes = 0;
}

static void result_free(Result *res)
{
    if (!res) return;
    if (res->chunk)
        for (Py_ssize_t s = 0; s < res->nslab; s++) chunk_free(&res->chunk[s]);
    free(res->chunk);
    free(res);
}

static void capsule_free(PyObject *cap)
{
    result_free((Result *)PyCapsule_GetPointer(cap, "meshlevel._pointtri.Result"));
}

/* Segment a + t e: returns the squared distance of ap (= p - a), t in *t. */
static inline double closest_seg(double px, double py, double pz, double ex, double ey, double ez,
                                 double ee, double *t)
{
    double s = 0.0;
    if (ee > 0) {
        s = (px * ex + py * ey + pz * ez) / ee;
        s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
    }
    double dx = px - s * ex, dy = py - s * ey, dz = pz - s * ez;
    *t = s;
    return dx * dx + dy * dy + dz * dz;
}

/* Ericson's region method; returns d2 and the weights (u, v, w) of a, b, c. */
static inline double closest_tri(const Tri *T, double apx, double apy, double apz,
                                 double *pu, double *pv, double *pw)
{
    const double abx = T->ab[0], aby = T->ab[1], abz = T->ab[2];
    const double acx = T->ac[0], acy = T->ac[1], acz = T->ac[2];
    double v, w;
    int on_bc = 0;
    if (T->deg) {
        /* union of the three edges; the first of equal distances wins */
        double t1, t2, t3;
        double q1 = closest_seg(apx, apy, apz, abx, aby, abz, T->aa, &t1);
        double q2 = closest_seg(apx, apy, apz, acx, acy, acz, T->cc, &t2);
        double q3 = closest_seg(apx - abx, apy - aby, apz - abz, acx - abx, acy - aby, acz - abz, T->ee, &t3);
        double best = q1 < q2 ? q1 : q2;
        best = best < q3 ? best : q3;
        if (q1 == best) { v = t1; w = 0.0; }
        else if (q2 == best) { v = 0.0; w = t2; }
        else { v = 1.0 - t3; w = t3; on_bc = 1; }
        if (pu) {
            *pu = on_bc ? 0.0 : 1.0 - v - w;
            *pv = v;
            *pw = w;
        }
        return best;
    }
    const double aa = T->aa, bc = T->bc, cc = T->cc;
    double d1 = abx * apx + aby * apy + abz * apz;
    double d2 = acx * apx + acy * apy + acz * apz;
    double d3 = d1 - aa, d4 = d2 - bc, d5 = d1 - bc, d6 = d2 - cc;
    double vb = cc * d1 - bc * d2;
    double vc = aa * d2 - bc * d1;
    double va = T->D - vb - vc;
    if (d1 <= 0 && d2 <= 0) { v = 0.0; w = 0.0; }                         /* vertex A */
    else if (d3 >= 0 && d4 <= d3) { v = 1.0; w = 0.0; }                   /* vertex B */
    else if (vc <= 0 && d1 >= 0 && d3 <= 0) { v = d1 / aa; w = 0.0; }     /* edge AB */
    else if (d6 >= 0 && d5 <= d6) { v = 0.0; w = 1.0; }                   /* vertex C */
    else if (vb <= 0 && d2 >= 0 && d6 <= 0) { v = 0.0; w = d2 / cc; }     /* edge AC */
    else if (va <= 0 && d4 >= d3 && d5 >= d6) {                           /* edge BC */
        double t = (d4 - d3) / T->ee;
        v = 1.0 - t;
        w = t;
        on_bc = (v + w > 0) && v != 0 && w != 0 && v != 1 && w != 1;
    } else { v = vb / T->D; w = vc / T->D; }                              /* interior */
    double dx = apx - v * abx - w * acx;
    double dy = apy - v * aby - w * acy;
    double dz = apz - v * abz - w * acz;
    if (pu) {
        *pu = on_bc ? 0.0 : 1.0 - v - w;
        *pv = v;
        *pw = w;
    }
    return dx * dx + dy * dy + dz * dz;
}

static inline double dmin(double a, double b) { return a < b ? a : b; }
static inline double dmax(double a, double b) { return a > b ? a : b; }

/* The world position of voxel ``flat``: Grid.points' arithmetic, in its order. */
static inline void voxel_centre(int64_t flat, int64_t ny, int64_t nz, const double *lin, const double *org,
                                double out[3])
{
    const double fi = (double)(flat / (ny * nz)), fj = (double)((flat / nz) % ny), fk = (double)(flat % nz);
    for (int c = 0; c < 3; c++) out[c] = org[c] + fi * lin[3 * c] + fj * lin[3 * c + 1] + fk * lin[3 * c + 2];
}

static inline void unit3(const double *x, double out[3])
{
    double n = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
    for (int c = 0; c < 3; c++) out[c] = n > 0 ? x[c] / n : 0.0;
}


/* floor and ceil of a column bound: baseline x86-64 has no rounding
 * instruction, the libm calls cost more than the arithmetic around them and
 * keep the loop scalar.  Exact for |x| <= 1e9 (int32); wider bounds are
 * clamped, which is harmless: they are intersected with the box. */
static inline double ffloor(double x)
{
    x = dmax(-1e9, dmin(1e9, x));
    double t = (double)(int32_t)x;
    return t > x ? t - 1.0 : t;
}
static inline double fceil(double x)
{
    x = dmax(-1e9, dmin(1e9, x));
    double t = (double)(int32_t)x;
    return t < x ? t + 1.0 : t;
}

/* Slack (index units) of the conservative cuts: a voxel whose exact distance
 * is r must survive the rounding of the box, plane and ball bounds. */
#define CUT_EPS 1e-7

/* Per-triangle constants (same operations as distance._Triangles) and box. */
/* The constants of triangle t (distance._Triangles' operations); its normal (unnormalized) in n. */
static void tri_constants(const double *V, const int64_t *F, Py_ssize_t t, double deg_rel, Tri *T, double n[3])
{
    const double *pa = V + 3 * F[3 * t], *pb = V + 3 * F[3 * t + 1], *pc = V + 3 * F[3 * t + 2];
    double bcv[3];
    for (int c = 0; c < 3; c++) {
        T->a[c] = pa[c];
        T->ab[c] = pb[c] - pa[c];
        T->ac[c] = pc[c] - pa[c];
        bcv[c] = pc[c] - pb[c];
    }
    const double *ab = T->ab, *ac = T->ac;
    T->aa = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    T->bc = ab[0] * ac[0] + ab[1] * ac[1] + ab[2] * ac[2];
    T->cc = ac[0] * ac[0] + ac[1] * ac[1] + ac[2] * ac[2];
    T->ee = bcv[0] * bcv[0] + bcv[1] * bcv[1] + bcv[2] * bcv[2];
    n[0] = ab[1] * ac[2] - ab[2] * ac[1];
    n[1] = ab[2] * ac[0] - ab[0] * ac[2];
    n[2] = ab[0] * ac[1] - ab[1] * ac[0];
    T->D = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    double L2 = dmax(dmax(T->aa, T->cc), T->ee);
    T->deg = sqrt(T->D) <= deg_rel * L2;
}

/* The index-space box of triangle t's corners dilated by the r-ball's half-widths dil, clipped to the
 * grid, in lo and hi; returns 1 when it is empty (then lo = 0, hi = -1 on the empty axis). */
static int tri_index_box(const double *V, const int64_t *F, Py_ssize_t t, const double *inv, const int64_t *shape,
                         const double *dil, int64_t lo[3], int64_t hi[3])
{
    const double *pa = V + 3 * F[3 * t], *pb = V + 3 * F[3 * t + 1], *pc = V + 3 * F[3 * t + 2];
    int empty = 0;
    for (int i = 0; i < 3; i++) {
        double x0 = inv[4 * i] * pa[0] + inv[4 * i + 1] * pa[1] + inv[4 * i + 2] * pa[2] + inv[4 * i + 3];
        double x1 = inv[4 * i] * pb[0] + inv[4 * i + 1] * pb[1] + inv[4 * i + 2] * pb[2] + inv[4 * i + 3];
        double x2 = inv[4 * i] * pc[0] + inv[4 * i + 1] * pc[1] + inv[4 * i + 2] * pc[2] + inv[4 * i + 3];
        double l = ceil(dmin(dmin(x0, x1), x2) - dil[i] - CUT_EPS);
        double h = floor(dmax(dmax(x0, x1), x2) + dil[i] + CUT_EPS);
        l = dmax(l, 0.0);
        h = dmin(h, (double)(shape[i] - 1));
        if (!(h >= l)) { empty = 1; l = 0; h = -1; }
        lo[i] = (int64_t)l;
        hi[i] = (int64_t)h;
    }
    return empty;
}

static void setup_triangle(const double *V, const int64_t *F, Py_ssize_t t, const double *lin,
                           const double *org, const double *inv, const int64_t *shape, double r,
                           double deg_rel, const double *dil, Tri *T, Box *B)
{
    const double *pa = V + 3 * F[3 * t], *pb = V + 3 * F[3 * t + 1], *pc = V + 3 * F[3 * t + 2];
    double n[3];
    tri_constants(V, F, t, deg_rel, T, n);
    double sD = sqrt(T->D);

    B->empty = tri_index_box(V, F, t, inv, shape, dil, B->lo, B->hi);
    /* ball around the centroid containing every point within r of the triangle */
    double rho = 0.0;
    for (int c = 0; c < 3; c++) B->cen[c] = (pa[c] + pb[c] + pc[c]) / 3.0;
    const double *corner[3] = {pa, pb, pc};
    for (int k = 0; k < 3; k++) {
        double s = 0.0;
        for (int c = 0; c < 3; c++) s += (corner[k][c] - B->cen[c]) * (corner[k][c] - B->cen[c]);
        rho = dmax(rho, sqrt(s));
    }
    B->rad = rho;
    rho = (rho + r) * (1.0 + 1e-9) + 1e-12 * (fabs(B->cen[0]) + fabs(B->cen[1]) + fabs(B->cen[2]));
    B->rho2 = rho * rho;
    /* plane: n . (x - a) = g . ijk + c0; columns along the axis of largest |g| */
    if (T->deg) {
        B->g[0] = B->g[1] = B->g[2] = 0.0;
        B->c0 = 0.0;
        B->axis = 2;
    } else {
        double nu[3] = {n[0] / sD, n[1] / sD, n[2] / sD};
        int ax = 0;
        for (int a = 0; a < 3; a++) {
            B->g[a] = nu[0] * lin[a] + nu[1] * lin[3 + a] + nu[2] * lin[6 + a];
            if (fabs(B->g[a]) > fabs(B->g[ax])) ax = a;
        }
        B->c0 = nu[0] * (org[0] - pa[0]) + nu[1] * (org[1] - pa[1]) + nu[2] * (org[2] - pa[2]);
        B->axis = B->g[ax] != 0.0 ? ax : 2;
    }
}

/* Angle-weighted pseudonormals (sign.pseudonormals): the unit face normals (#F*3), their sums over each
 * edge's faces en (#E*3), and over each vertex's corners weighted by the corner angle vn (#V*3). The
 * normals and angles (three acos per face) face by face on every thread, then the sums in one pass in
 * face order (np.bincount's). The face normals go to *fn_out, or are freed when it is NULL (the fused
 * scatter recomputes a face's normal from its constants: the same operations, the same bits). Call
 * without the GIL; 0, or -1 when out of memory. */
static int build_normals(const double *V, const int64_t *F, const int64_t *FE, Py_ssize_t nV, Py_ssize_t m,
                         Py_ssize_t n_edges, int threads, double **fn_out, double **en_out, double **vn_out)
{
    double *fn = malloc((size_t)(m ? m : 1) * 24), *ang = malloc((size_t)(m ? m : 1) * 24);
    double *en = calloc((size_t)(n_edges ? n_edges : 1), 24), *vn = calloc((size_t)(nV ? nV : 1), 24);
    if (!fn || !ang || !en || !vn) {
        free(fn);
        free(ang);
        free(en);
        free(vn);
        return -1;
    }
#pragma omp parallel for schedule(static) num_threads(threads)
    for (Py_ssize_t t = 0; t < m; t++) {
        const double *x[3] = {V + 3 * F[3 * t], V + 3 * F[3 * t + 1], V + 3 * F[3 * t + 2]};
        double e1[3], e2[3], nrm[3];
        for (int c = 0; c < 3; c++) {
            e1[c] = x[1][c] - x[0][c];
            e2[c] = x[2][c] - x[0][c];
        }
        nrm[0] = e1[1] * e2[2] - e1[2] * e2[1];
        nrm[1] = e1[2] * e2[0] - e1[0] * e2[2];
        nrm[2] = e1[0] * e2[1] - e1[1] * e2[0];
        unit3(nrm, fn + 3 * t);
        for (int k = 0; k < 3; k++) {
            double a[3], b[3], ua[3], ub[3];
            for (int c = 0; c < 3; c++) {
                a[c] = x[(k + 1) % 3][c] - x[k][c];
                b[c] = x[(k + 2) % 3][c] - x[k][c];
            }
            unit3(a, ua);
            unit3(b, ub);
            double d = ua[0] * ub[0] + ua[1] * ub[1] + ua[2] * ub[2];
            ang[3 * t + k] = acos(d < -1.0 ? -1.0 : (d > 1.0 ? 1.0 : d));
        }
    }
    for (Py_ssize_t t = 0; t < m; t++) {
        const double *u = fn + 3 * t;
        for (int k = 0; k < 3; k++) {
            double *pv = vn + 3 * F[3 * t + k], *pe = en + 3 * FE[3 * t + k];
            for (int c = 0; c < 3; c++) {
                pv[c] += ang[3 * t + k] * u[c];
                pe[c] += u[c];
            }
        }
    }
    free(ang);
    if (fn_out) *fn_out = fn;
    else free(fn);
    *en_out = en;
    *vn_out = vn;
    return 0;
}

/* The sign (-1 inside, +1 outside) of (p - c) . N, N the pseudonormal of the feature of face t that holds
 * the closest point c, chosen by the exact zeros of its barycentric coordinates w: the face (unit normal
 * fnt), the edge opposite the vanishing corner (en through FE), or the corner that carries the point
 * (vn). *kind is 0, 1 or 2 (face, edge, vertex). */
static inline int pseudonormal_sign(const double w[3], const double *fnt, const double *en, const double *vn,
                                    const int64_t *F, const int64_t *FE, int64_t t, const double p[3],
                                    const double c[3], int *kind)
{
    const int nonzero = (w[0] != 0.0) + (w[1] != 0.0) + (w[2] != 0.0);
    const double *nrm;
    if (nonzero == 3) {
        nrm = fnt;
        *kind = 0;
    } else if (nonzero == 2) {       /* on the edge opposite the vanishing corner */
        int k = w[0] == 0.0 ? 0 : (w[1] == 0.0 ? 1 : 2);
        nrm = en + 3 * FE[3 * t + k];
        *kind = 1;
    } else {                         /* at the corner that carries the point */
        int k = w[0] != 0.0 ? 0 : (w[1] != 0.0 ? 1 : (w[2] != 0.0 ? 2 : 0));
        nrm = vn + 3 * F[3 * t + k];
        *kind = 2;
    }
    const double dot = (p[0] - c[0]) * nrm[0] + (p[1] - c[1]) * nrm[1] + (p[2] - c[2]) * nrm[2];
    return dot < 0 ? -1 : 1;
}

#ifndef SCRAMBLE
#define SCRAMBLE 1024
#endif

/* 10 bits of x spread to every third bit (a Morton code's axis). */
static inline uint32_t spread10(uint32_t x)
{
    x &= 0x3ff;
    x = (x | (x << 16)) & 0x30000ff;
    x = (x | (x << 8)) & 0x300f00f;
    x = (x | (x << 4)) & 0x30c30c3;
    x = (x | (x << 2)) & 0x9249249;
    return x;
}

#include "_intersect.h"

/* order[0 .. m-1]: 0 .. m-1 sorted by the 30-bit keys (stable: three counting passes of 10 bits). */
static int radix_order(const uint32_t *key, Py_ssize_t m, int32_t *order)
{
    int32_t *tmp = malloc((size_t)(m ? m : 1) * sizeof(int32_t));
    int64_t *cnt = malloc(1025 * sizeof(int64_t));
    if (!tmp || !cnt) {
        free(tmp);
        free(cnt);
        return -1;
    }
    for (Py_ssize_t i = 0; i < m; i++) order[i] = (int32_t)i;
    int32_t *src = order, *dst = tmp;
    for (int pass = 0; pass < 3; pass++) {
        const int sh = 10 * pass;
        memset(cnt, 0, 1025 * sizeof(int64_t));
        for (Py_ssize_t i = 0; i < m; i++) cnt[((key[src[i]] >> sh) & 1023) + 1]++;
        for (int b = 0; b < 1024; b++) cnt[b + 1] += cnt[b];
        for (Py_ssize_t i = 0; i < m; i++) dst[cnt[(key[src[i]] >> sh) & 1023]++] = src[i];
        int32_t *sw = src;
        src = dst;
        dst = sw;
    }
    /* within each block of SCRAMBLE consecutive triangles, bit-reversed order: the block stays in the
     * cache, and a voxel's candidates come in no spatial sweep (a sweep towards a voxel brings ever
     * closer triangles, each a new best that the skip test cannot skip) */
    int bits = 0;
    while ((1 << bits) < SCRAMBLE) bits++;
    for (Py_ssize_t b0 = 0; b0 < m; b0 += SCRAMBLE) {
        const Py_ssize_t len = m - b0 < SCRAMBLE ? m - b0 : SCRAMBLE;
        Py_ssize_t o = 0;
        for (uint32_t i = 0; i < (1u << bits); i++) {
            uint32_t rev = 0;
            for (int k = 0; k < bits; k++) rev |= ((i >> k) & 1u) << (bits - 1 - k);
            if (rev < (uint32_t)len) dst[o++] = src[b0 + rev];
        }
        memcpy(src + b0, dst, (size_t)len * sizeof(int32_t));
    }
    if (src != order) memcpy(order, src, (size_t)m * sizeof(int32_t));
    free(tmp);
    free(cnt);
    return 0;
}

static PyObject *scatter(PyObject *self, PyObject *args)
{
    Py_buffer bv, bf, bl, bo, bi, bs, be;
    memset(&be, 0, sizeof(be));
    PyObject *fe_obj = Py_None;
    Py_ssize_t n_edges = 0;
    int want_u = 0;
    double r, deg_rel;
    Py_ssize_t planes, nthreads;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*y*ddnn|Oni", &bv, &bf, &bl, &bo, &bi, &bs, &r, &deg_rel, &planes,
                          &nthreads, &fe_obj, &n_edges, &want_u))
        return NULL;
    PyObject *ret = NULL;
    Result *res = NULL;
    int64_t *slab_start = NULL, *fill = NULL;
    int32_t *slab_tris = NULL, *lo0 = NULL, *hi0 = NULL, *order = NULL;
    uint32_t *key = NULL;
    double *en = NULL, *vn = NULL;
    const int signed_layout = fe_obj != Py_None;
    Py_ssize_t m = bf.len / (3 * (Py_ssize_t)sizeof(int64_t)), nV = bv.len / 24;
    if (signed_layout && PyObject_GetBuffer(fe_obj, &be, PyBUF_SIMPLE) < 0) goto done;
    if (check_len(&bl, 9 * 8, "lin") || check_len(&bo, 3 * 8, "org") || check_len(&bi, 12 * 8, "inv") ||
        check_len(&bs, 3 * 8, "shape") || (signed_layout && check_len(&be, m * 24, "face_edges")))
        goto done;
    if (planes < 1 || nthreads < 1 || !(r > 0)) {
        PyErr_SetString(PyExc_ValueError, "scatter: planes, threads and r must be positive");
        goto done;
    }
    if (m >= INT32_MAX) {
        PyErr_SetString(PyExc_ValueError, "scatter: too many faces for int32 face indices");
        goto done;
    }
    if (signed_layout) {   /* the pseudonormals index edges and vertices through these */
        const int64_t *F = bf.buf, *FE = be.buf;
        for (Py_ssize_t t = 0; t < 3 * m; t++)
            if (F[t] < 0 || F[t] >= nV || FE[t] < 0 || FE[t] >= n_edges) {
                PyErr_SetString(PyExc_IndexError, "scatter: a face or edge index is out of range");
                goto done;
            }
    }
    res = calloc(1, sizeof(Result));
    if (!res) { PyErr_NoMemory(); goto done; }
    res->m = m;
    res->deg_rel = deg_rel;
    res->layout = signed_layout ? (want_u ? LAYOUT_SIGNED_U : LAYOUT_SIGNED) : LAYOUT_FACES;
    memcpy(res->lin, bl.buf, 9 * 8);
    memcpy(res->org, bo.buf, 3 * 8);
    memcpy(res->shape, bs.buf, 3 * 8);

    const double *V = bv.buf, *lin = res->lin, *org = res->org, *inv = bi.buf;
    const int64_t *F = bf.buf, *FE = signed_layout ? be.buf : NULL, *shape = res->shape;
    const int nt = (int)nthreads, layout = res->layout;
    double dil[3];
    for (int i = 0; i < 3; i++)
        dil[i] = r * sqrt(inv[4 * i] * inv[4 * i] + inv[4 * i + 1] * inv[4 * i + 1] + inv[4 * i + 2] * inv[4 * i + 2]);
    int64_t n_pairs = 0, n_within = 0, n_skipped = 0;
    long n_face = 0, n_edge = 0, n_vert = 0;
    int failed = 0;

    Py_BEGIN_ALLOW_THREADS
    if (signed_layout && build_normals(V, F, FE, nV, m, n_edges, nt, NULL, &en, &vn)) failed = 1;
    /* each triangle's box (recomputed where it is used: no #F table of triangle constants), the union
     * of the boxes, and an order of the triangles along a Morton curve of their boxes' centres: the
     * triangles of a slab in that order touch the buffer where the previous ones did (in the cache),
     * where the mesh's own order jumps across the slab */
    int64_t blo[3] = {INT64_MAX, INT64_MAX, INT64_MAX}, bhi[3] = {-1, -1, -1};
    lo0 = malloc((size_t)(m ? m : 1) * sizeof(int32_t));
    hi0 = malloc((size_t)(m ? m : 1) * sizeof(int32_t));
    key = malloc((size_t)(m ? m : 1) * sizeof(uint32_t));
    order = malloc((size_t)(m ? m : 1) * sizeof(int32_t));
    if (!lo0 || !hi0 || !key || !order) failed = 1;
    int shift = 0;
    {
        int64_t maxdim = shape[0] > shape[1] ? (shape[0] > shape[2] ? shape[0] : shape[2])
                                             : (shape[1] > shape[2] ? shape[1] : shape[2]);
        while (((maxdim - 1) >> shift) >= 1024) shift++;
    }
    if (!failed) {
#pragma omp parallel num_threads(nt)
        {
            int64_t llo[3] = {INT64_MAX, INT64_MAX, INT64_MAX}, lhi[3] = {-1, -1, -1};
#pragma omp for schedule(static)
            for (Py_ssize_t t = 0; t < m; t++) {
                int64_t lo[3], hi[3];
                if (tri_index_box(V, F, t, inv, shape, dil, lo, hi)) {
                    lo0[t] = -1;
                    hi0[t] = -1;
                    key[t] = 0;
                    continue;
                }
                lo0[t] = (int32_t)lo[0];
                hi0[t] = (int32_t)hi[0];
                uint32_t c[3];
                for (int i = 0; i < 3; i++) {
                    if (lo[i] < llo[i]) llo[i] = lo[i];
                    if (hi[i] > lhi[i]) lhi[i] = hi[i];
                    c[i] = (uint32_t)(((lo[i] + hi[i]) / 2) >> shift);
                }
                key[t] = spread10(c[0]) | spread10(c[1]) << 1 | spread10(c[2]) << 2;
            }
#pragma omp critical
            for (int i = 0; i < 3; i++) {
                if (llo[i] < blo[i]) blo[i] = llo[i];
                if (lhi[i] > bhi[i]) bhi[i] = lhi[i];
            }
        }
        if (radix_order(key, m, order)) failed = 1;
    }
    free(key);
    key = NULL;
    Py_ssize_t nslab = !failed && bhi[0] >= blo[0] ? (bhi[0] - blo[0]) / planes + 1 : 0;
    res->nslab = nslab;
    res->chunk = calloc(nslab + 1, sizeof(Chunk));
    slab_start = calloc(nslab + 2, sizeof(int64_t));
    fill = calloc(nslab + 1, sizeof(int64_t));
    if (!res->chunk || !slab_start || !fill) failed = 1;
    if (!failed && nslab > 0) {
        /* the triangles of each slab (CSR), in the Morton order */
        for (Py_ssize_t t = 0; t < m; t++) {
            if (lo0[t] < 0) continue;
            for (int64_t s = (lo0[t] - blo[0]) / planes; s <= (hi0[t] - blo[0]) / planes; s++) slab_start[s + 1]++;
        }
        for (Py_ssize_t s = 0; s < nslab; s++) slab_start[s + 1] += slab_start[s];
        slab_tris = malloc((slab_start[nslab] ? slab_start[nslab] : 1) * sizeof(int32_t));
        if (!slab_tris) failed = 1;
    }
    if (!failed && nslab > 0) {
        for (Py_ssize_t e = 0; e < m; e++) {
            const int32_t t = order[e];
            if (lo0[t] < 0) continue;
            for (int64_t s = (lo0[t] - blo[0]) / planes; s <= (hi0[t] - blo[0]) / planes; s++)
                slab_tris[slab_start[s] + fill[s]++] = t;
        }
    }
    free(lo0);
    free(hi0);
    free(order);
    lo0 = hi0 = order = NULL;
    if (!failed && nslab > 0) {
        const int64_t ny = shape[1], nz = shape[2];
        const int64_t nyb = bhi[1] - blo[1] + 1, nzb = bhi[2] - blo[2] + 1;
        const int64_t plane = nyb * nzb;
        const int64_t maxdim = shape[0] > shape[1] ? (shape[0] > shape[2] ? shape[0] : shape[2])
                                                   : (shape[1] > shape[2] ? shape[1] : shape[2]);
        const double r2 = r * r;
        double ss[3];
        for (int a = 0; a < 3; a++) ss[a] = lin[a] * lin[a] + lin[3 + a] * lin[3 + a] + lin[6 + a] * lin[6 + a];
#pragma omp parallel num_threads(nt) reduction(+ : n_pairs, n_within, n_skipped, n_face, n_edge, n_vert) \
    reduction(| : failed)
        {
            double *bd = malloc(planes * plane * sizeof(double));
            int32_t *bfc = malloc(planes * plane * sizeof(int32_t));
            double *kA = malloc(2 * maxdim * sizeof(double)), *kB = kA ? kA + maxdim : NULL;
            if (!bd || !bfc || !kA) failed = 1;
            else
                for (int64_t q = 0; q < planes * plane; q++) {
                    bd[q] = INFINITY;
                    bfc[q] = 0;
                }
#pragma omp for schedule(dynamic, 1)
            for (Py_ssize_t s = 0; s < nslab; s++) {
                if (failed) continue;
                const int64_t s0 = blo[0] + s * planes;
                const int64_t s1 = s0 + planes - 1 < bhi[0] ? s0 + planes - 1 : bhi[0];
                int64_t jlo = INT64_MAX, jhi = -1, klo = INT64_MAX, khi = -1;
                for (int64_t e = slab_start[s]; e < slab_start[s + 1]; e++) {
                    const int64_t t = slab_tris[e];
                    /* the triangle's constants and box, set up here (on the stack: the compiler keeps
                     * them in registers across the stores to the buffer) */
                    Tri Tl;
                    Box Bl;
                    setup_triangle(V, F, t, lin, org, inv, shape, r, deg_rel, dil, &Tl, &Bl);
                    const Tri *T = &Tl;
                    const Box *B = &Bl;
                    const int ax = B->axis, pa = ax == 0 ? 1 : 0, qa = ax == 2 ? 1 : 2;
                    int64_t lo[3] = {B->lo[0], B->lo[1], B->lo[2]}, hi[3] = {B->hi[0], B->hi[1], B->hi[2]};
                    if (lo[0] < s0) lo[0] = s0;
                    if (hi[0] > s1) hi[0] = s1;
                    if (lo[1] < jlo) jlo = lo[1];
                    if (hi[1] > jhi) jhi = hi[1];
                    if (lo[2] < klo) klo = lo[2];
                    if (hi[2] > khi) khi = hi[2];
                    const int use_slab = !T->deg;
                    const double gk = B->g[ax], half = use_slab ? r / fabs(gk) : 1e300;
                    const double igk = use_slab ? 1.0 / gk : 0.0, iss = 1.0 / ss[ax];
                    const double gp = B->g[pa], gq = B->g[qa], c0 = B->c0, rho2 = B->rho2;
                    /* slack of the skip test: the rounding of pd (~1e-16 of the coordinates) and of d2 */
                    const double rad = B->rad,
                                 slack = 1e-9 * rho2 + 1e-12 * sqrt(rho2) *
                                         (fabs(org[0]) + fabs(org[1]) + fabs(org[2]) + fabs(B->cen[0]) +
                                          fabs(B->cen[1]) + fabs(B->cen[2]));
                    double wp[3], wq[3], w0[3], a0[3];
                    for (int c = 0; c < 3; c++) {
                        wp[c] = lin[3 * c + pa];
                        wq[c] = lin[3 * c + qa];
                        w0[c] = org[c] - B->cen[c];
                        a0[c] = T->a[c];
                    }
                    const double st[3] = {lin[ax], lin[3 + ax], lin[6 + ax]};
                    const int64_t strides[3] = {plane, nzb, 1};
                    const int64_t nq = hi[qa] - lo[qa] + 1;
                    const double kfirst = (double)lo[ax], klast = (double)hi[ax];
                    for (int64_t cp = lo[pa]; cp <= hi[pa]; cp++) {
                        const double fp = (double)cp;
                        /* Pass 1, without branches: the k range of every
                         * column of the row, cut to the plane's slab and to the
                         * ball |w + k s|^2 <= rho^2 (w the column's k = 0
                         * point).  Testing each column as it comes stalls on
                         * mispredicted branches that wait for a square root. */
                        const double pb = gp * fp + c0;
                        double w1[3];
                        for (int c = 0; c < 3; c++) w1[c] = w0[c] + fp * wp[c];
                        for (int64_t e2 = 0; e2 < nq; e2++) {
                            const double fq = (double)(lo[qa] + e2);
                            const double base = -(pb + gq * fq) * igk;
                            double k0 = dmax(kfirst, fceil(base - half - CUT_EPS));
                            double k1 = dmin(klast, ffloor(base + half + CUT_EPS));
                            const double wx = w1[0] + fq * wq[0], wy = w1[1] + fq * wq[1], wz = w1[2] + fq * wq[2];
                            const double sw = st[0] * wx + st[1] * wy + st[2] * wz;
                            const double disc = sw * sw - ss[ax] * (wx * wx + wy * wy + wz * wz - rho2);
                            const double sq = sqrt(dmax(disc, 0.0));
                            k0 = dmax(k0, fceil((-sw - sq) * iss - CUT_EPS));
                            k1 = dmin(k1, ffloor((-sw + sq) * iss + CUT_EPS));
                            kA[e2] = disc >= 0 ? k0 : 1.0;
                            kB[e2] = disc >= 0 ? k1 : 0.0;
                        }
                        for (int64_t e2 = 0; e2 < nq; e2++) {
                            if (kA[e2] > kB[e2]) continue;
                            const int64_t cq = lo[qa] + e2;
                            const double fq = (double)cq;
                            const int64_t ka = (int64_t)kA[e2], kb = (int64_t)kB[e2];
                            /* voxel minus corner a, as distance._group_pairs forms it */
                            double cb[3];
                            for (int c = 0; c < 3; c++)
                                cb[c] = org[c] + fp * wp[c] + fq * wq[c] - a0[c];
                            int64_t ijk[3];
                            ijk[pa] = cp;
                            ijk[qa] = cq;
                            ijk[ax] = ka;
                            int64_t q = (ijk[0] - s0) * plane + (ijk[1] - blo[1]) * nzb + (ijk[2] - blo[2]);
                            const int64_t dq = strides[ax];
                            n_pairs += kb - ka + 1;
                            /* a lower bound of the distance skips pairs that cannot win (d2 above the
                             * voxel's best, so no tie either): with pd the distance to the plane,
                             * linear in k, and x - cen = w + k s,
                             *     d^2 >= pd^2 + max(0, |x_plane - cen| - rad)^2,
                             * |x_plane - cen|^2 = |x - cen|^2 - pd^2 (the triangle lies in the disc
                             * of radius rad about cen); the plane's term alone first, no root */
                            const double P0 = pb + gq * fq;
                            const double wx = w1[0] + fq * wq[0], wy = w1[1] + fq * wq[1], wz = w1[2] + fq * wq[2];
                            const double ww = wx * wx + wy * wy + wz * wz;
                            const double sw2 = 2.0 * (st[0] * wx + st[1] * wy + st[2] * wz);
                            for (int64_t k = ka; k <= kb; k++, q += dq) {
                                const double fk = (double)k;
                                const double best = bd[q] + slack;
                                if (use_slab && best < INFINITY) {
                                    const double pd = P0 + gk * fk, pd2 = pd * pd;
                                    if (pd2 > best) {
                                        n_skipped++;
                                        continue;
                                    }
                                    const double lat = sqrt(dmax(ww + fk * (sw2 + fk * ss[ax]) - pd2, 0.0)) - rad;
                                    if (lat > 0 && pd2 + lat * lat > best) {
                                        n_skipped++;
                                        continue;
                                    }
                                }
                                double d2 = closest_tri(T, cb[0] + fk * st[0], cb[1] + fk * st[1], cb[2] + fk * st[2],
                                                        NULL, NULL, NULL);
                                /* without branches (whether a pair wins is unpredictable);
                                 * on equal d2 the smaller face index wins, whatever the order */
                                const double old = bd[q];
                                const int32_t of = bfc[q];
                                const int near = d2 <= r2;
                                const int take = near & ((d2 < old) | ((d2 == old) & (t < of)));
                                n_within += near;
                                bd[q] = take ? d2 : old;
                                bfc[q] = take ? (int32_t)t : of;
                            }
                        }
                    }
                }
                /* the slab's band voxels in flat order (counted, then written into a block of their
                 * size); the buffer goes back to +inf. In the signed layouts each voxel's closest point
                 * is recomputed at its centre (Grid.points' arithmetic, as gather does) and signed by
                 * its pseudonormal here, while the slab's triangles are in the cache */
                Chunk *ch = &res->chunk[s];
                if (jhi >= jlo && khi >= klo) {
                    int64_t count = 0;
                    for (int64_t i = s0; i <= s1; i++)
                        for (int64_t j = jlo; j <= jhi; j++) {
                            const double *row = bd + (i - s0) * plane + (j - blo[1]) * nzb + (klo - blo[2]);
                            for (int64_t k = 0; k <= khi - klo; k++) count += row[k] <= r2;
                        }
                    if (chunk_alloc(ch, count, layout)) {
                        failed = 1;
                        continue;
                    }
                    int64_t e = 0;
                    for (int64_t i = s0; i <= s1; i++)
                        for (int64_t j = jlo; j <= jhi; j++) {
                            int64_t q = (i - s0) * plane + (j - blo[1]) * nzb + (klo - blo[2]);
                            int64_t flat = (i * ny + j) * nz + klo;
                            for (int64_t k = klo; k <= khi; k++, q++, flat++) {
                                if (!(bd[q] <= r2)) continue;
                                bd[q] = INFINITY;
                                const int32_t f = bfc[q];
                                ch->idx[e] = flat;
                                ch->face[e] = f;
                                if (layout >= LAYOUT_SIGNED) {
                                    Tri Tl;
                                    double nrm[3], p[3], u, v, w, c[3], fnt[3];
                                    tri_constants(V, F, f, deg_rel, &Tl, nrm);
                                    voxel_centre(flat, ny, nz, lin, org, p);
                                    const double d2 = closest_tri(&Tl, p[0] - Tl.a[0], p[1] - Tl.a[1], p[2] - Tl.a[2],
                                                                  &u, &v, &w);
                                    for (int cc = 0; cc < 3; cc++) c[cc] = Tl.a[cc] + v * Tl.ab[cc] + w * Tl.ac[cc];
                                    unit3(nrm, fnt);
                                    const double bw[3] = {u, v, w};
                                    int kind;
                                    const int sg = pseudonormal_sign(bw, fnt, en, vn, F, FE, f, p, c, &kind);
                                    n_face += kind == 0;
                                    n_edge += kind == 1;
                                    n_vert += kind == 2;
                                    const double d = sqrt(d2);
                                    ch->psi[e] = sg < 0 ? -d : d;
                                    ch->vw[2 * e] = v;
                                    ch->vw[2 * e + 1] = w;
                                    if (layout == LAYOUT_SIGNED_U) ch->u[e] = u;
                                }
                                e++;
                            }
                        }
                }
            }
            free(bd);
            free(bfc);
            free(kA);
        }
    }
    Py_END_ALLOW_THREADS

    if (failed) { PyErr_NoMemory(); goto done; }
    res->total = 0;
    for (Py_ssize_t s = 0; s < res->nslab; s++) res->total += res->chunk[s].n;
    {
        PyObject *cap = PyCapsule_New(res, "meshlevel._pointtri.Result", capsule_free);
        if (!cap) goto done;
        Py_ssize_t total = res->total, ns = res->nslab;
        res = NULL;
        ret = Py_BuildValue("(NnLLnLlll)", cap, total, (long long)n_pairs, (long long)n_within, ns,
                            (long long)n_skipped, n_face, n_edge, n_vert);
    }
done:
    result_free(res);
    free(slab_start);
    free(slab_tris);
    free(fill);
    free(lo0);
    free(hi0);
    free(order);
    free(key);
    free(en);
    free(vn);
    release_buffers(7, &bv, &bf, &bl, &bo, &bi, &bs, &be);
    return ret;
}

/* Offsets of the slabs' chunks in the band (nslab + 1), or NULL with MemoryError set. */
static int64_t *chunk_offsets(const Result *res)
{
    int64_t *offset = malloc((res->nslab + 1) * sizeof(int64_t));
    if (!offset) {
        PyErr_NoMemory();
        return NULL;
    }
    offset[0] = 0;
    for (Py_ssize_t s = 0; s < res->nslab; s++) offset[s + 1] = offset[s] + res->chunk[s].n;
    return offset;
}

static PyObject *gather(PyObject *self, PyObject *args)
{
    PyObject *cap;
    Py_buffer bv, bF, bi, bd, bf, bb, bc;
    Py_ssize_t nthreads;
    if (!PyArg_ParseTuple(args, "Oy*y*w*w*w*w*w*n", &cap, &bv, &bF, &bi, &bd, &bf, &bb, &bc, &nthreads))
        return NULL;
    PyObject *ret = NULL;
    Result *res = PyCapsule_GetPointer(cap, "meshlevel._pointtri.Result");
    int64_t *offset = NULL;
    if (!res) goto done;
    if (res->total < 0) {
        PyErr_SetString(PyExc_ValueError, "gather: this scatter's band was gathered already");
        goto done;
    }
    if (res->layout != LAYOUT_FACES) {
        PyErr_SetString(PyExc_ValueError, "gather: this scatter signed its band (gather_signed copies it)");
        goto done;
    }
    if (bF.len != res->m * 3 * (Py_ssize_t)sizeof(int64_t)) {
        PyErr_SetString(PyExc_ValueError, "gather: the faces are not those of the scatter");
        goto done;
    }
    Py_ssize_t n = res->total;
    if (check_len(&bi, n * 8, "index") || check_len(&bd, n * 8, "dist") || check_len(&bf, n * 8, "face") ||
        check_len(&bb, n * 24, "bary") || check_len(&bc, n * 24, "closest"))
        goto done;
    offset = chunk_offsets(res);
    if (!offset) goto done;
    {
        int64_t *oi = bi.buf, *of = bf.buf;
        double *od = bd.buf, *ob = bb.buf, *oc = bc.buf;
        const double *V = bv.buf, deg_rel = res->deg_rel;
        const int64_t *F = bF.buf;
        const double *lin = res->lin, *org = res->org;
        const int64_t ny = res->shape[1], nz = res->shape[2];
        const int nt = (int)(nthreads < 1 ? 1 : nthreads);
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
        for (Py_ssize_t s = 0; s < res->nslab; s++) {
            Chunk *ch = &res->chunk[s];
            for (int64_t e = 0; e < ch->n; e++) {
                const int64_t o = offset[s] + e, flat = ch->idx[e];
                Tri Tl;
                double nrm[3];
                tri_constants(V, F, ch->face[e], deg_rel, &Tl, nrm);
                const Tri *T = &Tl;
                double ap[3];
                voxel_centre(flat, ny, nz, lin, org, ap);
                for (int c = 0; c < 3; c++) ap[c] -= T->a[c];
                double u, v, w;
                double d2 = closest_tri(T, ap[0], ap[1], ap[2], &u, &v, &w);
                oi[o] = flat;
                of[o] = ch->face[e];
                od[o] = sqrt(d2);
                ob[3 * o] = u;
                ob[3 * o + 1] = v;
                ob[3 * o + 2] = w;
                for (int c = 0; c < 3; c++) oc[3 * o + c] = T->a[c] + v * T->ab[c] + w * T->ac[c];
            }
            /* this slab's chunk is copied: its memory goes back before the next slabs' outputs are written */
            chunk_free(ch);
        }
        Py_END_ALLOW_THREADS
        res->total = -1;
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    free(offset);
    release_buffers(7, &bv, &bF, &bi, &bd, &bf, &bb, &bc);
    return ret;
}

static PyObject *gather_signed(PyObject *self, PyObject *args)
{
    PyObject *cap, *u_obj;
    Py_buffer bi, bp, bf, bw, bu;
    memset(&bu, 0, sizeof(bu));
    Py_ssize_t nthreads;
    if (!PyArg_ParseTuple(args, "Ow*w*w*w*On", &cap, &bi, &bp, &bf, &bw, &u_obj, &nthreads)) return NULL;
    PyObject *ret = NULL;
    Result *res = PyCapsule_GetPointer(cap, "meshlevel._pointtri.Result");
    int64_t *offset = NULL;
    if (!res) goto done;
    if (u_obj != Py_None && PyObject_GetBuffer(u_obj, &bu, PyBUF_WRITABLE) < 0) goto done;
    if (res->total < 0) {
        PyErr_SetString(PyExc_ValueError, "gather_signed: this scatter's band was gathered already");
        goto done;
    }
    if (res->layout == LAYOUT_FACES || (u_obj != Py_None && res->layout != LAYOUT_SIGNED_U)) {
        PyErr_SetString(PyExc_ValueError, "gather_signed: this scatter did not sign its band (or keep u)");
        goto done;
    }
    Py_ssize_t n = res->total;
    if (check_len(&bi, n * 8, "index") || check_len(&bp, n * 8, "psi") || check_len(&bf, n * 4, "face") ||
        check_len(&bw, n * 16, "vw") || (u_obj != Py_None && check_len(&bu, n * 8, "u")))
        goto done;
    offset = chunk_offsets(res);
    if (!offset) goto done;
    {
        int64_t *oi = bi.buf;
        double *op = bp.buf, *ow = bw.buf, *ou = u_obj != Py_None ? bu.buf : NULL;
        int32_t *of = bf.buf;
        const int nt = (int)(nthreads < 1 ? 1 : nthreads);
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(dynamic, 1) num_threads(nt)
        for (Py_ssize_t s = 0; s < res->nslab; s++) {
            Chunk *ch = &res->chunk[s];
            const int64_t o = offset[s], k = ch->n;
            if (k) {
                memcpy(oi + o, ch->idx, (size_t)k * 8);
                memcpy(op + o, ch->psi, (size_t)k * 8);
                memcpy(of + o, ch->face, (size_t)k * 4);
                memcpy(ow + 2 * o, ch->vw, (size_t)k * 16);
                if (ou) memcpy(ou + o, ch->u, (size_t)k * 8);
            }
            chunk_free(ch);   /* copied: its memory goes back as the caller's arrays fill */
        }
        Py_END_ALLOW_THREADS
        res->total = -1;
    }
    Py_INCREF(Py_None);
    ret = Py_None;
done:
    free(offset);
    release_buffers(5, &bi, &bp, &bf, &bw, &bu);
    return ret;
}

/* 64-bit keys and their 32-bit values sorted by key, stably (counting passes of 16 bits, as many as
 * the largest key needs), into tk, tv (arrays of n; key and val are overwritten); returns which pair
 * of arrays holds the result (0: key, val; 1: tk, tv). */
static int radix64(uint64_t *key, uint32_t *val, uint64_t *tk, uint32_t *tv, int64_t n, uint64_t max_key, int64_t *cnt)
{
    int passes = 0;
    while (passes < 4 && (max_key >> (16 * passes))) passes++;
    int where = 0;
    for (int pass = 0; pass < passes; pass++) {
        const int sh = 16 * pass;
        memset(cnt, 0, 65537 * sizeof(int64_t));
        for (int64_t i = 0; i < n; i++) cnt[((key[i] >> sh) & 0xffff) + 1]++;
        for (int b = 0; b < 65536; b++) cnt[b + 1] += cnt[b];
        for (int64_t i = 0; i < n; i++) {
            const int64_t o = cnt[(key[i] >> sh) & 0xffff]++;
            tk[o] = key[i];
            tv[o] = val[i];
        }
        uint64_t *x = key;
        key = tk;
        tk = x;
        uint32_t *y = val;
        val = tv;
        tv = y;
        where ^= 1;
    }
    return where;
}

/* Slabs of near_distance: this many cell planes along x, a thread's unit of work. */
#define NEAR_SLAB 8

/* The cells c0 .. c1 along one axis (clamped to 0 .. dims - 1; c1 < c0 when none) holding every point
 * within ``reach`` of the interval [bl, bh], points being filed in cell (int)((p - lo) / cell) with
 * p >= lo: the interval dilated by reach, widened by a margin far above the rounding of these few
 * operations (1e-6 cell, and 1e-13 of the magnitudes involved in cells), clamped before the casts. */
static inline void near_cells(double bl, double bh, double reach, double lo, double cell, int64_t dims, int64_t *c0,
                              int64_t *c1)
{
    const double e = 1e-6 + 1e-13 * (fabs(bl) + fabs(bh) + fabs(lo) + reach) / cell;
    const double a = dmin(dmax((bl - reach - lo) / cell - e, -1.0), (double)dims);
    const double b = dmin(dmax((bh + reach - lo) / cell + e, -1.0), (double)dims);
    const int64_t x0 = (int64_t)floor(a), x1 = (int64_t)floor(b);
    *c0 = x0 < 0 ? 0 : x0;
    *c1 = x1 > dims - 1 ? dims - 1 : x1;
}

static PyObject *near_distance(PyObject *self, PyObject *args)
{
    Py_buffer bv, bf, bp, bu, bd;
    double R, deg_rel;
    int threads;
    if (!PyArg_ParseTuple(args, "y*y*y*y*ddw*i", &bv, &bf, &bp, &bu, &R, &deg_rel, &bd, &threads)) return NULL;
    PyObject *ret = NULL;
    Py_ssize_t nV = bv.len / 24, m = bf.len / 24, np_ = bp.len / 24;
    uint64_t *key = NULL, *tk = NULL;
    uint32_t *val = NULL, *tv = NULL;
    int64_t *cnt = NULL, *col = NULL, *slab_start = NULL, *fill = NULL;
    int32_t *slab_tris = NULL, *tlo = NULL, *thi = NULL;
    double *Ps = NULL, *best = NULL;
    uint8_t *found = NULL;
    if (!(R > 0) || !(R < INFINITY) || check_len(&bd, np_ * 8, "d2") || check_len(&bu, np_ * 8, "ub")) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "near_distance: R must be > 0 and finite");
        goto done;
    }
    if (np_ >= INT32_MAX || m >= INT32_MAX) {
        PyErr_SetString(PyExc_ValueError, "near_distance: too many points or faces for 32-bit numbers");
        goto done;
    }
    {
        const double *V = (const double *)bv.buf, *P = (const double *)bp.buf, *ubp = (const double *)bu.buf;
        const int64_t *F = (const int64_t *)bf.buf;
        double *d2 = (double *)bd.buf;
        for (Py_ssize_t t = 0; t < 3 * m; t++)
            if (F[t] < 0 || F[t] >= nV) {
                PyErr_SetString(PyExc_IndexError, "near_distance: a face index is outside the vertices");
                goto done;
            }
        long n_far = 0;
        int oom = 0;
        const size_t pn = (size_t)(np_ ? np_ : 1);
        Py_BEGIN_ALLOW_THREADS
        /* cells of edge >= R over the points' box; the points sorted by cell (x, y, z), so that the
         * points of a column of cells (x, y) lie together; a triangle visits the columns of its box
         * dilated by R, split into slabs of NEAR_SLAB planes along x: a point belongs to one slab, so
         * each thread owns the minima of its slab's points (no atomics) */
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (Py_ssize_t i = 0; i < np_; i++)
            for (int c = 0; c < 3; c++) {
                lo[c] = dmin(lo[c], P[3 * i + c]);
                hi[c] = dmax(hi[c], P[3 * i + c]);
            }
        double cell = R;
        int64_t dims[3] = {1, 1, 1};
        for (;;) {   /* at most ~4 columns per point (the column table's size) */
            for (int c = 0; c < 3; c++) dims[c] = np_ ? (int64_t)((hi[c] - lo[c]) / cell) + 1 : 1;
            if ((double)dims[0] * (double)dims[1] <= 4.0 * (double)np_ + 64.0 &&
                (double)dims[0] * (double)dims[1] * (double)dims[2] < 9e18)
                break;
            cell *= 1.26;
        }
        const int64_t ncol = dims[0] * dims[1];
        key = malloc(pn * sizeof(uint64_t));
        tk = malloc(pn * sizeof(uint64_t));
        val = malloc(pn * sizeof(uint32_t));
        tv = malloc(pn * sizeof(uint32_t));
        cnt = malloc(65537 * sizeof(int64_t));
        col = malloc((size_t)(ncol + 1) * sizeof(int64_t));
        Ps = malloc(pn * 4 * sizeof(double));   /* x, y, z in the sorted order (padded to 32 bytes) */
        best = malloc(pn * sizeof(double));
        found = calloc(pn, 1);
        if (!key || !tk || !val || !tv || !cnt || !col || !Ps || !best || !found) oom = 1;
        uint32_t *order = NULL;
        uint64_t *skey = NULL;
        if (!oom) {
            uint64_t kmax = 0;
            for (Py_ssize_t i = 0; i < np_; i++) {
                int64_t q[3];
                for (int c = 0; c < 3; c++) {
                    int64_t x = (int64_t)((P[3 * i + c] - lo[c]) / cell);
                    q[c] = x < 0 ? 0 : (x > dims[c] - 1 ? dims[c] - 1 : x);
                }
                key[i] = (uint64_t)((q[0] * dims[1] + q[1]) * dims[2] + q[2]);
                val[i] = (uint32_t)i;
                if (key[i] > kmax) kmax = key[i];
            }
            const int where = radix64(key, val, tk, tv, np_, kmax, cnt);
            skey = where ? tk : key;
            order = where ? tv : val;
            const double R2 = R * R;
            for (Py_ssize_t i = 0; i < np_; i++) {
                const int64_t o = order[i];
                for (int c = 0; c < 3; c++) Ps[4 * i + c] = P[3 * o + c];
                const double u = ubp[o];
                best[i] = dmin(R2, u * u) * (1.0 + 1e-9);   /* the bound each point starts from */
                Ps[4 * i + 3] = 0.0;
            }
            int64_t p = 0;
            for (int64_t c = 0; c <= ncol; c++) {
                while (p < np_ && (int64_t)(skey[p] / (uint64_t)dims[2]) < c) p++;
                col[c] = p;
            }
        }
        /* the triangles of each slab (CSR): x cells of their boxes dilated by the largest reach of a
         * point (its starting bound: at most R^2 (1 + 1e-9), squared) */
        const double reach = R * (1.0 + 1e-8);
        const int64_t nslab = (dims[0] + NEAR_SLAB - 1) / NEAR_SLAB;
        tlo = malloc((size_t)(m ? m : 1) * sizeof(int32_t));
        thi = malloc((size_t)(m ? m : 1) * sizeof(int32_t));
        slab_start = calloc((size_t)nslab + 2, sizeof(int64_t));
        fill = calloc((size_t)nslab + 1, sizeof(int64_t));
        if (!tlo || !thi || !slab_start || !fill) oom = 1;
        if (!oom) {
#pragma omp parallel for schedule(static) num_threads(threads)
            for (Py_ssize_t t = 0; t < m; t++) {
                const double *pa = V + 3 * F[3 * t], *pb = V + 3 * F[3 * t + 1], *pc = V + 3 * F[3 * t + 2];
                int64_t x0, x1;
                near_cells(dmin(dmin(pa[0], pb[0]), pc[0]), dmax(dmax(pa[0], pb[0]), pc[0]), reach, lo[0], cell,
                           dims[0], &x0, &x1);
                if (x1 < x0) {   /* no point's cell near it */
                    tlo[t] = 0;
                    thi[t] = -1;
                    continue;
                }
                tlo[t] = (int32_t)x0;
                thi[t] = (int32_t)x1;
            }
            for (Py_ssize_t t = 0; t < m; t++)
                for (int64_t s = tlo[t] / NEAR_SLAB; s <= thi[t] / NEAR_SLAB && thi[t] >= tlo[t]; s++) slab_start[s + 1]++;
            for (int64_t s = 0; s < nslab; s++) slab_start[s + 1] += slab_start[s];
            slab_tris = malloc((size_t)(slab_start[nslab] ? slab_start[nslab] : 1) * sizeof(int32_t));
            if (!slab_tris) oom = 1;
            else
                for (Py_ssize_t t = 0; t < m; t++)
                    for (int64_t s = tlo[t] / NEAR_SLAB; s <= thi[t] / NEAR_SLAB && thi[t] >= tlo[t]; s++)
                        slab_tris[slab_start[s] + fill[s]++] = (int32_t)t;
        }
        if (!oom) {
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
            for (int64_t s = 0; s < nslab; s++) {
                const int64_t sx0 = s * NEAR_SLAB, sx1 = sx0 + NEAR_SLAB - 1 < dims[0] - 1 ? sx0 + NEAR_SLAB - 1 : dims[0] - 1;
                for (int64_t e = slab_start[s]; e < slab_start[s + 1]; e++) {
                    const int64_t t = slab_tris[e];
                    const double *pa = V + 3 * F[3 * t], *pb = V + 3 * F[3 * t + 1], *pc = V + 3 * F[3 * t + 2];
                    double box[6];
                    int64_t c0[3], c1[3];
                    for (int c = 0; c < 3; c++) {
                        box[c] = dmin(dmin(pa[c], pb[c]), pc[c]);
                        box[3 + c] = dmax(dmax(pa[c], pb[c]), pc[c]);
                        near_cells(box[c], box[3 + c], reach, lo[c], cell, dims[c], c0 + c, c1 + c);
                    }
                    if (c0[0] < sx0) c0[0] = sx0;
                    if (c1[0] > sx1) c1[0] = sx1;
                    int have = 0;
                    Tri Tl;
                    for (int64_t x = c0[0]; x <= c1[0]; x++)
                        for (int64_t y = c0[1]; y <= c1[1]; y++) {
                            const int64_t cc = x * dims[1] + y;
                            /* the column's points of cells c0[2] .. c1[2] (sorted by cell) */
                            const uint64_t k0 = (uint64_t)(cc * dims[2] + c0[2]), k1 = (uint64_t)(cc * dims[2] + c1[2]);
                            int64_t first = col[cc], last = col[cc + 1];
                            while (first < last) {
                                const int64_t mid = first + (last - first) / 2;
                                if (skey[mid] < k0) first = mid + 1;
                                else last = mid;
                            }
                            for (int64_t i = first; i < col[cc + 1] && skey[i] <= k1; i++) {
                                const double *q = Ps + 4 * i;
                                /* distance to the triangle's box first, against the point's best with a
                                 * margin for the rounding of this test (it only skips) */
                                double dq = 0.0;
                                for (int c = 0; c < 3; c++) {
                                    const double d = q[c] < box[c] ? box[c] - q[c] : (q[c] > box[3 + c] ? q[c] - box[3 + c] : 0.0);
                                    dq += d * d;
                                }
                                if (dq > best[i] * (1.0 + 1e-9)) continue;
                                if (!have) {   /* the constants of a triangle with a candidate (the same function, the same bits) */
                                    double nrm[3];
                                    tri_constants(V, F, t, deg_rel, &Tl, nrm);
                                    have = 1;
                                }
                                const double dd = closest_tri(&Tl, q[0] - Tl.a[0], q[1] - Tl.a[1], q[2] - Tl.a[2], NULL,
                                                              NULL, NULL);
                                if (dd <= best[i]) {
                                    best[i] = dd;
                                    found[i] = 1;
                                }
                            }
                        }
                }
            }
            for (Py_ssize_t i = 0; i < np_; i++) {
                if (!found[i]) n_far++;
                d2[order[i]] = found[i] ? best[i] : INFINITY;
            }
        }
        Py_END_ALLOW_THREADS
        if (oom) {
            PyErr_NoMemory();
            goto done;
        }
        ret = PyLong_FromLong(n_far);
    }
done:
    free(key);
    free(tk);
    free(val);
    free(tv);
    free(cnt);
    free(col);
    free(Ps);
    free(best);
    free(found);
    free(tlo);
    free(thi);
    free(slab_start);
    free(fill);
    free(slab_tris);
    PyBuffer_Release(&bv);
    PyBuffer_Release(&bf);
    PyBuffer_Release(&bp);
    PyBuffer_Release(&bu);
    PyBuffer_Release(&bd);
    return ret;
}

static PyObject *pseudonormal_signs(PyObject *self, PyObject *args)
{
    Py_buffer bv, bf, be, bi, bfc, bb, bc, bl, bo, bs, bout;
    Py_ssize_t n_edges;
    int threads;
    if (!PyArg_ParseTuple(args, "y*y*y*ny*y*y*y*y*y*y*w*i", &bv, &bf, &be, &n_edges, &bi, &bfc, &bb, &bc, &bl, &bo,
                          &bs, &bout, &threads))
        return NULL;
    PyObject *ret = NULL;
    Py_ssize_t nV = bv.len / 24, m = bf.len / 24, nb = bi.len / 8;
    double *fn = NULL, *en = NULL, *vn = NULL;
    if (check_len(&be, m * 24, "face_edges") || check_len(&bfc, nb * 8, "face") || check_len(&bb, nb * 24, "bary") ||
        check_len(&bc, nb * 24, "closest") || check_len(&bl, 9 * 8, "lin") || check_len(&bo, 3 * 8, "org") ||
        check_len(&bs, 3 * 8, "shape") || check_len(&bout, nb, "out"))
        goto done;
    {
        const double *V = bv.buf, *bary = bb.buf, *cl = bc.buf, *lin = bl.buf, *org = bo.buf;
        const int64_t *F = bf.buf, *FE = be.buf, *index = bi.buf, *face = bfc.buf, *shape = bs.buf;
        int8_t *out = bout.buf;
        for (Py_ssize_t t = 0; t < 3 * m; t++)
            if (F[t] < 0 || F[t] >= nV || FE[t] < 0 || FE[t] >= n_edges) {
                PyErr_SetString(PyExc_IndexError, "pseudonormal_signs: a face or edge index is out of range");
                goto done;
            }
        for (Py_ssize_t i = 0; i < nb; i++)
            if (face[i] < 0 || face[i] >= m) {
                PyErr_SetString(PyExc_IndexError, "pseudonormal_signs: a closest face is out of range");
                goto done;
            }
        long n_face = 0, n_edge = 0, n_vert = 0;
        int oom = 0;
        Py_BEGIN_ALLOW_THREADS
        oom = build_normals(V, F, FE, nV, m, n_edges, threads, &fn, &en, &vn) != 0;
        const int64_t ny = shape[1], nz = shape[2];
#pragma omp parallel for schedule(static) num_threads(threads) reduction(+ : n_face, n_edge, n_vert) if (!oom)
        for (Py_ssize_t i = oom ? nb : 0; i < nb; i++) {
            double p[3];
            voxel_centre(index[i], ny, nz, lin, org, p);
            int kind;
            out[i] = (int8_t)pseudonormal_sign(bary + 3 * i, fn + 3 * face[i], en, vn, F, FE, face[i], p, cl + 3 * i,
                                               &kind);
            n_face += kind == 0;
            n_edge += kind == 1;
            n_vert += kind == 2;
        }
        Py_END_ALLOW_THREADS
        if (oom) {
            PyErr_NoMemory();
            goto done;
        }
        ret = Py_BuildValue("lll", n_face, n_edge, n_vert);
    }
done:
    free(fn);
    free(en);
    free(vn);
    release_buffers(11, &bv, &bf, &be, &bi, &bfc, &bb, &bc, &bl, &bo, &bs, &bout);
    return ret;
}

/* The rows of a sorted band: row[r] is the first position whose flat index lies in grid row
 * r = i ny + j or after it (nx ny + 1 entries, the last nb); NULL when out of memory. */
static int64_t *band_rows(const int64_t *index, int64_t nb, const int64_t *shape)
{
    const int64_t nrow = shape[0] * shape[1], nz = shape[2];
    int64_t *row = malloc((size_t)(nrow + 1) * sizeof(int64_t));
    if (!row) return NULL;
    int64_t p = 0;
    for (int64_t r = 0; r <= nrow; r++) {
        const int64_t first = r * nz;
        while (p < nb && index[p] < first) p++;
        row[r] = p;
    }
    return row;
}

/* The band position of voxel (i, j, k), or -1 when it is not a band voxel (binary search in its row). */
static inline int64_t band_find(const int64_t *index, const int64_t *row, const int64_t *shape, int64_t i,
                                int64_t j, int64_t k)
{
    const int64_t r = i * shape[1] + j, want = r * shape[2] + k;
    int64_t lo = row[r], hi = row[r + 1];
    while (lo < hi) {
        const int64_t mid = lo + (hi - lo) / 2;
        if (index[mid] < want) lo = mid + 1;
        else hi = mid;
    }
    return lo < row[r + 1] && index[lo] == want ? lo : -1;
}

/* Upper bounds of the points' distances through their nearest voxel centre v: |p - v| + |psi(v)|;
 * psi dense (the box), or with ``index`` the band's values at those sorted flat indices (a voxel
 * outside the band bounds nothing: its bound is +inf, status -2). */
static PyObject *band_bounds(PyObject *self, PyObject *args)
{
    Py_buffer bp, bpsi, bs, bi, ba, bu, bx;
    memset(&bx, 0, sizeof(bx));
    PyObject *index_obj = Py_None;
    double limit, scale;
    int threads;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*ddw*i|O", &bp, &bpsi, &bs, &bi, &ba, &limit, &scale, &bu, &threads,
                          &index_obj))
        return NULL;
    PyObject *ret = NULL;
    int64_t *row = NULL;
    Py_ssize_t np_ = bp.len / 24;
    const int sparse = index_obj != Py_None;
    if (sparse && PyObject_GetBuffer(index_obj, &bx, PyBUF_SIMPLE) < 0) goto done;
    if (check_len(&bs, 24, "shape") || check_len(&bi, 96, "inv") || check_len(&ba, 96, "affine") ||
        check_len(&bu, np_ * 8, "ub"))
        goto done;
    {
        const double *P = bp.buf, *psi = bpsi.buf, *inv = bi.buf, *aff = ba.buf;
        const int64_t *shape = bs.buf, *index = sparse ? bx.buf : NULL, nb = sparse ? bx.len / 8 : 0;
        double *ub = bu.buf;
        if (sparse ? bpsi.len < nb * 8 : bpsi.len < shape[0] * shape[1] * shape[2] * 8) {
            PyErr_SetString(PyExc_ValueError, "band_bounds: psi is smaller than the grid (or the band)");
            goto done;
        }
        if (sparse && !(row = band_rows(index, nb, shape))) {
            PyErr_NoMemory();
            goto done;
        }
        int status = 0;
        double top = 0.0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) num_threads(threads) reduction(min : status) reduction(max : top)
        for (Py_ssize_t i = 0; i < np_; i++) {
            const double *p = P + 3 * i;
            double v[3];
            int64_t q[3];
            int inside = 1;
            for (int a = 0; a < 3; a++) {
                double x = p[0] * inv[4 * a] + p[1] * inv[4 * a + 1] + p[2] * inv[4 * a + 2] + inv[4 * a + 3];
                x = nearbyint(x);
                if (!(x >= 0 && x <= (double)(shape[a] - 1))) inside = 0;
                q[a] = inside ? (int64_t)x : 0;
                v[a] = x;
            }
            if (!inside) {
                status = status < -1 ? status : -1;
                ub[i] = INFINITY;
                continue;
            }
            double d;
            if (sparse) {
                const int64_t at = band_find(index, row, shape, q[0], q[1], q[2]);
                d = at >= 0 ? fabs(psi[at]) : INFINITY;
            } else {
                d = fabs(psi[(q[0] * shape[1] + q[1]) * shape[2] + q[2]]);
            }
            if (d > limit) status = status < -2 ? status : -2;
            double s = 0.0;
            for (int c = 0; c < 3; c++) {
                double w = aff[4 * c] * v[0] + aff[4 * c + 1] * v[1] + aff[4 * c + 2] * v[2] + aff[4 * c + 3] - p[c];
                s += w * w;
            }
            ub[i] = (sqrt(s) + d) * (1.0 + 1e-9) + 1e-12 * scale;
            if (ub[i] > top && ub[i] < INFINITY) top = ub[i];
        }
        Py_END_ALLOW_THREADS
        ret = Py_BuildValue("id", status, top);
    }
done:
    free(row);
    release_buffers(7, &bp, &bpsi, &bs, &bi, &ba, &bu, &bx);
    return ret;
}

/* Trilinear interpolation of psi at index coordinates (transfer._trilinear's arithmetic, in its
 * order: the coordinates clamped to the box, the cell's lower corner at most shape - 2, the eight
 * corners' weights as products of t and 1 - t, summed corner by corner from 0), the corners' values
 * from the band (sorted flat indices index, values psi). out #P float64; returns the number of points
 * with a corner outside the band (their out is NaN). */
static PyObject *band_trilinear(PyObject *self, PyObject *args)
{
    Py_buffer bx, bpsi, bs, bq, bo;
    int threads;
    if (!PyArg_ParseTuple(args, "y*y*y*y*w*i", &bx, &bpsi, &bs, &bq, &bo, &threads)) return NULL;
    PyObject *ret = NULL;
    int64_t *row = NULL;
    const Py_ssize_t nb = bx.len / 8, np_ = bq.len / 24;
    if (check_len(&bpsi, nb * 8, "psi") || check_len(&bs, 24, "shape") || check_len(&bo, np_ * 8, "out")) goto done;
    {
        const int64_t *index = bx.buf, *shape = bs.buf;
        const double *psi = bpsi.buf, *Q = bq.buf;
        double *out = bo.buf;
        if (!(row = band_rows(index, nb, shape))) {
            PyErr_NoMemory();
            goto done;
        }
        long missing = 0;
        Py_BEGIN_ALLOW_THREADS
#pragma omp parallel for schedule(static) num_threads(threads) reduction(+ : missing)
        for (Py_ssize_t i = 0; i < np_; i++) {
            int64_t base[3];
            double t[3];
            for (int a = 0; a < 3; a++) {
                const double hi = (double)(shape[a] - 1);
                double x = Q[3 * i + a];
                x = x < 0.0 ? 0.0 : x;
                x = x > hi ? hi : x;
                int64_t b = (int64_t)floor(x);
                const int64_t top = shape[a] - 2 > 0 ? shape[a] - 2 : 0;
                b = b < top ? b : top;
                base[a] = b;
                t[a] = x - (double)b;
            }
            double sum = 0.0;
            int ok = 1;
            for (int corner = 0; corner < 8 && ok; corner++) {
                const int d[3] = {(corner >> 2) & 1, (corner >> 1) & 1, corner & 1};
                double w = 1.0;
                int64_t c[3];
                for (int a = 0; a < 3; a++) {
                    const double f = d[a] ? t[a] : 1.0 - t[a];
                    w = a == 0 ? f : w * f;
                    c[a] = base[a] + d[a] < shape[a] - 1 ? base[a] + d[a] : shape[a] - 1;
                }
                const int64_t at = band_find(index, row, shape, c[0], c[1], c[2]);
                if (at < 0) ok = 0;
                else sum += w * psi[at];
            }
            out[i] = ok ? sum : NAN;
            missing += !ok;
        }
        Py_END_ALLOW_THREADS
        ret = PyLong_FromLong(missing);
    }
done:
    free(row);
    release_buffers(5, &bx, &bpsi, &bs, &bq, &bo);
    return ret;
}

static PyMethodDef methods[] = {
    {"scatter", scatter, METH_VARARGS,
     "scatter(V, F, lin, org, inv, shape, r, deg_rel, planes, threads[, face_edges, n_edges, want_u]) -> (result, "
     "n_band, n_pairs, n_within, n_slabs, n_skipped, at_faces, at_edges, at_vertices): the band's closest faces, "
     "signed by pseudonormals with face_edges (see the file header)."},
    {"gather", gather, METH_VARARGS,
     "gather(result, V, F, index, dist, face, bary, closest, threads): the band voxels, distances and closest "
     "points (a scatter without face_edges)."},
    {"gather_signed", gather_signed, METH_VARARGS,
     "gather_signed(result, index, psi, face, vw, u, threads): the band voxels, signed distances, closest faces "
     "(int32) and weights (v, w), and u or None (a scatter given face_edges)."},
    {"near_distance", near_distance, METH_VARARGS,
     "near_distance(V, F, P, ub, R, deg_rel, d2, threads) -> n_far: exact distances of points near the mesh."},
    {"band_bounds", band_bounds, METH_VARARGS,
     "band_bounds(P, psi, shape, inv, affine, limit, scale, ub, threads[, index]) -> (status, max ub): distance "
     "bounds of points through their nearest voxel, psi dense or (with index) the band's (status -1: a point "
     "outside the grid, -2: its voxel outside the band)."},
    {"band_trilinear", band_trilinear, METH_VARARGS,
     "band_trilinear(index, psi, shape, ijk, out, threads) -> n_missing: trilinear interpolation of a band's values "
     "at index coordinates (transfer._trilinear's arithmetic)."},
    {"undecided_pairs", undecided_pairs, METH_VARARGS,
     "undecided_pairs(V, F, threads) -> (pairs, n_candidates): the face pairs a certified floating-point filter "
     "cannot prove free of an intersection (see _intersect.h)."},
    {"pseudonormal_signs", pseudonormal_signs, METH_VARARGS,
     "pseudonormal_signs(V, F, face_edges, n_edges, index, face, bary, closest, lin, org, shape, out, threads) "
     "-> (at_faces, at_edges, at_vertices): signs of band voxels by angle-weighted pseudonormals."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_pointtri",
                                    "Exact point-triangle distances of a narrow band (C, OpenMP).", -1, methods};

PyMODINIT_FUNC PyInit__pointtri(void) { return PyModule_Create(&module); }
