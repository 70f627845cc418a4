/* Marching cubes over a dense volume, one slab of cells at a time.
 *
 * marching_cubes(psi, nx, ny, nz, level[, i0]) -> (verts, faces, corner, dropped[, first_end, last_start,
 *                                                   last_end])
 *     psi      nx*ny*nz float64, C order (the volume; with i0, the planes
 *              i0 .. i0 + nx - 1 of a larger one, whose vertices and corner
 *              indices are those of the larger volume)
 *     first_end, last_start, last_end (with i0) the vertices of the first
 *              plane's y and z edges are 0 .. first_end - 1, those of the
 *              last plane last_start .. last_end - 1: the slab after this one
 *              starts with the same vertices, in the same order
 *     verts    bytes of #V by 3 float64: vertex positions in index coordinates
 *     faces    bytes of #F by 3 int64, oriented so that the normal points
 *              towards increasing psi (right-hand rule)
 *     corner   bytes of #V int64: the flat index of the grid point a vertex
 *              sits on, else -1: where psi equals the level at a grid point,
 *              or within 1e-6 of the edge from it (the caller welds those:
 *              several edges share such a point)
 *     dropped  how many triangles of exactly zero area were left out (their
 *              vertices may then be unreferenced)
 *
 * Inside means psi < level. A grid edge whose ends are on different sides
 * carries one vertex, at the linear zero of psi along it, shared by the four
 * cells around the edge (vertex numbers of two planes and one slab are kept,
 * 5 * ny * nz ints). Each cell's triangles come from a table built here at
 * import, not copied from anywhere: on each of the cell's six faces the
 * crossings are joined by segments, oriented so that the inside lies on their
 * left seen from outside the cell; the segments chain into closed loops,
 * which are fanned into triangles. A face with four crossings (inside corners
 * diagonal) is resolved by the bilinear interpolant's saddle value (the
 * asymptotic decider): inside corners joined when the saddle is inside. Both
 * cells sharing a face see the same four values and decide alike, so the
 * surface has no cracks.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define MAXTRI 12

static signed char TABLE[1 << 14][MAXTRI][3];
static unsigned char NTRI[1 << 14];
static unsigned char AMBIG[256];       /* faces with four crossings, bit per face */
static int FACE_CORNERS[6][4];         /* cyclic order around each face */
static int EDGE_CORNERS[12][2];
static int TABLE_OK = 0;
static unsigned char NCENTER[1 << 14];   /* loops triangulated around an added centre vertex */
static unsigned short CENTER[1 << 14][2]; /* their edges, bit per cell edge */
static long CENTRED = 0;                  /* reachable configurations with such a loop */

/* corner k = dx + 2 dy + 4 dz; edges 0-3 run along x at (dy, dz) = (e & 1, e >> 1),
 * 4-7 along y at (dx, dz), 8-11 along z at (dx, dy) */
static int edge_of(int k0, int k1)
{
    int diff = k0 ^ k1, lo = k0 < k1 ? k0 : k1;
    int dx = lo & 1, dy = (lo >> 1) & 1, dz = (lo >> 2) & 1;
    if (diff == 1) return dy + 2 * dz;
    if (diff == 2) return 4 + dx + 2 * dz;
    return 8 + dx + 2 * dy;
}

static void corner_pos(int k, double p[3])
{
    p[0] = k & 1;
    p[1] = (k >> 1) & 1;
    p[2] = (k >> 2) & 1;
}

static void edge_mid(int e, double p[3])
{
    double a[3], b[3];
    corner_pos(EDGE_CORNERS[e][0], a);
    corner_pos(EDGE_CORNERS[e][1], b);
    for (int d = 0; d < 3; d++) p[d] = 0.5 * (a[d] + b[d]);
}

/* orient the segment ea -> eb on face f so that cross(d, n) points towards (sign > 0) or away from
 * (sign < 0) the given corner; record it in next[] */
