"""`avoidd check-config FILE`: the file validated, the signing key file and the sources it
names checked, and one line of what matters most in a deployment."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from avoidd.config import Config, ConfigError, RecordingConfig, load_config, show_value
from avoidd.flight_logs import folder_problem
from avoidd.preflight import check_sources
from avoidd.settings_from_config import signing_from_config


def check_config_main(path: str | Path) -> int:
    """`avoidd check-config FILE`: 0 and a summary when valid, else the error and 2."""
    try:
        config = load_config(path)
        signing_from_config(config.link, unix_s=0.0)
    except ConfigError as err:  # a bad gcs.params_file is named as itself
        print(err if err.source else err.with_source(str(path)), file=sys.stderr)
        return 2
    problems, notes = check_sources(config)
    problems += view_problems(config)
    for problem in problems:
        print(f"{path}: {problem}", file=sys.stderr)
    if problems:
        return 2
    print(f"OK: {path}")
    print(f"  {summary(config)}")
    for note in notes:
        print(f"  note: {note}")
    for warning in service_warnings(config) + recording_warnings(config):
        print(f"warning: {warning}", file=sys.stderr)
    return 0


def view_problems(config: Config) -> list[str]:
    """The live view on without its extra: the daemon would refuse to start. Looked up, not
    imported (the check stays as light as the daemon without the view)."""
    if config.view.enabled and importlib.util.find_spec("foxglove") is None:
        return ["view.enabled: needs the 'view' extra (foxglove-sdk is not installed): "
                "pip install 'avoidd[view]'"]
    return []


def recording_warnings(config: Config) -> list[str]:
    """Flight logs that this user could not write (the service's user may differ: it owns
    /var/lib/avoidd, which systemd creates)."""
    rec = config.recording
    problem = folder_problem(rec.folder) if rec.flight_logs else None
    if problem is None:
        return []
    return [f"recording.folder: {problem}: the daemon would fly without flight logs"]


def service_warnings(config: Config) -> list[str]:
    """What is valid but will not work under systemd/avoidd.service (the drone's install)."""
    out = []
    socket_path = Path(config.camera.sim_socket)
    if config.camera.source == "sim" and socket_path.parts[1:2] == ("tmp",):
        out.append(
            f"camera.source is sim, socket {socket_path}: under avoidd.service "
            "(PrivateTmp=yes) the daemon has a /tmp of its own and never sees a simulator's "
            "socket there; on the drone use camera.source: v4l2 (README, A real depth camera)")
    return out


def summary(config: Config) -> str:
    """One line of what matters most when checking a deployment."""
    endpoint = config.link.endpoint
    role = "listen" if endpoint.listens else "serial" if endpoint.is_serial else "connect"
    signing = "off" if not config.link.signing_key_file else (
        "on, unsigned accepted" if config.link.accept_unsigned else "on")
    return (
        f"link {endpoint} ({role}), signing {signing}, planner {config.planning.planner}, "
        f"setpoints {show_value(config.guidance.setpoint_rate_hz)} Hz, "
        f"cruise {show_value(config.guidance.cruise_speed_m_s)} m/s "
        f"(max {show_value(config.guidance.max_speed_m_s)}), "
        f"start_on_auto {show_value(config.mission.start_on_auto)}, "
        f"flight logs {_flight_logs(config.recording)}, "
        f"log level {config.logging.level}"
    )


def _flight_logs(rec: RecordingConfig) -> str:
    if not rec.flight_logs:
        return "off"
    return f"in {rec.folder} (at most {show_value(rec.max_total_mb)} MB)"
