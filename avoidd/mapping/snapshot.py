"""What the planner process receives: an immutable, serialised copy of the local map.

`binary` is octomap's `writeBinary()` format (occupied / free / unknown per voxel, no
probabilities): ~2 bits per node, readable by octomap and, header stripped, by fcl.
"""

from __future__ import annotations

import math
import platform
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import octomap

from avoidd.mapping.leaves import occupied_centres

if TYPE_CHECKING:
    import fcl

# Where an OcTree stream's header ends and its node data starts (octomap's write()).
OT_DATA_MARKER = b"\ndata\n"
# Whether C `char` is unsigned here, as fcl's binding converts the stream to vector<char>:
# unsigned on Linux on ARM, POWER and s390, signed on x86 and on Apple's arm64. A wrong guess
# shows as fcl's OverflowError and is corrected once (see fcl_octree).
_char_unsigned = (platform.system() != "Darwin" and
                  platform.machine().lower().startswith(("aarch64", "arm", "ppc", "s390")))


@dataclass(frozen=True)
class MapSnapshot:
    """The map at `t_s`; `bbox` is (min corner, max corner) of the rolling window in NED."""

    binary: bytes
    resolution_m: float
    t_s: float
    num_leaves: int
    bbox: tuple[tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class MapExport:
    """The live tree with its probabilities (`OcTree.write()`), taken in a few ms: the
    perception process ships this, and whoever plans turns it into a MapSnapshot in its own
    process, so the map's 15-35 ms `writeBinary` never stalls the camera loop."""

    data: bytes
    resolution_m: float
    t_s: float
    num_leaves: int
    bbox: tuple[tuple[float, float, float], tuple[float, float, float]]

    def snapshot(self) -> MapSnapshot:
        """The `writeBinary()` image, written from a copy so no live state is touched."""
        copy = octomap.OcTree.read(self.data)
        return MapSnapshot(binary=copy.writeBinary(), resolution_m=self.resolution_m,
                           t_s=self.t_s, num_leaves=copy.getNumLeafNodes(), bbox=self.bbox)


def data_stream(binary: bytes) -> bytes:
    """The node stream of a `writeBinary()` file: everything after the `data` header line."""
    at = binary.find(OT_DATA_MARKER)
    if not binary.startswith(b"# Octomap OcTree binary file") or at < 0:
        raise ValueError("not an octomap writeBinary() file")
    return binary[at + len(OT_DATA_MARKER):]


def octree_from_snapshot(s: MapSnapshot) -> octomap.OcTree:
    """An octomap tree of the snapshot (occupied leaves at the clamping maximum)."""
    tree = octomap.OcTree(s.resolution_m)
    if not tree.readBinary(s.binary):
        raise ValueError("octomap could not read the snapshot")
    return tree


def snapshot_occupied_centres(s: MapSnapshot) -> np.ndarray:
    """(M, 3) occupied voxel centres of a snapshot (see leaves.occupied_centres)."""
    return occupied_centres(octree_from_snapshot(s), s.resolution_m)


def fcl_octree(s: MapSnapshot) -> fcl.OcTree:
    """An fcl collision octree of the snapshot; unknown space counts as free in fcl.

    fcl reads the bare node stream as C chars: the header must go (fcl would parse it as
    nodes and build a wrong tree without any error) and each byte must be given as a value
    the platform's `char` holds (see char_values).
    """
    import fcl

    global _char_unsigned
    stream = data_stream(s.binary)
    try:
        return fcl.OcTree(s.resolution_m, char_values(stream, _char_unsigned))
    except OverflowError:  # the conversion to char refused a value: the guess was wrong
        _char_unsigned = not _char_unsigned
        return fcl.OcTree(s.resolution_m, char_values(stream, _char_unsigned))


def char_values(stream: bytes, unsigned: bool) -> list[int]:
    """The bytes as C `char` values: 0..255 where char is unsigned (aarch64 Linux), -128..127
    where it is signed (x86_64); the same bits either way."""
    return list(stream) if unsigned else np.frombuffer(stream, dtype=np.int8).tolist()


def fcl_box_collides(tree: fcl.OcTree, center: np.ndarray, half_extents: np.ndarray,
                     yaw_rad: float = 0.0) -> bool:
    """Whether a box (yawed about NED down) overlaps an occupied voxel of the fcl tree."""
    import fcl

    size = 2.0 * np.asarray(half_extents, float)
    c, s_ = math.cos(yaw_rad), math.sin(yaw_rad)
    rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
    box = fcl.CollisionObject(fcl.Box(*size), fcl.Transform(rot, np.asarray(center, float)))
    octree = fcl.CollisionObject(tree, fcl.Transform())
    return fcl.collide(box, octree, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


class FclBoxChecker:
    """Box-vs-map checks in a loop: reuses the fcl objects that `fcl_box_collides` builds
    on every call (~3 us per check instead of ~11 us)."""

    def __init__(self, tree: fcl.OcTree, half_extents: np.ndarray) -> None:
        import fcl

        self._fcl = fcl
        self._octree = fcl.CollisionObject(tree, fcl.Transform())
        self._box = fcl.CollisionObject(fcl.Box(*(2.0 * np.asarray(half_extents, float))),
                                        fcl.Transform())
        self._request = fcl.CollisionRequest()

    def collides(self, center: np.ndarray, yaw_rad: float = 0.0) -> bool:
        c, s_ = math.cos(yaw_rad), math.sin(yaw_rad)
        rot = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        self._box.setTransform(self._fcl.Transform(rot, np.asarray(center, float)))
        result = self._fcl.CollisionResult()
        return self._fcl.collide(self._box, self._octree, self._request, result) > 0
