"""Meshes as they come from scanners and CAD exports, through every command.

For each mesh of tests/realworld_meshes.py (overlapping closed parts, a non-manifold open shell,
duplicated poles, needles, interior faces, a thin plate, a part through itself, several components
with debris, a crack, obtuse triangles):

* ``info`` answers;
* ``convert`` to a level set: every band voxel's sign agrees with libigl's generalized winding
  number (inside where |w| > 1/2: the union of overlapping parts), beyond voxels within round-off
  of the surface;
* ``convert`` back: closed wherever the input was closed, every new vertex within a voxel of the
  input but those of the films ψ = 0 lays across its holes (within the band the winding number is ½
  there; a hole wider than the band is closed where the signs filled in beyond it meet), and the
  two-sided Hausdorff distance printed (the parts of overlapping parts inside their union, an open
  shell's rim and debris thinner than a voxel have no counterpart on ψ = 0);
* ``smooth`` with ``--backend auto``, ``explicit`` and ``implicit`` at their defaults: each runs
  (the level set takes meshes the mesh operators refuse), every value finite and inside the
  input's range (the flows' maximum principle);
* ``render`` draws it.

``pytest -s`` prints one row a mesh: mesh | route | sign method | wrong signs | range | seconds.
"""

from __future__ import annotations

import json
import time

import igl
import numpy as np
import pytest
import realworld_meshes as corpus
from helpers import run

from meshlevel.geometry.surface import Surface
from meshlevel.io import read_surface, write_surface
from meshlevel.io.levelset import read_levelset

#: Grid of the conversions checked voxel by voxel (the default grid of a small mesh is finer).
RESOLUTION = 64
#: Heat's width for the smoothing runs, as a fraction of the mesh's bounding-box diagonal.
FWHM_FRACTION = 0.05


def boundary_edges(F: np.ndarray) -> int:
    e = np.sort(np.r_[F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]], axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return int(np.count_nonzero(counts == 1))


def distances(Va, Fa, Vb, Fb) -> tuple[np.ndarray, float]:
    """(distance from each of b's vertices to mesh a, two-sided Hausdorff distance over both meshes'
    vertices), by libigl's exact point-mesh distances."""
    to_a = np.sqrt(igl.point_mesh_squared_distance(Vb, Va, Fa)[0])
    to_b = float(np.sqrt(igl.point_mesh_squared_distance(Va, Vb, Fb)[0].max()))
    return to_a, max(float(to_a.max()), to_b)


@pytest.mark.parametrize("name", list(corpus.CORPUS))
def test_mesh_through_every_command(name, tmp_path):
    build, what = corpus.CORPUS[name]
    V, F = build()
    u = corpus.field(V)
    mesh = tmp_path / f"{name}.ply"
    write_surface(Surface(V, F, {"u": u}), str(mesh))
    t0 = time.perf_counter()

    code, err = run("info", mesh)
    assert code == 0, err

    # mesh -> level set: signs against the winding number
    ls_path, rep_path = tmp_path / "ls.npz", tmp_path / "convert.json"
    code, err = run("convert", mesh, ls_path, "--field", "u", "--resolution", RESOLUTION, "--report", rep_path, "-q")
    assert code == 0, err
    rep = json.loads(rep_path.read_text())
    ls = read_levelset(str(ls_path))
    P = ls.index_to_world(ls.band_ijk())
    w = igl.winding_number(np.asarray(V, np.float64), np.asarray(F, np.int64), P)
    psi = ls.psi_band
    sure = np.abs(psi) > 1e-6 * ls.h
    wrong = int(np.count_nonzero(((np.abs(w) > 0.5) != (psi < 0)) & sure))
    assert wrong == 0, (name, wrong, rep["conversion"]["sign"])
    sign = rep["conversion"]["sign"]
    if sign["method"] == "pseudonormal" and "exact" in sign["why"]:
        assert "self_intersections" not in sign or sign.get("self_intersections", 0) == 0

    # level set -> mesh: closed where the input was, near it
    back = tmp_path / "back.ply"
    code, err = run("convert", ls_path, back, "-q")
    assert code == 0, err
    B = read_surface(str(back))
    if boundary_edges(F) == 0:
        assert boundary_edges(B.faces) == 0, name
    d_new, d = distances(np.asarray(V, float), np.asarray(F, np.int64), B.vertices, B.faces)
    # a vertex farther than a voxel from the input is on a film ψ = 0 lays across a hole, where the input
    # says neither inside nor outside: inside the band the winding number there is ½ to within its change
    # over a voxel; a hole wider than the band is closed where the signs filled in beyond the band meet
    far = d_new >= ls.h
    film = far & (d_new < (ls.band - 1) * ls.h)  # a voxel from the band's edge, where the filled signs begin
    w_film = np.abs(igl.winding_number(np.asarray(V, np.float64), np.asarray(F, np.int64), B.vertices[film]))
    assert np.all(np.abs(w_film - 0.5) < 0.1), (name, int(film.sum()), w_film.min(), w_film.max())
    beyond = int(np.count_nonzero(far & ~film))
    d_near = float(d_new[~far].max()) if np.any(~far) else 0.0

    # smoothing on every route at its defaults: runs, finite, inside the input's range
    fwhm = FWHM_FRACTION * float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    lo, hi = float(u.min()), float(u.max())
    routes = {}
    for backend in ("auto", "explicit", "implicit"):
        out, srep = tmp_path / f"s_{backend}.ply", tmp_path / f"s_{backend}.json"
        extra = ["--allow-nonmanifold"] if backend == "explicit" else []  # asked for: the mesh as it is
        code, err = run("smooth", mesh, out, "--field", "u", "--fwhm", fwhm, "--backend", backend, *extra,
                        "--report", srep, "-q")
        if backend == "explicit" and code != 0:
            # the mesh operators may refuse a mesh (a point cloud has none); auto must not
            assert code in (1, 2) and len(err.strip().splitlines()) == 1, err
            routes[backend] = "refused"
            continue
        assert code == 0, (name, backend, err)
        r = json.loads(srep.read_text())
        routes[backend] = r["backend"] + (f"/{r['operator']}" if r.get("operator") else "")
        s = read_surface(str(out)).fields["u"]
        assert np.all(np.isfinite(s))
        tol = 1e-9 * (hi - lo)
        assert s.min() >= lo - tol and s.max() <= hi + tol, (name, backend, s.min(), s.max(), lo, hi)
    assert routes["auto"] != "refused" and routes["implicit"] != "refused"

    code, err = run("render", mesh, tmp_path / "pic.png", "--field", "u", "-q")
    assert code == 0, err
    seconds = time.perf_counter() - t0
    w_range = f"|w| {w_film.min():.2f}–{w_film.max():.2f}" if film.any() else "none"
    print(f"\nrealworld: {name} | {routes['auto']} | {sign['method']} | {wrong} of {ls.n_band} | "
          f"[{lo:.3f}, {hi:.3f}] kept by auto, explicit ({routes['explicit']}), implicit | "
          f"back: new vertices within {d_near / ls.h:.2f} voxels (films {int(film.sum())}: {w_range}; "
          f"{beyond} beyond the band), Hausdorff {d:.3g} ({d / ls.h:.2f} voxels) | "
          f"{seconds:.1f} s")
