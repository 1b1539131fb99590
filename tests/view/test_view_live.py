"""The live view over its real I/O: foxglove-sdk's server with a WebSocket client that
does the subscribe handshake and reads every channel, and the MCAP recording read back with
the `mcap` library. Skipped without the `view` extra (and the test client's websockets)."""

from __future__ import annotations

import asyncio
import base64
import json
import re

import cv2
import numpy as np
import pytest

pytest.importorskip("foxglove", reason="the view extra is not installed: "
                                       "pip install 'avoidd[view]'")
pytest.importorskip("websockets", reason="the test client needs websockets (the test extra)")
mcap_reader = pytest.importorskip("mcap.reader",
                                  reason="reading MCAP back needs mcap (the test extra)")

from view_testing import ViewClient, map_export  # noqa: E402

from avoidd.config import default_config  # noqa: E402
from avoidd.sensing.frame import DepthFrame, Intrinsics  # noqa: E402
from avoidd.settings_from_config import view_settings  # noqa: E402
from avoidd.view import messages as m  # noqa: E402
from avoidd.view.composer import ViewComposer, ViewState  # noqa: E402
from avoidd.view.depth import depth_preview  # noqa: E402
from avoidd.view.publisher import FoxglovePublisher  # noqa: E402
from avoidd.view.voxels import NearVoxels, near_voxels  # noqa: E402

WALL_S = 1_766_660_000.0


def _depth():
    intr = Intrinsics(640, 480, 382.0, 382.0, 320.0, 240.0, 0.001)
    depth = np.full((480, 640), 3000, np.uint16)
    depth[200:280, 300:340] = 1200
    return depth_preview(DepthFrame.checked(depth, intr, 4.0, 3), 160, 5.0)


def _state(t_s: float) -> ViewState:
    sectors = np.full(72, 801, np.uint16)
    sectors[0], sectors[70] = 150, 420
    return ViewState(
        t_s=t_s, position=(3.0, 1.0, -2.5), attitude_rad=(0.02, -0.05, 0.4),
        path=((3.0, 1.0, -2.5), (6.0, 2.0, -2.5), (9.0, 0.0, -2.5)),
        reference=(3.4, 1.1, -2.5), holding=False, action="ok", phase="active",
        system_status=4, sectors_cm=sectors, sectors_max_cm=800,
        voxels=NearVoxels(9.0, near_voxels(map_export(
            [(4.55, 1.05, -2.45), (5.05, 1.55, -2.45), (30.05, 0.05, -2.45)]),
            (3.0, 1.0, -2.5), 6.0, 3000)),
        depth=_depth())


def _check(topic: str, msg: dict) -> None:
    """Sane content for each channel of `_state`."""
    if topic == m.TOPIC_TF:
        frames = [(t["parent_frame_id"], t["child_frame_id"]) for t in msg["transforms"]]
        assert frames == [("map", "ned"), ("ned", "body")]
        assert msg["transforms"][1]["translation"] == {"x": 3.0, "y": 1.0, "z": -2.5}
    elif topic == m.TOPIC_POSE:
        assert msg["frame_id"] == "ned"
        assert msg["pose"]["position"] == {"x": 3.0, "y": 1.0, "z": -2.5}
        q = msg["pose"]["orientation"]
        assert sum(v * v for v in q.values()) == pytest.approx(1.0, abs=1e-5)
        assert msg["timestamp"]["sec"] >= int(WALL_S)
    elif topic == m.TOPIC_HEALTH:
        assert (msg["action"], msg["phase"], msg["holding"]) == ("ok", "active", False)
    elif topic == m.TOPIC_PLAN:
        (entity,) = msg["entities"]
        assert len(entity["lines"][0]["points"]) == 3
        assert entity["spheres"][0]["pose"]["position"]["x"] == 3.4
    elif topic == m.TOPIC_SECTORS:
        lines = msg["entities"][0]["lines"]
        assert sum(len(line["points"]) for line in lines) == 4  # two sectors, two ends each
    elif topic == m.TOPIC_TRACK:
        assert msg["entities"][0]["id"] == "track"
    elif topic == m.TOPIC_VOXELS:
        pts = np.frombuffer(base64.b64decode(msg["data"]), "<f4").reshape(-1, 3)
        assert len(pts) == 2  # the third voxel is beyond voxel_radius_m
        assert np.all(np.linalg.norm(pts - [3.0, 1.0, -2.5], axis=1) < 6.0)
    elif topic == m.TOPIC_DEPTH:
        image = cv2.imdecode(np.frombuffer(base64.b64decode(msg["data"]), np.uint8),
                             cv2.IMREAD_UNCHANGED)
        assert msg["format"] == "png" and image.shape == (120, 160)
        assert image[60, 80] > image[5, 5] > 0  # the near box is brighter
    else:
        raise AssertionError(f"unexpected topic {topic}")


async def _publish(publisher: FoxglovePublisher, composer: ViewComposer, t_s: float) -> None:
    for topic, data in composer.compose(_state(t_s)):
        publisher.log(topic, data, round((t_s + WALL_S) * 1e9))
        await asyncio.sleep(0)


