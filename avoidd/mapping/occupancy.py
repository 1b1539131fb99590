"""The three states a map query answers."""

from __future__ import annotations

from enum import IntEnum


class Occupancy(IntEnum):
    """Values match octomap's `getLabels`: -1 never observed, 0 seen free, 1 occupied."""

    UNKNOWN = -1
    FREE = 0
    OCCUPIED = 1
