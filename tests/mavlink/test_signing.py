"""MAVLink 2 signing and the system ids we listen to: the key file, the session against the
simulated autopilot with and without the key, and messages from systems we do not know."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import time
from pathlib import Path

import pytest
import shipped_settings

from avoidd.check_config import check_config_main
from avoidd.cli import main as cli_main
from avoidd.config import ConfigError, default_config, load_config
from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.session import CommandDone, CompanionSession
from avoidd.mavlink.signing import (
    KeyFileError,
    SigningSettings,
    check_private,
    parse_key,
    passphrase_key,
    read_key_file,
    timestamp_of,
)
from avoidd.mission.wpl import read_wpl
from avoidd.settings_from_config import signing_from_config
from avoidd.sim.cli import ArgError, parse_config
from avoidd.sim.options import SimOptions
from avoidd.sim.vehicle import SimVehicle

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
NOW_TS = timestamp_of(time.time())
DEMO = Path(__file__).resolve().parents[2] / "missions" / "demo.waypoints"
SIGNED_FLAG = 0x01  # MAVLINK_IFLAG_SIGNED, the incompat_flags bit of a signed frame


def _key_file(tmp_path: Path, data: bytes, mode: int = 0o600) -> Path:
    path = tmp_path / "mavlink.key"
    path.write_bytes(data)
    path.chmod(mode)
    return path


def _heartbeat(codec: Codec, kind: int = mavlink.MAV_TYPE_QUADROTOR,
               autopilot: int = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA) -> bytes:
    return codec.encode(codec.mav.heartbeat_encode(
        kind, autopilot, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, mavlink.MAV_STATE_ACTIVE))


def _signed_codec(system_id: int, component_id: int, key: bytes = KEY) -> Codec:
    codec = Codec(system_id, component_id)
    codec.enable_signing(key, link_id=3, timestamp=NOW_TS, accept_unsigned=False)
    return codec


def _session(key: bytes | None = KEY, accept_unsigned: bool = False,
             **settings: object) -> CompanionSession:
    signing = None if key is None else SigningSettings(
        key, accept_unsigned=accept_unsigned, start_timestamp=NOW_TS)
    return CompanionSession(shipped_settings.session(signing=signing, **settings), now=0.0)


def _pump(session: CompanionSession, sim: SimVehicle, seconds: float) -> None:
    """The session on one channel of the vehicle, stepped together at 100 Hz."""
    channel = sim.open_channel()
    t = 0.0
    while t < seconds:
        t += 0.01
        sim.update(t)
        session.receive(sim.drain(channel), t)
        sim.receive(channel, session.poll(t), t)
    _pump.channel = channel  # type: ignore[attr-defined]


# --- the key file ------------------------------------------------------------------------


def test_passphrase_hashes_like_mission_planner_and_mavproxy() -> None:
    # SHA-256 of the UTF-8 passphrase: Mission Planner's MAVAuthKeys.AddKey, MAVProxy's
    # `signing setup`. The test vector is SHA-256("abc").
    assert passphrase_key("abc").hex() == (
        "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad")
    assert parse_key(b"abc\n") == parse_key(b"abc") == parse_key(b"abc\r\n")
    assert parse_key("flügel 7".encode()) == hashlib.sha256("flügel 7".encode()).digest()


def test_hex_and_raw_keys() -> None:
    assert parse_key(KEY.hex().encode() + b"\n") == KEY
    assert parse_key(KEY.hex().upper().encode()) == KEY
    raw = bytes([0xFF, 0x00]) * 16
    assert parse_key(raw) == raw
    # 32 characters of text are a passphrase, not a raw key.
    assert parse_key(b"a" * 32) == passphrase_key("a" * 32)


@pytest.mark.parametrize(("data", "problem"), [
    (b"", "empty"),
    (b"\n", "not one line of text"),
    (b"two\nlines\n", "not one line of text"),
    (b"\xff\x00\x01", "3 bytes that are not one line of text"),
    (bytes(32), "all zeros"),
    (b"0" * 64, "all zeros"),
])
def test_unusable_key_files_say_why(tmp_path: Path, data: bytes, problem: str) -> None:
    with pytest.raises(KeyFileError, match=problem):
        read_key_file(_key_file(tmp_path, data))


@pytest.mark.parametrize("mode", [0o640, 0o604, 0o660, 0o610])
def test_key_file_open_to_group_or_others_is_refused(tmp_path: Path, mode: int,
                                                     capsys: pytest.CaptureFixture) -> None:
    path = _key_file(tmp_path, b"passphrase\n", mode)
    with pytest.raises(KeyFileError, match=f"mode {mode:04o} gives group or others access"):
        check_private(path)
    config = tmp_path / "config.yaml"
    config.write_text(f"link:\n  signing_key_file: {str(path)!r}\n", encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        signing_from_config(load_config(config).link)
    assert info.value.key == "link.signing_key_file"
    problem = (f"{config}: link.signing_key_file: {path}: mode {mode:04o} gives group or "
               "others access; the key must be private to its owner (chmod 600)")
    assert str(info.value.with_source(str(config))) == problem
    for command in (["check-config", str(config)], ["run", "--config", str(config)]):
        capsys.readouterr()
        assert cli_main(command) == 2  # `run` stops before it opens the link
        err = capsys.readouterr().err.strip()
        assert err.removeprefix("avoidd: ") == problem, command


def test_missing_key_file_is_a_config_error(tmp_path: Path) -> None:
    link = dataclasses.replace(default_config().link,
                               signing_key_file=str(tmp_path / "absent.key"))
    with pytest.raises(ConfigError, match=r"link\.signing_key_file: .*absent\.key: cannot read"):
        signing_from_config(link)


def test_check_config_reports_signing(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = _key_file(tmp_path, b"passphrase\n", 0o400)
    config = tmp_path / "config.yaml"
    config.write_text(f"link:\n  signing_key_file: {str(path)!r}\n", encoding="utf-8")
    assert check_config_main(config) == 0
    assert "signing on," in capsys.readouterr().out
    settings = signing_from_config(load_config(config).link, unix_s=1_420_070_400 + 2.5)
    assert settings is not None
    assert settings.key == passphrase_key("passphrase") and not settings.accept_unsigned
    assert settings.start_timestamp == 250_000  # 10 us ticks since 2015
    assert "passphrase" not in repr(settings) and repr(KEY) not in repr(settings)


def test_no_key_file_no_signing() -> None:
    assert signing_from_config(default_config().link) is None


def test_sim_cli_reads_the_same_key_file(tmp_path: Path) -> None:
    import argparse

    from avoidd.sim.cli import add_arguments

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    good = _key_file(tmp_path, KEY.hex().encode())
    config = parse_config(parser.parse_args(["--signing-key-file", str(good)]))
    assert config.options.signing_key == KEY
    good.chmod(0o644)
    with pytest.raises(ArgError, match="^--signing-key-file: .*mode 0644"):
        parse_config(parser.parse_args(["--signing-key-file", str(good)]))


# --- what we send ------------------------------------------------------------------------


def test_every_frame_we_send_is_signed_with_our_key() -> None:
    session = _session()
    data = session.poll(0.0)
    assert data[0] == 0xFD and data[2] & SIGNED_FLAG
    assert len(data) == 10 + data[1] + 2 + 13  # header, payload, CRC, signature block
    checker = Codec(1, 1)
    checker.enable_signing(KEY, link_id=9, timestamp=0, accept_unsigned=False)
    [hb] = checker.decode(data)
    assert hb.get_type() == "HEARTBEAT" and hb.get_signed() and hb._link_id == 0
    wrong = Codec(1, 1)
    wrong.enable_signing(OTHER_KEY, link_id=9, timestamp=0, accept_unsigned=False)
    assert wrong.decode(data) == [] and wrong.rejected_frames == 1


def test_signing_timestamp_follows_now_not_the_wall_clock() -> None:
    session = _session()

    def stamp(data: bytes) -> int:
        return int.from_bytes(data[-12:-6], "little")

    first = stamp(session.poll(0.0))
    assert NOW_TS <= first < NOW_TS + 10
    later = stamp(session.poll(10.0))
    assert later >= NOW_TS + 10 * 100_000
    session.statustext("same now")
    assert stamp(session.poll(10.0)) > later  # strictly increasing, even within one `now`


# --- the session against the simulated autopilot -----------------------------------------


def test_signed_link_with_the_signed_autopilot() -> None:
    session = _session()
    sim = SimVehicle(SimOptions(signing_key=KEY, ekf_ready_s=0.5))
    _pump(session, sim, 3.0)
    assert session.link_up and session.autopilot == (1, 1)
    assert session.state.position is not None  # streams were requested and are flowing
    assert sim.rejected_frames(_pump.channel) == 0  # type: ignore[attr-defined]
    # The vehicle's first frames, stamped from its low start, are refused as an old stream
    # until our first signed frame brings its timestamp up; then everything gets through.
    assert session.dropped_unsigned < 20


def test_signed_flight_setpoints_are_obeyed(tmp_path: Path) -> None:
    from avoidd.sim.in_memory import make_flight

    key_file = _key_file(tmp_path, b"a long shared passphrase\n")
    config = default_config()
    config = dataclasses.replace(config, link=dataclasses.replace(
        config.link, signing_key_file=str(key_file)))
    f = make_flight(config=config, options=SimOptions(
        ekf_ready_s=2.0, signing_key=passphrase_key("a long shared passphrase")))
    f.upload(read_wpl(DEMO))
    f.start()
    assert f.harness.run_until(lambda: "avoidd: item 2 reached" in f.texts(), 120), f.texts()
    assert f.sim.setpoints_received
    assert min(s.down_m for s in f.sim.track) < -1.0  # it took off on our setpoints
    assert f.sim.rejected_frames(f.channel) == 0


def test_wrong_key_nothing_is_accepted_either_way() -> None:
    session = _session(OTHER_KEY)
    sim = SimVehicle(SimOptions(signing_key=KEY))
    _pump(session, sim, 2.0)
    assert session.autopilot is None and not session.link_up
    assert session.messages_in == 0 and session.dropped_unsigned > 50
    assert sim.rejected_frames(_pump.channel) > 0  # type: ignore[attr-defined]


def test_unsigned_autopilot_is_rejected_when_signing_is_required() -> None:
    session = _session()
    sim = SimVehicle(SimOptions())
    _pump(session, sim, 2.0)
    assert session.autopilot is None and session.messages_in == 0
    assert session.dropped_unsigned > 50


def test_unsigned_autopilot_is_accepted_with_accept_unsigned() -> None:
    session = _session(accept_unsigned=True)
    sim = SimVehicle(SimOptions(ekf_ready_s=0.5))
    _pump(session, sim, 2.0)
    assert session.link_up and session.dropped_unsigned == 0
    assert session.state.position is not None


def test_signed_vehicle_refuses_an_unsigned_companion() -> None:
    session = _session(None)
    sim = SimVehicle(SimOptions(signing_key=KEY, ekf_ready_s=0.5))
    _pump(session, sim, 5.0)
    # It hears the vehicle (unsigned receivers do not check signatures), but the vehicle
    # drops its requests: every command times out unanswered.
    assert session.link_up
    assert sim.rejected_frames(_pump.channel) > 0  # type: ignore[attr-defined]
    done = [e for e in session.pop_events() if isinstance(e, CommandDone)]
    assert done and not any(e.outcome.ok for e in done)


def test_a_companion_clock_far_behind_catches_up_from_the_autopilot() -> None:
    """No RTC, no NTP: the wall clock says 1970, so our timestamps start at 0, which the
    autopilot would refuse as a stream over a minute behind. Its first verified frame lifts
    ours to its own."""
    signing = SigningSettings(KEY, accept_unsigned=False)
    session = CompanionSession(shipped_settings.session(signing=signing), now=0.0)
    assert int.from_bytes(session.poll(0.0)[-12:-6], "little") < 10
    session.receive(_heartbeat(_signed_codec(1, 1)), 0.5)
    assert session.link_up
    session.statustext("caught up")
    assert int.from_bytes(session.poll(0.5)[-12:-6], "little") > NOW_TS


def test_replayed_frame_is_rejected() -> None:
    session = _session()
    ap = _signed_codec(1, 1)
    frame = _heartbeat(ap)
    session.receive(frame, 0.0)
    assert session.link_up
    session.receive(frame, 0.1)
    assert session.dropped_unsigned == 1 and session.messages_in == 1


def test_forged_timestamp_does_not_lock_out_the_autopilot() -> None:
    """A frame with the autopilot's stream, a far-future timestamp and a bad signature must
    not become that stream's newest timestamp (pymavlink records it before checking)."""
    session = _session()
    ap = _signed_codec(1, 1)
    forged = bytearray(_heartbeat(ap))
    forged[-12:-6] = (2**48 - 1).to_bytes(6, "little")
    session.receive(bytes(forged), 0.0)
    assert session.dropped_unsigned == 1
    session.receive(_heartbeat(ap), 0.1)
    assert session.link_up


