"""The scenario suite's flights as jobs, run in a local process pool or as Ray tasks.

A job flies one scenario and hands back its result and the files it leaves under --out (its
PNG; a failed flight's repro folder, `avoidd.sim.repro`) as bytes, so it runs the same in a
process here or on another machine of a Ray cluster, and only the process that started the
suite writes --out. Results come back as they finish; `Progress` is the line that counts
them (done / total, failures so far, ETA).
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from avoidd.config import Config
from avoidd.sim.repro import FAILURES_DIR, failure, folder_name, repro_files
from avoidd.sim.scenario import RunResult, Scenario, run_scenario
from avoidd.sim.scenario_plot import write_run_png
from avoidd.sim.worldgen import file_stem


class SweepError(RuntimeError):
    """The suite cannot run its flights as asked (no Ray, no cluster there); one line."""


@dataclass(frozen=True)
class Job:
    """One flight of the suite and what it should leave behind."""

    index: int  # its place in the suite's order: results are summarised in that order
    scenario: Scenario
    compute: str = "model"
    config: Config | None = None
    timeout_s: float = 240.0
    png: bool = True
    repro: bool = True  # a failure leaves its folder (and is flown again, recorded)


@dataclass
class Outcome:
    index: int
    result: RunResult
    files: dict[str, bytes] = field(default_factory=dict)  # relative to --out


def fly(job: Job) -> Outcome:
    """Fly `job` and judge it. The result crosses processes without its world (open3d
    scenes do not) and without its track and paths, which its files hold: a sweep of
    thousands keeps only the figures."""
    s = job.scenario
    result = run_scenario(s, config=job.config, compute=job.compute, timeout_s=job.timeout_s)
    failed = job.repro and failure(result) is not None
    png = run_png(result) if job.png or failed else None
    files: dict[str, bytes] = {}
    if job.png and png is not None:
        files[f"{file_stem(s.label)}_{s.seed}_{s.mode}.png"] = png
    if failed:
        folder = Path(FAILURES_DIR) / folder_name(s)
        for name, data in repro_files(result, compute=job.compute, timeout_s=job.timeout_s,
                                      config=job.config, png=png).items():
            files[str(folder / name)] = data
    result.world = None  # type: ignore[assignment]
    result.track, result.paths, result.waypoints, result.optimum_points = [], [], [], []
    return Outcome(job.index, result, files)


def run_png(result: RunResult) -> bytes:
    """The run's figure (avoidd.sim.scenario_plot) as PNG bytes."""
    s = result.scenario
    kinds = ["planned" if reason == "new" else "replanned" for _, _, reason in result.paths]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.png"
        write_run_png(path, world=result.world, track=result.track,
                      waypoints_ned=result.waypoints,
                      paths=[(t, pts, k) for (t, pts, _), k in zip(result.paths, kinds)],
                      title=f"{s.label} seed {s.seed} ({s.mode})",
                      optimum_points=result.optimum_points)
        return path.read_bytes()


def run_local(jobs: list[Job], workers: int) -> Iterator[Outcome]:
    """The jobs in a local process pool of `workers`, in the suite's order."""
    with ProcessPoolExecutor(max_workers=max(1, workers)) as pool:
        yield from pool.map(fly, jobs)


def connect_ray(address: str | None = None, num_cpus: int | None = None) -> str:
    """Join the Ray cluster at `address` ("auto": the one `ray start` made on this machine;
    "ray://HOST:10001"), or with None or "" start a local instance of `num_cpus` (default
    every core); one line saying where the flights go. SweepError when it cannot."""
    try:
        import ray
    except ImportError as err:
        raise SweepError("--ray needs Ray: pip install 'avoidd[scale]'") from err
    if not ray.is_initialized():
        try:
            if address:
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
        except (ConnectionError, ValueError) as err:
            raise SweepError(f"--ray {address or '(local)'}: "
                             f"{str(err).strip().splitlines()[0]}") from err
    cpus = ray.cluster_resources().get("CPU", 0)
    nodes = len(ray.nodes())
    return (f"flying on Ray at {ray.get_runtime_context().gcs_address}: {cpus:g} CPUs on "
            f"{nodes} node{'s' if nodes != 1 else ''}")


def run_ray(jobs: list[Job]) -> Iterator[Outcome]:
    """Each job a Ray task of one CPU (after `connect_ray`), results as they finish."""
    import ray

    task = ray.remote(num_cpus=1, max_retries=1)(fly)
    pending = [task.remote(job) for job in jobs]
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        yield ray.get(ready[0])


def write_files(out: Path, files: dict[str, bytes]) -> None:
    for name, data in files.items():
        path = out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


@dataclass
class Progress:
    """Counts results as they come: `line(elapsed_s)` says done / total, failures so far and
    the ETA at the rate so far."""

    total: int
    done: int = 0
    failures: int = 0

    def add(self, results: Iterable[RunResult]) -> None:
        for r in results:
            self.done += 1
            self.failures += failure(r) is not None

    def line(self, elapsed_s: float) -> str:
        eta = (elapsed_s / self.done * (self.total - self.done)) if self.done else math.nan
        return (f"[{self.done}/{self.total} done, {self.failures} failed, "
                f"ETA {format_duration(eta)}]")


def format_duration(seconds: float) -> str:
    """`42 s`, `7 min`, `2 h 05 min`; `?` before anything is known."""
    if not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = round(seconds / 60)
    return f"{minutes} min" if minutes < 90 else f"{minutes // 60} h {minutes % 60:02d} min"
