"""The robot's map for the agents of :mod:`gr_drl_ros.evaluation.agents`: an inflated cost
map rasterised from a world's static obstacles, least-cost grid paths on it
(:func:`scipy.sparse.csgraph.dijkstra` over the 8-connected grid), the geodesic distance to a
goal (scikit-fmm's fast marching), and the laser's returns as points. Pure numpy/scipy; no
rclpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Optional, Sequence

import numpy as np

from sim_bridge.world_config import WorldConfig



def world_map(world) -> WorldConfig:
    """The world's static geometry as a config: its own obstacles plus those drawn at the last
    reset (a training world's random boxes and cylinders), without the moving obstacles."""
    return replace(world.cfg, boxes=tuple(world.boxes), cylinders=tuple(world.cylinders))


@dataclass
class CostMap:
    """An inflated occupancy grid: ``lethal`` cells the robot's centre must not enter, and a
    traversal cost factor >= 1 per cell (1 far from obstacles, rising near them)."""

    x0: float
    y0: float
    resolution: float
    lethal: np.ndarray  #: (H, W) bool
    cost: np.ndarray  #: (H, W) float, >= 1
    clearance: np.ndarray  #: (H, W) distance from the cell centre to the nearest obstacle, m

    @classmethod
    def from_map(cls, cfg: WorldConfig, resolution: float, inflation: float,
                 cost_scale: float = 3.0, cost_decay: float = 0.25) -> "CostMap":
        """Rasterise ``cfg``'s walls and static obstacles. A cell is lethal within ``inflation``
        of an obstacle; beyond, its cost factor is ``1 + cost_scale exp(-(d - inflation) /
        cost_decay)`` at clearance ``d`` (Nav2's inflation layer, in a factor form)."""
        from scipy import ndimage

        from gr_drl_ros.core.baselines import OccupancyGrid

        raw = OccupancyGrid.from_world(cfg, resolution, inflation=0.0)
        clearance = ndimage.distance_transform_edt(~raw.occ) * resolution
        lethal = clearance <= inflation
        cost = 1.0 + cost_scale * np.exp(-np.maximum(clearance - inflation, 0.0) / cost_decay)
        return cls(raw.x0, raw.y0, resolution, lethal, cost, clearance)

    @property
    def shape(self) -> tuple[int, int]:
        return self.lethal.shape  # type: ignore[return-value]

    def cell(self, x: float, y: float) -> tuple[int, int]:
        h, w = self.shape
        j = int(np.clip(math.floor((x - self.x0) / self.resolution), 0, w - 1))
        i = int(np.clip(math.floor((y - self.y0) / self.resolution), 0, h - 1))
        return i, j

    def centre(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        return np.stack([self.x0 + (np.asarray(j) + 0.5) * self.resolution,
                         self.y0 + (np.asarray(i) + 0.5) * self.resolution], -1)

    def cells_of(self, xy: np.ndarray, radius: float) -> np.ndarray:
        """A (H, W) mask of every cell within ``radius`` of any of the (N, 2) points."""
        from scipy import ndimage

        mask = np.zeros(self.shape, dtype=bool)
        if len(xy):
            h, w = self.shape
            j = np.floor((xy[:, 0] - self.x0) / self.resolution).astype(int)
            i = np.floor((xy[:, 1] - self.y0) / self.resolution).astype(int)
            ok = (i >= 0) & (i < h) & (j >= 0) & (j < w)
            mask[i[ok], j[ok]] = True
            r = int(math.ceil(radius / self.resolution))
            yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
            mask = ndimage.binary_dilation(mask, structure=(xx * xx + yy * yy) <= r * r)
        return mask

    def nearest_free(self, i: int, j: int, blocked: np.ndarray) -> tuple[int, int]:
        """The free cell nearest to (i, j) (itself when free)."""
        if not blocked[i, j]:
            return i, j
        fi, fj = np.nonzero(~blocked)
        if fi.size == 0:
            raise RuntimeError("the cost map has no free cell")
        k = int(np.argmin((fi - i) ** 2 + (fj - j) ** 2))
        return int(fi[k]), int(fj[k])


_MOVES = ((0, 1), (1, 0), (0, -1), (-1, 0), (1, 1), (1, -1), (-1, 1), (-1, -1))


def grid_path(cmap: CostMap, start_xy: Sequence[float], goal_xy: Sequence[float],
              extra_lethal: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
    """The least-cost path on the 8-connected grid (no corner cutting), from the cell of
    ``start_xy`` to the cell of ``goal_xy`` (each moved to the nearest free cell when lethal),
    by :func:`scipy.sparse.csgraph.dijkstra`; a step costs its length times the mean cost
    factor of its two cells.

    Returns:
        (N, 2) cell centres from start to goal, the goal itself appended; None when the goal
        cannot be reached.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    blocked = cmap.lethal if extra_lethal is None else (cmap.lethal | extra_lethal)
    h, w = cmap.shape
    si, sj = cmap.nearest_free(*cmap.cell(*start_xy), blocked)
    gi, gj = cmap.nearest_free(*cmap.cell(*goal_xy), blocked)
    free = ~blocked
    idx = np.arange(h * w).reshape(h, w)
    rows, cols, wts = [], [], []
    for di, dj in _MOVES:
        a = (slice(max(0, -di), h - max(0, di)), slice(max(0, -dj), w - max(0, dj)))
        b = (slice(max(0, di), h + min(0, di)), slice(max(0, dj), w + min(0, dj)))
        ok = free[a] & free[b]
        if di and dj:  # a diagonal step must not cut past a blocked corner
            ok &= free[b[0], a[1]] & free[a[0], b[1]]
        step = math.hypot(di, dj) * cmap.resolution
        rows.append(idx[a][ok]), cols.append(idx[b][ok])
        wts.append(step * 0.5 * (cmap.cost[a][ok] + cmap.cost[b][ok]))
    graph = coo_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(h * w, h * w)).tocsr()
    s, g = int(idx[si, sj]), int(idx[gi, gj])
    dist, pred = dijkstra(graph, directed=True, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return None
    nodes = [g]
    while nodes[-1] != s:
        nodes.append(int(pred[nodes[-1]]))
    nodes = np.array(nodes[::-1])
    path = cmap.centre(nodes // w, nodes % w)
    return np.vstack([path, np.asarray(goal_xy, dtype=float)[None, :2]])


def geodesic_field(cmap: CostMap, goal_xy: Sequence[float]) -> np.ndarray:
    """Travel distance (m) from every cell to the goal around lethal cells, by scikit-fmm's
    fast marching; lethal and unreachable cells get ``inf``."""
    import skfmm

    gi, gj = cmap.nearest_free(*cmap.cell(*goal_xy), cmap.lethal)
    phi = np.ones(cmap.shape)
    phi[gi, gj] = -1.0
    d = skfmm.distance(np.ma.MaskedArray(phi, cmap.lethal), dx=cmap.resolution)
    out = np.ma.filled(d.astype(float), np.inf)
    out[gi, gj] = 0.0
    return out


def sample_field(field: np.ndarray, cmap: CostMap, xy: np.ndarray) -> np.ndarray:
    """Value of a cell-centred field at (..., 2) positions: ``inf`` where the position's own
    cell is ``inf`` (lethal or cut off), else the bilinear blend of the finite ones among
    the four neighbouring cells."""
    h, w = field.shape
    fx = np.clip((xy[..., 0] - cmap.x0) / cmap.resolution - 0.5, 0.0, w - 1.001)
    fy = np.clip((xy[..., 1] - cmap.y0) / cmap.resolution - 0.5, 0.0, h - 1.001)
    j0, i0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    tx, ty = fx - j0, fy - i0
    corners = np.stack([field[i0, j0], field[i0, j0 + 1], field[i0 + 1, j0], field[i0 + 1, j0 + 1]], -1)
    wts = np.stack([(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty], -1)
    fin = np.isfinite(corners)
    wsum = np.where(fin, wts, 0.0).sum(-1)
    val = np.where(fin, corners, 0.0)
    out = (val * wts).sum(-1) / np.maximum(wsum, 1e-12)
    own = field[np.clip(np.floor((xy[..., 1] - cmap.y0) / cmap.resolution).astype(int), 0, h - 1),
                np.clip(np.floor((xy[..., 0] - cmap.x0) / cmap.resolution).astype(int), 0, w - 1)]
    return np.where(np.isfinite(own) & (wsum > 1e-12), out, np.inf)


def ahead_distance(ranges: np.ndarray, beam_angles: np.ndarray, half_width: float) -> float:
    """How far ahead (along the heading, from the robot's centre) the nearest laser return
    lies inside the corridor of ``half_width`` either side of the heading that the robot
    sweeps when it drives straight on; ``inf`` when the corridor is clear."""
    r = np.asarray(ranges, dtype=float)
    fwd, side = r * np.cos(beam_angles), r * np.sin(beam_angles)
    hit = np.isfinite(r) & (fwd > 0) & (np.abs(side) < half_width)
    return float(np.min(fwd[hit])) if hit.any() else math.inf


def laser_points(pose: Sequence[float], ranges: np.ndarray, beam_angles: np.ndarray,
                 range_max: float) -> np.ndarray:
    """(P, 2) world positions of the laser's returns (beams that hit something)."""
    r = np.asarray(ranges, dtype=float)
    ok = np.isfinite(r) & (r < range_max)
    a = pose[2] + beam_angles[ok]
    return np.stack([pose[0] + r[ok] * np.cos(a), pose[1] + r[ok] * np.sin(a)], -1)


def wrap_angles(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi
