"""The link belongs to the autopilot: where the daemon sends is learnt only from a frame of
the autopilot's, then pinned; junk, bad CRCs, unsigned frames (signing on) and foreign or
spoofed system ids from another address never move it. Real loopback sockets, real Daemon."""

from __future__ import annotations

import asyncio
import dataclasses
import os
import socket
import time

import pytest
import shipped_settings

from avoidd.app import Daemon
from avoidd.config import default_config
from avoidd.mavlink.codec import Codec
from avoidd.mavlink.intake import Intake
from avoidd.mavlink.link_url import parse_link_url
from avoidd.mavlink.signing import SIGNING_EPOCH_S, TICKS_PER_S
from avoidd.mavlink.transport import UdpLink
from avoidd.sim.crafted import LinkAttack, drain, heartbeat, loopback_socket
from avoidd.sim.ports import free_port
from avoidd.systemd_notify import Notifier

KEY = bytes(range(32))


def _now_ticks() -> int:
    return int((time.time() - SIGNING_EPOCH_S) * TICKS_PER_S)


def _hostile_datagrams(signing: bool) -> list[bytes]:
    """What an attacker at another address sends: every kind the daemon must not follow."""
    spoof = Codec(1, 1)  # the autopilot's own system and component, unsigned
    good = bytearray(heartbeat(spoof, armed=False))
    bad_crc = bytes(good[:-2]) + bytes([good[-2] ^ 0xFF, good[-1]])
    foreign = heartbeat(Codec(42, 1), armed=False)
    out = [os.urandom(300), bad_crc, foreign, bytes(good), bytes(good[:7])]
    if signing:
        wrong_key = Codec(1, 1)
        wrong_key.enable_signing(bytes(32), 0, _now_ticks(), accept_unsigned=False)
        out.append(heartbeat(wrong_key, armed=False))
    return out


async def _fly(signing: bool, tmp_path, attacker_first: bool) -> tuple[int, int, UdpLink]:
    config = default_config()
    config = dataclasses.replace(
        config, camera=dataclasses.replace(config.camera, source="none"),
        planning=dataclasses.replace(config.planning, planner="straight_line"),
        recording=dataclasses.replace(config.recording, flight_logs=False))
    port = free_port(socket.SOCK_DGRAM)
    link_cfg = dataclasses.replace(config.link, url=f"udpin:127.0.0.1:{port}")
    autopilot = Codec(1, 1)
    if signing:
        key_file = tmp_path / "key"
        key_file.write_bytes(KEY.hex().encode())
        key_file.chmod(0o600)
        link_cfg = dataclasses.replace(link_cfg, signing_key_file=str(key_file))
        autopilot.enable_signing(KEY, 0, _now_ticks(), accept_unsigned=False)
    config = dataclasses.replace(config, link=link_cfg)
    link = UdpLink(parse_link_url(link_cfg.url))
    daemon = Daemon(config, link=link, notifier=Notifier(None))
    task = asyncio.create_task(daemon.run())
    rig = LinkAttack(port)
    await asyncio.sleep(0.3)
    if attacker_first:  # before the autopilot is heard: nothing may pin the attacker
        rig.hostile(_hostile_datagrams(signing) * 5)
        await asyncio.sleep(0.3)
    await rig.rounds(autopilot, _hostile_datagrams(signing), armed=False)
    daemon.stop_requested.set()
    await task
    rig.count()
    rig.close()
    return rig.at_attacker, rig.at_autopilot, link


@pytest.mark.realtime
@pytest.mark.parametrize("signing", [False, True])
def test_nothing_from_another_address_moves_the_setpoints(signing, tmp_path):
    at_attacker, at_autopilot, link = asyncio.run(_fly(signing, tmp_path, attacker_first=False))
    assert at_attacker == 0
    assert at_autopilot > 3  # heartbeats, stream requests, timesync went to the autopilot
    assert link.intake.pinned and link.intake.ignored > 50


@pytest.mark.realtime
def test_junk_and_foreign_frames_before_the_autopilot_pin_nothing(tmp_path):
    """Before the autopilot speaks, junk, bad CRCs, foreign, unsigned and wrongly signed
    frames (signing on) are parsed and refused: none becomes the peer, so nothing is sent
    there. (Without signing, a spoofed HEARTBEAT first would pin: plain UDP cannot tell.)"""
    at_attacker, at_autopilot, link = asyncio.run(_fly(True, tmp_path, attacker_first=True))
    assert at_attacker == 0
    assert at_autopilot > 3


