"""The track file is read while the simulator writes it: a line still being written is not
a sample yet, and is neither parsed nor lost once it is finished."""

from __future__ import annotations

from dataclasses import fields

from avoidd.sim.track import TrackSample, append_sample, read_track


def _sample(t: float) -> TrackSample:
    values = {f.name: 0 for f in fields(TrackSample)}
    values["t_s"] = t
    return TrackSample(**values)


def test_a_line_still_being_written_is_left_for_the_next_read(tmp_path):
    path = tmp_path / "track.jsonl"
    with path.open("w") as f:  # as the simulator writes it
        for t in (0.0, 0.1):
            append_sample(f, _sample(t))
    whole = path.read_text()
    path.write_text(whole + whole.splitlines()[0][:20])  # a third line, half written
    assert [s.t_s for s in read_track(path)] == [0.0, 0.1]
    path.write_text(whole + whole.splitlines()[0] + "\n")
    assert len(list(read_track(path))) == 3