def test_a_websocket_client_gets_every_channel_with_sane_content_and_the_mcap_holds_it(
        tmp_path):
    mcap_path = tmp_path / "view.mcap"
    publisher = FoxglovePublisher("127.0.0.1", 0, str(mcap_path))

    async def flight() -> dict:
        client = await ViewClient.connect(publisher.url)
        try:
            advertised = {c["topic"]: c for c in client.channels.values()}
            assert set(advertised) == set(m.SCHEMAS)
            for topic, (name, schema) in m.SCHEMAS.items():
                assert advertised[topic]["schemaName"] == name
                assert advertised[topic]["encoding"] == "json"
                assert json.loads(advertised[topic]["schema"]) == schema
            await client.subscribe_all()
            await asyncio.sleep(0.3)  # the subscription reaches the server
            composer = ViewComposer(view_settings(default_config()), 0.0, WALL_S)
            for k in range(3):
                await _publish(publisher, composer, 10.0 + k * 0.5)
            return await client.collect(lambda got: set(got) == set(m.SCHEMAS)
                                        and len(got[m.TOPIC_POSE]) == 3, 10.0)
        finally:
            await client.close()

    try:
        got = asyncio.run(flight())
    finally:
        publisher.close()
    assert set(got) == set(m.SCHEMAS), f"missing {set(m.SCHEMAS) - set(got)}"
    for topic, items in got.items():
        for _, msg in items:
            _check(topic, msg)
    assert [len(got[t]) for t in (m.TOPIC_POSE, m.TOPIC_VOXELS, m.TOPIC_DEPTH)] == [3, 1, 1]

    with mcap_path.open("rb") as f:
        recorded: dict[str, list[dict]] = {}
        times = []
        for schema, channel, message in mcap_reader.make_reader(f).iter_messages():
            assert schema.name == m.SCHEMAS[channel.topic][0]
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            recorded.setdefault(channel.topic, []).append(json.loads(message.data))
            times.append(message.log_time)
    assert set(recorded) == set(m.SCHEMAS)
    for topic, items in recorded.items():
        for msg in items:
            _check(topic, msg)
    assert len(recorded[m.TOPIC_POSE]) == 3
    assert min(times) >= int(WALL_S * 1e9) and times == sorted(times)


def test_a_port_in_use_is_one_clear_error():
    from avoidd.errors import ViewError

    first = FoxglovePublisher("127.0.0.1", 0, "")
    try:
        with pytest.raises(ViewError, match=rf"view: cannot serve on 127.0.0.1:{first.port}"):
            FoxglovePublisher("127.0.0.1", first.port, "")
    finally:
        first.close()


def test_an_mcap_file_that_exists_is_kept_and_the_new_one_named_by_the_time(tmp_path):
    path = tmp_path / "view.mcap"
    path.write_bytes(b"keep me")
    publisher = FoxglovePublisher("127.0.0.1", 0, str(path))
    try:
        assert publisher.mcap_path is not None and publisher.mcap_path != path
        assert re.fullmatch(r"view-\d{4}-\d\d-\d\d_\d\d-\d\d-\d\dZ\.mcap",
                            publisher.mcap_path.name)
    finally:
        publisher.close()
    assert path.read_bytes() == b"keep me"
    assert publisher.mcap_path.read_bytes().startswith(b"\x89MCAP")


def test_an_mcap_file_that_cannot_be_written_is_one_clear_error(tmp_path):
    from avoidd.errors import ViewError

    with pytest.raises(ViewError, match="view.mcap_file: cannot write"):
        FoxglovePublisher("127.0.0.1", 0, str(tmp_path / "no" / "such" / "dir.mcap"))


def test_a_stalled_client_never_makes_log_wait_and_gets_only_the_newest():
    """The I/O edge drops, never queues: a client that stops reading does not slow `log`,
    and what it gets when it reads again is the SDK's bounded backlog, not every message."""
    import time

    from avoidd.view.publisher import BACKLOG

    publisher = FoxglovePublisher("127.0.0.1", 0, "")
    payload = m.encode(m.depth_image(1.0, bytes(200_000)))  # ~270 kB each

    async def stalled() -> tuple[float, int]:
        client = await ViewClient.connect(publisher.url)
        try:
            await client.subscribe_all()
            await asyncio.sleep(0.3)
            slowest = 0.0
            for k in range(400):  # ~100 MB: far past what the sockets buffer
                started = time.perf_counter()
                publisher.log(m.TOPIC_DEPTH, payload, k)
                slowest = max(slowest, time.perf_counter() - started)
            await asyncio.sleep(1.0)
            got = await client.collect(lambda g: False, 3.0)
            return slowest, len(got.get(m.TOPIC_DEPTH, []))
        finally:
            await client.close()

    try:
        slowest, received = asyncio.run(stalled())
    finally:
        publisher.close()
    assert slowest < 0.1, slowest
    assert 0 < received < 400 - BACKLOG, received
