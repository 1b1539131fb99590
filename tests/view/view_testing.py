"""What the view's tests share: a map export of given obstacles, and a minimal Foxglove
WebSocket client (the handshake, the channels the server advertises, a subscription to
each, and the messages that come: the SDK has no client)."""

from __future__ import annotations

import asyncio
import json
import struct
import time

import numpy as np
import octomap

from avoidd.mapping.snapshot import MapExport

SUBPROTOCOL = "foxglove.sdk.v1"  # foxglove-sdk's server takes no other
MESSAGE_DATA = 0x01


def map_export(points: list[tuple[float, float, float]], t_s: float = 1.0) -> MapExport:
    """A 0.1 m map with a voxel occupied at each point (hit four times: well above 0.5)."""
    tree = octomap.OcTree(0.1)
    for p in points:
        for _ in range(4):
            tree.updateNode(np.array(p, dtype=float), True)
    return MapExport(tree.write(), 0.1, t_s, tree.getNumLeafNodes(),
                     ((-10, -10, -4), (10, 10, 4)))


class ViewClient:
    def __init__(self, ws) -> None:
        self.ws = ws
        self.server_info: dict = {}
        self.channels: dict[int, dict] = {}  # channel id -> its advertisement
        self._topic_of_subscription: dict[int, str] = {}

    @classmethod
    async def connect(cls, url: str, timeout_s: float = 10.0) -> ViewClient:
        import websockets  # the test extra's: only the live tests get here

        ws = await websockets.connect(url, subprotocols=[SUBPROTOCOL],
                                      open_timeout=timeout_s, max_size=None)
        client = cls(ws)
        await client._handshake(timeout_s)
        return client

    async def _handshake(self, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while not (self.server_info and self.channels):
            text = await asyncio.wait_for(self.ws.recv(), max(0.1, end - time.monotonic()))
            op = json.loads(text)
            if op["op"] == "serverInfo":
                self.server_info = op
            elif op["op"] == "advertise":
                self.channels.update({c["id"]: c for c in op["channels"]})

    async def subscribe_all(self) -> None:
        subs = []
        for n, (channel_id, channel) in enumerate(sorted(self.channels.items()), start=1):
            subs.append({"id": n, "channelId": channel_id})
            self._topic_of_subscription[n] = channel["topic"]
        await self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    async def collect(self, done, timeout_s: float) -> dict[str, list[tuple[int, dict]]]:
        """(log time ns, decoded JSON) per topic, until `done(got)` or the timeout."""
        got: dict[str, list[tuple[int, dict]]] = {}
        end = time.monotonic() + timeout_s
        while not done(got) and time.monotonic() < end:
            try:
                frame = await asyncio.wait_for(self.ws.recv(), end - time.monotonic())
            except asyncio.TimeoutError:
                break
            if isinstance(frame, str) or frame[0] != MESSAGE_DATA:
                continue  # a status or a new advertisement
            sub, log_ns = struct.unpack_from("<IQ", frame, 1)
            got.setdefault(self._topic_of_subscription[sub], []).append(
                (log_ns, json.loads(frame[13:])))
        return got

    async def close(self) -> None:
        await self.ws.close()