static int add_segment(int f, int ea, int eb, int corner, int sign, int next[12])
{
    double p[3], q[3], c[3], n[3] = {0, 0, 0}, d[3], cr[3], w[3];
    edge_mid(ea, p);
    edge_mid(eb, q);
    corner_pos(corner, c);
    n[f / 2] = (f % 2) ? 1.0 : -1.0;
    for (int i = 0; i < 3; i++) {
        d[i] = q[i] - p[i];
        w[i] = c[i] - 0.5 * (p[i] + q[i]);
    }
    cr[0] = d[1] * n[2] - d[2] * n[1];
    cr[1] = d[2] * n[0] - d[0] * n[2];
    cr[2] = d[0] * n[1] - d[1] * n[0];
    double s = sign * (cr[0] * w[0] + cr[1] * w[1] + cr[2] * w[2]);
    if (s < 0) {
        int t = ea;
        ea = eb;
        eb = t;
    }
    if (next[ea] != -1) return 1;
    next[ea] = eb;
    return 0;
}

/* the two cell faces edge e lies on, as bits 2 * axis + side */
static int edge_faces(int e)
{
    int k0 = EDGE_CORNERS[e][0], axis = EDGE_CORNERS[e][0] ^ EDGE_CORNERS[e][1], bits = 0;
    for (int b = 0; b < 3; b++)
        if (!((axis >> b) & 1)) bits |= 1 << (2 * b + ((k0 >> b) & 1));
    return bits;
}

/* a triangulation of the polygon loop[0..n-1] (cell edges) whose diagonals each avoid sharing a cell
 * face, by dynamic programming over sub-polygons; the number of triangles, or -1 if there is none */
static int triangulate(const int *loop, int n, int tri[MAXTRI][3])
{
    int ok[13][13], pick[13][13];
    for (int gap = 1; gap < n; gap++)
        for (int i = 0; i + gap < n; i++) {
            int j = i + gap;
            ok[i][j] = gap == 1;
            pick[i][j] = -1;
            if (gap == 1) continue;
            /* (i, j) is a side for the whole polygon, a diagonal otherwise */
            if (!(i == 0 && j == n - 1) && (edge_faces(loop[i]) & edge_faces(loop[j]))) continue;
            for (int k = i + 1; k < j && !ok[i][j]; k++)
                if (ok[i][k] && ok[k][j]) {
                    ok[i][j] = 1;
                    pick[i][j] = k;
                }
        }
    if (!ok[0][n - 1]) return -1;
    int stack[2 * 13], sp = 0, nt = 0;
    stack[sp++] = 0;
    stack[sp++] = n - 1;
    while (sp) {
        int j = stack[--sp], i = stack[--sp];
        if (j - i < 2) continue;
        int k = pick[i][j];
        tri[nt][0] = loop[i];
        tri[nt][1] = loop[k];
        tri[nt][2] = loop[j];
        nt++;
        stack[sp++] = i;
        stack[sp++] = k;
        stack[sp++] = k;
        stack[sp++] = j;
    }
    return nt;
}

