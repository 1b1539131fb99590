"""What the live view costs: the demo mission flown in memory through dense_field (the
simulated camera, perception and planning on board), the view's state tapped and composed
at `view.rate_hz` as the daemon does, optionally published through foxglove-sdk's server
with a client subscribed (--publish, needs the `view` extra).

CPU is thread time of the view's own work, so a loaded machine does not inflate it: the tap
and the composer (the daemon's event loop), the depth preview and the voxels (the
perception process's), and with --publish the SDK's threads (its tokio runtime's, from
/proc). The percentages are of one core per second of flight.

Run: .venv/bin/python bench/view_cost.py [--publish] [--rate-hz 2] [--max-kbit-s 200]
The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from avoidd.config import default_config
from avoidd.mission.wpl import read_wpl
from avoidd.resources import data_path
from avoidd.sensing.frame import DepthFrame
from avoidd.settings_from_config import view_settings
from avoidd.sim.in_memory import make_flight
from avoidd.sim.world import load_world
from avoidd.view.composer import ViewComposer
from avoidd.view.depth import depth_preview
from avoidd.view.voxels import NearVoxels, near_voxels
from avoidd.view_state import view_state

TESTS = Path(__file__).resolve().parents[1] / "tests" / "view"


class _Perception:
    """The PerceptionProcess attributes the tap reads, from the onboard perception: what the
    perception process makes for the view (the depth preview, the voxels), made here at the
    same rates and timed as the perception process's share."""

    def __init__(self, onboard, config) -> None:
        self.onboard, self.config = onboard, config
        self.latest_preview = self.latest_voxels = None
        self.preview_cpu_s = self.voxels_cpu_s = 0.0
        self._seq = None
        self._next_voxels_s = -1.0

    def poll_voxels(self):
        return self.latest_voxels

    def poll_preview(self):
        return self.latest_preview

    def make(self) -> None:
        """What the perception process would have sent by now (timed apart)."""
        self._make_voxels()
        self._make_preview()

    def _make_voxels(self) -> None:
        now = self.onboard.map_t_s
        pose = self.onboard.vehicle.truth
        if now is None or now < self._next_voxels_s:
            return
        self._next_voxels_s = now + 2.0 / self.config.view.rate_hz
        export = self.onboard.pipeline.map.export(now)  # the report's, in the daemon
        started = time.thread_time()
        here = (pose.north_m, pose.east_m, pose.down_m)
        centres = near_voxels(export, here, self.config.view.voxel_radius_m,
                              self.config.view.max_voxels)
        self.latest_voxels = NearVoxels(now, centres)
        self.voxels_cpu_s += time.thread_time() - started

    @property
    def latest_sectors(self):
        return self.onboard.sectors

    def _make_preview(self) -> None:
        seq = self.onboard._seq
        if seq != self._seq and self.onboard._last_depth is not None:
            self._seq = seq
            started = time.thread_time()
            frame = DepthFrame(self.onboard._last_depth, self.onboard.intrinsics, 0.0, seq)
            self.latest_preview = depth_preview(frame, self.config.view.image_width_px,
                                                self.config.perception.max_depth_m)
            self.preview_cpu_s += time.thread_time() - started


