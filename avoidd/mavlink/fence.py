"""The autopilot's own geofence, read from its FENCE_* parameters (ArduPilot AC_Fence).

FENCE_TYPE is a bitmask: 1 maximum altitude (FENCE_ALT_MAX, metres above home), 2 a circle
around home (FENCE_RADIUS, metres), 4 polygons, 8 minimum altitude. Only the circle and the
ceiling are taken here; a polygon is the autopilot's to enforce.
"""

from __future__ import annotations

FENCE_PARAMS = ("FENCE_ENABLE", "FENCE_TYPE", "FENCE_RADIUS", "FENCE_ALT_MAX")
_ALT_MAX = 1
_CIRCLE = 2


def autopilot_fence(params: dict[str, float]) -> tuple[float | None, float | None] | None:
    """(radius_m, ceiling_m) of an enabled fence, None for a part it does not enforce;
    None while any FENCE_* parameter is still unknown."""
    if any(name not in params for name in FENCE_PARAMS):
        return None
    if params["FENCE_ENABLE"] < 0.5:
        return (None, None)
    kinds = int(params["FENCE_TYPE"])
    radius = params["FENCE_RADIUS"] if kinds & _CIRCLE and params["FENCE_RADIUS"] > 0 else None
    ceiling = params["FENCE_ALT_MAX"] if kinds & _ALT_MAX and params["FENCE_ALT_MAX"] > 0 \
        else None
    return (radius, ceiling)