def test_the_pin_moves_only_after_a_release():
    intake = Intake(0.0)
    a, b = ("10.0.0.1", 14550), ("10.0.0.2", 14550)
    assert intake.admit(b, 100, 0.0) and intake.admit(a, 100, 0.0)  # both parsed: unknown
    assert intake.confirm(a, 0.0)
    assert not intake.admit(b, 100, 0.1) and intake.ignored == 1
    assert not intake.confirm(b, 0.1) and intake.peer == a  # pinned: b cannot take it
    intake.release()
    assert intake.peer == a  # still sent to until another address is confirmed
    assert intake.admit(b, 100, 0.2)
    assert intake.confirm(b, 0.2) and intake.peer == b
    assert not intake.admit(a, 100, 0.3)


def test_a_flood_from_one_stranger_is_shed_and_others_still_heard():
    intake = Intake(0.0)
    flooder, other = ("10.0.0.9", 1), ("10.0.0.1", 14550)
    admitted = sum(intake.admit(flooder, 1400, i / 5000) for i in range(5000))  # 7 MB in 1 s
    assert admitted * 1400 < 120_000  # about one second of a stranger's budget
    assert intake.shed == 5000 - admitted
    assert intake.admit(other, 280, 1.0)  # the autopilot is not starved by the flooder


def test_the_pinned_peer_has_a_budget_too():
    intake = Intake(0.0)
    peer = ("10.0.0.1", 14550)
    intake.confirm(peer, 0.0)
    admitted = sum(intake.admit(peer, 1400, i / 10000) for i in range(10000))  # 14 MB/s
    assert 500_000 < admitted * 1400 < 1_400_000


def test_a_truncated_datagram_does_not_eat_the_next_ones_frame():
    """Over UDP frames never span datagrams: a stranger's half frame must not swallow the
    autopilot's next HEARTBEAT (stream links keep the partial frame, as they must)."""
    from avoidd.mavlink.session import CompanionSession

    good = heartbeat(Codec(1, 1), armed=False)
    for whole, heard in ((True, True), (False, False)):
        session = CompanionSession(shipped_settings.session(), now=0.0)
        session.whole_frames = whole
        session.receive(good[:9], 0.0)
        assert session.receive(good, 0.1) is heard


@pytest.mark.realtime
def test_after_a_link_timeout_the_autopilot_is_found_at_its_new_address():
    """A router restarted: the autopilot falls silent, then speaks from another port. Only
    after the link timeout does the daemon follow it there."""

    async def scenario() -> tuple[int, int, int]:
        config = default_config()
        port = free_port(socket.SOCK_DGRAM)
        config = dataclasses.replace(
            config, link=dataclasses.replace(config.link, url=f"udpin:127.0.0.1:{port}"),
            camera=dataclasses.replace(config.camera, source="none"),
            planning=dataclasses.replace(config.planning, planner="straight_line"),
            recording=dataclasses.replace(config.recording, flight_logs=False))
        link = UdpLink(parse_link_url(config.link.url))
        daemon = Daemon(config, link=link, notifier=Notifier(None))
        task = asyncio.create_task(daemon.run())
        old, new = loopback_socket(), loopback_socket()
        target, ap = ("127.0.0.1", port), Codec(1, 1)
        await asyncio.sleep(0.2)
        for _ in range(10):
            old.sendto(heartbeat(ap, armed=False), target)
            await asyncio.sleep(0.05)
        for _ in range(10):  # too early: the link has not timed out
            new.sendto(heartbeat(ap, armed=False), target)
            await asyncio.sleep(0.05)
        early = drain(new)
        await asyncio.sleep(config.link.heartbeat_timeout_s + 0.3)
        drain(old)
        for _ in range(10):
            new.sendto(heartbeat(ap, armed=False), target)
            await asyncio.sleep(0.05)
        at_new, at_old = drain(new), drain(old)
        daemon.stop_requested.set()
        await task
        old.close()
        new.close()
        return early, at_new, at_old

    early, at_new, at_old = asyncio.run(scenario())
    assert early == 0
    assert at_new > 0 and at_old == 0