def _sdk_threads_cpu_s() -> float:
    """CPU seconds of foxglove-sdk's threads (its tokio runtime's, named tokio-*): not the
    camera's render threads or the test client's."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for tid in os.listdir("/proc/self/task"):
        with open(f"/proc/self/task/{tid}/stat") as f:
            raw = f.read()
        if not raw[raw.index("(") + 1:].startswith("tokio"):
            continue
        fields = raw.rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / tick
    return total


def _client(url: str, stop: threading.Event, counts: dict) -> threading.Thread:
    sys.path.insert(0, str(TESTS))
    from view_testing import ViewClient

    async def run() -> None:
        client = await ViewClient.connect(url)
        await client.subscribe_all()
        while not stop.is_set():
            got = await client.collect(lambda g: False, 0.5)
            for topic, items in got.items():
                counts[topic] = counts.get(topic, 0) + len(items)
        await client.close()

    thread = threading.Thread(target=lambda: asyncio.run(run()), daemon=True)
    thread.start()
    return thread


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--publish", action="store_true")
    parser.add_argument("--rate-hz", type=float)
    parser.add_argument("--max-kbit-s", type=float)
    args = parser.parse_args()
    config = default_config()
    view = config.view
    view = dataclasses.replace(view, enabled=True, port=0,
                               rate_hz=args.rate_hz or view.rate_hz,
                               max_kbit_s=args.max_kbit_s or view.max_kbit_s)
    config = dataclasses.replace(config, view=view)
    flight = make_flight(config=config, world=load_world(data_path("worlds",
                                                                   "dense_field.yaml")))
    perception = _Perception(flight.onboard, config)
    composer = ViewComposer(view_settings(config), flight.harness.now)
    publisher = stop = thread = None
    counts: dict[str, int] = {}
    if args.publish:
        from avoidd.view.publisher import FoxglovePublisher

        publisher = FoxglovePublisher("127.0.0.1", 0, "")
        stop = threading.Event()
        thread = _client(publisher.url, stop, counts)
        time.sleep(1.0)
    sdk_before = _sdk_threads_cpu_s()
    costs: list[float] = []
    flown = {"start": None}

    def tick(now: float) -> None:
        if not composer.due(now):
            return
        flown["start"] = flown["start"] if flown["start"] is not None else now
        perception.make()
        started = time.thread_time()
        for topic, data in composer.compose(view_state(flight.companion, perception, now)):
            if publisher is not None:
                publisher.log(topic, data, round(now * 1e9))
        costs.append(time.thread_time() - started)

    flight.harness.add_ticker(tick)
    flight.upload(read_wpl(data_path("missions", "dense_field.waypoints")))
    flight.start()
    flight.fly_to_end(600)
    flown_s = flight.harness.now - (flown["start"] or 0.0)
    sdk_cpu_s = _sdk_threads_cpu_s() - sdk_before if publisher is not None else 0.0
    if publisher is not None:
        time.sleep(1.0)
        stop.set()
        thread.join(5)
        publisher.close()
    ms = np.array(costs) * 1e3
    loop_cpu_s = float(np.sum(costs))
    figures = {
        "flown_s": round(flown_s, 1), "updates": len(costs), "rate_hz": view.rate_hz,
        "max_kbit_s": view.max_kbit_s,
        "update_ms_mean": round(float(ms.mean()), 2),
        "update_ms_p95": round(float(np.percentile(ms, 95)), 2),
        "update_ms_max": round(float(ms.max()), 2),
        "loop_core_pct": round(100 * loop_cpu_s / flown_s, 2),
        "preview_core_pct": round(100 * perception.preview_cpu_s / flown_s, 2),
        "voxels_core_pct": round(100 * perception.voxels_cpu_s / flown_s, 2),
        "sdk_core_pct": round(100 * sdk_cpu_s / flown_s, 2),
        "kbit_s": round(composer.bytes_sent * 8 / 1000 / flown_s, 1),
        "sent": {t: n for t, n in composer.sent.items()},
        "dropped": {t: n for t, n in composer.dropped.items() if n},
        "client_got": counts,
    }
    print(f"{len(costs)} updates over {flown_s:.0f} s of flight at {view.rate_hz:g} Hz: "
          f"{figures['update_ms_mean']} ms mean, {figures['update_ms_p95']} ms p95, "
          f"{figures['update_ms_max']} ms max")
    print(f"CPU, % of a core: the daemon's loop {figures['loop_core_pct']}, the SDK's threads "
          f"{figures['sdk_core_pct']}; in the perception process, the depth preview "
          f"{figures['preview_core_pct']}, the voxels {figures['voxels_core_pct']}")
    print(f"stream {figures['kbit_s']} kbit/s (cap {view.max_kbit_s:g}); dropped "
          f"{figures['dropped'] or 'none'}")
    print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
