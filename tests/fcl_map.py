"""The map snapshot as an fcl octree, and box checks against it: the reference the planner's
own collision checks are measured against (tests and bench/map_costs.py), not product code.

fcl is the simulator extra's; the drone has none.
"""

from __future__ import annotations

import math
import platform

import fcl
import numpy as np

from avoidd.mapping.leaves_stream import OT_DATA_MARKER
from avoidd.mapping.snapshot import MapSnapshot

# Whether C `char` is unsigned here, as fcl's binding converts the stream to vector<char>:
# unsigned on Linux on ARM, POWER and s390, signed on x86 and on Apple's arm64. A wrong guess
# shows as fcl's OverflowError and is corrected once (see fcl_octree).
_char_unsigned = (platform.system() != "Darwin" and
                  platform.machine().lower().startswith(("aarch64", "arm", "ppc", "s390")))


def data_stream(binary: bytes) -> bytes:
    """The node stream of a `writeBinary()` file: everything after the `data` header line."""
    at = binary.find(OT_DATA_MARKER)
    if not binary.startswith(b"# Octomap OcTree binary file") or at < 0:
        raise ValueError("not an octomap writeBinary() file")
    return binary[at + len(OT_DATA_MARKER):]


def fcl_octree(s: MapSnapshot) -> fcl.OcTree:
    """An fcl collision octree of the snapshot; unknown space counts as free in fcl.

    fcl reads the bare node stream as C chars: the header must go (fcl would parse it as
    nodes and build a wrong tree without any error) and each byte must be given as a value
    the platform's `char` holds (see char_values).
    """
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
