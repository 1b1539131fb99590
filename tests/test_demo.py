"""`avoidd demo`, the README's first command: the simulator, the daemon with its perception
and planner processes, and a ground station over UDP fly the mission through dense_field."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.realtime

BIN = Path(sys.executable).parent


def test_demo_flies_through_the_dense_field_without_touching_anything(tmp_path):
    out = tmp_path / "demo"
    result = subprocess.run([str(BIN / "avoidd"), "demo", "--out", str(out)],
                            capture_output=True, text=True, timeout=400)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    text = result.stdout
    assert "avoidd: mission finished" in text
    assert "avoidd: item 2 reached" in text, text
    approach = re.search(r"closest approach of the airframe to an obstacle: (-?\d+\.\d+) m "
                         r"\((no collision|COLLISION)", text)
    assert approach, text
    assert approach.group(2) == "no collision" and float(approach.group(1)) >= 0.1, text
    mapped = re.search(r"perception: (\d+) frames, (\d+) mapped", text)
    assert mapped and int(mapped.group(2)) > 100, text
    png = (out / "demo.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 50_000
    assert (out / "track.jsonl").stat().st_size > 10_000
