"""What the experiments share: images on surfaces, flows run in chained chunks, and their pictures.

image_on_uv(image, uv)               sample a 2-D image at (#V, 2) coordinates in [0, 1)²
smooth_mesh(V, F, U, flow, time)     the explicit backend (meshlevel.smooth.smooth_surface)
smooth_implicit(V, F, U, flow, time, grid)   the implicit backend (mesh → level set → vertices)
sweep(step, U0, times, measure)      the flow run to increasing times, measured at each
pick(rows, key, flat_key, target)    the row of the best PSNR, and the first at the target flat std
picture(path, panels, ...)           meshlevel.render's PNG, checked to stay ≤ 300 kB
result(...)                          the dict every experiment returns to run.py

Times are in world units² (heat: σ² = 2t), with meshes scaled so that
their mean edge is 1 (a pixel) and images on the 0–255 scale: the
thesis's units, in which its β values are given.
"""

from __future__ import annotations

import os
import time as _time
from collections.abc import Callable, Sequence

import numpy as np
from scipy import ndimage

from meshlevel.flows import Flow
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.render import Panel, render_png
from meshlevel.surface import Surface

MAX_PNG_BYTES = 300_000
NOISE_SIGMA = 40.0
SEED = 0


def image_on_uv(image: np.ndarray, uv: np.ndarray, wrap: bool = False) -> np.ndarray:
    """Bilinear samples of a 2-D image (rows × cols) at uv in [0, 1]² (u along columns, v down the rows)."""
    img = np.asarray(image, dtype=np.float64)
    rows = uv[:, 1] * (img.shape[0] - (0 if wrap else 1))
    cols = uv[:, 0] * (img.shape[1] - (0 if wrap else 1))
    return ndimage.map_coordinates(img, [rows, cols], order=1, mode="grid-wrap" if wrap else "nearest")


def add_noise(U: np.ndarray, sigma: float = NOISE_SIGMA, seed: int = SEED) -> np.ndarray:
    """U plus Gaussian noise of std ``sigma`` (seeded; not clipped, as in the thesis)."""
    return U + np.random.default_rng(seed).normal(0.0, sigma, np.shape(U))


def mean_edge(V: np.ndarray, F: np.ndarray) -> float:
    """Mean length of the mesh's edges (each face's three sides, shared edges counted twice)."""
    e = np.concatenate([V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 1]], V[F[:, 0]] - V[F[:, 2]]])
    return float(np.linalg.norm(e, axis=1).mean())


def smooth_mesh(V: np.ndarray, F: np.ndarray, U: np.ndarray, flow: Flow, time: float,
                operator: str = "cotan", color_mode: str = "coupled", kind: str | None = None) -> np.ndarray:
    """U (#V,) or (#V, C) smoothed on the mesh for ``time`` by the explicit backend."""
    s = Surface(V, F)
    s.add_field("u", U, kind=kind)
    from meshlevel.smooth import smooth_surface

    out, _ = smooth_surface(s, ["u"], flow, TimeSpec(time=time), operator=operator, color_mode=color_mode)
    return out.fields["u"].reshape(np.shape(U))


def smooth_implicit(V: np.ndarray, F: np.ndarray, U: np.ndarray, flow: Flow, time: float, grid: GridSpec,
                    scheme: str = "closest-point", color_mode: str = "coupled",
                    kind: str | None = None) -> np.ndarray:
    """U smoothed on the mesh's level set for ``time`` (closest-point or projection scheme), read at the vertices."""
    from meshlevel.chain import smooth_surface_implicit

    s = Surface(V, F)
    s.add_field("u", U, kind=kind)
    out, _ = smooth_surface_implicit(s, ["u"], flow, TimeSpec(time=time), grid, scheme=scheme,
                                     color_mode=color_mode)
    return out.fields["u"].reshape(np.shape(U))


def sweep(step: Callable[[np.ndarray, float], np.ndarray], U0: np.ndarray, times: Sequence[float],
          measure: Callable[[np.ndarray], dict]) -> tuple[list[dict], dict]:
    """Run a flow to each of the increasing ``times`` (each chunk from the previous result) and measure.

    ``step(U, dt)`` advances U by dt. The flows are autonomous, so chaining chunks gives the solution
    at the cumulative times (up to the integrator's restart at each chunk). Returns the rows (each
    ``measure(U)`` plus "time") and the fields at each time (time → U).
    """
    rows, fields = [], {}
    U, t = np.array(U0, dtype=np.float64), 0.0
    for T in times:
        U = step(U, T - t)
        t = T
        row = measure(U)
        row["time"] = float(T)
        rows.append(row)
        fields[float(T)] = U
    return rows, fields


def pick(rows: list[dict], flat_key: str, target: float, key: str = "psnr") -> tuple[dict, dict | None]:
    """(the row of the largest ``key``, the first row whose ``flat_key`` ≤ target, or None if none reaches it)."""
    best = max(rows, key=lambda r: r[key])
    equal = next((r for r in rows if r[flat_key] <= target), None)
    return best, equal


def geometric_times(t_max: float, n: int, ratio: float = 300.0) -> list[float]:
    """n times from t_max / ratio to t_max, evenly spaced in log."""
    return [float(x) for x in np.geomspace(t_max / ratio, t_max, n)]


def picture(path: str, panels: Sequence[Panel], **options) -> str:
    """Render panels to a PNG with meshlevel.render (size 300 px high per row unless given); returns the name.

    A file over MAX_PNG_BYTES (the repository keeps its pictures small) is drawn again 15 % smaller,
    up to six times; then RuntimeError.
    """
    options.setdefault("size", (min(300 * len(panels), 1500), 320))
    for _ in range(6):  # the size scaled down until the file fits
        render_png(path, panels, **options)
        n = os.path.getsize(path)
        if n <= MAX_PNG_BYTES:
            return os.path.basename(path)
        w, h = options["size"]
        options["size"] = (int(w * 0.85), int(h * 0.85))
    raise RuntimeError(f"{path} is {n} bytes, over {MAX_PNG_BYTES}")


class Clock:
    """Wall-clock seconds since construction (perf_counter)."""

    def __init__(self) -> None:
        self.t0 = _time.perf_counter()

    def __call__(self) -> float:
        return _time.perf_counter() - self.t0


def result(name: str, *, title: str, thesis: str, setup: str, claim: str, columns: Sequence[str],
           rows: Sequence[Sequence], verdict: str, why: str, pictures: Sequence[str] = (),
           conventions: str = "", numbers: dict | None = None, tables: Sequence[dict] = ()) -> dict:
    """The record run.py writes (results.json, table.md) and summarizes in experiments/README.md.

    ``verdict`` is one of "holds", "does not hold", "partly holds", "cannot be tested here"; ``why``
    states the rule that produced it from the numbers. Extra tables are dicts with "title", "columns", "rows".
    """
    assert verdict in ("holds", "does not hold", "partly holds", "cannot be tested here"), verdict
    return {"name": name, "title": title, "thesis": thesis, "setup": setup, "claim": claim,
            "conventions": conventions, "columns": list(columns), "rows": [list(r) for r in rows],
            "tables": list(tables), "verdict": verdict, "why": why, "pictures": list(pictures),
            "numbers": numbers or {}}


