"""One place that imports pymavlink, forcing MAVLink 2 before the import happens.

pymavlink falls back to MAVLink 1 unless MAVLINK20 is set when it is first imported, and then
MISSION_ITEM_INT with mission_type cannot be built. Every other module imports `mavlink` from here.
"""

from __future__ import annotations

import os

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

MAVLinkMessage = mavlink.MAVLink_message


class Codec:
    """Encodes and decodes MAVLink 2 frames with no I/O: bytes in, messages out.

    pymavlink's sequence counter is not locked, so one Codec belongs to one sender (one task).
    """

    def __init__(self, system_id: int, component_id: int) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.bad_frames = 0

    @property
    def system_id(self) -> int:
        return self.mav.srcSystem

    @property
    def component_id(self) -> int:
        return self.mav.srcComponent

    def encode(self, msg: MAVLinkMessage) -> bytes:
        return msg.pack(self.mav)

    def decode(self, data: bytes) -> list[MAVLinkMessage]:
        """Parse every complete frame in `data`; garbage and bad CRCs are counted, not raised."""
        out: list[MAVLinkMessage] = []
        msgs = self.mav.parse_buffer(data) or []
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.bad_frames += 1
            else:
                out.append(msg)
        # parse_buffer stops after one frame per call when the buffer holds several; drain it.
        while True:
            more = self.mav.parse_buffer(b"") or []
            if not more:
                break
            for msg in more:
                if msg.get_type() == "BAD_DATA":
                    self.bad_frames += 1
                else:
                    out.append(msg)
        return out
