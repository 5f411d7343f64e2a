"""The map sonar filter: an occupancy grid of the field, a Bayes filter that every reading of every ray adds to.

The mines stand still at cell centres and the vehicle knows its pose, so each reading is evidence
about the cells its ray crosses (Moravec and Elfes; Thrun, Burgard and Fox, *Probabilistic
Robotics*, chapter 9). Every cell holds a mine with probability p, first the field's density
``n_mines / (cells - 2)``; the start and target cells, and every cell the vehicle's body has
covered, are known free; the walls are certain. For one ray the hypotheses are "the first
obstacle is the mine of the k-th cell whose disc the ray crosses", met at that disc's edge
``h_k``, or the wall (or the sensor's range) at ``h_w``:

    post(k) ~ prod_{j<k} (1 - p_j) p_k L(z | h_k),   post(w) ~ prod_j (1 - p_j) L(z | h_w)

with ``L`` the noise model's likelihood of the reading ``z`` given a true distance. Each crossed
cell's marginal is written back, ``P(occ_j | z) = post(j) + p_j sum_{k<j} post(k)`` (a cell
beyond the first obstacle is not observed, one before it is free): the exact assumed-density
update for one ray. The ray then reports a distance ``h`` of its posterior, in the world's own
units, so an agent reads it as it reads a clean sonar: the nearest hypothesis within which the
first obstacle lies with probability at least ``DANGER_QUANTILE`` (a quantile that errs toward
danger; a hypothesis's own distance, so a reading rounded up to whole moves, as the grid world's
is, survives the rounding, which an expected distance does not).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from physics_minefield.errors import MinefieldError
from physics_minefield.noise import NoiseModel

try:
    from physics_minefield import _map_update as _compiled
except ImportError:  # built without a compiler: the NumPy update serves alone (the same readings, slower)
    _compiled = None

#: a ray reports the nearest distance within which its posterior puts the first obstacle with at least this
#: probability: a quantile that errs toward danger (chosen on seed group 0 against the most probable distance
#: and the quantiles 0.1-0.35; docs/explanation/method.md)
DANGER_QUANTILE = 0.25
ONE_MOVE = 1.0 + 1e-9  # moves: a first obstacle this near is adjacent (the grid's reading of 1)
_FREE_REACH = 0.5  # cells: a cell centre this close to the vehicle's centre cannot hold a mine (no contact)


class OccupancyMap:
    """The map of one environment, cleared every episode; ``__call__`` filters one sensing's rays."""

    def __init__(self, size: int, n_mines: int, mine_radius: float, noise: Sequence[NoiseModel]) -> None:
        sonar = [m for m in noise if m.kind.acts_on == "sonar" and not m.kind.after_filter]  # what it reads
        if len(sonar) != 1:
            raise MinefieldError(
                f"sonar_filter='map' is not allowed with noise={','.join(f'{m.name}={m.level:g}' for m in noise)!r}: "
                "the map filter reads one sonar noise model's likelihood; give exactly one sonar model"
            )
        self.model = sonar[0]
        if self.model.kind.likelihood is None:
            raise MinefieldError(
                f"sonar_filter='map' is not allowed with the noise model {self.model.name!r}: it declares no "
                "likelihood of a reading given the true distance (Kind.likelihood), which the map filter needs"
            )
        self.size, self.radius = size, mine_radius
        self.states: dict[str, dict] = {}  # the environment's stateful noise models' states (a stateful likelihood's)
        self.compiled = True  # the compiled update when it is built (False: the NumPy reference, for its tests)
        self.adjacent = np.zeros(0)  # the last rays' posterior probability that their first obstacle is adjacent
        self.prior = n_mines / max(size * size - 2, 1)
        ys, xs = np.divmod(np.arange(size * size), size)
        self._centres = np.stack([xs, ys], axis=1).astype(np.float64)  # cell (x, y) at index y * size + x
        self._free, self._wall = size * size, size * size + 1  # two slots past the cells: padding (free) and a wall
        self.p = np.full(size * size + 2, self.prior)
        self.p[self._free], self.p[self._wall] = 0.0, 1.0
        self._rays: dict[tuple, tuple[np.ndarray, np.ndarray, bool]] = {}  # geometry per grid pose

    def clear(self, free: Sequence[tuple[float, float]]) -> None:
        """A new field: every cell back to the prior, the ``free`` cells (start, target) known free."""
        self.p[:] = self.prior
        self.p[self._free], self.p[self._wall] = 0.0, 1.0
        for point in free:
            self._visit(point)

    @property
    def occupancy(self) -> np.ndarray:
        """P(mine) of every cell as a (size, size) array, row y and column x (a copy)."""
        return self.p[: self._free].reshape(self.size, self.size).copy()

    def __call__(
        self,
        position: tuple[float, float],
        directions: Sequence[tuple[float, float]],
        distances: Sequence[float],
        limit: float,
    ) -> list[float]:
        """The filtered distances (in moves) of the rays cast from ``position`` along ``directions`` (one move
        each), given their noisy ``distances``; ``limit`` is the sensor's range in moves."""
        self._visit(position)
        slots, hits, shared = self._geometry(position, tuple(directions), limit)
        z = np.asarray(distances, dtype=np.float64)
        if shared:  # two rays cross one cell: their updates are made one after the other
            parts = [self._update(slots[i : i + 1], hits[i : i + 1], z[i : i + 1]) for i in range(z.size)]
            reported, self.adjacent = (np.concatenate(column) for column in zip(*parts))
        else:
            reported, self.adjacent = self._update(slots, hits, z)
        return reported.tolist()

    def _update(self, slots: np.ndarray, hits: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One Bayes update per ray: the reported distances and each ray's posterior probability that its
        first obstacle is adjacent. ``slots`` (rays, K + 2): a free slot, the crossed cells (padded with
        free slots), then the certain wall; ``hits`` (rays, K + 1): the distance of each hypothesis."""
        if _compiled is None or not self.compiled:
            return self._update_numpy(slots, hits, z)
        likelihood = np.ascontiguousarray(self._likelihood(z[:, None], hits), dtype=float)
        out, adjacent = np.empty(z.size), np.empty(z.size)
        _compiled.update_rays(self.p, slots, hits, likelihood, z, DANGER_QUANTILE, out, adjacent)
        return out, adjacent

    def _likelihood(self, z: np.ndarray, hits: np.ndarray) -> np.ndarray:
        """The model's likelihood of the readings given each hypothesis (a stateful model's given its state)."""
        kind = self.model.kind
        if kind.stateful:
            return kind.likelihood(z, hits, self.model.level, self.states.setdefault(self.model.name, {}))
        return kind.likelihood(z, hits, self.model.level)

    def _update_numpy(self, slots: np.ndarray, hits: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The update as array operations: the reference the compiled update is held to."""
        p = self.p[slots]
        before = np.cumprod(1.0 - p[:, :-1], axis=1)  # prod_{j<k} (1 - p_j) for each hypothesis k
        prior = p[:, 1:]
        weight = before * prior * self._likelihood(z[:, None], hits)
        total = weight.sum(axis=1, keepdims=True)
        explained = total[:, 0] > 0.0
        if not explained.all():  # a reading no hypothesis explains (out of the model): that ray is left as read
            out, adjacent = z.copy(), (z <= ONE_MOVE).astype(np.float64)
            if explained.any():
                out[explained], adjacent[explained] = self._update_numpy(
                    slots[explained], hits[explained], z[explained]
                )
            return out, adjacent
        post = weight / total
        earlier = np.cumsum(post, axis=1) - post  # sum_{k<j} post(k)
        self.p[slots[:, 1:-1]] = post[:, :-1] + prior[:, :-1] * earlier[:, :-1]
        self.p[self._free] = 0.0  # the padding slot stays free
        first = (np.cumsum(post, axis=1) >= DANGER_QUANTILE).argmax(axis=1)  # the nearest such hypothesis
        return hits[np.arange(len(hits)), first], (post * (hits <= ONE_MOVE)).sum(axis=1)

    def _visit(self, point: tuple[float, float]) -> None:
        """Mark the cell under ``point`` free when no mine could be there without a contact."""
        x, y = round(point[0]), round(point[1])
        if 0 <= x < self.size and 0 <= y < self.size and math.hypot(point[0] - x, point[1] - y) < _FREE_REACH:
            self.p[y * self.size + x] = 0.0

    def _geometry(
        self, position: tuple[float, float], directions: tuple, limit: float
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """For each ray: its slots (a free slot, the cells whose disc it crosses in order, padded with free
        slots, then the wall), the distance in moves of each hypothesis (each disc's edge, then the wall or
        the sensor's range), and whether rays share a cell. Poses on the grid repeat, so their geometry is kept."""
        key = (position, directions, limit)
        found = self._rays.get(key)
        if found is not None:
            return found
        x, y = position
        d = np.asarray(directions, dtype=np.float64)  # (rays, 2): one move each
        move2 = (d * d).sum(axis=1)
        high = self.size - 0.5
        reach = np.full(len(d), float(limit))
        for axis, coordinate in ((0, x), (1, y)):
            step = d[:, axis]
            with np.errstate(divide="ignore", invalid="ignore"):
                to_wall = np.where(
                    step > 0, (high - coordinate) / step, np.where(step < 0, (-0.5 - coordinate) / step, np.inf)
                )
            reach = np.minimum(reach, to_wall)
        reach = np.maximum(reach, 0.0)
        rel = self._centres - (x, y)
        along = (rel @ d.T).T / move2[:, None]  # moves to the point nearest each centre
        cross = np.abs(rel[:, 0][None, :] * d[:, 1:2] - rel[:, 1][None, :] * d[:, 0:1]) / np.sqrt(move2)[:, None]
        inside = np.sqrt(np.maximum(self.radius**2 - cross**2, 0.0)) / np.sqrt(move2)[:, None]
        entry = along - inside
        crossed = (cross < self.radius) & (along > 0.0) & (entry < reach[:, None]) & (entry >= 0.0)
        entry = np.where(crossed, entry, np.inf)
        width = max(int(crossed.sum(axis=1).max()), 1)
        order = np.argsort(entry, axis=1, kind="stable")[:, :width]
        hits = np.take_along_axis(entry, order, axis=1)
        cells = np.where(np.isfinite(hits), order, self._free)
        rays = len(d)
        slots = np.concatenate([np.full((rays, 1), self._free), cells, np.full((rays, 1), self._wall)], axis=1)
        hits = np.concatenate([np.where(np.isfinite(hits), hits, reach[:, None]), reach[:, None]], axis=1)
        real = cells[cells != self._free]
        found = (slots, hits, bool(np.unique(real).size < real.size))
        if all(float(v).is_integer() for v in position):  # a grid pose: it comes again
            self._rays[key] = found
        return found
