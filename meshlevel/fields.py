"""The fields being smoothed, whatever the backend: which ones, their statistics, and how a field's
kind splits it into the channels a flow advances.

check_choice(parameter, value, choices)      a choice among vocabulary's, or ParameterError
select_fields(fields, names, ...) -> names   present and finite, or a one-line error
refuse_labels(surface, names)                label fields are keys, not numbers
field_stats(values) -> dict                  min, max, mean, std, channels (reports)
chromaticity_project(U) -> U                 colours onto the unit sphere (thesis §6.2.2)
smooth_by_kind(U, kind, flow, color_mode, run) -> (R, info)
    One field through a backend's ``run``: colours as brightness and
    chromaticity, heat's channels in blocks, the nonlinear flows' frames
    independent or coupled.

Both backends (meshlevel.smooth on meshes, meshlevel.smooth_levelset on level
sets) and volume smoothing stand on this module; it stands on neither.

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006 (§6.2.2: colour as brightness and chromaticity).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .errors import DataError, ParameterError, UsageError
from .flows import Flow
from .geometry.surface import Surface

__all__ = ["CHANNEL_BLOCK", "check_choice", "chromaticity_project", "field_stats", "merge_block_infos",
           "refuse_labels", "select_fields", "smooth_by_kind"]


def check_choice(parameter: str, value: str, choices: Sequence[str]) -> None:
    """Refuse (ParameterError naming ``parameter``) a ``value`` not among ``choices`` (vocabulary)."""
    if value not in choices:
        raise ParameterError(parameter, f"must be one of {', '.join(choices)}, got {value!r}")


def select_fields(fields: dict, names, where: str, nodes: str, hint: str) -> list[str]:
    """The fields to smooth (all if none named), checked present and finite.

    ``where`` names the container in messages ("the input", "the level set"),
    ``nodes`` its nodes ("vertices", "band voxels"), ``hint`` how to add a field.
    """
    names = list(names) if names else list(fields)
    if not names:
        raise UsageError(f"{where} carries no fields: {hint}")
    for name in names:
        if name not in fields:
            raise UsageError(f"no field '{name}' in {where} (fields: {', '.join(fields) or 'none'})")
        v = fields[name]
        bad = ~np.all(np.isfinite(v.reshape(v.shape[0], -1)), axis=1)
        if bad.any():
            nan = "; NaN as no data: --missing nan" if nodes == "vertices" and np.isnan(v).any() else ""
            raise DataError(f"field '{name}' has NaN or inf values at {int(bad.sum())} of {v.shape[0]} {nodes}{nan}")
    return names


def refuse_labels(surface: Surface, names: Sequence[str]) -> None:
    """Refuse (DataError) to smooth a label field (kind "label": the integer keys of a label table,
    ``.label.gii`` or ``.annot``): a flow would mix keys into fractions that name no label."""
    for name in names:
        if name in surface.fields and surface.kind(name) == "label":
            raise DataError(f"field '{name}' holds labels (the integer keys of a label table): smoothing would "
                            "mix keys into values that name no label")


#: Values field_stats squares at a time.
STATS_SLAB = 1 << 16


def field_stats(values: np.ndarray) -> dict:
    """min, max, mean, std and the channel count of (#N,) or (#N, C) values, for reports."""
    v = values.reshape(values.shape[0], -1)
    mean = float(v.mean(dtype=np.float64)) if v.size else None
    std = None
    if v.size:  # the squared deviations a slab of rows at a time (in float64): no temporary as large as the data
        rows = max(1, STATS_SLAB // max(1, v.shape[1]))
        ss = sum(float(np.square(np.asarray(v[a:a + rows], dtype=np.float64) - mean).sum())
                 for a in range(0, v.shape[0], rows))
        std = math.sqrt(ss / v.size)
    return {
        "min": float(v.min()) if v.size else None,
        "max": float(v.max()) if v.size else None,
        "mean": mean,
        "std": std,
        "channels": int(v.shape[1]),
    }


def chromaticity_project(U: np.ndarray) -> np.ndarray:
    """Each row of the (#N, C) colours U scaled onto the unit sphere (its chromaticity).

    Rows of norm ≤ 1e-12 (black) have no direction: they become grey,
    (1, …, 1)/√C. Used after every step of the chromaticity flow
    (thesis §6.2.2), on both backends.
    """
    r = np.linalg.norm(U, axis=1, keepdims=True)
    grey = np.full((1, U.shape[1]), 1.0 / math.sqrt(U.shape[1]))
    return np.where(r > 1e-12, U / np.where(r > 1e-12, r, 1.0), grey)


#: Channels a linear flow advances at once (smooth_by_kind); more are taken in blocks of this many.
CHANNEL_BLOCK = 32


def merge_block_infos(infos: list[dict]) -> dict:
    """One integrator report for a field advanced in blocks of channels: the first block's, with the
    per-channel masses of every block, the seconds summed and the number of blocks."""
    info = dict(infos[0])
    if isinstance(info.get("mass"), dict):
        mass = dict(info["mass"])
        for key in ("before", "after"):
            if isinstance(mass.get(key), list):
                mass[key] = [x for i in infos for x in i["mass"][key]]
        info["mass"] = mass
    if "seconds" in info:
        info["seconds"] = float(sum(i.get("seconds", 0.0) for i in infos))
    info["channel_blocks"] = len(infos)
    return info


def smooth_by_kind(U: np.ndarray, kind: str, flow: Flow, color_mode: str, run,
                   block_dtype: type = np.float64) -> tuple[np.ndarray, dict]:
    """Run a backend over one field's channels as its kind asks; shared by both backends.

    ``run(data (N, C), flow, renorm) -> (result, info)`` advances data with the
    backend's discretization; ``renorm`` asks it to renormalize onto the unit
    sphere after every step (chromaticity). Colours: coupled channels, or
    brightness |RGB| (scalar) and chromaticity RGB/|RGB|. A nonlinear flow
    runs channel by channel where the channels are independent (``flow.coupled``
    False, or None on a field of kind "frames": each frame of a time series its
    own conductance), on all channels at once otherwise (one metric); the
    info's "channels" says which. RGB results are clipped to [0, 1].
    ``block_dtype``: the dtype of a linear flow's result when its channels are
    taken in blocks (np.float32 for a run kept in float32, TimeSpec.precision:
    each block is rounded once, after its own result check).
    """
    coupled = flow.coupled if flow.coupled is not None else kind != "frames"
    if kind == "rgb" and color_mode == "chromaticity" and U.shape[1] > 1:
        b_new, info_b = run(np.linalg.norm(U, axis=1, keepdims=True), flow, False)
        c_new, info_c = run(chromaticity_project(U), flow, True)
        R, info = np.clip(b_new, 0, None) * c_new, {"brightness": info_b, "chromaticity": info_c}
    elif flow.linear and U.shape[1] > CHANNEL_BLOCK:
        # heat's channels never interact: blocks of them, so that the series' working set is four blocks
        # (not four copies of a whole time series) and each block's arrays stay in cache
        # (the result is filled block by block: no list of block results beside the whole)
        R, infos = np.empty(U.shape, dtype=block_dtype), []
        for a in range(0, U.shape[1], CHANNEL_BLOCK):
            R[:, a:a + CHANNEL_BLOCK], block_info = run(U[:, a:a + CHANNEL_BLOCK], flow, False)
            infos.append(block_info)
        info = merge_block_infos(infos)
    elif U.shape[1] > 1 and not coupled and not flow.linear:
        scalar = replace(flow, coupled=False)
        cols = [run(U[:, [c]], scalar, False) for c in range(U.shape[1])]
        R, info = np.concatenate([c[0] for c in cols], axis=1), {**cols[-1][1], "channels": "independent"}
    else:
        R, info = run(U, flow if flow.coupled is not None else replace(flow, coupled=True), False)
        if U.shape[1] > 1 and not flow.linear:
            info = {**info, "channels": "coupled"}
    if kind == "rgb":
        R = np.clip(R, 0.0, 1.0)
    return R, info
