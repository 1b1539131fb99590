"""The planner's collision world: dense boolean grids, built once per map update.

A sampling planner checks hundreds of thousands of states per second of budget; per-state fcl
or octomap calls from Python cannot keep up. So each map update rasterises the tree into two
grids whose cell says whether a drone box centred *anywhere* in it is safe: one over the
state box (the box touches an occupied voxel), one over the cube around the vehicle (it
touches an unknown one). A state check is then an array lookup, vectorised over whole
segments. The leaves come from parsing octomap's `write()` stream in numpy
(avoidd.mapping.leaves_stream), the grids from dilating them (avoidd.planning.dilation).

Conservative by construction: touching a voxel counts, a cell is blocked if a box centred
anywhere in it (or half a motion-check step beyond) would touch, so states between the
samples of a checked motion are covered too, at the price of being up to a voxel more
cautious than exact geometry (fcl).
The planner's drone may take any yaw (it turns along its path), so with `round_xy` its
footprint is the disc it sweeps, an upright cylinder, not the square around that disc: the
square's corners cost a cell of room on diagonals (0.14 m at 45 degrees, 0.1 m a side in the
narrow corridor's 30-degree bend, which is 2 m wide for a 1.13 m disc).
Within `near_radius_m` of the vehicle (its stopping distance plus a margin) the box must touch
only seen-free voxels: the planner never routes through unseen space it could not stop short
of. Farther out unknown is allowed at the leg's altitudes (`band_down_m`), because the path
is re-checked as the camera sees more; above and below them only within a column's seen-free
span (_Columns), since the camera sees ahead, not overhead.
The vehicle's own box, grown by _OWN_REACH_M, counts as seen-free: it is flying there, and
the camera never sees it.

With `footprint="oriented"` the box faces along its motion, as the vehicle's yaw does: a
vehicle facing its way needs its width, not its diagonal, across a window. The box is
covered by two discs on its centre line, `pair_offset_m` ahead of and behind its centre, of
the radius that reaches its corners; a state at heading h is valid when neither disc touches
anything. One disc grid serves every heading, so the world costs what the disc's does. A
motion is checked at its own heading, and around each turn of a path at every heading the
yaw sweeps on its way round (see `path_valid`); a state with no heading given is valid when
some heading is (what the sampling planner asks), and a vertical motion at every heading
(the yaw stays as it was).
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import octomap

from avoidd.geometry import NED
from avoidd.mapping.leaves_stream import Leaves, parse_leaves
from avoidd.mapping.snapshot import MapExport
from avoidd.planning.compute import WallMeter
from avoidd.planning.dilation import (
    dilate26,
    dilate_box,
    dilate_round,
    disc_rectangles,
    reach_cells,
)

# Edge of the blocks (in cells) the reachability flood fill works on.
_COARSE_CELLS = 4
_OWN_REACH_M = 0.3
_PAD_CELLS = 1  # see CollisionWorld.padded
# Headings in radians (mod pi: the box is symmetric) a state with none given is tried at,
# and the index of "every heading" after them in `surely_valid_blocks`.
SOME_HEADINGS = np.radians([0.0, 45.0, 90.0, 135.0])
EVERY = len(SOME_HEADINGS)
_EVERY_HEADINGS = np.radians(np.arange(0.0, 180.0, 22.5))
_SWEEP_STEP_RAD = math.radians(22.5)
# Around a turn of a path the yaw lies between the two segments' headings from this far
# before the vertex (the follower yaws toward a point 1 m ahead) to this far after it (the
# yaw-rate limit finishing the turn).
YAW_BEFORE_M = 1.0
YAW_AFTER_M = 1.5
# ... and a vehicle slowing into a sharp turn (OVERSHOOT_TURN_RAD or more) runs on past the
# vertex by up to this before it follows the new segment: the autopilot's tracking lag (a
# 90-degree turn in a 1.6 m corridor, flown at 1.2 m/s, ran 0.64 m past its vertex).
OVERSHOOT_M = 0.3
OVERSHOOT_TURN_RAD = math.radians(45.0)
_MIN_HORIZONTAL = 0.1  # steeper motions than ~84 degrees keep the yaw they had
# A state anywhere in a cell is checked as if at the cell's worst corner, which costs up to a
# voxel of room on each side: a 0.8 m box needs 11 free voxels across where 9 hold it at a
# cell's centre, and a 1.2 m window, which the camera maps a voxel narrower at each edge,
# leaves 10. So the oriented footprint lets that rounding spend this much of the box's
# margin (never more than the margin): the box less this is clear in the worst corner of a
# cell, the whole box at its centre.
ROUNDING_M = 0.075


@dataclass(frozen=True, eq=False)
class Bounds:
    """Where the planner may put the vehicle's centre: an axis-aligned box in NED, and
    optionally inside a fence of `fence_radius_m` around home (0, 0) north/east. (It holds
    arrays, so it compares by identity.)"""

    lo: np.ndarray
    hi: np.ndarray
    fence_radius_m: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "lo", np.asarray(self.lo, float).reshape(3))
        object.__setattr__(self, "hi", np.asarray(self.hi, float).reshape(3))
        if np.any(self.hi < self.lo):
            raise ValueError(f"empty bounds {self.lo} .. {self.hi}")

    def contains(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, float).reshape(-1, 3)
        inside = np.all((p >= self.lo) & (p <= self.hi), axis=1)
        if self.fence_radius_m is not None:
            inside &= p[:, 0] ** 2 + p[:, 1] ** 2 <= self.fence_radius_m ** 2
        return inside

    def contains_point(self, x: float, y: float, z: float) -> bool:
        lo, hi = self.lo, self.hi
        if not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]):
            return False
        r = self.fence_radius_m
        return r is None or x * x + y * y <= r * r


@dataclass(frozen=True, eq=False)
class _Grid:
    """Booleans per cell; cell index k covers [k * res, (k + 1) * res) per axis."""

    cells: np.ndarray
    lo: np.ndarray  # index of cells[0, 0, 0]

    def at(self, index: np.ndarray, outside: bool) -> np.ndarray:
        i = index - self.lo
        inside = np.all((i >= 0) & (i < self.cells.shape), axis=1)
        out = np.full(len(index), outside)
        j = i[inside]
        out[inside] = self.cells[j[:, 0], j[:, 1], j[:, 2]]
        return out

    def at1(self, i: int, j: int, k: int, outside: bool) -> bool:
        i, j, k = i - int(self.lo[0]), j - int(self.lo[1]), k - int(self.lo[2])
        nx, ny, nz = self.cells.shape
        if 0 <= i < nx and 0 <= j < ny and 0 <= k < nz:
            return bool(self.cells[i, j, k])
        return outside




@dataclass(frozen=True, eq=False)
class _Columns:
    """Per column of the state box (north, east cell), the highest and lowest seen-free
    voxel, as NED downs of their outer faces: above the band, unseen space below a column's
    highest seen-free voxel is allowed (a ceiling is assumed there, not above it), and below
    the band likewise above its lowest. So a path may come down behind an obstacle it flew
    over, where the camera saw over the top but not down, and still never climbs past what
    it has seen free."""

    lo: np.ndarray  # cell index of column (0, 0)
    top_down_m: np.ndarray  # (nx, ny); +inf where a column has no seen-free voxel
    bottom_down_m: np.ndarray  # (nx, ny); -inf likewise
    res: float

    def _at(self, i: np.ndarray, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = np.clip(i - self.lo[0], 0, self.top_down_m.shape[0] - 1)
        j = np.clip(j - self.lo[1], 0, self.top_down_m.shape[1] - 1)
        return self.top_down_m[i, j], self.bottom_down_m[i, j]

    def beyond_point(self, x: float, y: float, z: float, up: bool, down: bool) -> bool:
        """`beyond` for one point, without numpy's per-call overhead (valid_point)."""
        nx, ny = self.top_down_m.shape
        i = min(max(math.floor(x / self.res) - int(self.lo[0]), 0), nx - 1)
        j = min(max(math.floor(y / self.res) - int(self.lo[1]), 0), ny - 1)
        return (up and z < self.top_down_m[i, j]) or (down and z > self.bottom_down_m[i, j])

    def beyond(self, p: np.ndarray, up: np.ndarray, down: np.ndarray) -> np.ndarray:
        i = np.floor(p[:, 0] / self.res).astype(np.int64)
        j = np.floor(p[:, 1] / self.res).astype(np.int64)
        top, bottom = self._at(i, j)
        return (up & (p[:, 2] < top)) | (down & (p[:, 2] > bottom))

    def unseen_off_band(self, axes: list[np.ndarray], up: np.ndarray, down: np.ndarray,
                        strict: bool) -> np.ndarray:
        """`beyond` for whole cells (axes: their indices), any part of a cell (`strict`)
        or all of it."""
        top, bottom = self._at(axes[0][:, None], axes[1][None, :])
        z = axes[2] * self.res
        if strict:
            above = z[None, None, :] < top[:, :, None]
            below = z[None, None, :] + self.res > bottom[:, :, None]
        else:
            above = z[None, None, :] + self.res <= top[:, :, None]
            below = z[None, None, :] >= bottom[:, :, None]
        return (up[None, None, :] & above) | (down[None, None, :] & below)


