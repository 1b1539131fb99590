"""Fuzzing the link: whatever bytes arrive, the session neither raises nor lets anyone but the
autopilot change what it knows, counts what it drops, and recovers from the valid traffic.

Hostile input: random bytes, valid frames with a bad CRC, truncated frames, valid messages from
other systems, frames with valid CRCs and random payloads, and, with signing on, unsigned,
wrongly signed and replayed frames. Each test is bounded in examples and runs in seconds.
"""

from __future__ import annotations

import struct

import shipped_settings
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.session import CompanionSession
from avoidd.mavlink.signing import SigningSettings

KEY = bytes(range(1, 33))
WRONG_KEY = bytes(range(50, 82))
START_TS = 3_000_000_000_000  # a signing timestamp in 2025, fixed so examples replay exactly
AUTOPILOT = (1, 1)
TAIL_NED = (1.5, -2.25, -3.0)
POISON_NED = (66.0, 66.0, 66.0)  # only ever sent by someone the session must not believe
POISON_MODE = 99
FUZZ = settings(max_examples=60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

# Messages whose handling does something; frames of these with random payloads and good CRCs
# reach the session's state, TIMESYNC, command and mission code.
HANDLED = [
    "HEARTBEAT", "LOCAL_POSITION_NED", "ATTITUDE", "ATTITUDE_QUATERNION", "EXTENDED_SYS_STATE",
    "SYS_STATUS", "HOME_POSITION", "GPS_GLOBAL_ORIGIN", "MISSION_CURRENT", "COMMAND_ACK",
    "TIMESYNC", "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK",
    "MISSION_REQUEST", "MISSION_REQUEST_INT", "STATUSTEXT",
]


def _frame(name: str, payload: bytes, src: tuple[int, int], seq: int = 0) -> bytes:
    """A MAVLink 2 frame with a correct CRC around any payload (truncated to the message's
    size, as MAVLink 2 allows)."""
    msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    cls = mavlink.mavlink_map[msg_id]
    payload = payload[:cls.unpacker.size] or b"\x00"
    header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq & 0xFF, *src,
                         msg_id & 0xFFFF, msg_id >> 16)
    crc = mavlink.x25crc(header[1:] + payload)
    crc.accumulate(struct.pack("B", cls.crc_extra))
    return header + payload + struct.pack("<H", crc.crc)


def _heartbeat(codec: Codec, mode: int = 4) -> bytes:
    return codec.encode(codec.mav.heartbeat_encode(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, mavlink.MAV_STATE_ACTIVE))


def _position(codec: Codec, ned: tuple[float, float, float], boot_ms: int = 1000) -> bytes:
    return codec.encode(codec.mav.local_position_ned_encode(boot_ms, *ned, 0, 0, 0))


def _tail(codec: Codec) -> list[bytes]:
    """Valid autopilot traffic after the fuzz: garbage may swallow a few hundred bytes (a
    false start byte announces up to 280), so there is plenty of it."""
    out = []
    for i in range(40):
        out += [_heartbeat(codec), _position(codec, TAIL_NED, 100_000 + i)]
    return out


def _session(signing: bool, accept_unsigned: bool = False) -> CompanionSession:
    sg = SigningSettings(KEY, accept_unsigned, start_timestamp=START_TS) if signing else None
    return CompanionSession(shipped_settings.session(autopilot_system_id=1, signing=sg), now=0.0)


def _signed(system_id: int, component_id: int, key: bytes = KEY, link_id: int = 0) -> Codec:
    codec = Codec(system_id, component_id)
    codec.enable_signing(key, link_id=link_id, timestamp=START_TS, accept_unsigned=False)
    return codec


def _feed(session: CompanionSession, chunks: list[bytes]) -> None:
    """Deliver `chunks` 10 ms apart, running the session's timers as the daemon does, and
    check after each that nobody but the autopilot changed its state."""
    now = 0.0
    for chunk in chunks:
        now += 0.01
        session.receive(chunk, now)
        session.poll(now)
        pos = session.state.position
        assert pos is None or pos.value.ned != POISON_NED
        assert session.state.mode != POISON_MODE
        assert session.autopilot in (None, AUTOPILOT)


def _assert_recovered(session: CompanionSession) -> None:
    assert session.autopilot == AUTOPILOT and session.link_up
    assert session.state.position is not None
    assert session.state.position.value.ned == TAIL_NED


# --- strategies --------------------------------------------------------------------------

random_bytes = st.binary(min_size=1, max_size=300)


@st.composite
def damaged(draw: st.DrawFn, codec: Codec) -> bytes:
    """A valid autopilot frame with one byte changed (mostly a bad CRC), or cut short."""
    frame = _position(codec, POISON_NED)
    if draw(st.booleans()):
        return frame[:draw(st.integers(1, len(frame) - 1))]
    i = draw(st.integers(1, len(frame) - 1))
    flip = draw(st.integers(1, 255))
    return frame[:i] + bytes([frame[i] ^ flip]) + frame[i + 1:]


@st.composite
def foreign(draw: st.DrawFn) -> bytes:
    """A valid message from another system, as an impostor would send it."""
    sysid = draw(st.integers(2, 254))
    codec = Codec(sysid, 1)
    if draw(st.booleans()):
        return _heartbeat(codec, POISON_MODE)
    return _position(codec, POISON_NED)


