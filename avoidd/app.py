"""The asyncio supervisor of `avoidd run`: one TaskGroup, clean shutdown, systemd notify.

The tasks only move bytes and time: everything that decides lives in the sans-I/O
`Companion`. SIGTERM or SIGINT sets an event; the supervisor then leaves the vehicle holding
where it is (a final position target, which ArduPilot keeps forever), tells systemd it is
stopping, and closes the link (the hypercorn pattern: a shutdown exception out of the group).
With `record_dir`, every received MAVLink chunk is logged there (the perception worker
records the frames); the recorder only queues, so it can never stall or stop the flight.
With `recording.flight_logs`, each flight (arm to disarm) also gets a tlog of its own.
A recording also gets events.jsonl (what planning and the health check did), and at each
landing (a disarm on the ground) a child process writes its report.html (`avoidd report`).
With `view.enabled`, a task taps the companion's and perception's state for the live view
(avoidd.view): it drops what it cannot send and yields to the setpoint loop between messages.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import logging
import signal
import subprocess
import sys
import time
from pathlib import Path

from avoidd import params_file
from avoidd.clock import Clock
from avoidd.companion import Companion
from avoidd.compat import BaseExceptionGroup, TaskGroup
from avoidd.config import Config, ConfigError
from avoidd.errors import ChildError, LinkError
from avoidd.flight_logs import FlightLogs
from avoidd.link_notice import WaitingNotice
from avoidd.mavlink.transport import Link, make_link
from avoidd.perception.worker import PerceptionProcess
from avoidd.planning.process import PlannerProcess
from avoidd.planning.registry import planner_kind
from avoidd.report.events import EventsFile
from avoidd.report.landings import Landings
from avoidd.safety.drop_notices import DropNotices
from avoidd.sensing.recording import BackgroundTlogWriter
from avoidd.settings_from_config import make_replanner, session_settings, view_settings
from avoidd.systemd_notify import Notifier
from avoidd.view.composer import ViewComposer
from avoidd.view_state import view_state

log = logging.getLogger(__name__)

_LOOP_STALE_S = 1.0
_OPEN_RETRY_S = 0.5
_OPEN_RETRY_MAX_S = 10.0
_PERCEPTION_LOG_S = 10.0  # perception's figures at DEBUG this often
_PERCEPTION_INFO_S = 300.0  # and at INFO this often: routine, so not every few seconds


class _Shutdown(Exception):
    """Raised inside the TaskGroup to end every task."""


class Daemon:
    def __init__(self, config: Config, link: Link | None = None,
                 notifier: Notifier | None = None, clock: Clock | None = None,
                 record_dir: Path | None = None, config_path: str | None = None) -> None:
        """`config_path`: the file `config` came from, for the report written at landing."""
        self.config = config
        self.clock = clock or Clock()
        # First: a signing key file that cannot be used (a ConfigError) and a folder that
        # cannot hold the recording are refused before anything starts.
        session = session_settings(config)
        self.recorder = None if record_dir is None else BackgroundTlogWriter(
            record_dir, clock_to_wall_s=time.time() - self.clock.now(),
            own_component_id=config.link.component_id)
        if record_dir is not None and config.camera.source == "none":
            log.warning("camera.source is none: the recording holds MAVLink only")
        self.record_dir, self.config_path = record_dir, config_path
        self.events = None if record_dir is None else EventsFile(record_dir, self.clock.now)
        self._landings = Landings()
        self.report_process: subprocess.Popen | None = None
        rec = config.recording
        self.flight_logs = FlightLogs.for_daemon(
            rec.folder, rec.max_total_mb, time.time() - self.clock.now(),
            config.link.component_id) if rec.flight_logs else None
        self.link = link or make_link(config.link.url)
        self.notifier = notifier or Notifier.from_env()
        self.perception = (None if config.camera.source == "none"
                           else PerceptionProcess(config, self.clock,
                                                  config.logging.level.upper(), record_dir))
        self.planner = None
        kind = planner_kind(config.planning.planner)
        if kind.own_process:
            self.planner = PlannerProcess(functools.partial(make_replanner, config), self.clock,
                                          config.logging.level.upper())
        if kind.needs_map and self.perception is None:
            log.warning("camera.source is none: with no map the %s planner finds no path, "
                        "and the vehicle holds", kind.name)
        keep = (functools.partial(params_file.keep, config.gcs.params_file)
                if config.gcs.params_file else None)
        self.companion = Companion(config, self.clock.now(),
                                   self.perception.ring if self.perception else None,
                                   self.planner, session, observer=self.events, keep=keep,
                                   rebuild_planner=None if self.planner is None
                                   else self._rebuild_planner)
        self.companion.session.whole_frames = self.link.whole_frames
        self.stop_requested = asyncio.Event()
        self._view_publisher = _view_publisher_class(config)
        self.view = None  # the publisher, while running
        self.view_composer: ViewComposer | None = None
        self.view_cpu_s = 0.0  # the view loop's own CPU time (its SDK threads not counted)
        self._ready_sent = False
        self._map_t_s: float | None = None  # the newest map the worker made

    def _rebuild_planner(self, config: Config) -> None:
        """A GCS changed a setting the planner process was made with: a new one. (An
        inline planner is the Companion's own, which it rebuilds itself.)"""
        assert self.planner is not None
        self.planner.rebuild(functools.partial(make_replanner, config))

    async def _open_link(self) -> bool:
        """Open the link, retrying with backoff while the cause may pass (a port still held
        by a daemon that is stopping); a permanent LinkError is raised (exit 2). False when
        told to stop before it opened."""
        delay = _OPEN_RETRY_S
        while True:
            try:
                await self.link.open()
                return True
            except LinkError as err:
                if err.permanent:
                    raise
                log.warning("%s; retrying in %.1f s", err, delay)
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(self.stop_requested.wait(), delay)
            if self.stop_requested.is_set():
                return False
            delay = min(delay * 2, _OPEN_RETRY_MAX_S)

    async def run(self) -> None:
        self._start_view()  # first: a port taken or an MCAP file there stops start-up (exit 2)
        try:
            opened = await self._open_link()
        except BaseException:
            self._stop_view()
            raise
        if not opened:
            self._stop_view()
            log.info("avoidd stopped before the link opened")
            return
        if self.perception is not None:
            self.perception.start()
        if self.planner is not None:
            self.planner.start()
        log.info("avoidd running on %s", self.link.url)
        waiting = WaitingNotice(str(self.link.url), self.clock.now())
        self.notifier.status(f"waiting for the autopilot on {self.link.url}")
        try:
            async with TaskGroup() as tg:
                tg.create_task(self._receive_loop(), name="mavlink rx")
                tg.create_task(self._tick_loop(), name="setpoint loop")
                tg.create_task(self._watchdog_loop(), name="watchdog")
                tg.create_task(self._link_notice_loop(waiting), name="link notice")
                if self.perception is not None:
                    tg.create_task(self._perception_loop(), name="perception reports")
                if self.view is not None:
                    tg.create_task(self._view_loop(), name="live view")
                tg.create_task(self._wait_for_stop(), name="shutdown")
        except BaseExceptionGroup as group:
            _, rest = group.split(_Shutdown)
            if rest is not None:
                died, other = rest.split(ChildError)
                if other is None and died is not None:
                    raise died.exceptions[0] from None  # one line, not a traceback
                raise rest from None
        finally:
            self._send(self.companion.stop(self.clock.now()))
            self.notifier.stopping("holding position, link closing")
            await asyncio.sleep(0.05)  # wall time: let the final setpoint leave the socket
            await self.link.close()
            if self.perception is not None:
                self.perception.stop()
            if self.planner is not None:
                self.planner.stop()
            if self.recorder is not None:
                self.recorder.close()
            if self.events is not None:
                self.events.close()
            if self.flight_logs is not None:
                self.flight_logs.close()
            self._stop_view()
            log.info("avoidd stopped")

    def install_signal_handlers(self) -> None:
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, self.stop_requested.set)

    async def _wait_for_stop(self) -> None:
        await self.stop_requested.wait()
        raise _Shutdown

    async def _receive_loop(self) -> None:
        """One chunk at a time, yielding after each: a burst waiting in the queue is parsed
        between setpoint ticks, never in one stretch that starves them."""
        while True:
            data = await self.link.recv()
            now = self.clock.now()
            if self.recorder is not None:
                self.recorder.add(data, now)
            if self.companion.receive(data, now):
                self.link.confirm()
            self._log_flight(data, now, sent=False)
            self._send(self.companion.poll(now))
            if not self.companion.link_up:
                self.link.release()
            await asyncio.sleep(0)

    def _send(self, data: bytes) -> None:
        """Send to the autopilot; a recording keeps what avoidd sent beside what it heard."""
        if self.recorder is not None:
            self.recorder.add(data, self.clock.now(), sent=True)
        self._log_flight(data, self.clock.now(), sent=True)
        self.link.send(data)

    def _log_flight(self, data: bytes, now: float, sent: bool) -> None:
        armed = self.companion.session.state.armed
        if self.flight_logs is not None:
            self.flight_logs.observe(data, now, sent, armed)
        landed = self._landings.landed(armed, self.companion.session.state.landed)
        if landed and self.record_dir is not None:
            self._write_report()

    def _write_report(self) -> None:
        """`avoidd report` in a child at low priority, so the MAVLink loop never waits for
        the replay; one at a time (a landing while one runs is covered by the next)."""
        if self.report_process is not None and self.report_process.poll() is None:
            log.info("landed: the previous flight report is still being written")
            return
        argv = [sys.executable, "-m", "avoidd", "report", str(self.record_dir), "--background"]
        if self.config_path is not None:
            argv += ["--config", self.config_path]
        try:
            self.report_process = subprocess.Popen(argv, stdin=subprocess.DEVNULL,
                                                   stdout=subprocess.DEVNULL)
        except OSError as err:
            log.warning("landed: the flight report was not started: %s", err)
            return
        log.info("landed: writing the flight report into %s", self.record_dir)

    async def _tick_loop(self) -> None:
        while True:
            now = self.clock.now()
            if self.perception is not None:
                p = self.perception
                self.companion.on_perception(p.frame_t_s, p.frozen_since_s, self._map_t_s)
                sectors = p.poll_sectors()
                if sectors is not None:
                    self.companion.on_obstacle_sectors(sectors)
            self._send(self.companion.poll(now))
            if not self.companion.link_up:
                self.link.release()
            if self.companion.link_up and not self._ready_sent:
                self._ready_sent = True
                self.notifier.ready(f"autopilot connected on {self.link.url}")
            await self.clock.sleep(self.companion.next_deadline() - self.clock.now())

    async def _link_notice_loop(self, notice: WaitingNotice) -> None:
        while True:
            text = notice.poll(self.companion.link_up, self.clock.now())
            if text is not None:
                log.info("%s", text)
            await self.clock.sleep(1.0)

    async def _perception_loop(self) -> None:
        """Hand the perception worker's newest map to the planner; log how perception is
        doing now and then."""
        assert self.perception is not None
        period = 0.5 / self.config.map.snapshot_rate_hz
        next_log = next_info = self.clock.now()
        drops = DropNotices()
        while True:
            report = self.perception.poll()
            now = self.clock.now()
            if not self.perception.alive:
                await self._perception_died()
            if report is not None:
                for line in drops.update(report.stats, report.source):
                    log.warning("%s", line)
            if report is not None:
                self._map_t_s = report.t_s
                self.companion.on_clearance(report.clearance_m)
            if report is not None and self.planner is not None:
                self.planner.submit_map(report.map, now)
            if report is not None and now >= next_log:
                next_log = now + _PERCEPTION_LOG_S
                level = logging.INFO if now >= next_info else logging.DEBUG
                if level == logging.INFO:
                    next_info = now + _PERCEPTION_INFO_S
                st = report.stats
                log.log(level, "perception: %d frames, %d mapped, %d without pose, %d empty, "
                        "last %.1f ms, map %d leaves", st["frames"], st["inserted"],
                        st["dropped_no_pose"], st["empty"], st["last_total_ms"],
                        report.map.num_leaves)
            await self.clock.sleep(period)

    async def _view_loop(self) -> None:
        """The live view: the state tapped each update, the composer's messages handed to
        the publisher one at a time, yielding to the setpoint loop between them."""
        assert self.view is not None
        now = self.clock.now()
        offset_s = time.time() - now  # the view shows wall-clock times
        composer = ViewComposer(view_settings(self.config), now, offset_s)
        self.view_composer = composer
        while True:
            now = self.clock.now()
            started = time.thread_time()
            state = view_state(self.companion, self.perception, now)
            for topic, data in composer.compose(state):
                self.view.log(topic, data, round((now + offset_s) * 1e9))
                self.view_cpu_s += time.thread_time() - started
                await asyncio.sleep(0)
                started = time.thread_time()
            self.view_cpu_s += time.thread_time() - started
            await self.clock.sleep(composer.next_s - self.clock.now())

    def _start_view(self) -> None:
        if self._view_publisher is None:
            return
        view = self.config.view
        self.view = self._view_publisher(view.host, view.port, view.mcap_file)
        path = self.view.mcap_path
        log.info("live view on %s%s", self.view.url, f", recording {path}" if path else "")

    def _stop_view(self) -> None:
        if self.view is not None:
            self.view.close()
            self._log_view()

    def _log_view(self) -> None:
        """What the view cost, once at the end: sent, dropped, and its CPU in this loop."""
        c = self.view_composer
        if c is None:
            return
        dropped = {t: n for t, n in c.dropped.items() if n}
        log.info("live view: %d messages, %.0f kB sent, %.2f s CPU in the daemon's loop; "
                 "dropped %s", sum(c.sent.values()), c.bytes_sent / 1000, self.view_cpu_s,
                 dropped or "none")

    async def _perception_died(self) -> None:
        """No map from now on: the camera failsafe holds the vehicle; once it is disarmed
        (or the link is gone) the daemon exits 1 and systemd starts it afresh. Not a restart
        of the child in flight: one that died on its input would die again."""
        log.error("the perception process died (its error is logged above): the camera "
                  "failsafe holds the vehicle; avoidd exits once it is disarmed")
        state = self.companion.session.state
        while self.companion.link_up and state.armed:
            await self.clock.sleep(0.5)
        raise ChildError("the perception process died")

    async def _watchdog_loop(self) -> None:
        interval = self.notifier.watchdog_interval_s
        if interval is None:
            return
        while True:
            last = self.companion.last_tick_s
            if last is not None and self.clock.now() - last < _LOOP_STALE_S * self.clock.scale:
                self.notifier.watchdog()
            await asyncio.sleep(interval)  # systemd's watchdog runs on wall time


def _view_publisher_class(config: Config):
    """The live view's publisher class, imported only when the view is on: the daemon
    without the `view` extra never imports foxglove. A missing extra stops start-up."""
    if not config.view.enabled:
        return None
    try:
        from avoidd.view.publisher import FoxglovePublisher
    except ModuleNotFoundError as err:
        if (err.name or "").split(".")[0] != "foxglove":
            raise
        raise ConfigError("needs the 'view' extra (foxglove-sdk is not installed): "
                          "pip install 'avoidd[view]'", key="view.enabled") from err
    return FoxglovePublisher


async def run_daemon(config: Config, record_dir: Path | None = None,
                     duration_s: float | None = None, config_path: str | None = None) -> None:
    """`avoidd run` (and `avoidd record`, which adds a folder and optionally a duration)."""
    daemon = Daemon(config, record_dir=record_dir, config_path=config_path)
    daemon.install_signal_handlers()
    if duration_s is not None:
        asyncio.get_running_loop().call_later(duration_s, daemon.stop_requested.set)
    with contextlib.suppress(asyncio.CancelledError):
        await daemon.run()
