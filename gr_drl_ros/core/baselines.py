"""A cost-based goal recogniser in the style of Masters and Sardina (2017), the baseline of the
evaluation (design section 5).

The method, as built here from its description:

1. **Map.** The world's static obstacles and walls are rasterised into an occupancy grid
   and inflated by the robot radius, so a free cell is a position the robot's centre can
   take. Moving obstacles are not on the map (the observer does not know them in advance),
   which is what a planner-based recogniser has to live with in a dynamic world.
2. **Costs.** For each candidate goal g one Dijkstra search from g over the 8-connected grid
   (step cost = the Euclidean step length). A grid metric has preferred directions: a robot
   driving straight along an axis lowers its 8-connected (octile) cost to every goal within
   45 degrees of that axis equally fast, so those goals tie however long it drives;
   ``planner="dijkstra16"`` narrows that cone to 26.6 degrees and ``planner="fmm"`` (fast
   marching, the eikonal geodesic distance) removes it gives ``d(x, g)``, the optimal path cost from any
   cell to g; a continuous position is looked up by bilinear interpolation. Occupied cells
   carry the cost of the nearest free cell plus the distance to it, so a noisy or grazing
   pose still gets a sensible value.
3. **Cost difference.** With ``s`` the first observed position, ``n`` the latest and
   ``c(O)`` the length of the observed path (the polyline through the delivered positions):

   - ``formulation="observed"`` (Ramirez and Geffner's costdif with Masters and Sardina's
     shortcut for path planning): ``delta_g = c(O) + d(n, g) - d(s, g)``, the extra cost of
     reaching g through the observations over reaching it optimally;
   - ``formulation="current"`` (Masters and Sardina's observation that only the current
     position matters for the ranking): ``delta_g = d(n, g) - d(s, g)``.

4. **Posterior.** ``likelihood="sigmoid"`` (Ramirez and Geffner's Boltzmann sigmoid):
   ``P(O | g) = 1 / (1 + exp(delta_g / T))``; ``likelihood="softmax"``:
   ``P(O | g) = exp(-delta_g / T)``. Then ``P(g | O) ∝ P(O | g) P(g)``. ``T`` is the temperature
   in metres. Under the softmax the two formulations give the same posterior (they differ
   by ``c(O)``, the same for every goal); under the sigmoid they do not, and "current" with
   the sigmoid saturates (every goal the robot has got closer to has delta << 0 and
   likelihood ~1), so use it with the softmax.

It has the online shape of the GR_DRL recogniser: ``reset()``, then ``update(...)`` per
delivered observation returning the posterior; ``score_trajectory`` computes the same
posteriors for a whole sequence at once (vectorised). No rclpy, no torch.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Optional, Sequence

import numpy as np

if TYPE_CHECKING:  # only the attributes of a world are read; core imports no other package
    from sim_bridge.world_config import WorldConfig

FORMULATIONS = ("observed", "current")
LIKELIHOODS = ("sigmoid", "softmax")
PLANNERS = ("dijkstra8", "dijkstra16", "fmm")


@dataclass(frozen=True)
class CostConfig:
    """Settings of the cost-based recogniser."""

    resolution: float = 0.1  #: grid cell size in metres
    inflation: Optional[float] = None  #: obstacle inflation in metres (None: the robot radius)
    temperature: float = 1.0  #: Boltzmann temperature T in metres of cost difference
    formulation: str = "observed"  #: "observed" (costdif through the observations) or "current"
    likelihood: str = "sigmoid"  #: "sigmoid" (Ramirez-Geffner) or "softmax"
    #: how path costs are computed on the grid: "dijkstra8" (8-connected Dijkstra, Masters and
    #: Sardina's grid maps), "dijkstra16" (adds knight moves) or "fmm" (fast marching: the
    #: eikonal geodesic distance, close to Euclidean in every direction)
    planner: str = "dijkstra8"

    def __post_init__(self) -> None:
        if not self.resolution > 0:
            raise ValueError(f"resolution must be > 0 m, got {self.resolution}")
        if self.inflation is not None and self.inflation < 0:
            raise ValueError(f"inflation must be >= 0 m, got {self.inflation}")
        if not self.temperature > 0:
            raise ValueError(f"temperature must be > 0, got {self.temperature}")
        if self.formulation not in FORMULATIONS:
            raise ValueError(f"formulation must be one of {FORMULATIONS}, got {self.formulation!r}")
        if self.likelihood not in LIKELIHOODS:
            raise ValueError(f"likelihood must be one of {LIKELIHOODS}, got {self.likelihood!r}")
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {PLANNERS}, got {self.planner!r}")


@dataclass
class OccupancyGrid:
    """A boolean grid over a rectangle: ``occ[i, j]`` is the cell centred at
    ``(x0 + (j + 0.5) res, y0 + (i + 0.5) res)``."""

    x0: float
    y0: float
    resolution: float
    occ: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.occ.shape  # type: ignore[return-value]

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(H, W) x and y of every cell centre."""
        h, w = self.shape
        xs = self.x0 + (np.arange(w) + 0.5) * self.resolution
        ys = self.y0 + (np.arange(h) + 0.5) * self.resolution
        return np.meshgrid(xs, ys)

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding (x, y), clipped to the grid."""
        h, w = self.shape
        j = int(np.clip(math.floor((x - self.x0) / self.resolution), 0, w - 1))
        i = int(np.clip(math.floor((y - self.y0) / self.resolution), 0, h - 1))
        return i, j

    @classmethod
    def from_world(cls, cfg: WorldConfig, resolution: float = 0.1,
                   inflation: Optional[float] = None) -> "OccupancyGrid":
        """Rasterise the walls and static obstacles of a world, inflated by ``inflation``
        (default: the robot radius). A cell is occupied when its centre lies within the
        inflation distance of an obstacle or outside the arena shrunk by it."""
        infl = cfg.robot.radius if inflation is None else inflation
        a = cfg.arena
        w = int(math.ceil((a.x_max - a.x_min) / resolution))
        h = int(math.ceil((a.y_max - a.y_min) / resolution))
        grid = cls(a.x_min, a.y_min, resolution, np.zeros((h, w), dtype=bool))
        X, Y = grid.centres()
        occ = (X < a.x_min + infl) | (X > a.x_max - infl) | (Y < a.y_min + infl) | (Y > a.y_max - infl)
        for b in cfg.boxes:
            c, s = math.cos(b.yaw), math.sin(b.yaw)
            dx, dy = X - b.x, Y - b.y
            u, v = c * dx + s * dy, -s * dx + c * dy
            qx = np.maximum(np.abs(u) - b.sx / 2, 0.0)
            qy = np.maximum(np.abs(v) - b.sy / 2, 0.0)
            occ |= np.hypot(qx, qy) <= infl
        for cy in cfg.cylinders:
            occ |= np.hypot(X - cy.x, Y - cy.y) <= cy.radius + infl
        grid.occ = occ
        return grid


def _neighbours(connectivity: int) -> list[tuple[int, int, float, tuple]]:
    """(di, dj, length in cells, cells the move's segment passes through that must be free)."""
    out = []
    for di in (-2, -1, 0, 1, 2):
        for dj in (-2, -1, 0, 1, 2):
            if (di, dj) == (0, 0):
                continue
            if max(abs(di), abs(dj)) == 1:
                via = ((0, dj), (di, 0)) if di and dj else ()
                out.append((di, dj, math.hypot(di, dj), via))
            elif connectivity == 16 and {abs(di), abs(dj)} == {1, 2}:
                # a knight move crosses the two cells beside its midpoint
                if abs(di) == 2:
                    via = ((di // 2, 0), (di // 2, dj))
                else:
                    via = ((0, dj // 2), (di, dj // 2))
                out.append((di, dj, math.hypot(di, dj), via))
    return out


def distance_field(grid: OccupancyGrid, goal_xy: tuple[float, float], planner: str = "dijkstra8") -> np.ndarray:
    """Optimal path cost (metres) from every cell to the goal.

    ``dijkstra8`` / ``dijkstra16``: Dijkstra over the 8- (16-) connected grid, step cost the
    Euclidean step length, no corner-cutting past obstacles. ``fmm``: first-order fast
    marching (the eikonal equation |grad d| = 1 over free cells), which has no preferred
    directions. Either way the search starts at the goal's cell and expands through free
    cells; occupied cells are then reached from free ones (never the other way round), so
    they carry the cost of the nearest free cell plus the step into the obstacle; a cell cut
    off from the goal is inf.

    Returns:
        (H, W) float array.
    """
    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")
    occ = grid.occ
    res = grid.resolution
    gi, gj = grid.cell(*goal_xy)
    if occ[gi, gj]:
        raise ValueError(f"goal ({goal_xy[0]:.2f}, {goal_xy[1]:.2f}) lies in an occupied (inflated) cell")
    cx = grid.x0 + (gj + 0.5) * res
    cy = grid.y0 + (gi + 0.5) * res
    d0 = math.hypot(goal_xy[0] - cx, goal_xy[1] - cy)  # the goal's offset inside its cell
    if planner == "fmm":
        dist = _fast_marching(occ, gi, gj, d0, res)
        return _dijkstra(occ, [(float(dist[i, j]), i, j) for i, j in zip(*np.nonzero(np.isfinite(dist)))],
                         res, 8, dist, into_obstacles_only=True)
    dist = np.full(occ.shape, np.inf)
    dist[gi, gj] = d0
    return _dijkstra(occ, [(d0, gi, gj)], res, 8 if planner == "dijkstra8" else 16, dist)


def _dijkstra(occ: np.ndarray, seeds: list, res: float, connectivity: int, dist: np.ndarray,
              into_obstacles_only: bool = False) -> np.ndarray:
    h, w = occ.shape
    heap = list(seeds)
    heapq.heapify(heap)
    done = np.zeros((h, w), dtype=bool)
    moves = _neighbours(connectivity)
    while heap:
        d, i, j = heapq.heappop(heap)
        if done[i, j]:
            continue
        done[i, j] = True
        from_occ = occ[i, j]
        for di, dj, step, via in moves:
            ni, nj = i + di, j + dj
            if not (0 <= ni < h and 0 <= nj < w) or done[ni, nj]:
                continue
            if (from_occ or into_obstacles_only) and not occ[ni, nj]:
                continue  # never leave an obstacle back into free space
            if via and not from_occ and any(occ[i + a, j + b] for a, b in via):
                continue  # no corner-cutting past an obstacle
            nd = d + step * res
            if nd < dist[ni, nj]:
                dist[ni, nj] = nd
                heapq.heappush(heap, (nd, ni, nj))
    return dist


def _fast_marching(occ: np.ndarray, gi: int, gj: int, d0: float, res: float) -> np.ndarray:
    """First-order fast marching over the free cells from the goal cell."""
    h, w = occ.shape
    dist = np.full((h, w), np.inf)
    frozen = np.zeros((h, w), dtype=bool)
    dist[gi, gj] = d0
    heap = [(d0, gi, gj)]
    while heap:
        d, i, j = heapq.heappop(heap)
        if frozen[i, j]:
            continue
        frozen[i, j] = True
        for ni, nj in ((i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)):
            if not (0 <= ni < h and 0 <= nj < w) or frozen[ni, nj] or occ[ni, nj]:
                continue
            a = min(dist[ni - 1, nj] if ni > 0 and frozen[ni - 1, nj] else np.inf,
                    dist[ni + 1, nj] if ni < h - 1 and frozen[ni + 1, nj] else np.inf)
            b = min(dist[ni, nj - 1] if nj > 0 and frozen[ni, nj - 1] else np.inf,
                    dist[ni, nj + 1] if nj < w - 1 and frozen[ni, nj + 1] else np.inf)
            if abs(a - b) < res:
                t = 0.5 * (a + b + math.sqrt(2.0 * res * res - (a - b) ** 2))
            else:
                t = min(a, b) + res
            if t < dist[ni, nj]:
                dist[ni, nj] = t
                heapq.heappush(heap, (t, ni, nj))
    return dist


def _bilinear(fields: np.ndarray, grid: OccupancyGrid, xy: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of cell-centred fields at (N, 2) positions (clamped to the grid):
    one (H, W) field -> (N,), or (G, H, W) fields, all at once -> (N, G)."""
    single = fields.ndim == 2
    f = fields[None] if single else fields
    h, w = f.shape[-2:]
    fx = (xy[:, 0] - grid.x0) / grid.resolution - 0.5
    fy = (xy[:, 1] - grid.y0) / grid.resolution - 0.5
    fx = np.clip(fx, 0.0, w - 1.0)
    fy = np.clip(fy, 0.0, h - 1.0)
    j0 = np.minimum(np.floor(fx).astype(int), w - 2)
    i0 = np.minimum(np.floor(fy).astype(int), h - 2)
    tx, ty = fx - j0, fy - i0
    corners = np.stack([f[:, i0, j0], f[:, i0, j0 + 1], f[:, i0 + 1, j0], f[:, i0 + 1, j0 + 1]], -1)  # (G, N, 4)
    wts = np.stack([(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty], -1)
    # an unreachable (inf) corner must not poison its finite neighbours
    fin = np.isfinite(corners)
    wsum = np.where(fin, wts, 0.0).sum(-1)
    val = (np.where(fin, corners, 0.0) * wts).sum(-1)
    out = np.divide(val, wsum, out=np.full(val.shape, np.inf), where=wsum > 1e-12).T
    return out[:, 0] if single else out


class CostRecognizer:
    """Masters-and-Sardina-style cost-based recogniser over an occupancy grid.

    Args:
        world: the world whose static obstacles make the map.
        goals: (G, 2) candidate goal positions.
        config: settings (:class:`CostConfig`).
        prior: (G,) prior over goals (default uniform).
    """

    name = "cost"

    def __init__(self, world: WorldConfig, goals: np.ndarray, config: CostConfig = CostConfig(),
                 prior: Optional[Sequence[float]] = None):
        self.config = config
        self.goals = np.asarray(goals, dtype=float).reshape(-1, 2)
        if self.goals.shape[0] < 1:
            raise ValueError("the candidate goal set is empty")
        G = self.goals.shape[0]
        p = np.full(G, 1.0 / G) if prior is None else np.asarray(prior, dtype=float)
        if p.shape != (G,) or np.any(p < 0) or not np.isfinite(p).all() or p.sum() <= 0:
            raise ValueError(f"prior must be {G} non-negative finite weights, got {prior!r}")
        self.log_prior = np.log(np.maximum(p / p.sum(), 1e-300))
        self.grid = OccupancyGrid.from_world(world, config.resolution, config.inflation)
        self.fields = np.stack([distance_field(self.grid, (gx, gy), config.planner) for gx, gy in self.goals])
        self.reset()

    # ---- costs ----------------------------------------------------------------------------

    def cost_to_goals(self, xy: np.ndarray) -> np.ndarray:
        """Optimal path cost from (N, 2) positions to every goal: (N, G)."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return _bilinear(self.fields, self.grid, xy)

    def posterior_from_deltas(self, delta: np.ndarray, temperature: Optional[float] = None) -> np.ndarray:
        """(..., G) cost differences -> (..., G) posteriors (``temperature`` overrides the config's)."""
        T = self.config.temperature if temperature is None else float(temperature)
        z = -np.asarray(delta, dtype=float) / T
        if self.config.likelihood == "sigmoid":
            loglik = -np.logaddexp(0.0, -z)  # log sigmoid(z)
        else:
            loglik = z
        # unreachable goals (delta = +inf, or nan from inf - inf): zero likelihood
        loglik = np.where(np.isnan(loglik), -np.inf, loglik)
        logp = loglik + self.log_prior
        m = np.max(logp, axis=-1, keepdims=True)
        m = np.where(np.isfinite(m), m, 0.0)
        p = np.exp(logp - m)
        s = p.sum(-1, keepdims=True)
        G = p.shape[-1]
        return np.where(s > 0, p / np.where(s > 0, s, 1.0), 1.0 / G)

    # ---- online ---------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget every observation (start of a new trajectory)."""
        self._start_cost: Optional[np.ndarray] = None
        self._last_xy: Optional[np.ndarray] = None
        self._path = 0.0
        self.posterior = np.exp(self.log_prior)

    def update(self, pose: Sequence[float]) -> np.ndarray:
        """Take one delivered observation (x, y[, yaw]) and return the posterior (G,)."""
        xy = np.asarray(pose, dtype=float)[:2]
        if not np.isfinite(xy).all():
            raise ValueError(f"pose must be finite, got {tuple(pose)}")
        cost = self.cost_to_goals(xy)[0]
        if self._start_cost is None:
            self._start_cost = cost
        else:
            self._path += float(np.hypot(*(xy - self._last_xy)))
        self._last_xy = xy
        delta = cost - self._start_cost
        if self.config.formulation == "observed":
            delta = delta + self._path
        self.posterior = self.posterior_from_deltas(delta)
        return self.posterior

    # ---- batched --------------------------------------------------------------------------

    def cost_differences(self, poses: np.ndarray) -> np.ndarray:
        """``delta_g`` after each of a sequence of delivered poses, (K, 3) or (K, 2) -> (K, G)."""
        xy = np.asarray(poses, dtype=float).reshape(len(poses), -1)[:, :2]
        if xy.shape[0] == 0:
            return np.zeros((0, self.goals.shape[0]))
        cost = self.cost_to_goals(xy)
        delta = cost - cost[0]
        if self.config.formulation == "observed":
            steps = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
            delta = delta + np.concatenate([[0.0], np.cumsum(steps)])[:, None]
        return delta

    def score_trajectory(self, poses: np.ndarray, temperature: Optional[float] = None) -> np.ndarray:
        """Posteriors after each of a sequence of delivered poses: (K, G).

        Equal to calling :meth:`update` on each pose after :meth:`reset`.
        """
        return self.posterior_from_deltas(self.cost_differences(poses), temperature)
