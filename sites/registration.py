"""Place an AP plan on a floor map: the rigid transforms worth trying, from geometry alone.

    cands = footprint_candidates(floor_map, ap_xy)      # best first
    cands[0].apply(ap_xy)                               # (M, 2) AP positions in the map frame

An AP plan (positions in the plan's own frame, as a site survey or a building
drawing gives them) and a floor map (a laser map's frame) differ by a rotation
and an offset. Access points hang in rooms and corridors, so the right
transform puts them at or near the map's free space: ``footprint_candidates``
scores every rotation (``angle_step_deg``) and offset (``shift_step_m``) by the
share of APs within ``near_m`` of a free cell and returns the best distinct
local maxima. That narrows the search to a few hypotheses (in a long corridor:
the plan and its 180-degree flip, slid along it); which of them the recording
supports is for the filter's evidence to decide (experiments/replay.py,
``register``). Nothing here looks at ground truth.

Cost: one boolean raster at ``grid_m`` (the map's free cells, dilated by
``near_m``), then ``n_angles x n_offsets x M`` lookups, vectorised per angle:
about a second for a 20 m x 80 m map and 45 APs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deeplocnet.runtime.floormap import FloorMap

__all__ = ["Registration", "footprint_candidates", "near_free_raster"]


@dataclass(frozen=True)
class Registration:
    """``map = R(rotation) @ plan + offset`` (metres, radians), with the score that chose it."""

    rotation_rad: float
    offset: tuple[float, float]
    score: float = 0.0

    def apply(self, xy: ArrayLike) -> NDArray[np.float64]:
        p = np.asarray(xy, dtype=np.float64)
        c, s = math.cos(self.rotation_rad), math.sin(self.rotation_rad)
        rot = np.array([[c, -s], [s, c]])
        out: NDArray[np.float64] = p @ rot.T + np.asarray(self.offset)
        return out

    def moved(self, d_rotation_rad: float, d_offset: tuple[float, float], pivot: ArrayLike) -> Registration:
        """The same transform turned by ``d_rotation_rad`` about the mapped ``pivot`` and shifted."""
        piv = self.apply(np.asarray(pivot, dtype=np.float64)[None, :])[0]
        c, s = math.cos(d_rotation_rad), math.sin(d_rotation_rad)
        rot = np.array([[c, -s], [s, c]])
        off = rot @ (np.asarray(self.offset) - piv) + piv + np.asarray(d_offset)
        return Registration(self.rotation_rad + d_rotation_rad, (float(off[0]), float(off[1])))

    def to_json(self) -> dict[str, float | list[float]]:
        return {"rotation_deg": round(math.degrees(self.rotation_rad) % 360.0, 3),
                "offset_m": [round(self.offset[0], 3), round(self.offset[1], 3)],
                "score": round(self.score, 4)}


def near_free_raster(floor_map: FloorMap, near_m: float, grid_m: float
                     ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Cells of a ``grid_m`` raster (world-aligned, over the map's free box padded by ``near_m``)
    within about ``near_m`` of a free cell; returns ``(raster, lower-left corner)``."""
    lo = floor_map.bounds[0] - near_m - grid_m
    hi = floor_map.bounds[1] + near_m + grid_m
    shape = np.ceil((hi - lo) / grid_m).astype(int)
    ys, xs = np.mgrid[0:shape[1], 0:shape[0]]
    # sample each coarse cell at a few points: free if any sample is free
    near = np.zeros((shape[1], shape[0]), dtype=bool)
    hit = np.empty(xs.size, dtype=bool)
    for fx in (0.25, 0.75):
        for fy in (0.25, 0.75):
            x = (lo[0] + (xs.ravel() + fx) * grid_m).astype(np.float64)
            y = (lo[1] + (ys.ravel() + fy) * grid_m).astype(np.float64)
            floor_map.occupied_at(x, y, out=hit)
            near |= ~hit.reshape(near.shape)
    for _ in range(max(1, int(round(near_m / grid_m)))):   # dilate by near_m (4-neighbour steps)
        grown = near.copy()
        grown[1:] |= near[:-1]
        grown[:-1] |= near[1:]
        grown[:, 1:] |= near[:, :-1]
        grown[:, :-1] |= near[:, 1:]
        near = grown
    return near, lo


