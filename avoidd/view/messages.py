"""The live view's messages, as plain JSON in Foxglove's well-known schemas: no I/O, no SDK.

Why JSON and not the SDK's protobuf objects: a JSON message is a dict the tests read back as
it is (the SDK's objects are opaque), its size is known before it is sent (the bandwidth cap
drops by size), and its bulk, the depth image and the voxels, is binary anyway (base64, a
third larger). Foxglove and Lichtblick take JSON messages of their well-known schemas
(`foxglove.PointCloud` and the others) when the channel's JSON Schema names the schema and
marks its bytes fields `contentEncoding: base64`, as `SCHEMAS` does.

Frames: `map` is the view's root, z up, so Foxglove's ground grid is the ground; `ned`
hangs under it turned 180 degrees about north (x north, y west, z up becomes NED) and
carries everything avoidd knows in NED unchanged; `body` (FRD) is the vehicle, under `ned`.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from avoidd.geometry import NED, rotation_from_euler
from avoidd.sensing.quaternion import quaternion_from_rotation

FRAME_MAP = "map"
FRAME_NED = "ned"
FRAME_BODY = "body"
FRAME_CAMERA = "camera"

TOPIC_TF = "/tf"
TOPIC_POSE = "/avoidd/pose"
TOPIC_HEALTH = "/avoidd/health"
TOPIC_PLAN = "/avoidd/plan"
TOPIC_SECTORS = "/avoidd/sectors"
TOPIC_TRACK = "/avoidd/track"
TOPIC_VOXELS = "/avoidd/voxels"
TOPIC_DEPTH = "/avoidd/depth"

# Orange path, green reference, grey track; sectors red when near, amber further.
_PATH_RGBA = (1.0, 0.55, 0.0, 1.0)
_REFERENCE_RGBA = (0.1, 0.9, 0.2, 1.0)
_HOLD_RGBA = (0.9, 0.1, 0.1, 1.0)
_TRACK_RGBA = (0.6, 0.6, 0.6, 1.0)
_NEAR_RGBA = (1.0, 0.1, 0.1, 1.0)
_FAR_RGBA = (1.0, 0.75, 0.0, 1.0)
SECTOR_NEAR_M = 1.5
_DIGITS = 3  # millimetres: all a view needs, and shorter JSON


# --- the pieces -----------------------------------------------------------------------------


def stamp(t_s: float) -> dict[str, int]:
    """Foxglove's time: whole seconds and nanoseconds (a negative time is clamped to 0)."""
    ns = max(0, round(t_s * 1e9))
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def vector(v: Sequence[float]) -> dict[str, float]:
    return {"x": round(float(v[0]), _DIGITS), "y": round(float(v[1]), _DIGITS),
            "z": round(float(v[2]), _DIGITS)}


def quaternion(q_wxyz: Sequence[float]) -> dict[str, float]:
    w, x, y, z = (round(float(c), 6) for c in q_wxyz)
    return {"x": x, "y": y, "z": z, "w": w}


def attitude_quaternion(roll_rad: float, pitch_rad: float, yaw_rad: float) -> dict[str, float]:
    """Body FRD in NED, as ArduPilot's ATTITUDE gives it."""
    return quaternion(quaternion_from_rotation(rotation_from_euler(roll_rad, pitch_rad,
                                                                   yaw_rad)))


def yaw_quaternion(yaw_rad: float) -> dict[str, float]:
    """A turn of `yaw_rad` about NED's down (clockwise seen from above)."""
    return quaternion((math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)))


IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
# NED under the z-up map frame: 180 degrees about x (north stays, east -> west, down -> up).
NED_IN_MAP = {"x": 1.0, "y": 0.0, "z": 0.0, "w": 0.0}


def pose(position: Sequence[float], orientation: dict[str, float] = IDENTITY) -> dict:
    return {"position": vector(position), "orientation": orientation}


def colour(rgba: Sequence[float]) -> dict[str, float]:
    r, g, b, a = rgba
    return {"r": r, "g": g, "b": b, "a": a}


# Every primitive list of a SceneEntity, given even when empty: a viewer reading JSON need
# not default a missing one.
_PRIMITIVES = ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts",
               "models")


def _entity(t_s: float, entity_id: str, **primitives: list) -> dict:
    return {"timestamp": stamp(t_s), "frame_id": FRAME_NED, "id": entity_id,
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
            **{name: [] for name in _PRIMITIVES}, **primitives}


def _line(points: Sequence[Sequence[float]], rgba: Sequence[float], thickness_px: float,
          strip: bool = True) -> dict:
    return {"type": 0 if strip else 2, "pose": pose((0.0, 0.0, 0.0)),
            "thickness": thickness_px, "scale_invariant": True,
            "points": [vector(p) for p in points], "color": colour(rgba), "colors": [],
            "indices": []}


