"""Keeping the values a GCS set (gcs.params_file): the I/O half of avoidd.tuning.

The file is YAML shaped like the config (`guidance: {cruise_speed_m_s: 2.5}`), holding only
what a GCS set; the config loader reads it after the config file (avoidd.config.load_config),
so what was tuned in the field survives a restart, and a value set again replaces the one
kept. Written to a temporary file and renamed, so a power cut leaves the old file or the new.
"""

from __future__ import annotations

import os
from pathlib import Path

import yaml

__all__ = ["keep"]


def keep(path: str | Path, key: str, value: float) -> None:
    """Set `key` (section.setting) to `value` in the file, made if missing. OSError when it
    cannot be written, ValueError when what it holds is not a mapping of sections."""
    path = Path(path)
    data: dict = {}
    if path.exists():
        try:
            data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        except yaml.YAMLError as err:
            raise ValueError(f"{path}: not YAML ({err})") from err
        if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
            raise ValueError(f"{path}: not a mapping of sections")
    section, setting = key.split(".")
    data.setdefault(section, {})[setting] = float(value)
    tmp = path.with_name(f".{path.name}.tmp")
    text = "# Values set from a ground station (avoidd's parameters); read after the config.\n"
    tmp.write_text(text + yaml.safe_dump(data, sort_keys=True), encoding="utf-8")
    os.replace(tmp, path)
