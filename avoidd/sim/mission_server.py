"""The MAVLink mission protocol (mission_type MISSION), vehicle side.

Upload: MISSION_COUNT -> MISSION_REQUEST for each seq (ArduPilot asks with MISSION_REQUEST;
MISSION_ITEM and MISSION_ITEM_INT are both accepted) -> MISSION_ACK. One upload at a time,
bound to the link and the (system, component) that started it; other links' mission traffic
never touches it. A missing item is re-requested after REQUEST_RETRY_S, the upload is
cancelled after UPLOAD_TIMEOUT_S of silence. Download is stateless: MISSION_REQUEST_LIST ->
MISSION_COUNT, MISSION_REQUEST_INT -> MISSION_ITEM_INT, MISSION_REQUEST -> MISSION_ITEM; item 0
is always the current home. Fence and rally are not stored: they download as empty and their
uploads are refused with MAV_MISSION_UNSUPPORTED.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from avoidd.mavlink.codec import MAVLinkMessage, mavlink
from avoidd.mavlink.mission_items import GLOBAL_FRAMES, MissionItem
from avoidd.sim.mission_store import MAX_ITEMS, MissionStore
from avoidd.sim.msgfactory import FACTORY as _F

REQUEST_RETRY_S = 1.0
UPLOAD_TIMEOUT_S = 8.0
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
EMPTY_TYPES = {mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY}

C = mavlink
LOCATION_COMMANDS = {
    C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_UNLIM, C.MAV_CMD_NAV_LOITER_TURNS,
    C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_TAKEOFF,
    C.MAV_CMD_NAV_SPLINE_WAYPOINT,
}
OTHER_COMMANDS = {
    C.MAV_CMD_NAV_RETURN_TO_LAUNCH, C.MAV_CMD_NAV_DELAY, C.MAV_CMD_CONDITION_DELAY,
    C.MAV_CMD_CONDITION_DISTANCE, C.MAV_CMD_CONDITION_YAW, C.MAV_CMD_DO_JUMP,
    C.MAV_CMD_DO_CHANGE_SPEED, C.MAV_CMD_DO_SET_HOME, C.MAV_CMD_DO_SET_RELAY,
    C.MAV_CMD_DO_REPEAT_RELAY, C.MAV_CMD_DO_SET_SERVO, C.MAV_CMD_DO_REPEAT_SERVO,
    C.MAV_CMD_DO_LAND_START, C.MAV_CMD_DO_SET_ROI, C.MAV_CMD_DO_SET_ROI_LOCATION,
    C.MAV_CMD_DO_SET_ROI_NONE, C.MAV_CMD_DO_DIGICAM_CONTROL, C.MAV_CMD_DO_MOUNT_CONTROL,
    C.MAV_CMD_DO_SET_CAM_TRIGG_DIST, C.MAV_CMD_DO_GRIPPER, C.MAV_CMD_DO_AUX_FUNCTION,
    C.MAV_CMD_IMAGE_START_CAPTURE, C.MAV_CMD_IMAGE_STOP_CAPTURE,
}
SUPPORTED_COMMANDS = LOCATION_COMMANDS | OTHER_COMMANDS

Send = Callable[[int, MAVLinkMessage], None]


@dataclass
class _Upload:
    channel: int
    peer: tuple[int, int]  # (system, component) of the uploader
    count: int
    items: list[MissionItem] = field(default_factory=list)
    last_progress_s: float = 0.0
    last_request_s: float = 0.0


def validate_item(item: MissionItem) -> int:
    """MAV_MISSION_RESULT for one uploaded item (ACCEPTED if it can be stored)."""
    if item.seq == 0:
        return mavlink.MAV_MISSION_ACCEPTED  # home: replaced by the real home anyway
    if item.command not in SUPPORTED_COMMANDS:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if not all(math.isfinite(p) for p in (item.param1, item.param2, item.param3, item.param4)):
        return mavlink.MAV_MISSION_INVALID_PARAM1
    if not math.isfinite(item.z):
        return mavlink.MAV_MISSION_INVALID_PARAM7
    if item.command in LOCATION_COMMANDS:
        if item.frame not in GLOBAL_FRAMES:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        if abs(item.x) > 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if abs(item.y) > 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    return mavlink.MAV_MISSION_ACCEPTED


class MissionServer:
    """Handles mission-protocol messages for `store`; replies go out through `send`."""

    def __init__(self, store: MissionStore, send: Send,
                 home_item: Callable[[], MissionItem],
                 on_current: Callable[[int, float], bool],
                 on_guided: Callable[[MissionItem, float], bool] | None = None) -> None:
        """`on_guided(item, now)`: a guided-mode waypoint (an item with current=2), which
        ArduPilot never stores but flies to in GUIDED; True when taken."""
        self.store = store
        self._on_guided = on_guided
        self._send = send
        self._home_item = home_item
        self._on_current = on_current
        self._upload: _Upload | None = None

    def items(self) -> list[MissionItem]:
        """The stored mission as a download would return it (item 0 = current home)."""
        return [self._download_item(seq) for seq in range(self.store.count)]

    def handle(self, channel: int, msg: MAVLinkMessage, now: float) -> bool:
        """Process `msg` if it belongs to the mission protocol; return whether it did."""
        kind = msg.get_type()
        handler = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM": self._on_item,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST": self._on_request,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_CLEAR_ALL": self._on_clear_all,
            "MISSION_SET_CURRENT": self._on_set_current,
            "MISSION_ACK": self._on_ack,
        }.get(kind)
        if handler is None:
            return False
        handler(channel, msg, now)
        return True

    def update(self, now: float) -> None:
        """Re-request a missing item, or give the upload up, as time passes."""
        up = self._upload
        if up is None:
            return
        if now - up.last_progress_s >= UPLOAD_TIMEOUT_S:
            self._ack(up.channel, up.peer, mavlink.MAV_MISSION_OPERATION_CANCELLED, MISSION)
            self._upload = None
        elif now - up.last_request_s >= REQUEST_RETRY_S:
            self._request_next(up, now)

    def close_channel(self, channel: int) -> None:
        if self._upload is not None and self._upload.channel == channel:
            self._upload = None

    # --- upload ---------------------------------------------------------------------------
    def _on_count(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        peer = _peer(msg)
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type != MISSION:
            self._ack(channel, peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        if self._upload is not None and not self._is_uploader(channel, msg):
            self._ack(channel, peer, mavlink.MAV_MISSION_DENIED, MISSION)
            return
        if msg.count > MAX_ITEMS:
            self._upload = None
            self._ack(channel, peer, mavlink.MAV_MISSION_NO_SPACE, MISSION)
            return
        if msg.count == 0:
            self._upload = None
            self.store.clear()
            self._ack(channel, peer, mavlink.MAV_MISSION_ACCEPTED, MISSION)
            return
        self._upload = _Upload(channel, peer, msg.count, last_progress_s=now)
        self._request_next(self._upload, now)

    def _on_item(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        if msg.current == 2:
            # GCS_MAVLINK::handle_mission_item: current=2 is a "guided mode" waypoint, not
            # part of any upload, answered by MISSION_ACK ACCEPTED or ERROR.
            item = MissionItem.from_msg(msg)
            ok = self._on_guided is not None and \
                validate_item(replace(item, seq=1)) == mavlink.MAV_MISSION_ACCEPTED and \
                self._on_guided(item, now)
            self._ack(channel, _peer(msg), mavlink.MAV_MISSION_ACCEPTED if ok
                      else mavlink.MAV_MISSION_ERROR, MISSION)
            return
        up = self._upload
        if up is None or not self._is_uploader(channel, msg):
            return  # stray or another link's: never disturbs the upload in progress
        if getattr(msg, "mission_type", MISSION) != MISSION:
            return
        expected = len(up.items)
        if msg.seq < expected:
            return  # a duplicate answer to a re-request
        if msg.seq > expected:
            self._ack(channel, up.peer, mavlink.MAV_MISSION_INVALID_SEQUENCE, MISSION)
            return
        item = MissionItem.from_msg(msg)
        result = validate_item(item)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self._upload = None
            self._ack(channel, up.peer, result, MISSION)
            return
        up.items.append(replace(item, current=0))
        up.last_progress_s = now
        if len(up.items) < up.count:
            self._request_next(up, now)
            return
        self._upload = None
        self.store.replace(up.items)
        self._ack(channel, up.peer, mavlink.MAV_MISSION_ACCEPTED, MISSION)

    def _request_next(self, up: _Upload, now: float) -> None:
        up.last_request_s = now
        self._send(up.channel, _F.mission_request_encode(up.peer[0], up.peer[1],
                                                         len(up.items), MISSION))

    def _is_uploader(self, channel: int, msg: MAVLinkMessage) -> bool:
        up = self._upload
        return up is not None and up.channel == channel and up.peer == _peer(msg)

    # --- download and the rest ------------------------------------------------------------
    def _on_request_list(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        mission_type = getattr(msg, "mission_type", MISSION)
        peer = _peer(msg)
        if mission_type == MISSION:
            count = self.store.count
        elif mission_type in EMPTY_TYPES:
            count = 0
        else:
            self._ack(channel, peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        self._send(channel, _F.mission_count_encode(peer[0], peer[1], count, mission_type))

    def _on_request(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        peer = _peer(msg)
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type != MISSION:
            self._ack(channel, peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        if not 0 <= msg.seq < self.store.count:
            self._ack(channel, peer, mavlink.MAV_MISSION_INVALID_SEQUENCE, MISSION)
            return
        item = self._download_item(msg.seq)
        if msg.get_type() == "MISSION_REQUEST_INT":
            self._send(channel, item.to_msg(_F, peer[0], peer[1]))
        else:
            self._send(channel, _legacy_item(item, peer))

    def _on_clear_all(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        peer = _peer(msg)
        mission_type = getattr(msg, "mission_type", MISSION)
        if mission_type not in (MISSION, mavlink.MAV_MISSION_TYPE_ALL):
            self._ack(channel, peer, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)
            return
        if self._upload is not None and not self._is_uploader(channel, msg):
            self._ack(channel, peer, mavlink.MAV_MISSION_DENIED, mission_type)
            return
        self._upload = None
        self.store.clear()
        self._ack(channel, peer, mavlink.MAV_MISSION_ACCEPTED, mission_type)

    def _on_set_current(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        self._on_current(msg.seq, now)  # answered by MISSION_CURRENT, which has no ack

    def _on_ack(self, channel: int, msg: MAVLinkMessage, now: float) -> None:
        """The GCS's final ack of a download: nothing to do (the download is stateless)."""

    def _download_item(self, seq: int) -> MissionItem:
        item = self._home_item() if seq == 0 else self.store.items[seq]
        return replace(item, seq=seq, current=1 if seq == self.store.current_seq else 0)

    def _ack(self, channel: int, peer: tuple[int, int], result: int, mission_type: int) -> None:
        self._send(channel, _F.mission_ack_encode(peer[0], peer[1], result, mission_type))


def _peer(msg: MAVLinkMessage) -> tuple[int, int]:
    return msg.get_srcSystem(), msg.get_srcComponent()


def _legacy_item(item: MissionItem, peer: tuple[int, int]) -> MAVLinkMessage:
    """MISSION_ITEM: like MISSION_ITEM_INT but x/y are float degrees in global frames."""
    x, y = float(item.x), float(item.y)
    if item.frame in GLOBAL_FRAMES:
        x, y = item.x / 1e7, item.y / 1e7
    return _F.mission_item_encode(peer[0], peer[1], item.seq, item.frame, item.command,
                                  item.current, item.autocontinue, item.param1, item.param2,
                                  item.param3, item.param4, x, y, item.z, MISSION)
