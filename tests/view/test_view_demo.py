"""`avoidd demo --view` end to end: the daemon taps its own state while it flies the demo
mission, a WebSocket client watches every channel, and the MCAP it recorded is read back:
the path it planned, the voxels it mapped, the depth it saw, the sectors and the health."""

from __future__ import annotations

import asyncio
import base64
import json
import re
import subprocess
import sys
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

pytest.importorskip("foxglove", reason="the view extra is not installed: "
                                       "pip install 'avoidd[view]'")
pytest.importorskip("websockets", reason="the test client needs websockets (the test extra)")
mcap_reader = pytest.importorskip("mcap.reader",
                                  reason="reading MCAP back needs mcap (the test extra)")

from view_testing import ViewClient  # noqa: E402

from avoidd.view import messages as m  # noqa: E402

pytestmark = pytest.mark.realtime

BIN = Path(sys.executable).parent


def _flying(got: dict) -> bool:
    """Every channel seen, and the plan with a path and the map with voxels in it."""
    if set(got) != set(m.SCHEMAS):
        return False
    paths = [e for _, msg in got[m.TOPIC_PLAN] for e in msg["entities"] if e["lines"]]
    voxels = [msg for _, msg in got[m.TOPIC_VOXELS] if msg["data"]]
    return bool(paths and voxels)


@pytest.mark.timeout(900)  # the demo flies at real time: on a loaded machine, slowly
def test_the_demo_streams_every_channel_while_it_flies_and_records_them(tmp_path):
    mcap_path = tmp_path / "view.mcap"
    demo = subprocess.Popen(
        [str(BIN / "avoidd"), "demo", "--out", str(tmp_path / "demo"), "--view",
         "--view-port", "0", "--view-mcap", str(mcap_path)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    url: list[str] = []
    seen_url = threading.Event()

    def read() -> None:
        assert demo.stdout is not None
        for line in demo.stdout:
            lines.append(line)
            found = re.search(r"live view: open (ws://\S+)", line)
            if found:
                url.append(found.group(1))
                seen_url.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert seen_url.wait(120), "".join(lines)[-3000:]

        async def watch() -> dict:
            client = await ViewClient.connect(url[0])
            try:
                await client.subscribe_all()
                return await client.collect(_flying, 300.0)
            finally:
                await client.close()

        got = asyncio.run(watch())
        assert _flying(got), (sorted(got), "".join(lines)[-3000:])
        assert demo.wait(700) == 0, "".join(lines)[-3000:]
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait()
    reader.join(5)
    assert "avoidd: mission finished" in "".join(lines)

    recorded: dict[str, list[dict]] = {}
    with mcap_path.open("rb") as f:
        for _, channel, message in mcap_reader.make_reader(f).iter_messages():
            recorded.setdefault(channel.topic, []).append(json.loads(message.data))
    assert set(recorded) == set(m.SCHEMAS)
    heights = [-msg["pose"]["position"]["z"] for msg in recorded[m.TOPIC_POSE]]
    assert max(heights) > 2.0  # it climbed to the mission's altitude
    north = [msg["pose"]["position"]["x"] for msg in recorded[m.TOPIC_POSE]]
    assert max(north) - min(north) > 10.0  # and flew the 17 m north
    phases = {msg["phase"] for msg in recorded[m.TOPIC_HEALTH]}
    assert "active" in phases
    paths = [e["lines"][0]["points"] for msg in recorded[m.TOPIC_PLAN]
             for e in msg["entities"] if e["lines"]]
    assert paths and max(len(p) for p in paths) >= 2
    clouds = [np.frombuffer(base64.b64decode(msg["data"]), "<f4").reshape(-1, 3)
              for msg in recorded[m.TOPIC_VOXELS]]
    assert max(len(c) for c in clouds) > 20  # the obstacle field, mapped
    arcs = [line for msg in recorded[m.TOPIC_SECTORS] for e in msg["entities"]
            for line in e["lines"]]
    assert arcs  # the poles were in the backstop's sectors at some point
    image = cv2.imdecode(np.frombuffer(base64.b64decode(
        recorded[m.TOPIC_DEPTH][-1]["data"]), np.uint8), cv2.IMREAD_UNCHANGED)
    assert image.shape == (120, 160)