def test_radio_status_is_accepted_unsigned() -> None:
    session = _session(autopilot_system_id=0)
    radio = Codec(51, 68)  # a SiK radio's ids
    session.receive(radio.encode(radio.mav.radio_status_encode(200, 190, 90, 40, 30, 0, 0)), 0.0)
    assert session.dropped_unsigned == 0 and session.messages_in == 1


# --- whose messages count ---------------------------------------------------------------


def test_foreign_systems_are_dropped_and_counted() -> None:
    session = _session(None)
    ap, gcs, stranger = Codec(1, 1), Codec(255, 190), Codec(42, 1)
    session.receive(_heartbeat(stranger, kind=mavlink.MAV_TYPE_GCS,
                               autopilot=mavlink.MAV_AUTOPILOT_INVALID), 0.0)
    assert session.dropped_foreign == 0  # before an autopilot, anyone might turn out to be it
    session.receive(_heartbeat(ap), 0.1)
    assert session.autopilot == (1, 1)
    session.receive(stranger.encode(stranger.mav.local_position_ned_encode(1, 9, 9, 9, 0, 0, 0)),
                    0.2)
    assert session.dropped_foreign == 1 and session.state.position is None
    # A configured ground station is heard, not counted, and changes nothing.
    session.receive(gcs.encode(gcs.mav.local_position_ned_encode(1, 7, 7, 7, 0, 0, 0)), 0.3)
    session.receive(_heartbeat(gcs, kind=mavlink.MAV_TYPE_GCS,
                               autopilot=mavlink.MAV_AUTOPILOT_INVALID), 0.3)
    assert session.dropped_foreign == 1 and session.state.position is None
    # Another component of the autopilot's own system (a camera) is not foreign either.
    camera = Codec(1, 100)
    session.receive(camera.encode(camera.mav.local_position_ned_encode(1, 5, 5, 5, 0, 0, 0)),
                    0.4)
    assert session.dropped_foreign == 1 and session.state.position is None
    session.receive(ap.encode(ap.mav.local_position_ned_encode(1, 1, 2, 3, 0, 0, 0)), 0.5)
    assert session.state.position is not None and session.state.position.value.ned == (1, 2, 3)


