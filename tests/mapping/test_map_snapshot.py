"""Snapshots: octomap and fcl read them back; the live map is left untouched; replays are
byte-identical."""

from __future__ import annotations

import numpy as np
import pytest
import shipped_settings
from fcl_map import data_stream
from map_scenes import crossing_frames

from avoidd.mapping.local_map import LocalMap
from avoidd.mapping.snapshot import octree_from_snapshot

SENSOR = np.array([0.0, 0.0, -1.0])


def build() -> LocalMap:
    m = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
    for pts, pos, t in crossing_frames(SENSOR):
        m.insert(pts, pos, t)
        m.recenter(pos)
    return m


@pytest.fixture(scope="module")
def mapped() -> LocalMap:
    return build()


def test_snapshot_fields(mapped):
    s = mapped.snapshot(12.5)
    assert s.binary.startswith(b"# Octomap OcTree binary file")
    assert (s.resolution_m, s.t_s) == (0.1, 12.5)
    assert s.bbox == mapped.bbox and s.num_leaves > 0


def test_an_export_names_its_newest_frame():
    """How old what the map shows is, however late it is exported (a busy CPU)."""
    m = LocalMap(shipped_settings.local_map(), center_world=SENSOR)
    assert m.export(1.0).seen_t_s is None
    frames = list(crossing_frames(SENSOR))
    for pts, pos, t in frames:
        m.insert(pts, pos, t)
    export = m.export(frames[-1][2] + 2.0)
    assert export.seen_t_s == frames[-1][2] and export.t_s == frames[-1][2] + 2.0


def test_readbinary_gives_the_same_leaves_and_states(mapped):
    s = mapped.snapshot(0.0)
    tree = octree_from_snapshot(s)
    assert tree.getNumLeafNodes() == s.num_leaves
    probe = np.random.default_rng(3).uniform([-1, -4, -3], [5, 4, 1], (20000, 3))
    np.testing.assert_array_equal(tree.getLabels(probe), mapped.tree.getLabels(probe))


def test_snapshot_leaves_the_live_probabilities_alone(mapped):
    before = mapped.tree.write()
    mapped.snapshot(0.0)
    assert mapped.tree.write() == before


def test_data_stream_rejects_other_bytes():
    with pytest.raises(ValueError):
        data_stream(b"# Octomap OcTree file\nid OcTree\nsize 1\nres 0.1\ndata\n\x00")


def test_same_frames_give_byte_identical_maps():
    a, b = build(), build()
    assert a.tree.write() == b.tree.write()
    assert a.snapshot(1.0).binary == b.snapshot(1.0).binary


def test_an_export_converts_to_the_same_snapshot_and_leaves_the_live_map_alone(mapped):
    before = mapped.tree.write()
    export = mapped.export(3.0)
    assert mapped.tree.write() == before
    assert export.snapshot().binary == mapped.snapshot(3.0).binary
    assert export.num_leaves == mapped.num_leaves
