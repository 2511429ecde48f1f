"""The memory guide (beyond the paper): the way to the evader, planned on what the lidar has hit.

A 9-ray policy sees 15 units around it and nothing of the map behind; in a pocket it cannot
tell which way leads out. With a scenario's ``guide`` section set, ``PursuitEnv`` keeps a grid
of the arena in which every cell within ``inflate`` of a lidar hit seen in this episode is
blocked (unseen cells count as free; the cells within the pursuer's radius of a wall are
blocked from the start), and plans on it, by Dijkstra from the evader, a shortest 8-connected
path to the pursuer. The observation's target entries (evader x, y, bearing, distance, alpha)
then describe a **waypoint** on that path instead of the evader:

- the evader itself when the straight line to it crosses no blocked cell (in memory);
- else the farthest path node, at most ``lookahead`` nodes on, that is on a clear line from
  the pursuer;

and the distance entry is the path's length (the straight distance when the line is clear),
so a detour does not read as "nearly there". Everything else in the observation is as in the
paper. The plan is redone every ``replan_every`` steps, and at once when the memory gains a
blocked cell or the line to the evader closes. The rays are read as observed (with their noise,
if any): the guide knows what the agent could know, never the map itself.

With ``shaping = "path"`` the distance and angle terms of the reward (Eq. 11, 12) are computed
on the guide too: ``k_D`` times the step's decrease of the path length, clipped to
``+-(v_p_max + v_e_max)`` (the most one step can truly gain or lose; a replan that finds the
way longer is news about the map, not a move), and the angle to the waypoint instead of to the
evader. Capture, collisions and the other terms are unchanged.

The grid (``cell`` units square) costs ``(w / cell) * (h / cell)`` nodes: 22,500 for the
paper's arena at the default 2 units; a plan there takes a few milliseconds (SciPy's Dijkstra).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .geometry import wrap_pi
from .lidar import ray_offsets
from .observation import ObservationLayout
from .params import GuideParams, Scenario


class MemoryMap:
    """A grid of the arena in which every lidar hit blocks the cells within ``inflate`` of it."""

    def __init__(self, width: float, height: float, cell: float, inflate: float, wall_margin: float) -> None:
        self.cell, self.inflate = float(cell), float(inflate)
        self.nx, self.ny = int(math.ceil(width / cell)), int(math.ceil(height / cell))
        self.cx = (np.arange(self.nx) + 0.5) * cell
        self.cy = (np.arange(self.ny) + 0.5) * cell
        r = int(math.ceil(inflate / cell)) + 1
        self._offsets = np.array([(di, dj) for di in range(-r, r + 1) for dj in range(-r, r + 1)])
        base = np.zeros((self.ny, self.nx), bool)
        base[:, (self.cx < wall_margin) | (self.cx > width - wall_margin)] = True
        base[(self.cy < wall_margin) | (self.cy > height - wall_margin), :] = True
        self._base = base
        # every 8-connected edge of the grid once; a plan keeps those between two free cells
        idx = np.arange(self.nx * self.ny).reshape(self.ny, self.nx)
        rows, cols, weights = [], [], []
        for dj, di in ((0, 1), (1, 0), (1, 1), (1, -1)):
            lo, hi = max(0, -di), self.nx - max(0, di)
            a, b = idx[0:self.ny - dj, lo:hi], idx[dj:self.ny, lo + di:hi + di]
            rows.append(a.ravel())
            cols.append(b.ravel())
            weights.append(np.full(a.size, math.hypot(di, dj) * cell))
        from scipy.sparse import csr_matrix

        n = self.nx * self.ny
        full = csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        full.sort_indices()
        # the whole grid's graph once, in CSR order; a plan masks it to the free cells, which keeps
        # each row's edges in the same order as building the masked graph from scratch would, so
        # Dijkstra visits (and breaks ties) exactly as it would on that graph, for a fraction of the cost
        self._data, self._indices = full.data, full.indices
        self._entry_rows = np.repeat(np.arange(n), np.diff(full.indptr))
        self._n = n
        # per segment length: the sample parameters of line_clear (np.linspace of that many points)
        self._ts: dict[int, np.ndarray] = {}
        self.reset()

    def reset(self) -> None:
        self.blocked = self._base.copy()
        self.changed = True

    def node(self, x: float, y: float) -> int:
        i = min(max(int(x / self.cell), 0), self.nx - 1)
        j = min(max(int(y / self.cell), 0), self.ny - 1)
        return j * self.nx + i

    def point(self, node: int) -> tuple[float, float]:
        j, i = divmod(int(node), self.nx)
        return float(self.cx[i]), float(self.cy[j])

    def add_hit(self, x: float, y: float) -> None:
        ii = int(x / self.cell) + self._offsets[:, 0]
        jj = int(y / self.cell) + self._offsets[:, 1]
        ok = (ii >= 0) & (ii < self.nx) & (jj >= 0) & (jj < self.ny)
        ii, jj = ii[ok], jj[ok]
        near = (self.cx[ii] - x) ** 2 + (self.cy[jj] - y) ** 2 <= self.inflate ** 2
        ii, jj = ii[near], jj[near]
        if not self.blocked[jj, ii].all():
            self.blocked[jj, ii] = True
            self.changed = True

    def line_clear(self, x0: float, y0: float, x1: float, y1: float) -> bool:
        """No blocked cell on the segment, but for a blocked run at either end no longer than a
        hit's inflation: the pursuer flying close by an obstacle, or an evader near a wall or an
        obstacle, sits inside one."""
        length = math.hypot(x1 - x0, y1 - y0)
        k = max(2, int(length / (0.5 * self.cell)) + 1)
        t = self._ts.get(k)
        if t is None:
            t = self._ts[k] = np.linspace(0.0, 1.0, k)
        ii = ((x0 + t * (x1 - x0)) / self.cell).astype(int)
        jj = ((y0 + t * (y1 - y0)) / self.cell).astype(int)
        np.minimum(np.maximum(ii, 0, out=ii), self.nx - 1, out=ii)
        np.minimum(np.maximum(jj, 0, out=jj), self.ny - 1, out=jj)
        b = self.blocked[jj, ii]
        if not b.any():
            return True
        if b.all():
            return False
        slack = (self.inflate + self.cell) / max(length, 1e-9)
        lead, trail = int(np.argmin(b)), int(np.argmin(b[::-1]))
        if t[lead] > slack or 1.0 - t[k - 1 - trail] > slack:
            return False
        return not b[lead:k - trail].any()

    def plan(self, goal: int, start: int) -> tuple[np.ndarray, np.ndarray]:
        """Dijkstra from ``goal`` over the free cells (``start`` and ``goal`` count as free)."""
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import dijkstra

        free = ~self.blocked.ravel()
        free[goal] = free[start] = True
        keep = free[self._entry_rows] & free[self._indices]
        indptr = np.zeros(self._n + 1, dtype=self._indices.dtype)
        np.cumsum(np.bincount(self._entry_rows[keep], minlength=self._n), out=indptr[1:])
        graph = csr_matrix((self._data[keep], self._indices[keep], indptr), shape=(self._n, self._n))
        graph.has_sorted_indices = True
        return dijkstra(graph, directed=False, indices=goal, return_predecessors=True)


@dataclass(frozen=True)
class Guidance:
    """One step's guidance: the waypoint, the path length to the evader through it, and the
    bearing (beta) and signed heading-to-waypoint angle (alpha) of the waypoint, radians."""

    waypoint: tuple[float, float]
    path: float
    beta: float
    alpha: float


class MemoryGuide:
    """The waypoint of the module docstring, step by step for one env (``reset`` each episode)."""

    def __init__(self, scenario: Scenario, params: GuideParams | None = None) -> None:
        gp = params if params is not None else scenario.guide
        if gp is None:
            raise ValueError("MemoryGuide needs guide parameters: the scenario has no 'guide' section")
        self.params = gp
        self.layout = ObservationLayout.for_scenario(scenario)
        self._offsets = ray_offsets(scenario.lidar)
        self._range = float(scenario.lidar.range)
        self.memory = MemoryMap(scenario.arena.width, scenario.arena.height, gp.cell, gp.inflate,
                                wall_margin=scenario.pursuer.radius + 0.5)
        self.replan_every, self.lookahead = int(gp.replan_every), int(gp.lookahead)
        self.reset()

    def reset(self) -> None:
        self.memory.reset()
        self._dist = self._pred = None
        self._since = 0
        self.current: Guidance | None = None

    def update(self, obs: np.ndarray, pursuer: tuple[float, ...], evader: tuple[float, ...]) -> Guidance:
        """Add this observation's ray hits to the memory and return the guidance at
        ``pursuer`` = (x, y, v, theta) towards ``evader`` = (x, y, ...)."""
        px, py, _v, theta = (float(a) for a in pursuer[:4])
        ex, ey = float(evader[0]), float(evader[1])
        mem = self.memory
        for d, off in zip(np.asarray(obs[self.layout.rays], float) * self._range, self._offsets):
            if d < self._range - 1e-6:
                mem.add_hit(px + d * math.cos(theta + off), py + d * math.sin(theta + off))
        (wx, wy), path = self._waypoint(px, py, ex, ey)
        beta = math.atan2(wy - py, wx - px)
        self.current = Guidance((wx, wy), path, beta, wrap_pi(beta - theta))
        return self.current

    def _waypoint(self, px: float, py: float, ex: float, ey: float) -> tuple[tuple[float, float], float]:
        mem = self.memory
        straight = math.hypot(ex - px, ey - py)
        if mem.line_clear(px, py, ex, ey):
            self._since = self.replan_every  # replan as soon as the view closes
            return (ex, ey), straight
        goal, start = mem.node(ex, ey), mem.node(px, py)
        if self._pred is None or self._since >= self.replan_every or mem.changed:
            self._dist, self._pred = mem.plan(goal, start)
            mem.changed = False
            self._since = 0
        self._since += 1
        if not np.isfinite(self._dist[start]):
            return (ex, ey), straight
        ahead, node = [], start
        for _ in range(self.lookahead):
            node = int(self._pred[node])
            if node < 0:
                break
            ahead.append(node)
        # the farthest node on a clear line: searched from the far end, the first clear one
        for node in reversed(ahead):
            point = mem.point(node)
            if mem.line_clear(px, py, *point):
                return point, float(self._dist[start])
        return mem.point(start), float(self._dist[start])

    def rewrite(self, obs: np.ndarray, guidance: Guidance) -> np.ndarray:
        """``obs`` (in place) with its target entries describing ``guidance``'s waypoint."""
        L = self.layout
        wx, wy = guidance.waypoint
        obs[L.evader_xy] = (min(max(wx / L.width, 0.0), 1.0), min(max(wy / L.height, 0.0), 1.0))
        obs[L.bearing] = guidance.beta / math.pi
        obs[L.distance] = min(guidance.path / L.diagonal, 1.0)
        obs[L.alpha] = guidance.alpha / math.pi
        return obs
