"""Writing a command's results: where smoothed fields may go, and the one-line summaries."""

from __future__ import annotations

import os

from meshlevel.errors import UsageError
from meshlevel.io import carries_fields, is_data_path, is_writable_mesh_path, mesh_format, write_field, write_surface
from meshlevel.report import input_record


def check_field_output(output: str, names: list[str], what: str = "smoothed") -> None:
    """Refuse (UsageError) an OUTPUT that would drop fields: a geometry-only mesh format, or a
    data file for several fields. Called before any work, so the refusal costs nothing."""

    check_writable(output)
    if is_data_path(output):
        if len(names) > 1:
            raise UsageError(f"{output} is a data file and holds one field; {len(names)} would be {what} "
                             f"({', '.join(names)}): pick one with --field or write a .ply or .vtk mesh")
        return
    fmt = mesh_format(output)
    if fmt is not None and names and not carries_fields(output):
        shown = ", ".join(names)
        raise UsageError(f"{output}: {fmt.upper() if fmt != 'freesurfer' else 'a FreeSurfer surface'} stores geometry "
                         f"only, so the {what} field(s) {shown} would be lost; write a .ply or .vtk mesh, or one "
                         f"field to a data file (.npy .txt .csv .func.gii .shape.gii .mgh, curv)")


def check_writable(output: str) -> None:
    """Refuse (UsageError) an OUTPUT mesh format that is read only (GLB, 3MF, DAE …), before any work."""

    if mesh_format(output) is not None and not is_writable_mesh_path(output):
        raise UsageError(f"{output}: this mesh format is read only here; write .ply or .vtk (with fields), "
                         ".obj .off .stl .surf.gii or FreeSurfer (geometry only)")


def write_result(surface, names: list[str], output: str, target: str) -> None:
    """Write the fields ``names`` of ``surface`` as OUTPUT asks, to the path ``target`` (its temporary).

    A data-file OUTPUT holds the one field, with the header of the file it was read from when the
    format is the same (a GIfTI's intents and metadata, an MGH's TR); a mesh OUTPUT the mesh with all
    its fields.
    """

    if is_data_path(output):
        write_field(surface.fields[names[0]], target, header=surface.headers.get(names[0]))
    else:
        write_surface(surface, target)


def say_fields(talk, report: dict, flow_name: str) -> None:
    """One line per smoothed field: flow, integrator, steps, time, std before and after."""
    for name, f in report["fields"].items():
        info = f["integrator"]
        info = info.get("brightness", info)
        talk.say(f"{name}: {flow_name}, {info['integrator']} order {info['order']}, {info['steps']} steps of "
                 f"dt={info['dt']:.4g} to t={info['time']:.4g}; std {f['before']['std']:.4g} -> "
                 f"{f['after']['std']:.4g}")


def input_records(paths: list[str]) -> list[dict]:
    """Path, size and SHA-256 of each input, for --report."""

    return [input_record(p) for p in paths]


def absolute(path: str) -> str:
    return os.path.abspath(path)
