"""avoidd.progress: the status line's text, and when and how it is written."""

from __future__ import annotations

import io

import pytest

from avoidd.progress import Progress, duration_text, progress, status_line


@pytest.mark.parametrize(("seconds", "text"), [
    (0.4, "0 s"), (7.2, "7 s"), (59.6, "1 min 00 s"), (125, "2 min 05 s"),
    (3725, "1 h 02 min"), (float("inf"), "?"), (float("nan"), "?"),
])
def test_durations_read_at_a_glance(seconds, text):
    assert duration_text(seconds) == text


@pytest.mark.parametrize(("done", "total", "elapsed", "line"), [
    (0, 40, 3.0, "flights 0/40 (0 %), 3 s"),  # no pace yet: no ETA
    (4, 40, 20.0, "flights 4/40 (10 %), 20 s, ETA 3 min 00 s"),
    (30, 40, 60.0, "flights 30/40 (75 %), 1 min 00 s, ETA 20 s"),
    (40, 40, 80.0, "flights 40/40 (100 %), 1 min 20 s, done"),
    (7, None, 5.0, "flights 7, 5 s"),  # total unknown
])
def test_the_status_line(done, total, elapsed, line):
    assert status_line("flights", done, total, elapsed) == line


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_off_a_terminal_it_writes_plain_lines_now_and_then_and_at_the_end():
    out, clock = io.StringIO(), FakeClock()
    bar = Progress("frames", 100, out, tty=False, clock=clock, plain_every_s=10.0)
    for done in range(1, 101):
        clock.t += 0.5
        bar.update(done)
    bar.close()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue() and "\x1b" not in out.getvalue()
    assert len(lines) == 5  # every 10 s of 50 s, the last being the end
    assert lines[0] == "frames 20/100 (20 %), 10 s, ETA 40 s"
    assert lines[-1] == "frames 100/100 (100 %), 50 s, done"


def test_on_a_terminal_it_redraws_one_line_and_leaves_it_at_the_end():
    out, clock = io.StringIO(), FakeClock()
    bar = Progress("frames", 3, out, tty=True, clock=clock, redraw_s=0.2)
    for done in (1, 2, 3):
        clock.t += 1.0
        bar.update(done)
    bar.close()
    text = out.getvalue()
    assert text.count("\n") == 1 and text.endswith("done\n")
    assert text.count("\r\x1b[K") >= 3
    assert "frames 1/3 (33 %), 1 s, ETA 2 s" in text


def test_a_terminal_is_not_redrawn_faster_than_asked():
    out, clock = io.StringIO(), FakeClock()
    bar = Progress("frames", 1000, out, tty=True, clock=clock, redraw_s=0.2)
    for done in range(1, 1000):
        clock.t += 0.001
        bar.update(done)
    assert out.getvalue().count("\r") <= 6  # 1 s of updates, every 0.2 s


def test_the_iterator_clears_the_status_before_each_item_is_printed():
    out, clock = io.StringIO(), FakeClock()
    seen = []
    for item in progress(["a", "b"], 2, "runs", stream=out, tty=True, clock=clock):
        # What the loop prints lands on a clean line: the status was just erased.
        assert out.getvalue().endswith("\r\x1b[K")
        seen.append(item)
        clock.t += 1.0
    assert seen == ["a", "b"]
    assert out.getvalue().endswith("runs 2/2 (100 %), 2 s, done\n")


def test_the_iterator_ends_its_line_when_the_loop_stops_early():
    out = io.StringIO()
    for _ in progress(range(5), 5, "runs", stream=out, tty=True, clock=FakeClock()):
        break
    assert out.getvalue().endswith("runs 0/5 (0 %), 0 s\n")
