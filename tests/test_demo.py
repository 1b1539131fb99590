"""`avoidd demo`, the README's first command, flies its mission and draws the map."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent


def test_demo_flies_the_mission_maps_the_obstacle_and_writes_the_png(tmp_path):
    out = tmp_path / "demo"
    result = subprocess.run([str(BIN / "avoidd"), "demo", "--time-scale", "3", "--out",
                             str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    text = result.stdout
    assert "avoidd: mission finished" in text
    misses = [float(m) for m in re.findall(r"#\d+ (\d+\.\d+)", text)]
    assert len(misses) == 7 and max(misses) < 0.5, text
    mapped = re.search(r"perception: (\d+) frames, (\d+) mapped", text)
    assert mapped and int(mapped.group(2)) > 50, text
    png = (out / "demo.png").read_bytes()
    assert png.startswith(b"\x89PNG") and len(png) > 50_000
    assert (out / "track.jsonl").stat().st_size > 10_000