class BandRun:
    """A mesh's level set built once, a flow stepped on its band, values read back at the mesh's vertices.

    ``BandRun(V, F, U, grid)`` converts (meshlevel.convert.pipeline.mesh_to_levelset, the field
    carried into the band by closest-point extension); ``step(B, flow, dt)`` smooths band values B
    (#B,) or (#B, C) for dt (meshlevel.smooth_levelset.smooth_levelset); ``at_vertices(B)`` samples
    them at the vertices with the tricubic interpolation the closest-point scheme uses.
    """

    def __init__(self, V: np.ndarray, F: np.ndarray, U: np.ndarray, grid: GridSpec, kind: str | None = None,
                 scheme: str = "closest-point", color_mode: str = "coupled") -> None:
        from meshlevel.convert.pipeline import mesh_to_levelset
        from meshlevel.implicit.closest_point import interpolation_matrix

        self.V, self.F, self.scheme, self.color_mode, self.kind = V, F, scheme, color_mode, kind
        s = Surface(V, F)
        s.add_field("u", U, kind=kind)
        clock = Clock()
        self.ls, self.report = mesh_to_levelset(s, ["u"], grid.with_band(5.0))
        self.convert_seconds = clock()
        self.W = interpolation_matrix(self.ls, V, order=3)
        self.B0 = self.ls.fields["u"]

    @property
    def n_band(self) -> int:
        return int(self.ls.n_band)

    def step(self, B: np.ndarray, flow: Flow, dt: float, timing: TimeSpec | None = None) -> np.ndarray:
        from meshlevel.smooth_levelset import smooth_levelset

        self.ls.fields["u"] = B
        if self.kind:
            self.ls.kinds["u"] = self.kind
        out, self.last = smooth_levelset(self.ls, ["u"], flow, timing or TimeSpec(time=dt), scheme=self.scheme,
                                         color_mode=self.color_mode, vertices=self.V, faces=self.F)
        return out.fields["u"]

    def at_vertices(self, B: np.ndarray) -> np.ndarray:
        return self.W @ B


def denoise_rows(step: Callable[[np.ndarray, Flow, float], np.ndarray], read: Callable[[np.ndarray], np.ndarray],
                 noisy: np.ndarray, clean_v: np.ndarray, faces: np.ndarray, flows: Sequence[tuple[str, Flow, float]],
                 masks: dict, target: float, n_times: int) -> tuple[list[list], dict]:
    """The denoising table: for each (label, flow, t_max), its best-PSNR time and its equal-noise time.

    ``step(X, flow, dt)`` advances the data X (vertex or band values) and ``read(X)`` gives them at the
    vertices, where they are measured against ``clean_v``. ``masks``: "flat" (clean constant or smooth: the
    stopping rule reads the std of u − clean there), "edge" (two rings around the true edges), optionally
    "ramp" (a smooth ramp).
    Returns rows [label, t_best, PSNR, edge RMSE, plateau, TV excess, t_eq, PSNR, edge RMSE, plateau]
    and label → (field at the best time, field at equal noise or None) at the vertices.
    """
    from metrics import edge_rmse, flat_std, plateau_fraction, psnr, tv_excess

    ramp = masks.get("ramp")

    def measure(X):
        u = read(X)
        r = {"psnr": psnr(u, clean_v), "edge": edge_rmse(u, clean_v, masks["edge"]),
             "flat_std": flat_std(u - clean_v, masks["flat"])}
        if ramp is not None:
            r["plateau"] = plateau_fraction(u, clean_v, faces, ramp)
            r["tvx"] = tv_excess(u, clean_v, faces, ramp)
        else:
            r["plateau"] = r["tvx"] = float("nan")
        return r

    r0 = measure(noisy)
    rows = [["noisy", 0.0, r0["psnr"], r0["edge"], r0["plateau"], r0["tvx"], 0.0, r0["psnr"], r0["edge"],
             r0["plateau"]]]
    fields = {"noisy": (read(noisy), read(noisy))}
    for label, flow, t_max in flows:
        rs, fs = sweep(lambda X, dt, fl=flow: step(X, fl, dt), noisy, geometric_times(t_max, n_times), measure)
        best, eq = pick(rs, "flat_std", target)
        nan = float("nan")
        rows.append([label, best["time"], best["psnr"], best["edge"], best["plateau"], best["tvx"],
                     eq["time"] if eq else nan, eq["psnr"] if eq else nan, eq["edge"] if eq else nan,
                     eq["plateau"] if eq else nan])
        fields[label] = (read(fs[best["time"]]), read(fs[eq["time"]]) if eq else None)
    return rows, fields


