"""One place that imports pymavlink, forcing MAVLink 2 before the import happens.

pymavlink falls back to MAVLink 1 unless MAVLINK20 is set when it is first imported, and then
MISSION_ITEM_INT with mission_type cannot be built. Every other module imports `mavlink` from here.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import struct

os.environ["MAVLINK20"] = "1"

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

MAVLinkMessage = mavlink.MAVLink_message

# Accepted unsigned even with signing on, as ArduPilot and MAVProxy do: a SiK radio injects
# these into the stream and cannot sign; they carry no commands.
UNSIGNED_ALWAYS_ACCEPTED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS,
                                      mavlink.MAVLINK_MSG_ID_RADIO})
_NEW_STREAM_WINDOW = 60 * 100_000  # a new stream may start up to 60 s behind our timestamp
_SIGNATURE_TIMESTAMP = struct.Struct("<IH")


class _MAVLink(mavlink.MAVLink):
    """pymavlink's MAVLink with the signature checked before its timestamp, as the C library
    does. pymavlink records a stream's timestamp before it checks the signature, so one
    forged frame with a huge timestamp would make every genuine frame of that stream look
    like a replay, and the autopilot would fall silent for us."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        signing = self.signing
        assert signing.secret_key is not None
        digest = hashlib.sha256(bytes(signing.secret_key) + bytes(msgbuf[:-6])).digest()
        if not hmac.compare_digest(digest[:6], bytes(msgbuf[-6:])):
            return False
        low, high = _SIGNATURE_TIMESTAMP.unpack(msgbuf[-12:-6])
        timestamp = low + (high << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = signing.stream_timestamps.get(stream)
        if last is None:
            if timestamp + _NEW_STREAM_WINDOW < signing.timestamp:
                return False
        elif timestamp <= last:
            return False  # a replay, or an old frame
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True


class Codec:
    """Encodes and decodes MAVLink 2 frames with no I/O: bytes in, messages out.

    pymavlink's sequence counter is not locked, so one Codec belongs to one sender (one task).
    With signing enabled every frame sent is signed, and a received frame without a valid
    signature is dropped and counted in `rejected_frames`.
    """

    def __init__(self, system_id: int, component_id: int) -> None:
        self.mav = _MAVLink(None, srcSystem=system_id, srcComponent=component_id)
        self.mav.robust_parsing = True
        self.bad_frames = 0
        self.rejected_frames = 0
        self._accept_unsigned = False

    @property
    def system_id(self) -> int:
        return self.mav.srcSystem

    @property
    def component_id(self) -> int:
        return self.mav.srcComponent

    @property
    def signing(self) -> bool:
        return self.mav.signing.secret_key is not None

    def enable_signing(self, key: bytes, link_id: int, timestamp: int, *,
                       accept_unsigned: bool) -> None:
        """Sign every frame sent from now on with `key`, starting at `timestamp` (10 us ticks
        since 2015), and drop received frames not signed with it unless `accept_unsigned`."""
        signing = self.mav.signing
        signing.secret_key = bytes(key)
        signing.link_id = link_id
        signing.timestamp = timestamp
        signing.sign_outgoing = True
        signing.allow_unsigned_callback = self._allow_unsigned
        self._accept_unsigned = accept_unsigned

    def advance_signing_clock(self, timestamp: int) -> None:
        """Move the signing timestamp up to `timestamp`; it never goes back."""
        signing = self.mav.signing
        signing.timestamp = max(signing.timestamp, timestamp)

    def _allow_unsigned(self, _mav: mavlink.MAVLink, msg_id: int) -> bool:
        return self._accept_unsigned or msg_id in UNSIGNED_ALWAYS_ACCEPTED

    def encode(self, msg: MAVLinkMessage) -> bytes:
        return msg.pack(self.mav)

    def drop_partial(self) -> None:
        """Forget a frame begun but not finished (counted as bad). Over UDP every datagram
        holds whole frames: a tail carried into the next datagram, which may come from
        someone else, would only corrupt that one's first frame."""
        if len(self.mav.buf) > self.mav.buf_index:
            self.bad_frames += 1
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        self.mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        self.mav.have_prefix_error = False

    def decode(self, data: bytes) -> list[MAVLinkMessage]:
        """Parse every complete frame in `data`. Garbage, bad CRCs and unknown message ids
        (whose CRC cannot be checked) are counted in `bad_frames`, unsigned or wrongly signed
        frames in `rejected_frames`; none is raised or returned."""
        out: list[MAVLinkMessage] = []
        rejected_before = self.mav.signing.reject_count
        bad = 0
        msgs = self.mav.parse_buffer(data) or []
        # parse_buffer stops after one frame per call when the buffer holds several; drain it.
        while msgs:
            for msg in msgs:
                if msg.get_type() == "BAD_DATA" or isinstance(msg, mavlink.MAVLink_unknown):
                    bad += 1
                else:
                    out.append(msg)
            msgs = self.mav.parse_buffer(b"") or []
        rejected = self.mav.signing.reject_count - rejected_before
        self.rejected_frames += rejected
        self.bad_frames += bad - rejected  # a rejected frame also comes out as BAD_DATA
        return out
