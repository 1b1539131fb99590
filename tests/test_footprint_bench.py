"""bench/footprint.py's /proc sampling: a process tree is found with its children, and the
CPU a busy child burns and the memory the tree holds are counted."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

# A busy child's CPU over a second of wall time: the serial pass, not beside other workers.
pytestmark = pytest.mark.realtime

_PATH = Path(__file__).parents[1] / "bench" / "footprint.py"
_spec = importlib.util.spec_from_file_location("bench_footprint", _PATH)
assert _spec and _spec.loader
bench = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = bench
_spec.loader.exec_module(bench)


def test_a_busy_child_is_counted_in_its_parents_tree():
    child = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        assert child.pid in bench.process_tree(os.getpid())
        sampler = bench.Sampler(os.getpid())
        sampler.sample()
        time.sleep(1.0)
        sampler.sample()
        assert sampler.processes >= 2
        assert sampler.cores[0] > 0.3  # most of a core, on a shared machine
        assert sampler.rss_mb[0] > 10.0
    finally:
        child.kill()
        child.wait()
    cpu, _ = bench.cpu_and_rss([child.pid])
    assert cpu == {}  # gone: nothing to read, and no error


def test_garbage_on_the_command_line_gets_one_line(capsys):
    try:
        bench.main(["--camera-fps", "500"])
    except SystemExit as exit_:
        assert exit_.code == 2
    assert "--camera-fps must be 1..90, got 500" in capsys.readouterr().err