DENOISE_COLUMNS = ["flow", "best t", "PSNR (dB)", "edge RMSE", "plateau share", "TV excess",
                   "equal-noise t", "PSNR (dB)", "edge RMSE", "plateau share"]


def intermediate_beats(rows: list[list], middle: str, others: Sequence[str], col: int = 7) -> tuple[bool, str]:
    """Whether row ``middle`` has the highest value in column ``col`` (equal-noise PSNR by default) among
    itself and ``others`` (a missing value loses); and the comparison as text."""
    by = {r[0]: r for r in rows}
    m = by[middle][col]
    parts, ok = [], m == m
    for o in others:
        v = by[o][col]
        ok = ok and (v != v or m >= v)
        parts.append(f"{o}: {v:.2f}")
    return bool(ok), f"{middle}: {m:.2f} vs " + ", ".join(parts)


def image_masks(F: np.ndarray, clean: np.ndarray, jump: float = 30.0, far: int = 4) -> dict:
    """Masks for denoise_rows from the clean image alone: "edge" (two rings around mesh edges where it
    jumps by more than ``jump``), "flat" and "ramp" (the vertices more than ``far`` rings from any such edge:
    the smooth parts, where the noise is read off u − clean and staircasing off the clean slopes)."""
    from metrics import edge_vertices, ring_mask

    n = len(clean)
    e = edge_vertices(F, clean, jump)
    smooth = ~ring_mask(F, n, e, far)
    return {"edge": ring_mask(F, n, e, 2), "flat": smooth, "ramp": smooth}


def standard_flows(t_heat: float, betas: Sequence[float], g: float = 40.0, cap: float = 6.0,
                   t_tv: float | None = None) -> list[tuple[str, Flow, float]]:
    """(label, flow, t_max): heat to t_heat, Beltrami β to t_heat·min(1 + (gβ)², cap) (Beltrami slows by
    about 1 + β²|∇u|² where the noise's gradient is g), TV ε = 1 to ``t_tv`` (default 6 t_heat)."""
    flows = [("heat", Flow("heat"), t_heat)]
    flows += [(f"Beltrami β = {b:g}", Flow("beltrami", beta=b), t_heat * min(1 + (g * b) ** 2, cap)) for b in betas]
    flows.append(("TV ε = 1", Flow("tv", epsilon=1.0), t_tv or cap * t_heat))
    return flows


def middle_beta_verdict(rows: list[list], middle: str, heat: str, tv: str, stop: str) -> tuple[str, str]:
    """The verdict on "an intermediate β denoises like heat, keeps edges, and does not staircase like TV".

    At equal noise (``stop`` describes the rule), the row ``middle`` must have (a) the highest PSNR of
    heat, middle and TV, (b) an edge error ≤ heat's and (c) a plateau share ≤ TV's: "holds" if all three,
    "partly holds" if one or two, "does not hold" if none. Returns (verdict, why).
    """
    ok_a, text_a = intermediate_beats(rows, middle, [heat, tv])
    by = {r[0]: r for r in rows}
    m, h, t = by[middle], by[heat], by[tv]
    ok_b = m[8] == m[8] and (h[8] != h[8] or m[8] <= h[8])
    ok_c = m[9] == m[9] and (t[9] != t[9] or m[9] <= t[9])
    n = sum([ok_a, ok_b, ok_c])
    verdict = "holds" if n == 3 else ("does not hold" if n == 0 else "partly holds")
    yes = {True: "yes", False: "no"}
    why = (f"Rule: at equal noise ({stop}), {middle} must have (a) the highest PSNR of heat, it and TV, (b) an edge "
           f"error ≤ heat's and (c) a plateau share ≤ TV's; holds if all three, partly if one or two. "
           f"(a) {yes[ok_a]} ({text_a}); (b) {yes[ok_b]} ({m[8]:.1f} vs {h[8]:.1f}); "
           f"(c) {yes[ok_c]} ({m[9]:.3f} vs {t[9]:.3f}).")
    return verdict, why
