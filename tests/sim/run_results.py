"""RunResult values made by hand, for tests of what the suite does with results."""

from __future__ import annotations

from avoidd.sim.scenario import RunResult, Scenario


def run_result(world: str, seed: int, *, collided: bool = False, finished: bool = True,
               clear: float = 0.5, flown: float = 12.0, time_ratio: float = 1.2,
               deviation: float = 0.3, corridor: float = 10.0) -> RunResult:
    return RunResult(
        scenario=Scenario(world, seed), finished=finished, collided=collided,
        min_clearance_m=clear, flown_m=flown, optimum_m=10.0, mission_s=9.0, replans=1,
        failures=0, latencies_ms=[100.0], brake_latencies_ms=[], reactions_ms=[],
        contacts_seen=0, contacts_unseen=0, cpu_s=1.0, wall_s=1.0, sim_s=10.0, texts=[],
        track=[], paths=[], waypoints=[], optimum_points=[], world=None,  # type: ignore
        error="" if finished else "the mission did not end", time_ratio=time_ratio,
        max_deviation_m=deviation, corridor_m=corridor)
