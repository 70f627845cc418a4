"""Reading a command's inputs: the mesh with its side-car fields, and a vertex region."""

from __future__ import annotations

import os

import numpy as np

from meshlevel.errors import DataError
from meshlevel.io import (
    OutputPlan,
    check_input_file,
    drop_suffix,
    read_field,
    read_field_and_header,
    read_surface,
    referenced_files,
)
from meshlevel.io.freesurfer import read_label


def field_name_from_path(path: str) -> str:
    """A field's default name: the file's name without its data suffix (``lh.thickness.mgh`` → ``lh.thickness``)."""
    return drop_suffix(os.path.basename(path)) or "field"


def parse_field_file(spec: str) -> tuple[str, str]:
    """``NAME=FILE`` or ``FILE`` → (name, path). A file whose own name contains ``=`` is taken whole."""
    name, sep, path = spec.partition("=")
    if not sep or not name or os.path.exists(spec):
        return field_name_from_path(spec), spec
    return name, path


def field_file_paths(field_files: tuple[str, ...]) -> list[str]:
    """The paths of ``--field-file`` specs (what the command reads)."""
    return [parse_field_file(s)[1] for s in field_files]


def command_plan(inputs: list[str], field_files: tuple[str, ...] = (), reads: dict | None = None,
                 writes: dict | None = None):
    """The checked OutputPlan of a command: its INPUTs, the paths of its ``--field-file`` specs and
    the other files it reads (``reads``: label → path or None), each with the files reading it
    opens (meshlevel.io.referenced_files: GIfTI external data, glTF buffers, a NIfTI level set's
    field volumes), against what it writes (``writes``: label → path or None). A late signal is
    discarded: the command has succeeded."""
    import click

    plan = OutputPlan(late_signals="discard")
    ctx = click.get_current_context(silent=True)
    if ctx is not None:  # main's error handling asks whether the outputs were committed
        ctx.find_root().meta.setdefault("output_plans", []).append(plan)
    # A NIfTI INPUT is a level set (with its field volumes) except under smooth --surface (volume
    # data, one file); a NIfTI named by another option (--like) is a grid: one file.
    levelset_input = not (ctx is not None and ctx.params.get("surface_path"))

    def read(label: str, p: str | None, levelset: bool = False) -> None:
        if p is None:
            return
        plan.read(label, p)
        for other in referenced_files(p, volume_data=not levelset):
            plan.read(f"{label}'s referenced file", other)

    for p in inputs:
        read("INPUT", p, levelset_input)
    for p in field_file_paths(field_files):
        read("--field-file", p)
    for label, p in (reads or {}).items():
        read(label, p)
    for label, p in (writes or {}).items():
        plan.write(label, p)
    plan.check()
    return plan


def load_surface(path: str, field_files: tuple[str, ...]):
    """The mesh of ``path`` with each side-car field attached; returns (Surface, names added)."""

    surface = read_surface(path)
    added = []
    for spec in field_files:
        name, fpath = parse_field_file(spec)
        values, header = read_field_and_header(fpath, n_vertices=surface.n_vertices)
        labels = (header is not None and header.labels) or fpath.lower().endswith((".annot", ".label.gii",
                                                                                  ".label.gii.gz"))
        # several columns of a data file are frames (a time series): under a nonlinear flow each its own
        frames = values.ndim == 2 and values.shape[1] > 1
        surface.add_field(name, values, kind="label" if labels else ("frames" if frames else None))
        if header is not None:
            surface.headers[name] = header  # written back onto a data OUTPUT of the same format
        added.append(name)
    return surface, added


def read_region(path: str | None, n_vertices: int) -> np.ndarray | None:
    """Vertex indices from a file of indices or a 0/1 mask of ``n_vertices`` values (None → None)."""
    if path is None:
        return None

    r = np.asarray(read_field(path)).ravel()
    if r.size == n_vertices and np.isin(r, (0, 1)).all() and n_vertices > 2:
        return np.flatnonzero(r)
    if not np.all(r == np.round(r)):
        raise DataError(f"--region {path}: expected vertex indices (integers) or a 0/1 mask of {n_vertices} values")
    r = r.astype(np.int64)
    if r.size and (r.min() < 0 or r.max() >= n_vertices):
        raise DataError(f"--region {path} lists vertex indices outside 0..{n_vertices - 1}")
    return r


def read_roi(path: str, n_vertices: int) -> np.ndarray:
    """The (#V,) bool mask of ``--roi``: a FreeSurfer label file (``lh.cortex.label``: its vertices), a
    map of one value per vertex in any field format (nonzero: inside), or a list of vertex indices."""

    check_input_file(path)
    if path.lower().endswith(".label"):
        index = read_label(path)
    else:
        r = np.asarray(read_field(path), dtype=np.float64)
        if r.ndim == 2 and r.shape[1] != 1 and r.shape[0] == n_vertices:
            raise DataError(f"--roi {path}: {r.shape[1]} columns; a region is one value per vertex")
        r = r.reshape(-1)
        if not np.all(np.isfinite(r)):
            raise DataError(f"--roi {path}: NaN or inf values; a region is 0/1 (or nonzero) per vertex, or indices")
        if r.size == n_vertices:
            return r != 0
        if not np.all(r == np.round(r)) or (r.size > 2 and np.isin(r, (0, 1)).all()):
            # a map (fractions, or 0/1 flags), not indices: of another mesh
            raise DataError(f"--roi {path} has {r.size} values but the mesh has {n_vertices} vertices")
        index = r.astype(np.int64)
    if index.size and (index.min() < 0 or index.max() >= n_vertices):
        raise DataError(f"--roi {path} names vertices outside 0..{n_vertices - 1} (a region of another mesh?)")
    mask = np.zeros(n_vertices, dtype=bool)
    mask[index] = True
    return mask
