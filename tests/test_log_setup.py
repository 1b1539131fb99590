"""Under systemd the daemon's lines carry journald priorities and no timestamp of ours; at a
terminal they are as before. `--log-level` works before and after the subcommand."""

from __future__ import annotations

import io
import logging
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from avoidd.cli import build_parser
from avoidd.log_setup import JournalFormatter, formatter_for, priority_of, stderr_is_journal
from avoidd.sim.ports import free_port

ROOT = Path(__file__).resolve().parent.parent


def _record(level: int, msg: str, exc_info=None) -> logging.LogRecord:
    return logging.LogRecord("avoidd.app", level, __file__, 1, msg, None, exc_info)


def test_each_level_gets_its_syslog_priority():
    assert [priority_of(v) for v in (50, 40, 30, 20, 10)] == [2, 3, 4, 6, 7]
    assert priority_of(25) == 6 and priority_of(5) == 7


def test_a_journal_line_has_the_priority_on_every_line_and_no_timestamp():
    fmt = formatter_for(None, journal=True)
    assert isinstance(fmt, JournalFormatter)
    assert fmt.format(_record(logging.WARNING, "link lost")) == "<4>WARNING avoidd.app: link lost"
    try:
        raise RuntimeError("boom")
    except RuntimeError:
        lines = fmt.format(_record(logging.ERROR, "crashed", sys.exc_info())).splitlines()
    assert len(lines) > 3 and all(line.startswith("<3>") for line in lines), lines
    assert lines[-1] == "<3>RuntimeError: boom"


def test_a_terminal_line_keeps_its_timestamp():
    line = formatter_for("planner", journal=False).format(_record(logging.INFO, "solved"))
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3} INFO planner: solved", line), line


def test_journal_stream_must_name_this_very_stream(tmp_path):
    with open(tmp_path / "a", "w") as a, open(tmp_path / "b", "w") as b:
        st = os.fstat(a.fileno())
        env = {"JOURNAL_STREAM": f"{st.st_dev}:{st.st_ino}"}
        assert stderr_is_journal(a, env)
        assert not stderr_is_journal(b, env)  # e.g. stderr redirected to a file by hand
        assert not stderr_is_journal(a, {})
        assert not stderr_is_journal(io.StringIO(), env)


@pytest.mark.parametrize("argv", [["--log-level", "error", "check-config", "f"],
                                  ["check-config", "f", "--log-level", "error"],
                                  ["run", "--log-level", "error"]])
def test_log_level_before_or_after_the_subcommand(argv):
    assert build_parser(argv).parse_args(argv).log_level == "error"
    assert build_parser(["run"]).parse_args(["run"]).log_level is None


@pytest.mark.realtime
def test_the_daemon_under_a_journal_stream_writes_priorities(tmp_path):
    """The real daemon, its stderr a file systemd would have named in JOURNAL_STREAM."""
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    config["link"]["url"] = f"udpin:127.0.0.1:{free_port()}"
    config["camera"]["source"] = "none"
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config))
    with open(tmp_path / "journal", "w") as journal:
        st = os.fstat(journal.fileno())
        env = dict(os.environ, JOURNAL_STREAM=f"{st.st_dev}:{st.st_ino}", PYTHONUNBUFFERED="1",
                   PYTHONPATH=str(ROOT))
        proc = subprocess.Popen([sys.executable, "-m", "avoidd", "run", "--config",
                                 str(tmp_path / "config.yaml")], stderr=journal,
                                stdout=journal, env=env, cwd=tmp_path)
        end = time.monotonic() + 30
        while "waiting for the autopilot" not in (tmp_path / "journal").read_text():
            assert time.monotonic() < end and proc.poll() is None
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(15) == 0
    lines = (tmp_path / "journal").read_text().splitlines()
    assert any(re.fullmatch(r"<6>INFO avoidd\.app: waiting for the autopilot on udpin:.*", line)
               for line in lines), lines
    assert any(line.startswith("<4>WARNING") for line in lines), lines  # camera.source none
    assert all(re.match(r"<\d>", line) for line in lines), lines
    assert not any(re.search(r"\d\d:\d\d:\d\d", line) for line in lines), lines