@st.composite
def random_payload(draw: st.DrawFn, src: tuple[int, int]) -> bytes:
    """A frame with a good CRC and a random payload: odd but well-formed values."""
    name = draw(st.sampled_from(HANDLED))
    return _frame(name, draw(st.binary(min_size=1, max_size=255)), src,
                  draw(st.integers(0, 255)))


# --- tests -------------------------------------------------------------------------------


@FUZZ
@given(st.lists(random_bytes, min_size=1, max_size=20))
def test_random_bytes_are_counted_and_the_link_recovers(chunks: list[bytes]) -> None:
    session = _session(signing=False)
    _feed(session, chunks)
    assert session.autopilot is None
    _feed(session, _tail(Codec(*AUTOPILOT)))
    _assert_recovered(session)
    assert session.dropped_bad >= 1


@FUZZ
@given(st.data())
def test_garbage_between_valid_traffic_is_dropped_and_counted(data: st.DataObject) -> None:
    ap = Codec(*AUTOPILOT)
    hostile = st.one_of(random_bytes, damaged(ap), foreign())
    chunks: list[bytes] = []
    n_hostile = 0
    for _ in range(data.draw(st.integers(1, 25), label="n")):
        if data.draw(st.booleans(), label="valid?"):
            chunks.append(_heartbeat(ap))
        else:
            chunks.append(data.draw(hostile, label="hostile"))
            n_hostile += 1
    session = _session(signing=False)
    _feed(session, chunks + _tail(ap))
    _assert_recovered(session)
    if n_hostile:
        assert session.dropped_bad + session.dropped_foreign >= 1


@FUZZ
@given(st.lists(random_payload(AUTOPILOT), min_size=1, max_size=40))
def test_well_formed_frames_with_random_values_from_the_autopilot(frames: list[bytes]) -> None:
    ap = Codec(*AUTOPILOT)
    session = _session(signing=False)
    _feed(session, [_heartbeat(ap), *frames, *_tail(ap)])
    _assert_recovered(session)


@FUZZ
@given(st.lists(random_payload((200, 1)), min_size=1, max_size=20))
def test_well_formed_frames_from_a_foreign_system_change_nothing(frames: list[bytes]) -> None:
    ap = Codec(*AUTOPILOT)
    session = _session(signing=False)
    _feed(session, [_heartbeat(ap), _position(ap, TAIL_NED)])
    before = session.messages_in
    _feed(session, frames)
    assert session.dropped_foreign == session.messages_in - before == len(frames)
    assert session.state.position is not None
    assert session.state.position.value.ned == TAIL_NED


@FUZZ
@given(st.data())
def test_signed_link_drops_unsigned_wrong_and_replayed_frames(data: st.DataObject) -> None:
    ap = _signed(*AUTOPILOT)
    unsigned, impostor = Codec(*AUTOPILOT), _signed(*AUTOPILOT, key=WRONG_KEY, link_id=7)
    sent: list[bytes] = []

    def genuine() -> bytes:
        frame = _heartbeat(ap)
        sent.append(frame)
        return frame

    def rejected() -> bytes:
        kind = data.draw(st.sampled_from(["unsigned", "wrong key", "replay", "forged"]))
        if kind == "unsigned":
            return _position(unsigned, POISON_NED)
        if kind == "wrong key":
            return _position(impostor, POISON_NED)
        if kind == "replay" and sent:
            return data.draw(st.sampled_from(sent))
        forged = bytearray(_position(ap, POISON_NED))
        forged[-12:-6] = data.draw(st.integers(0, 2**48 - 1)).to_bytes(6, "little")
        return bytes(forged)

    chunks: list[bytes] = [genuine()]
    n_rejected = 0
    for _ in range(data.draw(st.integers(1, 25), label="n")):
        choice = data.draw(st.sampled_from(["genuine", "rejected", "garbage"]))
        if choice == "genuine":
            chunks.append(genuine())
        elif choice == "rejected":
            chunks.append(rejected())
            n_rejected += 1
        else:
            chunks.append(data.draw(random_bytes, label="garbage"))
    session = _session(signing=True)
    _feed(session, chunks + _tail(ap))
    _assert_recovered(session)
    if n_rejected:
        assert session.dropped_unsigned + session.dropped_bad >= 1


@FUZZ
@given(st.lists(st.one_of(random_bytes, random_payload(AUTOPILOT)), min_size=1, max_size=20))
def test_signed_link_believes_no_unsigned_frame(chunks: list[bytes]) -> None:
    """Well-formed unsigned frames claiming to be the autopilot are all dropped."""
    session = _session(signing=True)
    _feed(session, chunks)
    assert session.autopilot is None and session.messages_in == 0
    _feed(session, _tail(_signed(*AUTOPILOT)))
    _assert_recovered(session)


@FUZZ
@given(st.lists(st.one_of(random_bytes, random_payload(AUTOPILOT)), min_size=1, max_size=20))
def test_accept_unsigned_never_raises(chunks: list[bytes]) -> None:
    session = _session(signing=True, accept_unsigned=True)
    _feed(session, [_heartbeat(Codec(*AUTOPILOT)), *chunks, *_tail(Codec(*AUTOPILOT))])
    _assert_recovered(session)