def _columns(seen_free: np.ndarray, c_lo: np.ndarray, res: float) -> _Columns:
    """The seen-free span of every column of `seen_free` (cells from `c_lo`)."""
    nz = seen_free.shape[2]
    anywhere = seen_free.any(axis=2)
    first = np.argmax(seen_free, axis=2)  # smallest down index: the highest voxel
    last = nz - 1 - np.argmax(seen_free[:, :, ::-1], axis=2)
    top = np.where(anywhere, (c_lo[2] + first) * res, np.inf)
    bottom = np.where(anywhere, (c_lo[2] + last + 1) * res, -np.inf)
    return _Columns(c_lo[:2].copy(), top, bottom, res)



@lru_cache(maxsize=8)
def _lattice(radius_m: float, res: float) -> np.ndarray:
    """Offsets at voxel spacing within `radius_m`, nearest first."""
    n = int(radius_m / res)
    axis = np.arange(-n, n + 1) * res
    offsets = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    d = np.linalg.norm(offsets, axis=1)
    keep = d <= radius_m + 1e-9
    return offsets[keep][np.argsort(d[keep], kind="stable")]


def _shift(x: np.ndarray, di: int, dj: int) -> np.ndarray:
    """out[i, j] = x[i + di, j + dj]; True where that is outside x."""
    out = np.ones_like(x)
    ni, nj = x.shape[0], x.shape[1]
    if abs(di) >= ni or abs(dj) >= nj:
        return out
    out[max(-di, 0):ni - max(di, 0), max(-dj, 0):nj - max(dj, 0)] = \
        x[max(di, 0):ni - max(-di, 0), max(dj, 0):nj - max(-dj, 0)]
    return out