def _sphere(at: Sequence[float], size_m: float, rgba: Sequence[float]) -> dict:
    return {"pose": pose(at), "size": vector((size_m, size_m, size_m)),
            "color": colour(rgba)}


def scene(t_s: float, entity_id: str, **primitives: list) -> dict:
    """A SceneUpdate replacing entity `entity_id` (an empty one clears what it showed)."""
    return {"deletions": [], "entities": [_entity(t_s, entity_id, **primitives)]}


# --- the messages ---------------------------------------------------------------------------


def transforms(t_s: float, position: NED, roll_rad: float, pitch_rad: float,
               yaw_rad: float) -> dict:
    """FrameTransforms: `ned` under `map`, and the vehicle's `body` under `ned`."""
    return {"transforms": [
        {"timestamp": stamp(t_s), "parent_frame_id": FRAME_MAP, "child_frame_id": FRAME_NED,
         "translation": vector((0.0, 0.0, 0.0)), "rotation": NED_IN_MAP},
        {"timestamp": stamp(t_s), "parent_frame_id": FRAME_NED, "child_frame_id": FRAME_BODY,
         "translation": vector(position),
         "rotation": attitude_quaternion(roll_rad, pitch_rad, yaw_rad)},
    ]}


def vehicle_pose(t_s: float, position: NED, roll_rad: float, pitch_rad: float,
                 yaw_rad: float) -> dict:
    """PoseInFrame of the vehicle in NED."""
    return {"timestamp": stamp(t_s), "frame_id": FRAME_NED,
            "pose": pose(position, attitude_quaternion(roll_rad, pitch_rad, yaw_rad))}


def plan(t_s: float, path: Sequence[NED] | None, reference: NED | None,
         holding_at: NED | None) -> dict:
    """SceneUpdate of the planned path (a line), the reference point the setpoints follow
    (green) and the point held (red) while holding."""
    lines = [_line(path, _PATH_RGBA, 3.0)] if path is not None and len(path) >= 2 else []
    spheres = []
    if reference is not None and all(map(math.isfinite, reference)):
        spheres.append(_sphere(reference, 0.25, _REFERENCE_RGBA))
    if holding_at is not None:
        spheres.append(_sphere(holding_at, 0.35, _HOLD_RGBA))
    return scene(t_s, "plan", lines=lines, spheres=spheres)


def track(t_s: float, points: Sequence[NED]) -> dict:
    """SceneUpdate of the track flown (a line through the points kept)."""
    lines = [_line(points, _TRACK_RGBA, 2.0)] if len(points) >= 2 else []
    return scene(t_s, "track", lines=lines)


def sector_arcs(t_s: float, position: NED, yaw_rad: float, distances_cm: np.ndarray,
                max_cm: int) -> dict:
    """SceneUpdate of the OBSTACLE_DISTANCE sectors that hold an obstacle: one arc each, at
    its distance, across its width, at the vehicle's height (the sectors are levelled).
    Sector 0 is ahead and they go clockwise, as in the message; red within SECTOR_NEAR_M.
    A sector at max_cm + 1 (nothing there) or 65535 (unknown) draws nothing."""
    d = np.asarray(distances_cm)
    width = 2.0 * math.pi / len(d) if len(d) else 0.0
    near, far = [], []
    for i in np.flatnonzero(d <= max_cm):
        r = float(d[i]) / 100.0
        a0, a1 = yaw_rad + (i - 0.5) * width, yaw_rad + (i + 0.5) * width
        ends = [(position[0] + r * math.cos(a), position[1] + r * math.sin(a), position[2])
                for a in (a0, a1)]
        (near if r < SECTOR_NEAR_M else far).extend(ends)
    lines = [_line(pts, rgba, 4.0, strip=False)
             for pts, rgba in ((near, _NEAR_RGBA), (far, _FAR_RGBA)) if pts]
    return scene(t_s, "sectors", lines=lines)


def voxel_cloud(t_s: float, centres_ned: np.ndarray) -> dict:
    """PointCloud of occupied voxel centres (N, 3) in NED, float32 x, y, z."""
    pts = np.ascontiguousarray(np.asarray(centres_ned, dtype="<f4").reshape(-1, 3))
    return {"timestamp": stamp(t_s), "frame_id": FRAME_NED, "pose": pose((0.0, 0.0, 0.0)),
            "point_stride": 12,
            "fields": [{"name": n, "offset": 4 * i, "type": 7} for i, n in enumerate("xyz")],
            "data": base64.b64encode(pts.tobytes()).decode("ascii")}


def depth_image(t_s: float, png: bytes) -> dict:
    """CompressedImage of the decimated depth image (8-bit PNG, near is bright)."""
    return {"timestamp": stamp(t_s), "frame_id": FRAME_CAMERA,
            "data": base64.b64encode(png).decode("ascii"), "format": "png"}


