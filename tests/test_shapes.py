"""Counts, geometry and orientation of the built-in test surfaces."""

import numpy as np
import pytest

from meshlevel.errors import UsageError
from meshlevel.geometry.shapes import grid, icosphere, torus


def signed_volume(v: np.ndarray, f: np.ndarray) -> float:
    # Divergence theorem: positive iff the faces point outward.
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


def face_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("n, nv, nf", [(0, 12, 20), (1, 42, 80), (2, 162, 320), (5, 10242, 20480)])
def test_icosphere_counts(n, nv, nf):
    v, f = icosphere(n)
    assert v.shape == (nv, 3) and f.shape == (nf, 3)
    assert v.dtype == np.float64 and f.dtype == np.int64
    assert len(np.unique(np.round(v, 12), axis=0)) == nv      # midpoints are shared, not duplicated
    assert len(np.unique(np.sort(f, axis=1), axis=0)) == nf


def test_icosphere_level7_counts():
    v, f = icosphere(7)
    assert v.shape == (163842, 3) and f.shape == (327680, 3)


@pytest.mark.parametrize("radius", [1.0, 2.5])
def test_icosphere_on_sphere_and_outward(radius):
    v, f = icosphere(4, radius)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), radius, rtol=1e-14)
    vol = signed_volume(v, f)
    exact = 4.0 / 3.0 * np.pi * radius**3
    assert 0.99 * exact < vol < exact                          # inscribed polyhedron: a bit less
    centroids = v[f].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", face_normals(v, f), centroids) > 0)


def test_icosphere_volume_converges():
    vols = [signed_volume(*icosphere(k)) for k in range(1, 6)]
    assert np.all(np.diff(vols) > 0)
    assert abs(vols[-1] - 4 * np.pi / 3) / (4 * np.pi / 3) < 1e-3


def test_icosphere_nested_levels():
    v3, _ = icosphere(3)
    v5, _ = icosphere(5)
    np.testing.assert_array_equal(v5[: len(v3)], v3)


def test_icosphere_nearly_uniform_edges():
    v, f = icosphere(4)
    e = np.linalg.norm(v[f[:, [1, 2, 0]]] - v[f], axis=2)
    assert e.max() / e.min() < 1.3


def test_torus_counts_geometry_orientation():
    R, r, nu, nv = 1.0, 0.35, 60, 20
    v, f = torus(R, r, nu, nv)
    assert v.shape == (nu * nv, 3) and f.shape == (2 * nu * nv, 3)
    rho = np.hypot(v[:, 0], v[:, 1])
    np.testing.assert_allclose(np.hypot(rho - R, v[:, 2]), r, rtol=1e-12)
    vol = signed_volume(v, f)
    exact = 2 * np.pi**2 * R * r**2
    assert 0.97 * exact < vol < exact
    # Outward: the normal points away from the tube's core circle.
    c = v[f].mean(axis=1)
    core = np.stack([c[:, 0], c[:, 1], np.zeros(len(c))], axis=1)
    core *= R / np.linalg.norm(core, axis=1, keepdims=True)
    assert np.all(np.einsum("ij,ij->i", face_normals(v, f), c - core) > 0)


def test_torus_euler_characteristic():
    v, f = torus(2.0, 0.5, 24, 12)
    edges = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    assert len(v) - len(edges) + len(f) == 0


@pytest.mark.parametrize("tri", ["biased", "symmetric"])
def test_grid_counts_and_orientation(tri):
    nx, ny, h = 7, 5, 0.25
    v, f = grid(nx, ny, h, tri)
    assert v.shape == (nx * ny, 3) and f.shape == (2 * (nx - 1) * (ny - 1), 3)
    assert np.all(v[:, 2] == 0)
    np.testing.assert_allclose(v.min(axis=0), [0, 0, 0])
    np.testing.assert_allclose(v.max(axis=0), [(nx - 1) * h, (ny - 1) * h, 0])
    np.testing.assert_allclose(v[3 * nx + 2], [2 * h, 3 * h, 0])   # x varies fastest
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    np.testing.assert_allclose(n[:, 2], h * h)                      # CCW from +z, all area h^2/2
    assert np.all(n[:, :2] == 0)


def diagonals(v, f):
    """Per face, the direction of its hypotenuse: +1 along (1,1), -1 along (1,-1)."""
    p = v[f]
    e = p[:, [1, 2, 0]] - p
    longest = e[np.arange(len(f)), np.argmax(np.linalg.norm(e, axis=2), axis=1)]
    return np.sign(longest[:, 0] * longest[:, 1])


def test_grid_biased_has_one_diagonal():
    v, f = grid(6, 6, 1.0, "biased")
    assert np.all(diagonals(v, f) == 1)


def _edge_set(f):
    return {tuple(sorted(e)) for e in np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]).tolist()}


def test_grid_symmetric_checkerboard():
    nx = ny = 7
    v, f = grid(nx, ny, 1.0, "symmetric")
    d = diagonals(v, f).reshape(ny - 1, nx - 1, 2)
    assert np.all(d[..., 0] == d[..., 1])
    j, i = np.mgrid[0 : ny - 1, 0 : nx - 1]
    np.testing.assert_array_equal(d[..., 0], np.where((i + j) % 2 == 0, 1, -1))
    # Interior valences alternate 8 and 4: the 4-8 ("union jack") mesh.
    edges = np.array(sorted(_edge_set(f)))
    valence = np.bincount(edges.ravel(), minlength=len(v)).reshape(ny, nx)
    jj, ii = np.mgrid[1 : ny - 1, 1 : nx - 1]
    np.testing.assert_array_equal(valence[1:-1, 1:-1], np.where((ii + jj) % 2 == 0, 8, 4))


def _image(nx, ny, mapping):
    """Vertex index map of a symmetry of the square grid given on (i, j)."""
    k = np.arange(nx * ny)
    i, j = mapping(k % nx, k // nx)
    return j * nx + i


@pytest.mark.parametrize(
    "name, mapping",
    [
        ("quarter turn", lambda i, j: (6 - j, i)),
        ("mirror x", lambda i, j: (6 - i, j)),
        ("transpose", lambda i, j: (j, i)),
    ],
)
def test_grid_symmetric_is_symmetric_biased_is_not(name, mapping):
    # With an odd number of vertices per side the centre is a vertex, and the
    # checkerboard mesh maps onto itself under the square's symmetries.
    for tri, invariant in [("symmetric", True), ("biased", name == "transpose")]:
        _, f = grid(7, 7, 1.0, tri)
        perm = _image(7, 7, mapping)
        assert (_edge_set(perm[f]) == _edge_set(f)) is invariant, (tri, name)


def test_bad_arguments():
    with pytest.raises(UsageError):
        icosphere(-1)
    with pytest.raises(UsageError):
        torus(1.0, 1.5, 10, 10)
    with pytest.raises(UsageError):
        grid(1, 5)
    with pytest.raises(UsageError):
        grid(4, 4, triangulation="crisscross")