def test_configured_autopilot_makes_strangers_foreign_from_the_start() -> None:
    session = _session(None, autopilot_system_id=1, gcs_system_ids=(255, 250))
    for sysid in (42, 7):
        other = Codec(sysid, 1)
        session.receive(_heartbeat(other), 0.0)
    session.receive(_heartbeat(Codec(250, 190), kind=mavlink.MAV_TYPE_GCS,
                               autopilot=mavlink.MAV_AUTOPILOT_INVALID), 0.0)
    assert session.dropped_foreign == 2 and session.autopilot is None
    session.receive(_heartbeat(Codec(1, 1)), 0.1)
    assert session.autopilot == (1, 1)


def test_config_gcs_system_ids(tmp_path: Path) -> None:
    config = tmp_path / "config.yaml"
    config.write_text("link:\n  gcs_system_ids: [255, 250]\n", encoding="utf-8")
    assert load_config(config).link.gcs_system_ids == (255, 250)
    for text, problem in [
        ("[0]", "0 is not a system id (1 to 255)"),
        ("[256]", "256 is not a system id (1 to 255)"),
        ("255", "expected a list of integers, got 255"),
        ("[true]", "expected a list of integers, got true in it"),
    ]:
        config.write_text(f"link:\n  gcs_system_ids: {text}\n", encoding="utf-8")
        with pytest.raises(ConfigError) as info:
            load_config(config)
        assert str(info.value) == f"{config}: link.gcs_system_ids: {problem}"


def test_drops_are_logged_now_and_then(caplog: pytest.LogCaptureFixture) -> None:
    session = _session()
    unsigned = Codec(1, 1)
    with caplog.at_level("WARNING", logger="avoidd.mavlink.session"):
        for i in range(100):
            session.receive(_heartbeat(unsigned), i * 0.1)  # 10 s of rejected heartbeats
    assert session.dropped_unsigned == 100
    lines = [r.getMessage() for r in caplog.records if "dropped so far" in r.getMessage()]
    assert 1 <= len(lines) <= 2, lines
    assert lines[0].startswith("dropped so far: 1 frames unsigned or wrongly signed")


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_unreadable_key_file(tmp_path: Path) -> None:
    path = _key_file(tmp_path, b"x\n", 0o000)
    with pytest.raises(KeyFileError, match="cannot read"):
        read_key_file(path)
