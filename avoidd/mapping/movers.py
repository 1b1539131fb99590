"""What moves in the map: obstacles tracked from one map update to the next, and where they
will be.

The octree has no notion of motion: a person walking across the path is a blob of occupied
voxels that appears ahead of where it was and clears behind it as rays see through. On each
map update the occupied voxels between the floor and a few metres up are projected onto a
ground grid and split into blobs of touching cells; a blob small enough to be a person or a
vehicle is associated with the track whose predicted box is nearest (nearest pairs first,
within a gate), and each track follows a constant-velocity model fitted by least squares to
its box's leading edge over the last `_WINDOW_S`. A track that has moved the same way fast
enough over a few updates is a mover. The planner treats the space a mover sweeps over the
next `horizon_s` (`swept_boxes`), grown by the track's uncertainty (more along its motion
than across it); avoidd.planning.mover_sweeps says what the vehicle does about it.

Map deltas rather than the depth frames' foreground: the planner, which needs the
prediction, receives maps, not frames, and a frame sees a mover only while it is in the
camera's 90-degree view; the map keeps what went out of view. Blobs rather than voxels: a
voxel turns occupied and clears over several frames (log-odds), so its own history says
little about speed, while a blob's edges move with the obstacle. The leading edge rather
than the centre: the voxels a mover leaves behind stay occupied until rays have crossed
them a few times (about 0.6 s at 15 frames a second), so a car's blob first grows forward
with a trail that stays put, and its centre moves at half its speed. Per axis the edge that
moves outward is the leading one; both moving outward is a blob being discovered, not
moving. A fit over a window rather than update-to-update differences: at 10 maps a second
a 0.1 m voxel quantises a difference to 1 m/s. Coasting: a mover that walks out of the
camera's view leaves a blob that no longer changes, which says nothing about where it is,
so a track whose box stops changing keeps its velocity for `_COAST_S` (with uncertainty
growing) instead of being read as having stopped; a person who really stopped is treated
as walking on for that long, which errs on the safe side.
Sans-I/O: the map's occupied leaves and its time in, movers and their swept boxes out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from avoidd.clock import SAME_TIME_S

_CELL_VOXELS = 2  # ground grid cell, in voxels
_MIN_ALT_M = 0.3  # below: the floor, which would join every blob into one
_MAX_ALT_M = 4.0
_MAX_SIZE_M = 5.0  # blobs longer are structures, not movers (a car is 4.5 m)
_MIN_CELLS = 2
_GATE_M = 0.6  # a blob this far from a track's predicted box (plus its motion) is new
_MIN_SPEED_M_S = 0.35
_MAX_SPEED_M_S = 6.0
_WINDOW_S = 0.6  # the leading edge is fitted over this much of the track's past ...
_MIN_SPAN_S = 0.2  # ... once it spans this much
_MIN_HITS = 3  # fits of consistent motion before a track is a mover
_MAX_TURN_RAD = math.radians(60.0)
_COAST_S = 1.0  # a mover whose box stops changing is predicted on for this long
_LOST_S = 1.0  # a track neither seen nor coasting is dropped after this
_GROW_M = 0.2  # uncertainty: the swept box grows by this ...
_GROW_PER_S = 0.2  # ... and this much more per second ahead, across the motion
_GROW_ALONG = 0.25  # ... and this fraction of the distance it covers, along the motion
_LEAVES_AT_ONCE = 4096  # free leaves tested against a blob's new cells in one array
# A blob new or grown into space seen free less than this ago that is no taller than a person
# or a car (its top below _CANDIDATE_TOP_M) may be one that has not moved long enough, or
# fast enough, to be tracked: a candidate.
CANDIDATE_YOUNG_S = 1.0
_CANDIDATE_TOP_M = 2.5


@dataclass(frozen=True)
class Mover:
    """A tracked obstacle that moves: its box (voxel indices lo..hi inclusive) as last seen
    changing at `t_s`, and its horizontal velocity."""

    track_id: int
    lo: np.ndarray
    hi: np.ndarray
    velocity_m_s: np.ndarray
    t_s: float

    @property
    def speed_m_s(self) -> float:
        return float(np.hypot(*self.velocity_m_s[:2]))


@dataclass(frozen=True)
class SweptBox:
    """Where one mover may be over the horizon: the union of the horizontal boxes `lo[k]`..
    `hi[k]` (metres, (K, 2) each, from now on), between the downs `down_m` (top, bottom)."""

    track_id: int
    lo: np.ndarray
    hi: np.ndarray
    down_m: tuple[float, float]
    velocity_m_s: np.ndarray


@dataclass
class _Track:
    track_id: int
    lo: np.ndarray  # the box as last seen changing, at t_changed_s
    hi: np.ndarray
    t_s: float  # last matched
    t_changed_s: float
    samples: list[tuple[float, np.ndarray, np.ndarray]] = field(default_factory=list)
    velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros(2))
    hits: int = 0  # consistent fits, less one per inconsistent one
    cells: np.ndarray = field(default_factory=lambda: np.empty((0, 3), np.int64))

    def predicted_box_m(self, t_s: float, res: float) -> tuple[np.ndarray, np.ndarray]:
        shift = self.velocity_m_s * (t_s - self.t_changed_s)
        return self.lo[:2] * res + shift, (self.hi[:2] + 1) * res + shift

    def is_mover(self, t_s: float) -> bool:
        return (self.hits >= _MIN_HITS and math.hypot(*self.velocity_m_s) >= _MIN_SPEED_M_S
                and t_s - self.t_changed_s <= _COAST_S)

    def is_candidate(self, t_s: float, res: float) -> bool:
        return (t_s - self.t_changed_s < CANDIDATE_YOUNG_S and self.t_s >= t_s - SAME_TIME_S
                and -self.lo[2] * res <= _CANDIDATE_TOP_M and not self.is_mover(t_s))


class MoverTracker:
    """Tracks blobs across map updates (see the module docstring)."""

    def __init__(self, resolution_m: float, horizon_s: float = 2.0) -> None:
        self.resolution_m = resolution_m
        self.horizon_s = horizon_s
        self._tracks: list[_Track] = []
        self._next_id = 1
        self.movers: list[Mover] = []
        self._free: _FreeCells | None = None  # the last update's seen-free cells

    def update(self, first: np.ndarray, size: np.ndarray, t_s: float,
               free_first: np.ndarray | None = None,
               free_size: np.ndarray | None = None) -> list[Mover]:
        """Track the occupied leaves of one map update (first voxel index (M, 3) and edge in
        voxels (M,), octomap's keys less its origin) at map time `t_s`; the movers now.
        With the free leaves too, a box grows only where the last update had seen free
        space (see _FreeCells); without them every outward growth counts."""
        blobs = self._blobs(np.asarray(first, np.int64).reshape(-1, 3),
                            np.asarray(size, np.int64).reshape(-1))
        self._match(blobs, t_s)
        if free_first is not None and free_size is not None:
            self._free = _FreeCells.of(np.asarray(free_first, np.int64).reshape(-1, 3),
                                       np.asarray(free_size, np.int64).reshape(-1),
                                       self.resolution_m)
        self.movers = [Mover(t.track_id, t.lo, t.hi, np.append(t.velocity_m_s, 0.0),
                             t.t_changed_s)
                       for t in self._tracks if t.is_mover(t_s)]
        return self.movers

    def candidates(self, t_s: float) -> list[tuple[np.ndarray, np.ndarray]]:
        """Horizontal boxes (metres, low and high corners) of the blobs in this update that
        may yet turn out to move: new or grown into space seen free lately
        (`CANDIDATE_YOUNG_S`), and low enough to be a person or a car. A person first seen at
        the camera's range needs a few maps to be tracked, which at full cruise is most of the
        distance to stop in, and a slow walker's blob grows a voxel at a time, too little for
        a fit; tall things (poles, walls) do not walk."""
        res = self.resolution_m
        return [(t.lo[:2] * res, (t.hi[:2] + 1) * res) for t in self._tracks
                if t.is_candidate(t_s, res)]

    def reset(self) -> None:
        """A new map (a pose jump): what was tracked is in the old frame."""
        self._tracks.clear()
        self.movers = []
        self._free = None

    def swept_boxes(self, t_s: float) -> list[SweptBox]:
        """Per mover, the boxes (metres) it covers from `t_s` to `horizon_s` ahead, grown by
        its uncertainty: more along its motion (its speed may be off) than across it, and
        more the longer since its box last changed (it may be coasting)."""
        res = self.resolution_m
        out = []
        for m in self.movers:
            v = m.velocity_m_s[:2]
            speed = m.speed_m_s
            along = np.abs(v) / max(speed, 1e-9)
            lead_s = max(0.0, t_s - m.t_s)
            steps = max(1, math.ceil(speed * self.horizon_s / res))
            ahead = lead_s + self.horizon_s * np.arange(steps + 1)[:, None] / steps
            grow = _GROW_M + _GROW_PER_S * ahead + _GROW_ALONG * speed * ahead * along
            shift = v * ahead
            out.append(SweptBox(m.track_id, m.lo[:2] * res + shift - grow,
                                (m.hi[:2] + 1) * res + shift + grow,
                                (float(m.lo[2] * res), float((m.hi[2] + 1) * res)), v.copy()))
        return out

    def _blobs(self, first: np.ndarray, size: np.ndarray) -> list[tuple[np.ndarray, ...]]:
        """(centre m (2,), voxel lo (3,), voxel hi (3,), cells (C, 3)) of each small blob
        of occupied voxels between _MIN_ALT_M and _MAX_ALT_M, found on the ground grid; its
        cells are the 3-D ones (of _CELL_VOXELS) its voxels are in."""
        res = self.resolution_m
        # NED down: altitude is -(index + 0.5) * res.
        top_alt = -(first[:, 2] * res)
        bottom_alt = -((first[:, 2] + size) * res)
        keep = (top_alt > _MIN_ALT_M) & (bottom_alt < _MAX_ALT_M) & (size <= 4)
        first, size = first[keep], size[keep]
        if not len(first):
            return []
        voxels = _expand(first, size)
        voxels = voxels[(-(voxels[:, 2] + 0.5) * res > _MIN_ALT_M)
                        & (-(voxels[:, 2] + 0.5) * res < _MAX_ALT_M)]
        if not len(voxels):
            return []
        cells = voxels[:, :2] // _CELL_VOXELS
        origin = cells.min(axis=0) - 1
        shape = cells.max(axis=0) - origin + 2
        image = np.zeros(tuple(shape), np.uint8)
        image[cells[:, 0] - origin[0], cells[:, 1] - origin[1]] = 1
        count, labels, stats, _ = cv2.connectedComponentsWithStats(image, connectivity=8)
        label_of = labels[cells[:, 0] - origin[0], cells[:, 1] - origin[1]]
        cell_m = _CELL_VOXELS * res
        blobs = []
        for k in range(1, count):
            w, h, area = stats[k, cv2.CC_STAT_WIDTH], stats[k, cv2.CC_STAT_HEIGHT], \
                stats[k, cv2.CC_STAT_AREA]
            if area < _MIN_CELLS or max(w, h) * cell_m > _MAX_SIZE_M:
                continue
            mine = voxels[label_of == k]
            lo, hi = mine.min(axis=0), mine.max(axis=0)
            centre = (mine[:, :2].mean(axis=0) + 0.5) * res
            blobs.append((centre, lo, hi, np.unique(mine // _CELL_VOXELS, axis=0)))
        return blobs

    def _match(self, blobs: list[tuple[np.ndarray, ...]], t_s: float) -> None:
        """Each blob to the unclaimed track whose predicted box is nearest, within the gate,
        nearest pairs first; the rest start tracks; tracks neither seen nor coasting end."""
        res = self.resolution_m
        pairs = []
        for j, track in enumerate(self._tracks):
            dt = t_s - track.t_s
            if dt <= 0:
                continue
            p_lo, p_hi = track.predicted_box_m(t_s, res)
            gate = _GATE_M + _MAX_SPEED_M_S * dt * 0.5
            for i, (_, lo, hi, _) in enumerate(blobs):
                b_lo, b_hi = lo[:2] * res, (hi[:2] + 1) * res
                gap = float(np.linalg.norm(np.maximum(0.0, np.maximum(b_lo - p_hi, p_lo - b_hi))))
                if gap <= gate:
                    centres = float(np.linalg.norm((b_lo + b_hi - p_lo - p_hi) / 2))
                    pairs.append((gap + 0.1 * centres, i, j))
        used_blobs, used_tracks = set(), set()
        for _, i, j in sorted(pairs):
            if i in used_blobs or j in used_tracks:
                continue
            used_blobs.add(i)
            used_tracks.add(j)
            self._follow(self._tracks[j], blobs[i][1], blobs[i][2], blobs[i][3], t_s)
        for i, (_, lo, hi, cells) in enumerate(blobs):
            if i not in used_blobs:
                self._tracks.append(_Track(self._next_id, lo, hi, t_s, t_s,
                                           [(t_s, *_edges_m(lo, hi, res))], cells=cells))
                self._next_id += 1
        self._tracks = [t for t in self._tracks
                        if t_s - t.t_s < _LOST_S or t.is_mover(t_s)]

    def _follow(self, track: _Track, lo: np.ndarray, hi: np.ndarray, cells: np.ndarray,
                t_s: float) -> None:
        """A matched blob. Only a box whose side moved outward into space seen free is a
        sample of where the leading edge is: an unchanged box is no news (the mover may have
        left the view), one that only shrank is a trail cleared, or the rays clearing where
        a mover was as it leaves the view, and one that grew into space nobody had seen is
        more of it being discovered (a wall's far end as the camera comes closer); all
        coast on the velocity the window's fit last gave."""
        track.t_s = t_s
        new_cells = _new_cells(cells, track.cells)
        track.cells = cells
        outward = bool(np.any(lo[:2] < track.lo[:2]) or np.any(hi[:2] > track.hi[:2]))
        if outward and self._free is not None and not self._free.holds_most(new_cells):
            outward = False
        if not outward:
            track.lo, track.hi = lo, hi
            if t_s - track.t_changed_s > _COAST_S:
                track.velocity_m_s, track.hits = np.zeros(2), 0
            return
        track.lo, track.hi, track.t_changed_s = lo, hi, t_s
        track.samples = [s for s in track.samples if s[0] >= t_s - _WINDOW_S - 1e-9]
        track.samples.append((t_s, *_edges_m(lo, hi, self.resolution_m)))
        if len(track.samples) < 3 or t_s - track.samples[0][0] < _MIN_SPAN_S - 1e-9:
            return
        measured = _leading_edge_velocity(track.samples)
        speed = float(np.hypot(*measured))
        if speed > _MAX_SPEED_M_S:  # a jump, not motion: start over from here
            track.velocity_m_s, track.hits = np.zeros(2), 0
            track.samples = track.samples[-1:]
            return
        old = track.velocity_m_s
        moving = speed >= _MIN_SPEED_M_S
        same_way = moving and (float(np.hypot(*old)) < _MIN_SPEED_M_S
                               or _angle(old, measured) <= _MAX_TURN_RAD)
        track.hits = min(track.hits + 1, 2 * _MIN_HITS) if same_way \
            else max(track.hits - 1, 0)
        track.velocity_m_s = measured


def _edges_m(lo: np.ndarray, hi: np.ndarray, res: float) -> tuple[np.ndarray, np.ndarray]:
    """A box's horizontal edges in metres: the low sides, the high sides."""
    return lo[:2] * res, (hi[:2] + 1) * res


def _leading_edge_velocity(samples: list[tuple[float, np.ndarray, np.ndarray]]) -> np.ndarray:
    """Per axis, the least-squares rate of the edge that moves outward (the high side moving
    up, or the low side moving down); none where both move outward (a blob being
    discovered), and an edge moving inward is a trail clearing, which says nothing."""
    t = np.array([s[0] for s in samples])
    t = t - t.mean()
    lo = np.array([s[1] for s in samples])
    hi = np.array([s[2] for s in samples])
    denom = float(t @ t)
    rate_lo = (t @ (lo - lo.mean(axis=0))) / denom
    rate_hi = (t @ (hi - hi.mean(axis=0))) / denom
    up, down = np.maximum(rate_hi, 0.0), np.minimum(rate_lo, 0.0)
    both = (up > _MIN_SPEED_M_S / 2) & (down < -_MIN_SPEED_M_S / 2)
    return np.where(both, 0.0, up + down)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    na, nb = float(np.hypot(*a)), float(np.hypot(*b))
    if na == 0.0 or nb == 0.0:
        return math.pi
    return math.acos(max(-1.0, min(1.0, float(a @ b) / (na * nb))))


def _expand(first: np.ndarray, size: np.ndarray) -> np.ndarray:
    """The voxels of leaves of edge <= 4 voxels, as (N, 3) indices."""
    out = [first[size == 1]]
    for n in (2, 4):
        at = first[size == n]
        if len(at):
            k = np.arange(n)
            offsets = np.stack(np.meshgrid(k, k, k, indexing="ij"), -1).reshape(-1, 3)
            out.append((at[:, None, :] + offsets[None]).reshape(-1, 3))
    return np.concatenate(out) if out else np.empty((0, 3), np.int64)


def _new_cells(cells: np.ndarray, before: np.ndarray) -> np.ndarray:
    """The rows of `cells` (C, 3) not in `before`."""
    if not len(before):
        return cells
    old = {tuple(c) for c in before.tolist()}
    keep = np.array([tuple(c) not in old for c in cells.tolist()], bool)
    return cells[keep]


@dataclass(frozen=True)
class _FreeCells:
    """Cells (of `_CELL_VOXELS` a side, between _MIN_ALT_M and _MAX_ALT_M) where some voxel
    was seen free. A real mover's leading edge moves into space the camera saw free, for it
    saw through it before the mover got there; a static object's blob grows into space
    nobody had seen, as more of it comes into view or range. In 3-D, not on the ground:
    rays that passed over a car's roof saw the columns behind its near side free, but not
    at the car's height, where the rest of it is being discovered. Kept as the free leaves'
    boxes in cells and asked only about the few cells a blob grew into: a dense grid of
    the whole window would cost more per map than the rest of the tracker."""

    lo: np.ndarray  # (L, 3) first cell of each free leaf
    hi: np.ndarray  # (L, 3) one past its last

    @classmethod
    def of(cls, first: np.ndarray, size: np.ndarray, res: float) -> _FreeCells:
        top_alt = -(first[:, 2] * res)
        bottom_alt = -((first[:, 2] + size) * res)
        keep = (top_alt > _MIN_ALT_M) & (bottom_alt < _MAX_ALT_M)
        first, size = first[keep], size[keep]
        return cls(first // _CELL_VOXELS, (first + size[:, None] - 1) // _CELL_VOXELS + 1)

    def holds_most(self, cells: np.ndarray) -> bool:
        """At least half of `cells` (C, 3) were seen free (none: no growth to judge)."""
        if not len(cells):
            return False
        near = np.all((self.lo <= cells.max(axis=0)) & (self.hi > cells.min(axis=0)), axis=1)
        lo, hi = self.lo[near], self.hi[near]
        free = np.zeros(len(cells), bool)
        for k in range(0, len(lo), _LEAVES_AT_ONCE):
            a, b = lo[None, k:k + _LEAVES_AT_ONCE], hi[None, k:k + _LEAVES_AT_ONCE]
            c = cells[:, None, :]
            free |= np.all((c >= a) & (c < b), axis=2).any(axis=1)
        return bool(free.sum() * 2 >= len(cells))