def headings_of(directions: np.ndarray) -> np.ndarray:
    """Heading (radians) that faces along each (N, 3) NED direction; NaN where it is (nearly)
    vertical, where the vehicle keeps the yaw it had."""
    d = np.asarray(directions, float).reshape(-1, 3)
    horizontal = np.hypot(d[:, 0], d[:, 1])
    h = np.arctan2(d[:, 1], d[:, 0])
    h[horizontal <= _MIN_HORIZONTAL * np.hypot(horizontal, d[:, 2])] = np.nan
    return h



class CollisionWorld:
    """Validity of drone-box states and straight motions in one map update (see module)."""

    def __init__(self, *, resolution_m: float, bounds: Bounds, half_extents: np.ndarray,
                 blocked: _Grid, near: _Grid | None, near_center: np.ndarray | None,
                 near_radius_m: float, map_t_s: float, check_step_m: float,
                 meter: WallMeter | None = None, pair_offset_m: float = 0.0) -> None:
        self.resolution_m = resolution_m
        self.pair_offset_m = pair_offset_m
        self.bounds = bounds
        self.half_extents = np.asarray(half_extents, float)
        self.near_center = near_center
        self.near_radius_m = near_radius_m if near is not None else 0.0
        self.map_t_s = map_t_s
        self.check_step_m = check_step_m
        self._blocked = blocked
        self._near = near
        self.meter = meter or WallMeter()
        # Outside (top, bottom) in NED down, only seen-free space is valid (see _build),
        # except below the highest and above the lowest seen-free voxel of its column.
        self.band_down_m: tuple[float, float] = (-math.inf, math.inf)
        self._columns: _Columns | None = None
        self._padded: CollisionWorld | None = None
        self._views: dict[tuple[int, bool], np.ndarray] = {}
        self._yaw_free: CollisionWorld | None = None
        self._yaw_free_build: Callable[[], CollisionWorld] | None = None

    @classmethod
    def from_tree(cls, tree: octomap.OcTree, *, resolution_m: float, bounds: Bounds,
                  half_extents: np.ndarray | tuple[float, float, float],
                  near_center: NED | np.ndarray | None = None, near_radius_m: float = 0.0,
                  near_half_extents: np.ndarray | tuple[float, float, float] | None = None,
                  map_t_s: float = 0.0, check_step_m: float = 0.05,
                  meter: WallMeter | None = None, **footprint) -> CollisionWorld:
        """Grids over `bounds` for a box of `half_extents` (the yaw-free ones, or the box's
        own with `oriented`; `footprint`: `round_xy`, `oriented`, `band_down_m` as for
        `_build`). Near
        the vehicle, a box of `near_half_extents` (default `half_extents`; the airframe's
        own, without margin, is enough) must touch only seen-free voxels."""
        if not math.isclose(tree.getResolution(), resolution_m):
            raise ValueError(f"tree resolution {tree.getResolution()} != {resolution_m}")
        leaves = Leaves.of(tree.write(), tree.getOccupancyThresLog())
        return cls._build(leaves, resolution_m=resolution_m, bounds=bounds,
                          half_extents=half_extents, near_center=near_center,
                          near_radius_m=near_radius_m, near_half_extents=near_half_extents,
                          map_t_s=map_t_s, check_step_m=check_step_m, meter=meter,
                          **footprint)

    @classmethod
    def from_export(cls, export: MapExport, leaves: Leaves | None = None,
                    **kwargs) -> CollisionWorld:
        """As `from_tree`, straight from the export's bytes (no tree is read), or from its
        `leaves` already parsed (`parse_leaves`). The stream holds no occupancy threshold:
        octomap's default (p = 0.5) applies, as in LocalMap."""
        kwargs.setdefault("map_t_s", export.t_s)
        return cls._build(leaves or parse_leaves(export), resolution_m=export.resolution_m,
                          **kwargs)

    @classmethod
    def _build(cls, leaves: Leaves, *, resolution_m: float, bounds: Bounds,
               half_extents: np.ndarray | tuple[float, float, float],
               near_center: NED | np.ndarray | None = None, near_radius_m: float = 0.0,
               near_half_extents: np.ndarray | tuple[float, float, float] | None = None,
               map_t_s: float = 0.0, check_step_m: float = 0.05,
               meter: WallMeter | None = None, round_xy: bool = False,
               oriented: bool = False, band_down_m: tuple[float, float] | None = None,
               rounding_m: float = 0.0) -> CollisionWorld:
        """`oriented`: `half_extents` are the box's own (length along the heading, width,
        height), checked as the two discs of the module docstring; else with `round_xy`
        the disc of radius `half_extents[0]`, else the axis-aligned box. `band_down_m`
        (top, bottom, NED downs): above and below it, as near the vehicle, the box must
        touch only seen-free voxels, wherever it is (the near rule's grid then spans the
        whole state box). `rounding_m` (with
        `oriented`): how much of the box's margin the grid's rounding may spend (see
        ROUNDING_M)."""
        res = resolution_m
        meter = meter or WallMeter()
        h = np.asarray(half_extents, float).reshape(3)
        pair_offset = 0.0
        if oriented:
            pair_offset = h[0] / 2
            radius_m = math.hypot(pair_offset, h[1]) - rounding_m
            h = np.array([radius_m, radius_m, h[2]])
            round_xy = True
        # Half a check step more: a state between two samples of a checked motion is covered.
        reach = reach_cells(h + check_step_m / 2, res)
        c_lo = np.floor(bounds.lo / res).astype(np.int64)
        c_hi = np.floor(bounds.hi / res).astype(np.int64)
        occupied = leaves.rasterise(c_lo - reach, c_hi + reach, only_occupied=True)
        if round_xy:
            radius = (h[0] + check_step_m / 2) / res
            blocked = _Grid(dilate_round(occupied, radius, reach), c_lo)
            meter.cells += occupied.size * len(disc_rectangles(radius, int(reach[0])))
        else:
            blocked = _Grid(dilate_box(occupied, reach), c_lo)
            meter.cells += occupied.size
        meter.leaves += len(leaves.occupied)
        near = None
        center = None
        if near_center is not None and (near_radius_m > 0 or band_down_m is not None):
            center = np.asarray(near_center, float).reshape(3)
            n_lo = np.maximum(np.floor((center - near_radius_m) / res).astype(np.int64), c_lo)
            n_hi = np.minimum(np.floor((center + near_radius_m) / res).astype(np.int64), c_hi)
            if band_down_m is not None:
                n_lo, n_hi = c_lo, c_hi
            n_hi = np.maximum(n_hi, n_lo - 1)  # an empty grid when the vehicle is far outside
            hn = h if near_half_extents is None else np.asarray(near_half_extents, float)
            reach_n = reach_cells(hn.reshape(3) + check_step_m / 2, res)
            u_lo = n_lo - reach_n
            known = leaves.rasterise(u_lo, n_hi + reach_n, only_occupied=False)
            # Every voxel the box can touch within _OWN_REACH_M of the vehicle's cell: the
            # camera never sees beside and just ahead of its own airframe (its field of
            # view starts at the lens), yet the vehicle must be able to start moving.
            here = np.floor(center / res).astype(np.int64)
            own = reach_n + int(round(_OWN_REACH_M / res))
            b_lo = np.maximum(here - own - u_lo, 0)
            b_hi = np.maximum(here + own - u_lo + 1, 0)
            known[b_lo[0]:b_hi[0], b_lo[1]:b_hi[1], b_lo[2]:b_hi[2]] = True
            near = _Grid(~dilate_box(~known, reach_n), n_lo)
            meter.cells += known.size
            if band_down_m is not None:
                n = c_hi - c_lo + 1
                seen_free = known[reach_n[0]:reach_n[0] + n[0], reach_n[1]:reach_n[1] + n[1],
                                  reach_n[2]:reach_n[2] + n[2]] & \
                    ~occupied[reach[0]:reach[0] + n[0], reach[1]:reach[1] + n[1],
                              reach[2]:reach[2] + n[2]]
                columns = _columns(seen_free, c_lo, res)
                meter.cells += seen_free.size
        world = cls(resolution_m=res, bounds=bounds, half_extents=h, blocked=blocked,
                    near=near, near_center=center, near_radius_m=near_radius_m,
                    map_t_s=map_t_s, check_step_m=check_step_m, meter=meter,
                    pair_offset_m=pair_offset)
        if oriented:
            box = np.asarray(half_extents, float).reshape(3)
            r = math.hypot(box[0], box[1])
            world._yaw_free_build = functools.partial(
                cls._build, leaves, resolution_m=res, bounds=bounds,
                half_extents=np.array([r, r, box[2]]), near_center=near_center,
                near_radius_m=near_radius_m, near_half_extents=near_half_extents,
                map_t_s=map_t_s, check_step_m=check_step_m, meter=meter, round_xy=True,
                band_down_m=band_down_m)
        if near is not None and band_down_m is not None:
            world.band_down_m = (float(band_down_m[0]), float(band_down_m[1]))
            world._columns = columns
        return world

    def yaw_free(self) -> CollisionWorld:
        """This world for the disc the box sweeps at any yaw (itself when it is that
        already): where the box facing its way finds no path (a goal beside a column, whose
        last turn has no room), a path valid at every yaw needs no room to turn. Built on
        first use from the same leaves."""
        if self._yaw_free_build is None:
            return self
        if self._yaw_free is None:
            self._yaw_free = self._yaw_free_build()
        return self._yaw_free

    def for_path(self, path) -> CollisionWorld:
        """The world `path` was planned in (see Path.yaw_free), to re-check it in."""
        return self.yaw_free() if getattr(path, "yaw_free", False) else self

    def padded(self) -> CollisionWorld:
        """This world with every obstacle grown by one more voxel, for planning: a path
        planned here survives the voxel or two that depth noise adds at obstacles' edges on
        the next map updates, which the path is re-checked on with the true box (this
        world). Built on first use; the near rule is the same."""
        if self._padded is None:
            grid = self._blocked
            grown = dilate_box(np.pad(grid.cells, _PAD_CELLS, constant_values=True),
                                  np.full(3, _PAD_CELLS))
            self.meter.cells += grown.size
            world = copy.copy(self)
            world._blocked = _Grid(grown, grid.lo)
            world._padded = world
            world._views = {}
            world._yaw_free, world._yaw_free_build = None, None
            self._padded = world
        return self._padded

    def _cells(self, p: np.ndarray) -> np.ndarray:
        return np.floor(p / self.resolution_m).astype(np.int64)

    def _touches(self, p: np.ndarray, headings: np.ndarray | None, outside: bool
                 ) -> np.ndarray:
        """Per point: the box touches an occupied voxel, at its heading (NaN: at some of
        every heading, as a vertical motion keeps whatever yaw it had), or with no headings
        at every one of SOME_HEADINGS (no heading is free)."""
        blocked = self._blocked
        d = self.pair_offset_m
        if d == 0.0:
            return blocked.at(self._cells(p), outside=outside)

        def at(q: np.ndarray, h: float | np.ndarray) -> np.ndarray:
            u = np.stack([np.cos(h) * d, np.sin(h) * d, np.zeros_like(np.asarray(h, float))],
                         axis=-1).reshape(-1, 3)
            return (blocked.at(self._cells(q + u), outside=outside)
                    | blocked.at(self._cells(q - u), outside=outside))

        if headings is None:
            hit = np.ones(len(p), dtype=bool)
            for h in SOME_HEADINGS:
                hit &= at(p, np.full(len(p), h))
            return hit
        h = np.broadcast_to(np.asarray(headings, float), (len(p),))
        hit = np.zeros(len(p), dtype=bool)
        level = np.isfinite(h)
        hit[level] = at(p[level], h[level])
        up = ~level
        if up.any():
            for every in _EVERY_HEADINGS:
                hit[up] |= at(p[up], np.full(int(up.sum()), every))
        return hit

    def valid(self, points: np.ndarray, headings: np.ndarray | None = None) -> np.ndarray:
        """Per (N, 3) point: in bounds, the box touches nothing occupied (at `headings`, see
        `_touches`), and near the vehicle it touches only seen-free voxels."""
        p = np.asarray(points, float).reshape(-1, 3)
        self.meter.calls += 1
        self.meter.states += len(p)
        ok = self.bounds.contains(p) & ~self._touches(p, headings, outside=True)
        if self._near is not None:
            close = np.sum((p - self.near_center) ** 2, axis=1) <= self.near_radius_m ** 2
            close |= self._off_band(p)
            ok &= ~close | self._near.at(self._cells(p), outside=False)
        return ok

    def _off_band(self, p: np.ndarray) -> np.ndarray:
        """Per point: outside the altitude band where unseen space is allowed, and beyond
        its column's seen-free span (see _Columns)."""
        top, bottom = self.band_down_m
        up, down = p[:, 2] < top, p[:, 2] > bottom
        if self._columns is None:
            return up | down
        return self._columns.beyond(p, up, down)

    def valid_everywhere(self, point: NED | np.ndarray) -> bool:
        """`valid` at every heading: where the vehicle may arrive from any side and turn."""
        p = np.asarray(point, float).reshape(1, 3)
        return bool(self.valid(p, np.full(1, np.nan))[0])

    def valid_point(self, x: float, y: float, z: float) -> bool:
        """`valid` for one point at some heading, without numpy's per-call overhead (OMPL
        asks per state)."""
        self.meter.calls += 1
        if not self.bounds.contains_point(x, y, z):
            return False
        res = self.resolution_m
        i, j, k = math.floor(x / res), math.floor(y / res), math.floor(z / res)
        d = self.pair_offset_m
        if d == 0.0:
            if self._blocked.at1(i, j, k, outside=True):
                return False
        elif not self._some_heading_clear(x, y, k):
            return False
        if self._near is None:
            return True
        c = self.near_center
        top, bottom = self.band_down_m
        up, down = z < top, z > bottom
        off_band = (up or down) if self._columns is None else \
            self._columns.beyond_point(x, y, z, up, down)
        if not off_band and \
                (x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2 > self.near_radius_m ** 2:
            return True
        return self._near.at1(i, j, k, outside=False)

    def _some_heading_clear(self, x: float, y: float, k: int) -> bool:
        res, d, blocked = self.resolution_m, self.pair_offset_m, self._blocked
        for h in SOME_HEADINGS:
            ux, uy = math.cos(h) * d, math.sin(h) * d
            if not blocked.at1(math.floor((x + ux) / res), math.floor((y + uy) / res), k,
                               outside=True) and \
                    not blocked.at1(math.floor((x - ux) / res), math.floor((y - uy) / res), k,
                                    outside=True):
                return True
        return False

    def occupied(self, points: np.ndarray, headings: np.ndarray | None = None) -> np.ndarray:
        """Per point: the box touches an occupied voxel (unknown ignored; at `headings` as
        in `valid`). Outside the bounds nothing is known, so False there."""
        p = np.asarray(points, float).reshape(-1, 3)
        self.meter.calls += 1
        self.meter.states += len(p)
        return self._touches(p, headings, outside=False)

    def motion_valid(self, a: NED | np.ndarray, b: NED | np.ndarray) -> bool:
        """Every state along the straight segment, sampled at `check_step_m` or finer, at
        the segment's heading."""
        a, b = np.asarray(a, float), np.asarray(b, float)
        d = b - a
        n = max(1, math.ceil(math.sqrt(float(d @ d)) / self.check_step_m))
        t = np.arange(n + 1) / n
        heading = headings_of(d)[0] if self.pair_offset_m else None
        return bool(self.valid(a + t[:, None] * d, heading).all())

    def _samples(self, points: np.ndarray, sweep: bool = True
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Samples along a polyline at `check_step_m` or finer, in order, their arc lengths
        and the headings to check them at (None for a footprint with no heading, or without
        `sweep`). With a heading, samples around each turn repeat at every heading the yaw
        sweeps there (see YAW_BEFORE_M)."""
        p = np.asarray(points, float).reshape(-1, 3)
        if len(p) < 2:
            return p, np.zeros(len(p)), None if not self.pair_offset_m else np.full(len(p),
                                                                                    np.nan)
        seg = np.diff(p, axis=0)
        length = np.linalg.norm(seg, axis=1)
        n = np.maximum(1, np.ceil(length / self.check_step_m)).astype(np.int64)
        which = np.repeat(np.arange(len(seg)), n)
        t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)) / n[which]
        start_s = np.concatenate([[0.0], np.cumsum(length)])
        samples = np.vstack([p[which] + t[:, None] * seg[which], p[-1:]])
        s = np.concatenate([start_s[which] + t * length[which], start_s[-1:]])
        if not self.pair_offset_m or not sweep:
            return samples, s, None
        seg_heading = headings_of(seg)
        headings = np.concatenate([seg_heading[which], seg_heading[-1:]])
        more_p, more_s, more_h = [samples], [s], [headings]
        for v in range(1, len(seg)):
            h1, h2 = seg_heading[v - 1], seg_heading[v]
            if not (np.isfinite(h1) and np.isfinite(h2)):
                continue
            turn = (h2 - h1 + math.pi) % (2 * math.pi) - math.pi
            steps = math.ceil(abs(turn) / _SWEEP_STEP_RAD)
            if steps == 0:
                continue
            near = np.flatnonzero((s >= start_s[v] - YAW_BEFORE_M)
                                  & (s <= start_s[v] + YAW_AFTER_M))
            around = samples[near]
            at = s[near]
            if abs(turn) >= OVERSHOOT_TURN_RAD:
                u = seg[v - 1] / max(length[v - 1], 1e-9)
                d = np.arange(1, math.ceil(OVERSHOOT_M / self.check_step_m) + 1) \
                    * (OVERSHOOT_M / math.ceil(OVERSHOOT_M / self.check_step_m))
                around = np.vstack([around, p[v] + d[:, None] * u])
                at = np.concatenate([at, np.full(len(d), start_s[v])])
            for k in range(steps + 1):
                more_p.append(around)
                more_s.append(at)
                more_h.append(np.full(len(around), h1 + turn * k / steps))
        if len(more_p) == 1:
            return samples, s, headings
        return np.vstack(more_p), np.concatenate(more_s), np.concatenate(more_h)

    def priced_m(self, points: np.ndarray, unseen_cost: float) -> float:
        """The polyline's length with each stretch where the box may touch unseen voxels
        counted `unseen_cost` times (its plain length where the world knows the unseen only
        near the vehicle): what paths are compared by, so a seen opening beats a shorter way
        through the unseen."""
        p = np.asarray(points, float).reshape(-1, 3)
        if len(p) < 2:
            return 0.0
        near = self._near
        if near is None or not np.isfinite(self.band_down_m[0]):
            return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
        samples, s, _ = self._samples(p, sweep=False)
        seen = near.at(self._cells(samples), outside=False)
        self.meter.calls += 1
        self.meter.states += len(samples)
        step = np.diff(s)
        weight = np.where(seen[1:] & seen[:-1], 1.0, unseen_cost)
        return float(np.sum(step * weight))

    def path_valid(self, points: np.ndarray) -> bool:
        samples, _, headings = self._samples(points)
        return bool(self.valid(samples, headings).all())

    def first_blocked_m(self, points: np.ndarray, max_m: float = math.inf,
                        leave_m: float = 0.0) -> float | None:
        """Arc length of the first sample within `max_m` whose box touches an occupied voxel
        (for re-checking the flown path on each map update), or None. A run of such samples
        at the very start that ends within `leave_m` is not counted: the path there is the
        way out for a vehicle already too close, and a new path would start there too."""
        samples, s, headings = self._samples(points)
        ahead = s <= max_m
        hit_any = self.occupied(samples[ahead], None if headings is None else headings[ahead])
        s_ahead = s[ahead]
        # Per arc length: any of its samples (a turn checks several headings) touches.
        order = np.argsort(s_ahead, kind="stable")
        s_sorted = s_ahead[order]
        unique_s, start = np.unique(s_sorted, return_index=True)
        hit = np.logical_or.reduceat(hit_any[order], start) if len(start) else hit_any[:0]
        if leave_m > 0 and len(hit) and hit[0]:
            out = np.flatnonzero(~hit)
            if len(out) and unique_s[out[0]] <= leave_m:
                hit[:out[0]] = False
        first = np.flatnonzero(hit)
        return float(unique_s[first[0]]) if len(first) else None

    def seen_free_m(self, points: np.ndarray) -> float:
        """Arc length of the first invalid sample (near rule included), or the whole length
        of the polyline when every sample is valid."""
        samples, s, headings = self._samples(points)
        bad = ~self.valid(samples, headings)
        return float(s[bad].min()) if bad.any() else float(s.max()) if len(s) else 0.0

    def repair(self, point: NED | np.ndarray, radius_m: float, every_heading: bool = False
               ) -> NED | None:
        """The nearest valid state within `radius_m`, on a lattice at voxel spacing around
        `point` (the thesis's fixInvalidInputStates), or None; with `every_heading` valid at
        every heading (a goal: the vehicle arrives from any side and holds at any yaw)."""
        p = np.asarray(point, float).reshape(3)
        candidates = p + _lattice(float(radius_m), self.resolution_m)
        headings = np.full(len(candidates), np.nan) if every_heading else None
        ok = np.flatnonzero(self.valid(candidates, headings))
        if not len(ok):
            return None
        x, y, z = candidates[ok[0]]
        return (float(x), float(y), float(z))

    def surely_valid_cells(self) -> tuple[np.ndarray, np.ndarray]:
        """Per cell of the grid (and the index of cells[0, 0, 0]): every state in the cell
        is valid at every heading, except that the fence is not applied (for a grid search,
        whose path is re-checked)."""
        return self._passable(strict=True, index=EVERY), self._blocked.lo

    def surely_valid_blocks(self, block_cells: int) -> tuple[np.ndarray, np.ndarray]:
        """For a grid search on blocks of `block_cells` cells a side: per heading of
        SOME_HEADINGS (a step that way), then for every heading (a vertical step), the blocks
        every state of which is valid at that heading, except that the fence is not applied,
        as (EVERY + 1, nx, ny, nz) over the grid's whole blocks; and the index of the first
        block's first cell. Pooled into blocks before the headings' shifts, which then cost
        a block's worth, not its cells'."""
        f = block_cells
        allowed = self._allowed(strict=True)
        n = np.array(allowed.shape) // f

        def pool(x: np.ndarray, whole: bool) -> np.ndarray:
            x = x[:n[0] * f, :n[1] * f, :n[2] * f].reshape(n[0], f, n[1], f, n[2], f)
            return x.all(axis=(1, 3, 5)) if whole else x.any(axis=(1, 3, 5))

        ok = pool(allowed, whole=True) if f > 1 else allowed
        blocked = pool(self._blocked.cells, whole=False) if f > 1 else self._blocked.cells
        self.meter.cells += 2 * allowed.size
        if not self.pair_offset_m:
            one = ok & ~blocked
            return np.broadcast_to(one, (EVERY + 1, *one.shape)), self._blocked.lo
        views = [self._shifted(blocked, h, f, strict=True) for h in SOME_HEADINGS]
        every = np.logical_or.reduce(views)
        return np.stack([ok & ~v for v in [*views, every]]), self._blocked.lo

    def unseen_blocks(self, block_cells: int) -> np.ndarray | None:
        """Per block of `surely_valid_blocks(block_cells)`: a box in it may touch a voxel
        the map has not seen; None when this world knows that only near the vehicle (no
        altitude band, see _build), so a search cannot price the unseen."""
        if self._near is None or not np.isfinite(self.band_down_m[0]):
            return None
        near, blocked = self._near, self._blocked
        if near.cells.shape != blocked.cells.shape or np.any(near.lo != blocked.lo):
            return None
        f = block_cells
        n = np.array(near.cells.shape) // f
        seen = near.cells[:n[0] * f, :n[1] * f, :n[2] * f].reshape(n[0], f, n[1], f, n[2], f)
        self.meter.cells += near.cells.size
        return ~seen.all(axis=(1, 3, 5))

    def _shifted(self, blocked: np.ndarray, heading: float, f: int, strict: bool
                 ) -> np.ndarray:
        """Blocks (of f cells a side) where the box at `heading` touches an occupied voxel
        from some state in the block (`strict`, over-approximated by whole blocks), or from
        every state in it (f = 1 only; over-approximated: where a disc of the pair surely
        does): `blocked` (per block) looked up where the pair's discs' centres fall."""
        o = self.pair_offset_m / self.resolution_m * np.array([math.cos(heading),
                                                               math.sin(heading)])
        view = np.zeros_like(blocked)
        for sign in (1.0, -1.0):
            spans = []
            for c in sign * o:
                # A state in cell k puts this disc's centre in cell k + floor(c) .. k + ceil(c);
                # a block of f cells from f b, in blocks b + these.
                k_lo, k_hi = math.floor(c + 1e-9), math.ceil(c - 1e-9)
                spans.append(range(k_lo // f, (f - 1 + k_hi) // f + 1))
            disc = None
            for di in spans[0]:
                for dj in spans[1]:
                    part = _shift(blocked, di, dj)
                    disc = part if disc is None else (disc | part if strict else disc & part)
                    self.meter.cells += blocked.size
            view |= disc
        return view

    def _view(self, index: int, strict: bool) -> np.ndarray:
        """Cells where the box at heading SOME_HEADINGS[index] (EVERY: at all of them)
        touches an occupied voxel from some state in the cell (`strict`), or from every
        state in it (else; see `_shifted`)."""
        key = (index, strict)
        view = self._views.get(key)
        if view is not None:
            return view
        cells = self._blocked.cells
        if not self.pair_offset_m:
            view = cells
        elif index == EVERY:
            view = np.zeros_like(cells)
            for i in range(EVERY):
                view |= self._view(i, strict)
        else:
            view = self._shifted(cells, SOME_HEADINGS[index], 1, strict)
        self._views[key] = view
        return view

    def _passable(self, strict: bool, index: int | None = None) -> np.ndarray:
        """Cells where some state may be valid, or (`strict`) where every state is, at
        heading `index` (None: some heading)."""
        if index is None:
            free = np.zeros_like(self._blocked.cells)
            for i in range(EVERY if self.pair_offset_m else 1):
                free |= ~self._view(i, strict)
        else:
            free = ~self._view(index, strict)
        return free & self._allowed(strict)

    def _allowed(self, strict: bool) -> np.ndarray:
        """Cells the bounds and the near rule allow, whatever the obstacles: the near rule
        applies to a cell any part (strict) or all (not strict) of which is near."""
        key = (-1, strict)
        cached = self._views.get(key)
        if cached is not None:
            return cached
        res, blocked = self.resolution_m, self._blocked
        passable = np.ones_like(blocked.cells)
        if strict:  # the grid's first and last cells reach past the bounds
            for axis in range(3):
                k = blocked.lo[axis] + np.arange(passable.shape[axis])
                inside = (k * res >= self.bounds.lo[axis] - 1e-9) & \
                    ((k + 1) * res <= self.bounds.hi[axis] + 1e-9)
                shape = [1, 1, 1]
                shape[axis] = -1
                passable &= inside.reshape(shape)
        if self._near is not None and self._near.cells.size:
            # The near grid may reach past the bounds: work on the overlap only.
            near, c = self._near, self.near_center
            off = near.lo - blocked.lo
            lo = np.maximum(off, 0)
            hi = np.minimum(off + np.array(near.cells.shape), np.array(passable.shape))
            if np.all(hi > lo):
                seen = near.cells[lo[0] - off[0]:hi[0] - off[0], lo[1] - off[1]:hi[1] - off[1],
                                  lo[2] - off[2]:hi[2] - off[2]]
                axes = [np.arange(blocked.lo[i] + lo[i], blocked.lo[i] + hi[i])
                        for i in range(3)]
                if strict:  # the cell's nearest point to the centre
                    d = [np.clip(c[i], k * res, (k + 1) * res) - c[i] for i, k in enumerate(axes)]
                else:  # its farthest
                    d = [np.maximum(np.abs(k * res - c[i]), np.abs((k + 1) * res - c[i]))
                         for i, k in enumerate(axes)]
                inside = (d[0][:, None, None] ** 2 + d[1][None, :, None] ** 2
                          + d[2][None, None, :] ** 2 <= self.near_radius_m ** 2)
                top, bottom = self.band_down_m
                z = axes[2]
                if strict:  # any part of the cell outside the band
                    up, down = z * res < top, (z + 1) * res > bottom
                else:  # all of it
                    up, down = (z + 1) * res <= top, z * res >= bottom
                outside = up[None, None, :] | down[None, None, :]
                if self._columns is not None:
                    outside = self._columns.unseen_off_band(axes, up, down, strict)
                inside = inside | outside
                passable[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] &= seen | ~inside
        self.meter.cells += passable.size
        self._views[key] = passable
        return passable

    def reachable(self, a: NED | np.ndarray, b: NED | np.ndarray) -> bool:
        """False only when no path of valid states can join a and b: a flood fill over
        blocks of cells, each passable if any state in it may be valid. It over-approximates,
        so True proves nothing; False lets a planner give up without spending its budget."""
        f = _COARSE_CELLS
        blocked = self._blocked
        passable = self._passable(strict=False)
        shape = np.array(passable.shape)
        padded = np.zeros(tuple(-(-shape // f) * f), dtype=bool)
        padded[:shape[0], :shape[1], :shape[2]] = passable
        nx, ny, nz = (np.array(padded.shape) // f).tolist()
        coarse = padded.reshape(nx, f, ny, f, nz, f).any(axis=(1, 3, 5))
        ends = []
        for point in (a, b):
            i = (self._cells(np.asarray(point, float).reshape(1, 3))[0] - blocked.lo) // f
            if np.any(i < 0) or np.any(i >= coarse.shape):
                return True
            ends.append(tuple(i.tolist()))
        reached = np.zeros_like(coarse)
        reached[ends[0]] = True
        count = 1
        while not reached[ends[1]]:
            reached |= dilate26(reached) & coarse
            self.meter.cells += coarse.size
            grown = int(np.count_nonzero(reached))
            if grown == count:
                return False
            count = grown
        return True
