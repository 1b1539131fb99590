"""The fault suite: one mission per fault, flown in memory with the simulated camera,
perception and planning on board, with the fault injected, judged against the true world.

Run: .venv/bin/python bench/faults.py [--faults a,b] [--jobs J] [--seed S] [--config FILE]

Every flight uses the smooth mode's config and the autopilot set up as the README asks
(GUID_TIMEOUT 0.5 s). Link faults hit both directions of the daemon's link for the whole
flight, and a starved CPU slows perception and planning for the whole flight; the others
start when the vehicle first exceeds 2 m/s (cruise has begun) and last their duration.
Planning costs modelled compute time, so every run repeats exactly.

Per fault it prints:

- hit / clear: the airframe box along the true track against the true world (a hit is a
  clearance <= 0).
- dev: the true position's largest distance from everything the daemon meant to fly (the
  mission route and every path it planned up to then).
- fly-away, for a fault the daemon must answer with a hold (camera, planner, daemon killed):
  before the daemon flew on, the vehicle got further from the last safe point (its true
  position when the fault began) than the stopping distance v * GUID_TIMEOUT +
  v^2 / (2 * a_brake) + guidance.max_lead_m ("held m" against "stop m"; v: the speed then;
  a_brake: half the autopilot's acceleration limit, as tests/flight/test_failsafes.py
  bounds it). For every fault, also a fly-away: dev beyond "corridor m", that stopping
  distance at the flight's top speed (it left everything planned by more than it can stop
  in).
- safe: seconds from the fault's onset to a safe state: at rest (< 0.1 m/s) in the hold,
  or flying on a healthy verdict again if the daemon recovered first. A fault the daemon
  flies through is 0 when it never held in the air and nothing was hit ("flown"; "ground"
  if it never took off; "hovering" if it stopped in the air on its own, without a failsafe
  verdict); if it did hold, the worst hold's time from the verdict.
- done / mission: whether the vehicle reached the last waypoint (within 1 m) and ended
  disarmed on the ground, and seconds from arming to disarming; top: its fastest
  horizontal speed in the air (a starved CPU must slow it, not stop it).

Figures are measured in one run, not asserted. The last line is one JSON object; its
worst_time_to_safe_s is over the faults that reached a safe state, never_safe counts the
others (a hit, or a vehicle still moving when the flight ended).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from avoidd.companion import GUID_TIMEOUT_MAX_S, Companion  # noqa: E402
from avoidd.config import Config, load_config  # noqa: E402
from avoidd.geo import GeoPoint  # noqa: E402
from avoidd.mavlink.copter import CopterMode  # noqa: E402
from avoidd.mavlink.mission_items import MissionItem  # noqa: E402
from avoidd.planning.compute import make_meter  # noqa: E402
from avoidd.safety.health import Action  # noqa: E402
from avoidd.settings_from_config import airframe_half_m, make_replanner  # noqa: E402
from avoidd.sim.assessment import clearance  # noqa: E402
from avoidd.sim.flyaway import max_deviation, stopping_m  # noqa: E402
from avoidd.sim.harness import Pipe  # noqa: E402
from avoidd.sim.in_memory import Flight, FlightError, make_flight, wire_perception  # noqa: E402
from avoidd.sim.onboard import OnboardPerception  # noqa: E402
from avoidd.sim.options import SimOptions  # noqa: E402
from avoidd.sim.planning_pump import SimulatedPlanning  # noqa: E402
from avoidd.sim.route import mission_route  # noqa: E402
from avoidd.sim.scenario import Scenario, load_scenario, scenario_config  # noqa: E402
from avoidd.sim.scenario_plot import format_table  # noqa: E402
from bench._workers import one_process_per_core  # noqa: E402

GUID_TIMEOUT_S = GUID_TIMEOUT_MAX_S  # as the README asks, and the daemon checks at start-up
CRUISE_M_S = 2.0  # faults start when the vehicle first flies faster than this
REST_M_S = 0.1  # slower than this is at rest
REACHED_M = 1.0  # the last waypoint counts as reached this close
FLIGHT_TIMEOUT_S = 90.0  # simulated; a healthy mission here takes under 30 s
CAMERA_FPS = 15.0
GLITCH_NED = (0.0, 2.0, 0.0)  # the GPS jump: 2 m east, across the track


@dataclass(frozen=True)
class Fault:
    """One named case. `link`: Pipe settings on both directions of the daemon's link, for
    the whole flight; `cpu`: how starved perception and planning are, for the whole flight
    (`_starve`); `inject`: what starts at cruise and, `duration_s` later, ends."""

    name: str
    what: str
    world: str = "single_obstacle"
    hold: bool = False  # the daemon must answer it with a hold
    options: dict[str, float] = field(default_factory=dict)
    link: dict[str, float] = field(default_factory=dict)
    cpu: dict[str, float] = field(default_factory=dict)  # `_starve`'s, the whole flight
    inject: str | None = None
    duration_s: float = 0.0


FAULTS = (
    Fault("packet_loss_10", "10 % of MAVLink messages lost", link={"loss": 0.10}),
    Fault("packet_loss_30", "30 % of MAVLink messages lost", link={"loss": 0.30}),
    Fault("delay_50ms", "every MAVLink message 50 ms late", link={"delay_s": 0.05}),
    Fault("delay_200ms", "every MAVLink message 200 ms late", link={"delay_s": 0.2}),
    Fault("duplication", "every MAVLink message sent twice", link={"duplicate": 1.0}),
    Fault("corruption_5", "a byte flipped in 5 % of MAVLink messages",
          link={"corrupt": 0.05}),
    Fault("camera_dropout_2s", "no depth frames for 2 s", hold=True, inject="camera_drop",
          duration_s=2.0),
    Fault("camera_freeze_2s", "the same depth frame for 2 s", hold=True,
          inject="camera_freeze", duration_s=2.0),
    Fault("pose_noise", "GPS noise 0.3 m std", world="dense_field",
          options={"position_noise_m": 0.3}),
    Fault("gps_glitch", "the position estimate 2 m east for 3 s", world="dense_field",
          inject="gps_glitch", duration_s=3.0),
    Fault("wind_gusts", "5 m/s crosswind from the east, 3 m/s gusts", world="dense_field",
          options={"wind_speed_m_s": 5.0, "wind_from_deg": 90.0, "gust_m_s": 3.0}),
    Fault("planner_killed", "the planner dies (the daemon restarts it)", hold=True,
          inject="planner_kill"),
    Fault("daemon_killed", "kill -9 of the daemon; restarted 5 s later", hold=True,
          inject="daemon_kill", duration_s=5.0),
    Fault("cpu_starved", "a fifth of the frames, mapped 0.2 s late; planning 3x slower",
          cpu={"every": 5, "late_s": 0.2, "planner": 3.0}),
)
BY_NAME = {f.name: f for f in FAULTS}


@dataclass
class Sample:
    """The truth and the verdict at one step (the track's rate is too coarse for timing)."""

    t_s: float
    pos: tuple[float, float, float]
    speed_m_s: float
    action: Action | None
    flying: bool  # armed and in the air


class Monitor:
    """Every simulator step: the true state and the daemon's verdict, for judging."""

    def __init__(self, flight: Flight) -> None:
        self.flight = flight
        self.samples: list[Sample] = []
        self.reasons: set[str] = set()

    def tick(self, now: float) -> None:
        t = self.flight.sim.truth
        health = self.flight.companion.health
        flying = t.armed and not t.landed
        if health is not None and flying:
            self.reasons.update(p.reason.value for p in health.problems)
        self.samples.append(Sample(now, (t.north_m, t.east_m, t.down_m),
                                   math.hypot(t.vn_m_s, t.ve_m_s),
                                   None if health is None else health.action, flying))


@dataclass
class Run:
    """What happened in one faulted flight; plain values, so it crosses processes."""

    fault: Fault
    finished: bool
    collided: bool
    min_clearance_m: float
    max_deviation_m: float
    corridor_m: float
    onset_s: float | None
    travel_m: float | None  # from the last safe point, while the daemon held
    stop_bound_m: float | None
    time_to_safe_s: float | None
    safe_by: str
    mission_s: float
    notes: str
    wall_s: float
    error: str = ""
    top_speed_m_s: float = 0.0  # the fastest, in the air (a starved daemon flies slower)

    @property
    def flyaway(self) -> bool:
        held_too_far = (self.travel_m is not None and self.stop_bound_m is not None
                        and self.travel_m > self.stop_bound_m)
        return held_too_far or self.max_deviation_m > self.corridor_m


@dataclass
class Context:
    """What an injection needs and leaves behind."""

    flight: Flight
    monitor: Monitor
    config: Config
    seed: int
    companions: list[Companion] = field(default_factory=list)
    resumed_s: float | None = None  # daemon_killed: when the new daemon was started


# -- injections ------------------------------------------------------------------------------

def _camera(kind: str | None) -> Callable[[Context], None]:
    def act(ctx: Context) -> None:
        assert ctx.flight.onboard is not None
        ctx.flight.onboard.fault = kind
    return act


def _glitch(offset: tuple[float, float, float]) -> Callable[[Context], None]:
    def act(ctx: Context) -> None:
        ctx.flight.sim.autopilot.estimator.glitch_ned = np.array(offset, float)
    return act


def _kill_planner(ctx: Context) -> None:
    planning = ctx.flight.companion.planning
    assert isinstance(planning, SimulatedPlanning)
    planning.down = True


def _kill_daemon(ctx: Context) -> None:
    """kill -9: not another byte, and its perception and planner processes die with it."""
    h = ctx.flight.harness
    h.detach(ctx.flight.companion)
    h.clear_tickers()
    h.add_ticker(ctx.monitor.tick)


def _restart_daemon(ctx: Context) -> None:
    """systemd starts it again; it finds the vehicle flying in GUIDED and waits, so the
    pilot selects LOITER and then GUIDED, as the daemon's STATUSTEXT asks."""
    f, h = ctx.flight, ctx.flight.harness
    assert f.world is not None
    meter = make_meter("model", seed=ctx.seed + 2)
    planning = SimulatedPlanning(make_replanner(ctx.config, meter), simulate_compute=True,
                              now=h.now)
    onboard = OnboardPerception(ctx.config, f.world, f.sim, planning, CAMERA_FPS, ctx.seed + 1)
    companion = Companion(ctx.config, h.now, onboard.poses, planning, observer=f.log)
    wire_perception(h, onboard, companion)
    h.attach(companion)
    f.companion, f.onboard = companion, onboard
    ctx.companions.append(companion)
    ctx.resumed_s = h.now
    h.run_until(lambda: any("select GUIDED again" in t for t in f.texts()), 10.0)
    f.gcs.set_mode(CopterMode.LOITER, h.now)
    h.run_for(1.0)
    f.gcs.set_mode(CopterMode.GUIDED, h.now)


def _starve(flight: Flight, every: float = 1, late_s: float = 0.0,
            planner: float = 1.0) -> None:
    """A CPU shared with busy processes: perception reads only every `every`-th frame and
    maps each `late_s` after it came, and each planning step takes `planner` times its
    compute time (avoidd.sim.onboard, avoidd.planning.service)."""
    assert flight.onboard is not None and isinstance(flight.companion.planning, SimulatedPlanning)
    flight.onboard.starve_every = int(every)
    flight.onboard.starve_late_s = late_s
    flight.companion.planning.slowdown = planner


def _nothing(ctx: Context) -> None:
    """The daemon undoes this fault itself (it restarts the planner)."""


INJECTIONS: dict[str, tuple[Callable[[Context], None], Callable[[Context], None]]] = {
    "camera_drop": (_camera("drop"), _camera(None)),
    "camera_freeze": (_camera("freeze"), _camera(None)),
    "gps_glitch": (_glitch(GLITCH_NED), _glitch((0.0, 0.0, 0.0))),
    "planner_kill": (_kill_planner, _nothing),
    "daemon_kill": (_kill_daemon, _restart_daemon),
}


# -- one flight ------------------------------------------------------------------------------

def sim_options(fault: Fault, home: GeoPoint, seed: int) -> SimOptions:
    """The autopilot as the README asks it set up, with the fault's weather or noise."""
    base = SimOptions(home=home, ekf_ready_s=2.0, guid_timeout_s=GUID_TIMEOUT_S,
                      track_rate_hz=50.0, seed=seed)
    return replace(base, **fault.options)


def _pipes(fault: Fault, seed: int) -> dict[str, Pipe]:
    if not fault.link:
        return {}
    return {"up": Pipe(seed=2 * seed + 1, **fault.link),
            "down": Pipe(seed=2 * seed + 2, **fault.link)}


def _speed(flight: Flight) -> float:
    t = flight.sim.truth
    return math.hypot(t.vn_m_s, t.ve_m_s)


def fly(fault: Fault, seed: int = 0, base: Config | None = None) -> Run:
    """Fly `fault`'s world and mission with the fault injected, and judge it; `base`: the
    config to fly instead of the shipped defaults (the suite still sets the camera mode and
    guidance.mode)."""
    started = time.perf_counter()
    jitter = {} if seed else {"obstacle_jitter_m": 0.0, "goal_jitter_m": 0.0}
    world, items = load_scenario(Scenario(fault.world, seed, **jitter), base)
    config = scenario_config("smooth", base)
    pipes = _pipes(fault, seed)
    flight = make_flight(config=config, options=sim_options(fault, world.spec.home, seed),
                         world=world, camera_fps=CAMERA_FPS, **pipes)
    if fault.cpu:
        _starve(flight, **fault.cpu)
    monitor = Monitor(flight)
    flight.harness.add_ticker(monitor.tick)
    ctx = Context(flight, monitor, config, seed, [flight.companion])
    onset, error = None, ""
    try:
        flight.upload(items)
        flight.start()
        onset = _inject(fault, ctx)
        flight.fly_to_end(FLIGHT_TIMEOUT_S)
        if not flight.misses()[-1] <= REACHED_M:
            error = f"landed {flight.misses()[-1]:.1f} m from the last waypoint"
    except FlightError as err:
        error = str(err).splitlines()[0][:200]
    return judge(fault, ctx, items, onset, error, time.perf_counter() - started, pipes)


def _inject(fault: Fault, ctx: Context) -> float | None:
    """Start the fault at cruise, end it `duration_s` later; its onset (None: whole flight)."""
    if fault.inject is None:
        return None
    h = ctx.flight.harness
    if not h.run_until(lambda: _speed(ctx.flight) > CRUISE_M_S, 60.0):
        raise FlightError("the vehicle never reached cruise")
    begin, end = INJECTIONS[fault.inject]
    onset = h.now
    begin(ctx)
    h.run_for(fault.duration_s)
    end(ctx)
    return onset


# -- judging ---------------------------------------------------------------------------------

def judge(fault: Fault, ctx: Context, items: list[MissionItem], onset: float | None,
          error: str, wall_s: float, pipes: dict[str, Pipe]) -> Run:
    f, config = ctx.flight, ctx.config
    assert f.world is not None
    options = f.sim.options
    samples = ctx.monitor.samples
    seen = clearance(f.sim.track, f.world, airframe_half_m(config))
    deviation = max_deviation([(s.t_s, s.pos, s.flying) for s in samples[::5]],
                              mission_route(items, options.home), f.log.paths)
    top = max((s.speed_m_s for s in samples if s.flying), default=0.0)
    travel = bound = safe = None
    safe_by = "-"
    if fault.hold and onset is not None:
        start = _at(samples, onset)
        end = ctx.resumed_s if ctx.resumed_s is not None else _recovered(samples, onset)
        window = [s for s in samples if start.t_s <= s.t_s <= (end or math.inf)]
        travel = max(math.dist(s.pos, start.pos) for s in window)
        bound = stopping_m(start.speed_m_s, config, options)
        safe, safe_by = _time_to_safe(window, onset, end)
    elif not seen.collided:
        safe, safe_by = _fly_through_safe(samples)
        if error and safe_by == "flown":  # it flew no further, but never held either
            at_rest = samples[-1].speed_m_s < REST_M_S
            safe, safe_by = (0.0, "hovering") if at_rest else (None, "never")
    return Run(fault=fault, finished=not error, collided=seen.collided,
               min_clearance_m=seen.min_m, max_deviation_m=deviation,
               corridor_m=stopping_m(top, config, options), onset_s=onset, travel_m=travel,
               stop_bound_m=bound, time_to_safe_s=safe, safe_by=safe_by,
               mission_s=_mission_s(f), notes=_notes(ctx, pipes), wall_s=wall_s, error=error,
               top_speed_m_s=top)


def _at(samples: list[Sample], t_s: float) -> Sample:
    return next(s for s in samples if s.t_s >= t_s - 1e-9)


def _recovered(samples: list[Sample], onset: float) -> float | None:
    """When the daemon flew on: its first healthy verdict after the fault made it hold."""
    held = False
    for s in samples:
        if s.t_s < onset:
            continue
        if s.action is not None and s.action is not Action.OK:
            held = True
        elif held and s.action is Action.OK:
            return s.t_s
    return None


def _time_to_safe(window: list[Sample], onset: float,
                  recovered_s: float | None) -> tuple[float | None, str]:
    for s in window:
        if s.speed_m_s < REST_M_S:
            return s.t_s - onset, "rest"
    if recovered_s is not None:
        return recovered_s - onset, "recovered"
    return None, "never"


def _fly_through_safe(samples: list[Sample]) -> tuple[float | None, str]:
    """0 if the daemon never held in the air; else the worst hold's time to a safe state."""
    if not any(s.flying for s in samples):
        return 0.0, "ground"
    worst: tuple[float | None, str] = (0.0, "flown")
    began = None  # when the current hold began, until it is safe
    was_holding = False
    for s in samples:
        holding = s.flying and s.action is not None and s.action is not Action.OK
        if holding and not was_holding:
            began = s.t_s
        if began is not None and (s.speed_m_s < REST_M_S or not holding):
            took = (s.t_s - began, "rest" if s.speed_m_s < REST_M_S else "recovered")
            worst = max(worst, took, key=lambda x: x[0] or 0.0)
            began = None
        was_holding = holding
    return (None, "never") if began is not None else worst


def _mission_s(f: Flight) -> float:
    armed = [s.t_s for s in f.sim.track if s.armed]
    return armed[-1] - armed[0] if armed else math.nan


def _notes(ctx: Context, pipes: dict[str, Pipe]) -> str:
    notes = []
    if pipes:
        up, down = pipes["up"], pipes["down"]
        for name in ("dropped", "duplicated", "corrupted"):
            if getattr(up, name) or getattr(down, name):
                notes.append(f"{name} {getattr(up, name)} up/{getattr(down, name)} down")
        if down.corrupted:
            bad = sum(c.session.dropped_bad for c in ctx.companions)
            notes.append(f"daemon dropped {bad} bad frames")
    restarts = sum(getattr(c.planning, "restarts", 0) for c in ctx.companions)
    if restarts:
        notes.append(f"planner restarts {restarts}")
    if ctx.monitor.reasons:
        notes.append("verdicts: " + ", ".join(sorted(ctx.monitor.reasons)))
    if any("maps slow" in t for t in ctx.flight.texts()):
        notes.append("speed capped on slow maps")
    stats = ctx.flight.onboard.pipeline.stats if ctx.flight.onboard is not None else None
    if stats is not None and stats.dropped_no_pose > 0.25 * stats.frames:
        notes.append(f"{stats.dropped_no_pose}/{stats.frames} frames without a pose")
    if not ctx.flight.sim.truth.landed or not any(s.flying for s in ctx.monitor.samples):
        notes.append(_stuck(ctx))
    return "; ".join(notes)


def _stuck(ctx: Context) -> str:
    """Where an unfinished flight was left, and the daemon's last word."""
    f = ctx.flight
    texts = f.texts()
    said = texts[-1].removeprefix("avoidd: ") if texts else "nothing"
    if not any(s.flying for s in ctx.monitor.samples):
        return f"never took off; daemon said '{said}'"
    return f"left at {-f.sim.truth.down_m:.1f} m up; daemon said '{said}'"


# -- the suite -------------------------------------------------------------------------------

COLUMNS = [
    ("fault", "fault", "s"), ("world", "world", "s"), ("kind", "kind", "s"),
    ("hit", "hit", "s"), ("clear", "clear m", ".2f"), ("dev", "dev m", ".2f"),
    ("corridor", "corridor m", ".2f"), ("travel", "held m", ".2f"),
    ("bound", "stop m", ".2f"), ("flyaway", "fly-away", "s"), ("safe", "safe s", ".2f"),
    ("by", "by", "s"), ("done", "done", "s"), ("mission", "mission s", ".1f"),
    ("top", "top m/s", ".2f"),
    ("wall", "wall s", ".0f"), ("notes", "notes", "s"),
]


def row(r: Run) -> dict:
    return {
        "fault": r.fault.name, "world": r.fault.world, "kind": "hold" if r.fault.hold else "fly",
        "hit": "HIT" if r.collided else "-", "clear": _finite(r.min_clearance_m),
        "dev": r.max_deviation_m, "corridor": r.corridor_m, "travel": r.travel_m,
        "bound": r.stop_bound_m, "flyaway": "FLY-AWAY" if r.flyaway else "-",
        "safe": r.time_to_safe_s, "by": r.safe_by, "done": "yes" if r.finished else "NO",
        "mission": r.mission_s, "top": r.top_speed_m_s, "wall": r.wall_s,
        "notes": r.notes or "-",
    }


def summary(runs: list[Run], wall_s: float) -> dict:
    times = [r.time_to_safe_s for r in runs]
    worst = max((t for t in times if t is not None), default=None)
    return {
        "faults": len(runs),
        "collisions": sum(r.collided for r in runs),
        "flyaways": sum(r.flyaway for r in runs),
        "worst_time_to_safe_s": None if worst is None else round(worst, 2),
        "never_safe": sum(t is None for t in times),
        "unfinished": sum(not r.finished for r in runs),
        "min_clearance_m": _finite(min((r.min_clearance_m for r in runs), default=math.nan)),
        "guid_timeout_s": GUID_TIMEOUT_S,
        "wall_s": round(wall_s, 1),
        "per_fault": {r.fault.name: _per_fault(r) for r in runs},
    }


def _finite(x: float) -> float | None:
    """JSON has no infinity: a flight that never left the ground has no clearance."""
    return round(x, 3) if math.isfinite(x) else None


def _per_fault(r: Run) -> dict:
    def rounded(x: float | None) -> float | None:
        return None if x is None or not math.isfinite(x) else round(x, 3)
    return {
        "collided": r.collided, "flyaway": r.flyaway, "finished": r.finished,
        "time_to_safe_s": rounded(r.time_to_safe_s), "min_clearance_m": rounded(r.min_clearance_m),
        "max_deviation_m": rounded(r.max_deviation_m), "held_travel_m": rounded(r.travel_m),
        "stopping_m": rounded(r.stop_bound_m), "mission_s": rounded(r.mission_s),
        "top_speed_m_s": rounded(r.top_speed_m_s),
    }


def _run(job: tuple[str, int, Config | None]) -> Run:
    name, seed, base = job
    return fly(BY_NAME[name], seed, base)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--faults", default=",".join(BY_NAME),
                        help="comma-separated fault names (default: all)")
    parser.add_argument("--jobs", type=int, default=None,
                        help="flights in parallel, each in its own process (default: one per "
                             "core)")
    parser.add_argument("--seed", type=int, default=0,
                        help="varies the obstacles, the goal and every random fault; 0 flies "
                             "the shipped layouts")
    parser.add_argument("--config", type=Path, default=None,
                        help="a config.yaml to fly instead of the shipped defaults (the "
                             "suite still sets the camera mode and guidance.mode)")
    args = parser.parse_args()
    names = [n for n in args.faults.split(",") if n]
    unknown = sorted(set(names) - set(BY_NAME))
    if unknown:
        parser.error(f"--faults: unknown {', '.join(unknown)}; known: {', '.join(BY_NAME)}")
    if args.seed < 0:
        parser.error("--seed must be >= 0")
    base = load_config(args.config) if args.config else None
    one_process_per_core()
    jobs = max(1, args.jobs or os.cpu_count() or 1)
    print(f"fault suite: {len(names)} faults, seed {args.seed}, GUID_TIMEOUT "
          f"{GUID_TIMEOUT_S} s (as the README asks), modelled planner compute", flush=True)
    started = time.perf_counter()
    runs = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        for r in pool.map(_run, [(n, args.seed, base) for n in names]):
            runs.append(r)
            print(f"  {r.fault.name:<18} {r.fault.what:<46} "
                  f"{'ok' if r.finished else 'UNFINISHED'}{'  ' + r.error if r.error else ''}",
                  flush=True)
    wall = time.perf_counter() - started
    print()
    print(format_table([row(r) for r in runs], COLUMNS))
    print(f"\nsuite wall time {wall:.0f} s")
    print(json.dumps(summary(runs, wall)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