def health(t_s: float, action: str, reasons: Sequence[str], phase: str,
           holding: bool, system_status: int, dropped: dict[str, int]) -> dict:
    """avoidd.Health: the failsafe ladder's verdict and its reasons, the mission's phase,
    whether the vehicle holds (a failsafe or no path yet), and what the view dropped."""
    return {"timestamp": stamp(t_s), "action": action, "reasons": list(reasons),
            "phase": phase, "holding": holding, "system_status": system_status,
            "dropped": dict(dropped)}


def encode(message: dict) -> bytes:
    """Compact JSON; a NaN or infinity (which JSON cannot carry) is an error here, not in the
    viewer."""
    return json.dumps(message, separators=(",", ":"), allow_nan=False).encode("utf-8")


# --- the channels' schemas ------------------------------------------------------------------


def _obj(title: str | None = None, **properties: Any) -> dict:
    out: dict[str, Any] = {"type": "object", "properties": properties}
    if title is not None:
        out["title"] = title
    return out


_NUM, _INT, _STR, _BOOL = ({"type": "number"}, {"type": "integer"}, {"type": "string"},
                           {"type": "boolean"})
_BYTES = {"type": "string", "contentEncoding": "base64"}
_TIME = _obj("time", sec=_INT, nsec=_INT)
_DURATION = _obj("duration", sec=_INT, nsec=_INT)
_VECTOR = _obj("foxglove.Vector3", x=_NUM, y=_NUM, z=_NUM)
_QUATERNION = _obj("foxglove.Quaternion", x=_NUM, y=_NUM, z=_NUM, w=_NUM)
_POSE = _obj("foxglove.Pose", position=_VECTOR, orientation=_QUATERNION)
_COLOR = _obj("foxglove.Color", r=_NUM, g=_NUM, b=_NUM, a=_NUM)


def _array(items: dict) -> dict:
    return {"type": "array", "items": items}


_LINE = _obj("foxglove.LinePrimitive", type=_INT, pose=_POSE, thickness=_NUM,
             scale_invariant=_BOOL, points=_array(_VECTOR), color=_COLOR,
             colors=_array(_COLOR), indices=_array(_INT))
_SPHERE = _obj("foxglove.SpherePrimitive", pose=_POSE, size=_VECTOR, color=_COLOR)
_ENTITY = _obj("foxglove.SceneEntity", timestamp=_TIME, frame_id=_STR, id=_STR,
               lifetime=_DURATION, frame_locked=_BOOL,
               metadata=_array(_obj("foxglove.KeyValuePair", key=_STR, value=_STR)),
               lines=_array(_LINE), spheres=_array(_SPHERE),
               **{name: _array({"type": "object"}) for name in _PRIMITIVES
                  if name not in ("lines", "spheres")})
_SCENE = _obj("foxglove.SceneUpdate",
              deletions=_array(_obj("foxglove.SceneEntityDeletion", timestamp=_TIME,
                                    type=_INT, id=_STR)),
              entities=_array(_ENTITY))
_TRANSFORM = _obj("foxglove.FrameTransform", timestamp=_TIME, parent_frame_id=_STR,
                  child_frame_id=_STR, translation=_VECTOR, rotation=_QUATERNION)

# Topic -> (schema name, JSON Schema): every channel the view opens.
SCHEMAS: dict[str, tuple[str, dict]] = {
    TOPIC_TF: ("foxglove.FrameTransforms",
               _obj("foxglove.FrameTransforms", transforms=_array(_TRANSFORM))),
    TOPIC_POSE: ("foxglove.PoseInFrame",
                 _obj("foxglove.PoseInFrame", timestamp=_TIME, frame_id=_STR, pose=_POSE)),
    TOPIC_HEALTH: ("avoidd.Health",
                   _obj("avoidd.Health", timestamp=_TIME, action=_STR, reasons=_array(_STR),
                        phase=_STR, holding=_BOOL, system_status=_INT,
                        dropped={"type": "object", "additionalProperties": _INT})),
    TOPIC_PLAN: ("foxglove.SceneUpdate", _SCENE),
    TOPIC_SECTORS: ("foxglove.SceneUpdate", _SCENE),
    TOPIC_TRACK: ("foxglove.SceneUpdate", _SCENE),
    TOPIC_VOXELS: ("foxglove.PointCloud",
                   _obj("foxglove.PointCloud", timestamp=_TIME, frame_id=_STR, pose=_POSE,
                        point_stride=_INT,
                        fields=_array(_obj("foxglove.PackedElementField", name=_STR,
                                           offset=_INT, type=_INT)),
                        data=_BYTES)),
    TOPIC_DEPTH: ("foxglove.CompressedImage",
                  _obj("foxglove.CompressedImage", timestamp=_TIME, frame_id=_STR,
                       data=_BYTES, format=_STR)),
}
