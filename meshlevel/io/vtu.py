"""VTK XML UnstructuredGrid (``.vtu``), read only, through meshio.

read_vtu(path) -> Surface
    The surface cells (triangles, quads and polygons fan-triangulated;
    vertices, lines and volume cells are not surface and are left out: a
    tetrahedral mesh reads as a point cloud of its nodes) and every point-data
    array as a per-vertex field: one component a scalar, three a vector (a
    colour when named ``rgb``/``RGB``/``Colors`` and of 8-bit values), any other
    count ``C`` a (#V, C) field.

Simulation codes (FEniCS, deal.II, OpenFOAM's foamToVTK, ParaView) write it.
meshio (``pip install 'meshlevel[formats]'``) is imported when a file is read,
so that the other formats do not pay for it.

Known bugs / limitations
    Cell data are not read (meshlevel smooths per-vertex data only); a
    file holding several pieces is read as meshio reads it (the pieces
    merged).

References
----------
VTK file formats, "XML File Formats: UnstructuredGrid"
(https://docs.vtk.org/en/latest/design_documents/VTKFileFormats.html).
"""

from __future__ import annotations

import contextlib
import io

import numpy as np

from ..errors import UsageError
from ..geometry.surface import Surface
from ._common import as_field, fan_triangulate

__all__ = ["read_vtu"]

#: Point-data names meshlevel reads as colours (with 8-bit values, scaled to [0, 1]).
COLOUR_NAMES = ("rgb", "colors", "colours", "rgba")


def read_vtu(path: str) -> Surface:
    """Read a VTK XML UnstructuredGrid file (module header).

    Parameters
    ----------
    path : str, a ``.vtu`` file

    Returns
    -------
    Surface
        vertices (#V, 3) float64, faces (#F, 3) int64 (polygons fan-triangulated, #F may be 0),
        one field per point-data array (float64; 8-bit colours as rgb in [0, 1]).

    Raises UsageError when meshio is not installed; anything meshio raises on a bad file is
    the caller's DataError (meshlevel.io.read_surface).
    """
    try:
        import meshio  # optional (the formats extra): imported only when a .vtu is read
    except ImportError:
        raise UsageError(f"reading {path} needs meshio: pip install 'meshlevel[formats]'") from None
    said = io.StringIO()
    try:
        with contextlib.redirect_stderr(said), contextlib.redirect_stdout(said):
            mesh = meshio.read(path, file_format="vtu")
    except SystemExit:  # meshio ends the process on some damaged files: their message is its last line
        lines = said.getvalue().strip().splitlines()
        raise ValueError(lines[-1] if lines else "meshio could not parse it") from None
    points = np.asarray(mesh.points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise ValueError(f"points of shape {points.shape}")
    if points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    faces = [np.zeros((0, 3), dtype=np.int64)]
    for block in mesh.cells:
        data = np.asarray(block.data, dtype=np.int64)
        if block.type == "triangle":
            faces.append(data.reshape(-1, 3))
        elif block.type in ("quad", "polygon") or block.type.startswith("polygon"):
            data = data.reshape(len(data), -1)
            faces.append(fan_triangulate(np.full(len(data), data.shape[1]), data.ravel()))
    surface = Surface(points, np.concatenate(faces))
    for name, values in mesh.point_data.items():
        values = np.asarray(values)
        colour = name.lower() in COLOUR_NAMES and values.dtype == np.uint8 and values.ndim == 2
        if colour:
            surface.add_field("rgb", values[:, :3].astype(np.float64) / 255.0, "rgb")
        else:
            surface.add_field(name, as_field(values.reshape(len(values), -1)))
    return surface