static int build_tables(void)
{
    for (int e = 0; e < 12; e++) {
        int k0, k1;
        if (e < 4) { k0 = 2 * (e & 1) + 4 * (e >> 1); k1 = k0 + 1; }
        else if (e < 8) { k0 = ((e - 4) & 1) + 4 * ((e - 4) >> 1); k1 = k0 + 2; }
        else { k0 = ((e - 8) & 1) + 2 * ((e - 8) >> 1); k1 = k0 + 4; }
        EDGE_CORNERS[e][0] = k0;
        EDGE_CORNERS[e][1] = k1;
    }
    for (int f = 0; f < 6; f++) { /* face f: axis f / 2, side f % 2 */
        int ax = f / 2, s = f % 2, ua = ax == 0 ? 1 : 0, va = ax == 2 ? 1 : 2;
        static const int UV[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        for (int m = 0; m < 4; m++) FACE_CORNERS[f][m] = (s << ax) | (UV[m][0] << ua) | (UV[m][1] << va);
    }
    for (int c = 0; c < 256; c++) {
        AMBIG[c] = 0;
        for (int f = 0; f < 6; f++) {
            int in[4], nin = 0;
            for (int m = 0; m < 4; m++) nin += in[m] = (c >> FACE_CORNERS[f][m]) & 1;
            if (nin == 2 && in[0] == in[2]) AMBIG[c] |= 1 << f;
        }
    }
    for (int cfg = 0; cfg < (1 << 14); cfg++) {
        int c = cfg & 255, joined = cfg >> 8, next[12];
        for (int e = 0; e < 12; e++) next[e] = -1;
        NTRI[cfg] = 0;
        NCENTER[cfg] = 0;
        if (c == 0 || c == 255) continue;
        /* join bits of faces that are not ambiguous change nothing: such a configuration is a copy
         * of the one without them, built earlier (a smaller number): the table builds each once */
        const int canon = c | ((joined & AMBIG[c]) << 8);
        if (canon != cfg) {
            NTRI[cfg] = NTRI[canon];
            NCENTER[cfg] = NCENTER[canon];
            memcpy(CENTER[cfg], CENTER[canon], sizeof CENTER[cfg]);
            memcpy(TABLE[cfg], TABLE[canon], sizeof TABLE[cfg]);
            continue;
        }
        int bad = 0;
        for (int f = 0; f < 6; f++) {
            const int *q = FACE_CORNERS[f];
            int in[4], E[4], nx = 0;
            for (int m = 0; m < 4; m++) {
                in[m] = (c >> q[m]) & 1;
                E[m] = edge_of(q[m], q[(m + 1) % 4]);
            }
            for (int m = 0; m < 4; m++) nx += in[m] != in[(m + 1) % 4];
            if (nx == 2) {
                int ea = -1, eb = -1, ci = -1;
                for (int m = 0; m < 4; m++) {
                    if (in[m] != in[(m + 1) % 4]) {
                        if (ea < 0) ea = E[m];
                        else eb = E[m];
                    }
                    if (in[m]) ci = q[m];
                }
                bad |= add_segment(f, ea, eb, ci, +1, next);
            } else if (nx == 4) {
                int join = (AMBIG[c] >> f) & 1 ? (joined >> f) & 1 : 0;
                for (int m = 0; m < 4; m++) {
                    /* cut off each inside corner, or each outside corner when the insides are joined */
                    if (in[m] == !join) bad |= add_segment(f, E[(m + 3) % 4], E[m], q[m], join ? -1 : +1, next);
                }
            }
        }
        int seen[12] = {0}, nt = 0;
        for (int e = 0; e < 12 && !bad; e++) {
            if (next[e] < 0 || seen[e]) continue;
            int loop[13], len = 0, x = e;
            do {
                if (len == 12 || next[x] < 0) { bad = 1; break; }
                seen[x] = 1;
                loop[len++] = x;
                x = next[x];
            } while (x != e);
            /* triangulate the loop so that no diagonal joins two points of one cell face: the neighbour
             * across that face would draw the same diagonal, an edge of four triangles */
            int tri[MAXTRI][3], n_tri = triangulate(loop, len, tri);
            if (n_tri < 0) {
                /* none exists (the loop crosses one face twice): fan from a vertex at the loop's centre,
                 * marker 12 + m for the m-th such loop of the cell */
                int m = NCENTER[cfg]++;
                if (m == 2) { bad = 1; break; }
                CENTER[cfg][m] = 0;
                n_tri = 0;
                for (int i = 0; i < len; i++, n_tri++) {
                    CENTER[cfg][m] |= 1 << loop[i];
                    tri[n_tri][0] = 12 + m;
                    tri[n_tri][1] = loop[i];
                    tri[n_tri][2] = loop[(i + 1) % len];
                }
                if (!(joined & ~AMBIG[c])) CENTRED++;
            }
            for (int t = 0; t < n_tri; t++) {
                if (nt == MAXTRI) { bad = 1; break; }
                for (int s = 0; s < 3; s++) TABLE[cfg][nt][s] = (signed char)tri[t][s];
                nt++;
            }
        }
        if (bad) return 0;
        NTRI[cfg] = (unsigned char)nt;
    }
    return 1;
}

typedef struct {
    double *v;
    int64_t *corner;
    Py_ssize_t nv, capv, capc;
    int64_t *f;
    Py_ssize_t nf, capf;
    Py_ssize_t dropped;
    int err;
} Mesh;

/* a vertex closer than this (in edge fractions) to a grid point is put on it and welded there: the
 * slivers such vertices make would otherwise have areas of 1e-18 voxel faces and below */
#define SNAP 1e-6
/* triangles of exactly zero area (three collinear vertices) are dropped */
#define MIN_AREA2 0.0

static int grow(void **p, Py_ssize_t *cap, Py_ssize_t need, size_t item)
{
    if (need <= *cap) return 0;
    Py_ssize_t c = *cap ? *cap : 4096;
    while (c < need) c *= 2;
    void *q = realloc(*p, (size_t)c * item);
    if (!q) return 1;
    *p = q;
    *cap = c;
    return 0;
}

/* the vertex on the grid edge from point a (value fa, relative to the level) to b along axis ax, or -1 */
static int32_t edge_vertex(Mesh *M, double fa, double fb, Py_ssize_t i, Py_ssize_t j, Py_ssize_t k, int ax,
                           int64_t flat_a, int64_t flat_b)
{
    if ((fa < 0) == (fb < 0)) return -1;
    if (M->nv >= INT32_MAX || grow((void **)&M->v, &M->capv, M->nv + 1, 3 * sizeof(double)) ||
        grow((void **)&M->corner, &M->capc, M->nv + 1, sizeof(int64_t))) {
        M->err = 1;
        return -1;
    }
    double t = fa / (fa - fb);
    if (t < SNAP) t = 0.0;
    else if (t > 1.0 - SNAP) t = 1.0;
    double *p = M->v + 3 * M->nv;
    p[0] = (double)i;
    p[1] = (double)j;
    p[2] = (double)k;
    p[ax] += t;
    M->corner[M->nv] = t == 0.0 ? flat_a : (t == 1.0 ? flat_b : -1);
    return (int32_t)M->nv++;
}

/* inside flags of plane i: ib[p] = psi[i, p] < level (a loop the compiler vectorizes) */
static void plane_flags(const double *psi, Py_ssize_t i, Py_ssize_t P, double level, uint8_t *ib)
{
    const double *w = psi + i * P;
    for (Py_ssize_t p = 0; p < P; p++) ib[p] = w[p] < level;
}

/* the y and z edges of plane i (values w): a vertex where the flags differ, -1 elsewhere */
static void plane_edges(Mesh *M, const double *w, const uint8_t *ib, Py_ssize_t i, Py_ssize_t ny, Py_ssize_t nz,
                        double level, int32_t *ey, int32_t *ez)
{
    Py_ssize_t P = ny * nz;
    for (Py_ssize_t j = 0; j < ny; j++)
        for (Py_ssize_t k = 0; k < nz; k++) {
            Py_ssize_t p = j * nz + k;
            int64_t flat = (int64_t)i * P + p;
            ey[p] = (j + 1 < ny && ib[p] != ib[p + nz])
                        ? edge_vertex(M, w[p] - level, w[p + nz] - level, i, j, k, 1, flat, flat + nz) : -1;
            ez[p] = (k + 1 < nz && ib[p] != ib[p + 1])
                        ? edge_vertex(M, w[p] - level, w[p + 1] - level, i, j, k, 2, flat, flat + 1) : -1;
        }
}

/* the triangles of the cells between planes i (flags fa, edges ey[0], ez[0]) and i + 1 (fb, ey[1], ez[1]) */
static void march_slab(Mesh *M, const double *psi, Py_ssize_t i, const uint8_t *fa, const uint8_t *fb,
                       uint8_t *cases, const int32_t *ex, int32_t *const ey[2], int32_t *const ez[2],
                       Py_ssize_t ny, Py_ssize_t nz, double level)
{
    Py_ssize_t P = ny * nz;
    const double *a = psi + i * P, *b = a + P;
    for (Py_ssize_t j = 0; j + 1 < ny; j++) {
        /* the cases of a row of cells at once (vectorized), then only the cells the surface crosses */
        const uint8_t *a0 = fa + j * nz, *a1 = a0 + nz, *b0 = fb + j * nz, *b1 = b0 + nz;
        for (Py_ssize_t k = 0; k + 1 < nz; k++)
            cases[k] = (uint8_t)(a0[k] | b0[k] << 1 | a1[k] << 2 | b1[k] << 3 | a0[k + 1] << 4 | b0[k + 1] << 5 |
                                 a1[k + 1] << 6 | b1[k + 1] << 7);
        for (Py_ssize_t k = 0; k + 1 < nz; k++) {
            int c = cases[k];
            if (c == 0 || c == 255) continue;
            Py_ssize_t p = j * nz + k;
            double v[8] = {a[p] - level,          b[p] - level,          a[p + nz] - level,     b[p + nz] - level,
                           a[p + 1] - level,      b[p + 1] - level,      a[p + nz + 1] - level, b[p + nz + 1] - level};
            int joined = 0;
            for (int f = 0; f < 6; f++) {
                if (!((AMBIG[c] >> f) & 1)) continue;
                const int *q = FACE_CORNERS[f];
                double sd = (v[q[0]] * v[q[2]] - v[q[1]] * v[q[3]]) / (v[q[0]] + v[q[2]] - v[q[1]] - v[q[3]]);
                if (sd < 0) joined |= 1 << f;
            }
            int cfg = c | (joined << 8), nt = NTRI[cfg];
            int32_t id[14];
            for (int e = 0; e < 12; e++) {
                if (e < 4) id[e] = ex[(j + (e & 1)) * nz + k + (e >> 1)];
                else if (e < 8) id[e] = ey[(e - 4) & 1][j * nz + k + ((e - 4) >> 1)];
                else id[e] = ez[(e - 8) & 1][(j + ((e - 8) >> 1)) * nz + k];
            }
            for (int m = 0; m < NCENTER[cfg]; m++) { /* the centre vertex of a loop that needs one */
                double ctr[3] = {0, 0, 0};
                int cnt = 0;
                for (int e = 0; e < 12; e++)
                    if ((CENTER[cfg][m] >> e) & 1) {
                        if (id[e] < 0) { M->err = 1; return; }
                        for (int d = 0; d < 3; d++) ctr[d] += M->v[3 * id[e] + d];
                        cnt++;
                    }
                if (M->nv >= INT32_MAX || grow((void **)&M->v, &M->capv, M->nv + 1, 3 * sizeof(double)) ||
                    grow((void **)&M->corner, &M->capc, M->nv + 1, sizeof(int64_t))) {
                    M->err = 1;
                    return;
                }
                for (int d = 0; d < 3; d++) M->v[3 * M->nv + d] = ctr[d] / cnt;
                M->corner[M->nv] = -1;
                id[12 + m] = (int32_t)M->nv++;
            }
            if (grow((void **)&M->f, &M->capf, M->nf + nt, 3 * sizeof(int64_t))) {
                M->err = 1;
                return;
            }
            int64_t *out = M->f + 3 * M->nf;
            int kept = 0;
            for (int t = 0; t < nt; t++) {
                int32_t tv[3];
                for (int s = 0; s < 3; s++) {
                    tv[s] = id[(int)TABLE[cfg][t][s]];
                    if (tv[s] < 0) { M->err = 1; return; }
                }
                /* drop triangles of (numerically) zero area: the surface grazing a grid point */
                const double *p0 = M->v + 3 * tv[0], *p1 = M->v + 3 * tv[1], *p2 = M->v + 3 * tv[2];
                double u[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]};
                double w[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
                double cx = u[1] * w[2] - u[2] * w[1], cy = u[2] * w[0] - u[0] * w[2], cz = u[0] * w[1] - u[1] * w[0];
                if (cx * cx + cy * cy + cz * cz <= MIN_AREA2) { M->dropped++; continue; }
                for (int s = 0; s < 3; s++) out[3 * kept + s] = tv[s];
                kept++;
            }
            M->nf += kept;
        }
    }
}

static PyObject *marching_cubes(PyObject *self, PyObject *args)
{
    Py_buffer bp;
    Py_ssize_t nx, ny, nz, i0 = 0;
    double level;
    if (!PyArg_ParseTuple(args, "y*nnnd|n", &bp, &nx, &ny, &nz, &level, &i0)) return NULL;
    PyObject *ret = NULL;
    if (!TABLE_OK) {
        PyErr_SetString(PyExc_RuntimeError, "marching_cubes: the case table failed to build");
        goto done;
    }
    if (nx < 2 || ny < 2 || nz < 2 || bp.len < nx * ny * nz * 8) {
        PyErr_SetString(PyExc_ValueError, "marching_cubes: need a volume of at least 2 x 2 x 2 float64");
        goto done;
    }
    {
        const double *psi = (const double *)bp.buf;
        Py_ssize_t P = ny * nz;
        int32_t *ex = malloc(P * sizeof(int32_t)), *eyb[2], *ezb[2];
        uint8_t *flags[2] = {malloc(P), malloc(P)}, *cases = malloc(nz);
        for (int t = 0; t < 2; t++) {
            eyb[t] = malloc(P * sizeof(int32_t));
            ezb[t] = malloc(P * sizeof(int32_t));
        }
        Mesh M = {0};
        M.err = !ex || !flags[0] || !flags[1] || !cases || !eyb[0] || !eyb[1] || !ezb[0] || !ezb[1];
        /* the vertices of the first plane, and the range of those of the last (a slab's neighbours share them) */
        Py_ssize_t first_end = 0, last_start = 0, last_end = 0;
        Py_BEGIN_ALLOW_THREADS
        if (!M.err) {
            plane_flags(psi, 0, P, level, flags[0]);
            plane_edges(&M, psi, flags[0], i0, ny, nz, level, eyb[0], ezb[0]);
            first_end = last_end = M.nv;
        }
        for (Py_ssize_t i = 0; i + 1 < nx && !M.err; i++) {
            uint8_t *fa = flags[i % 2], *fb = flags[(i + 1) % 2];
            plane_flags(psi, i + 1, P, level, fb);
            const double *a = psi + i * P, *b = a + P;
            for (Py_ssize_t p = 0; p < P; p++) {
                if (fa[p] == fb[p]) { ex[p] = -1; continue; }
                int64_t flat = (int64_t)(i + i0) * P + p;
                ex[p] = edge_vertex(&M, a[p] - level, b[p] - level, i + i0, p / nz, p % nz, 0, flat, flat + P);
            }
            int32_t *ey[2] = {eyb[i % 2], eyb[(i + 1) % 2]}, *ez[2] = {ezb[i % 2], ezb[(i + 1) % 2]};
            last_start = M.nv;
            plane_edges(&M, b, fb, i + i0 + 1, ny, nz, level, ey[1], ez[1]);
            last_end = M.nv;
            march_slab(&M, psi, i, fa, fb, cases, ex, ey, ez, ny, nz, level);
        }
        Py_END_ALLOW_THREADS
        free(ex);
        free(flags[0]);
        free(flags[1]);
        free(cases);
        for (int t = 0; t < 2; t++) {
            free(eyb[t]);
            free(ezb[t]);
        }
        if (M.err) {
            free(M.v);
            free(M.corner);
            free(M.f);
            PyErr_SetString(PyExc_MemoryError, "marching_cubes: out of memory (or more than 2^31 vertices)");
            goto done;
        }
        PyObject *bv = PyBytes_FromStringAndSize((const char *)M.v, M.nv * 3 * sizeof(double));
        PyObject *bf = PyBytes_FromStringAndSize((const char *)M.f, M.nf * 3 * sizeof(int64_t));
        PyObject *bc = PyBytes_FromStringAndSize((const char *)M.corner, M.nv * sizeof(int64_t));
        free(M.v);
        free(M.corner);
        free(M.f);
        PyObject *nd = PyLong_FromSsize_t(M.dropped);
        if (bv && bf && bc && nd) {
            if (PyTuple_Size(args) > 5)
                ret = Py_BuildValue("OOOOnnn", bv, bf, bc, nd, first_end, last_start, last_end);
            else
                ret = PyTuple_Pack(4, bv, bf, bc, nd);
        }
        Py_XDECREF(nd);
        Py_XDECREF(bv);
        Py_XDECREF(bf);
        Py_XDECREF(bc);
    }
done:
    PyBuffer_Release(&bp);
    return ret;
}

static PyMethodDef methods[] = {
    {"marching_cubes", marching_cubes, METH_VARARGS,
     "marching_cubes(psi, nx, ny, nz, level[, i0]) -> (verts, faces, corner, dropped[, first_end, last_start, "
     "last_end]) (see the file header)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_marching", "Marching cubes (C).", -1, methods};

PyMODINIT_FUNC PyInit__marching(void)
{
    TABLE_OK = build_tables();
    PyObject *m = PyModule_Create(&module);
    if (m) PyModule_AddIntConstant(m, "centred_configurations", CENTRED);
    return m;
}