def footprint_candidates(
    floor_map: FloorMap, ap_xy: ArrayLike, *, near_m: float = 3.0, grid_m: float = 0.5,
    angle_step_deg: float = 2.0, shift_step_m: float = 1.0, keep: int = 6,
    min_angle_apart_deg: float = 20.0, min_shift_apart_m: float = 6.0,
) -> list[Registration]:
    """The ``keep`` best distinct transforms of ``ap_xy`` (M, 2) onto ``floor_map``, best first.

    Score: the share of APs within ``near_m`` of the map's free space. Two
    candidates are distinct when their rotations differ by ``min_angle_apart_deg``
    or their mapped AP centroids by ``min_shift_apart_m``.
    """
    aps = np.asarray(ap_xy, dtype=np.float64)
    if aps.ndim != 2 or aps.shape[1] != 2 or aps.shape[0] < 2 or not np.all(np.isfinite(aps)):
        raise ValueError(f"ap_xy has shape {aps.shape}, must be (M >= 2, 2) finite metres")
    for name, v in (("near_m", near_m), ("grid_m", grid_m), ("angle_step_deg", angle_step_deg),
                    ("shift_step_m", shift_step_m)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} == {v!r}, must be finite and > 0")
    near, lo = near_free_raster(floor_map, near_m, grid_m)
    centre = aps.mean(axis=0)
    rel = aps - centre
    box_lo, box_hi = floor_map.bounds
    cx = np.arange(box_lo[0], box_hi[0] + 1e-9, shift_step_m)
    cy = np.arange(box_lo[1], box_hi[1] + 1e-9, shift_step_m)
    gx, gy = np.meshgrid(cx, cy)
    centres = np.stack([gx.ravel(), gy.ravel()], axis=1)             # (C, 2) where the centroid goes
    angles = np.radians(np.arange(0.0, 360.0, angle_step_deg))
    scores = np.empty((angles.size, centres.shape[0]))
    rows, cols = near.shape
    for a, th in enumerate(angles):
        c, s = math.cos(th), math.sin(th)
        px = centres[:, 0, None] + (c * rel[:, 0] - s * rel[:, 1])[None, :]   # (C, M)
        py = centres[:, 1, None] + (s * rel[:, 0] + c * rel[:, 1])[None, :]
        j = np.floor((px - lo[0]) / grid_m).astype(np.intp)
        i = np.floor((py - lo[1]) / grid_m).astype(np.intp)
        inside = (i >= 0) & (i < rows) & (j >= 0) & (j < cols)
        hit = np.zeros(px.shape, dtype=bool)
        hit[inside] = near[i[inside], j[inside]]
        scores[a] = hit.mean(axis=1)
    order = np.argsort(scores, axis=None, kind="stable")[::-1]
    picked: list[tuple[float, NDArray[np.float64], float]] = []
    for flat in order:
        a, k = divmod(int(flat), centres.shape[0])
        th, cen = float(angles[a]), centres[k]
        if any(_angle_apart(th, t) < math.radians(min_angle_apart_deg)
               and float(np.hypot(*(cen - c0))) < min_shift_apart_m for t, c0, _ in picked):
            continue
        picked.append((th, cen, float(scores[a, k])))
        if len(picked) == keep:
            break
    out = []
    for th, cen, score in picked:
        c, s = math.cos(th), math.sin(th)
        off = cen - np.array([[c, -s], [s, c]]) @ centre
        out.append(Registration(th, (float(off[0]), float(off[1])), score))
    return out


def _angle_apart(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)
