"""The scenario suite on Ray flies the same flights as the local pool: a 2-flight sweep both
ways, on a local Ray instance, gives the same figures with planning time modelled."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SWEEP = ["--worlds", "single_obstacle", "--seeds", "2", "--modes", "smooth",
         "--compute", "model", "--timeout-s", "2", "--no-png", "--no-repro"]
# What this machine's load changes; every other figure is the simulation's own.
MEASURED = ("cpu_per_sim_s_median",)

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("ray") is None,
    reason="Ray is not installed (pip install 'avoidd[scale]'): --ray is not checked")


def _suite(out: Path, *extra: str) -> tuple[dict, str]:
    run = subprocess.run(
        [sys.executable, str(ROOT / "bench" / "scenarios.py"), *SWEEP, "--out", str(out),
         *extra], capture_output=True, text=True, cwd=ROOT, timeout=600,
        env={**os.environ, "PYTHONPATH": str(ROOT), "RAY_ADDRESS": ""})
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.splitlines()[-1]), run.stdout


def test_a_sweep_on_ray_gives_the_local_pool_s_figures(tmp_path: Path) -> None:
    local, _ = _suite(tmp_path / "local", "--jobs", "1")
    on_ray, said = _suite(tmp_path / "ray", "--ray")
    assert "flying on Ray at " in said
    assert local["runs"] == 2 and local["failed"]  # 2 s is too short: both unfinished
    for key in MEASURED:
        local.pop(key), on_ray.pop(key)
    assert on_ray == local
