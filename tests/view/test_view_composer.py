"""What the live view sends when: the rate, the bandwidth cap (drop, never queue, bulky
messages first), the track's thinning, and the voxels near the vehicle from a real map."""

from __future__ import annotations

import json

import numpy as np
import octomap
import pytest
from view_testing import map_export

from avoidd.config import default_config
from avoidd.mapping.leaves import occupied_centres
from avoidd.mapping.snapshot import MapExport
from avoidd.settings_from_config import view_settings
from avoidd.view import messages as m
from avoidd.view.composer import TokenBucket, ViewComposer, ViewSettings, ViewState
from avoidd.view.depth import DepthPreview
from avoidd.view.voxels import NearVoxels, near_voxels

DEFAULTS = view_settings(default_config())


def _settings(**changes) -> ViewSettings:
    from dataclasses import replace

    return replace(DEFAULTS, **changes)


@pytest.mark.parametrize(("steps", "left"), [
    ([("take", 600)], 400),
    ([("take", 600), ("take", 600)], 400),            # refused: the tokens stay
    ([("take", 1000), ("wait", 0.5)], 500),
    ([("wait", 10.0)], 1000),                         # never more than the capacity
    ([("take", 1000), ("wait", -1.0)], 0),            # a clock going back adds nothing
])
def test_the_token_bucket_allows_the_rate_and_no_burst_past_its_capacity(steps, left):
    bucket, now = TokenBucket(1000.0, 1000.0, 0.0), 0.0
    for what, n in steps:
        if what == "take":
            bucket.take(n)
        else:
            now += n
            bucket.refill(now)
    assert bucket.tokens == pytest.approx(left)


def _map(points: list[tuple[float, float, float]], t_s: float = 1.0) -> MapExport:
    return map_export(points, t_s)


def _voxels(points, t_s: float = 1.0, here=(1.0, 2.0, -2.5)) -> NearVoxels:
    """What the perception process sends: the map's voxels nearest `here`."""
    return NearVoxels(t_s, near_voxels(_map(points, t_s), here, 6.0, 3000))


def _png(n: int) -> bytes:
    return bytes(range(256)) * (n // 256 + 1)


def _state(t_s: float, **changes) -> ViewState:
    base = dict(t_s=t_s, position=(1.0, 2.0, -2.5), attitude_rad=(0.0, 0.0, 0.3),
                path=((1.0, 2.0, -2.5), (5.0, 2.0, -2.5)), reference=(1.5, 2.0, -2.5),
                action="ok", phase="active", system_status=4,
                sectors_cm=np.full(72, 801, np.uint16), sectors_max_cm=800)
    if "voxels" not in changes:
        base["voxels"] = _voxels([(2.0, 2.0, -2.5)])
    if "depth" not in changes:
        base["depth"] = DepthPreview(t_s, 1, 160, 120, _png(8000))
    return ViewState(**(base | changes))


def _topics(out) -> list[str]:
    return [topic for topic, _ in out]


def test_the_first_update_sends_every_channel_most_useful_first():
    composer = ViewComposer(DEFAULTS, 0.0)
    out = list(composer.compose(_state(0.0)))
    assert _topics(out) == [m.TOPIC_TF, m.TOPIC_POSE, m.TOPIC_HEALTH, m.TOPIC_PLAN,
                            m.TOPIC_SECTORS, m.TOPIC_TRACK, m.TOPIC_VOXELS, m.TOPIC_DEPTH]
    assert composer.bytes_sent == sum(len(data) for _, data in out)
    for topic, data in out:
        assert json.loads(data), topic


def test_the_map_and_the_image_go_only_when_new_and_the_track_every_fourth_update():
    composer = ViewComposer(DEFAULTS, 0.0)
    state = _state(0.0)
    sent = [_topics(composer.compose(
        ViewState(**(vars(state) | {"t_s": k * 0.5})))) for k in range(5)]  # the same voxels
    assert [m.TOPIC_TRACK in s for s in sent] == [True, False, False, False, True]
    assert [m.TOPIC_VOXELS in s for s in sent] == [True, False, False, False, False]
    assert [m.TOPIC_DEPTH in s for s in sent] == [True, False, False, False, False]
    assert all(m.TOPIC_POSE in s and m.TOPIC_HEALTH in s for s in sent)


def test_new_voxels_go_when_they_come():
    composer = ViewComposer(DEFAULTS, 0.0)
    made = [0.0, 0.0, 1.0, 1.0, 2.0]  # when the perception process made the ones it has
    voxels = {t: _voxels([(2.0, 2.0, -2.5)], t_s=t) for t in set(made)}
    sent = [m.TOPIC_VOXELS in _topics(composer.compose(_state(k * 0.5, voxels=voxels[t],
                                                              depth=None)))
            for k, t in enumerate(made)]
    assert sent == [True, False, True, False, True]


def test_due_keeps_the_rate():
    composer = ViewComposer(_settings(rate_hz=2.0), 0.0)
    assert composer.due(0.0)
    list(composer.compose(_state(0.0)))
    assert not composer.due(0.49) and composer.due(0.5)
    list(composer.compose(_state(3.0)))  # late: the next is a period after now, not a burst
    assert not composer.due(3.49) and composer.due(3.5)


def test_a_tight_cap_drops_the_bulky_messages_and_never_sends_them_later():
    composer = ViewComposer(_settings(max_kbit_s=8.0), 0.0)  # 1000 bytes a second
    first = _topics(composer.compose(_state(0.0)))
    assert m.TOPIC_TF in first and m.TOPIC_POSE in first
    assert m.TOPIC_DEPTH not in first and composer.dropped[m.TOPIC_DEPTH] == 1
    later = _topics(composer.compose(_state(10.0, depth=_state(0.0).depth)))
    assert m.TOPIC_DEPTH not in later  # the same frame is not retried: dropped, not queued
    assert composer.bytes_sent <= 1000 + 10 * 1000


def test_the_whole_stream_stays_under_the_cap_over_a_flight():
    cap_kbit_s = 40.0
    composer = ViewComposer(_settings(max_kbit_s=cap_kbit_s, rate_hz=5.0), 0.0)
    t = 0.0
    for k in range(100):  # 20 s, a new map and image every update
        t = k * 0.2
        list(composer.compose(_state(t, voxels=_voxels([(2.0, 2.0, -2.5), (3.0, 1.0, -2.0)], t),
                                     depth=DepthPreview(t, k, 160, 120, _png(3000)))))
    capacity = cap_kbit_s * 125
    assert composer.bytes_sent <= capacity + t * cap_kbit_s * 125
    assert composer.sent[m.TOPIC_POSE] == 100  # the small ones always go
    assert composer.dropped[m.TOPIC_DEPTH] > 0


def test_voxels_are_dropped_while_too_few_would_fit():
    wall = [(3.05, y + 0.05, z - 0.05) for y in np.arange(-2.0, 2.0, 0.1)
            for z in np.arange(-3.0, -2.0, 0.1)]  # 400 voxels
    composer = ViewComposer(_settings(max_kbit_s=8.0), 0.0)
    composer.budget.tokens = 0.0
    assert m.TOPIC_VOXELS not in _topics(composer.compose(_state(0.0, voxels=_voxels(wall),
                                                                 depth=None)))
    assert composer.dropped[m.TOPIC_VOXELS] == 1


def test_no_pose_yet_sends_health_and_plan_but_no_frames():
    composer = ViewComposer(DEFAULTS, 0.0)
    topics = _topics(composer.compose(_state(0.0, position=None, attitude_rad=None)))
    assert m.TOPIC_HEALTH in topics and m.TOPIC_PLAN in topics
    assert not {m.TOPIC_TF, m.TOPIC_POSE, m.TOPIC_SECTORS} & set(topics)


def test_the_track_is_thinned_by_distance_and_stays_bounded():
    composer = ViewComposer(_settings(max_kbit_s=100000.0), 0.0)
    for k in range(1500):  # 0.1 m steps north: a point every 0.3 m, then halved
        list(composer.compose(_state(k * 0.5, position=(k * 0.1, 0.0, -2.0), voxels=None,
                                     depth=None, sectors_cm=None, path=None)))
    track = composer._seen.track
    assert 300 <= len(track) <= 601
    assert track[0] == (0.0, 0.0, -2.0) and track[-1][0] > 149.0
    gaps = np.diff(np.array(track)[:, 0])
    assert gaps.min() >= 0.25 - 1e-9


def test_near_voxels_are_the_maps_occupied_centres_within_the_radius():
    obstacles = [(1.05, 0.05, -2.05), (2.05, -1.05, -2.05), (8.05, 0.05, -2.05)]
    export = _map(obstacles)
    got = near_voxels(export, (0.0, 0.0, -2.0), 5.0, 100)
    tree = octomap.OcTree.read(export.data)
    every = occupied_centres(tree, 0.1)
    near = every[np.linalg.norm(every - np.array([0.0, 0.0, -2.0]), axis=1) <= 5.0]
    np.testing.assert_allclose(got[np.lexsort(got.T[::-1])], near, atol=1e-9)
    assert len(got) == 2
    assert np.all(np.diff(np.linalg.norm(got - [0.0, 0.0, -2.0], axis=1)) >= 0)  # nearest first


def test_near_voxels_keeps_the_nearest_when_there_are_too_many():
    export = _map([(x + 0.05, 0.05, -2.05) for x in np.arange(1.0, 4.0, 0.5)])
    got = near_voxels(export, (0.0, 0.0, -2.0), 10.0, 3)
    assert [round(p[0], 2) for p in got] == [1.05, 1.55, 2.05]


def test_a_map_with_nothing_occupied_gives_no_voxels():
    tree = octomap.OcTree(0.1)
    tree.updateNode(np.array([1.0, 1.0, 1.0]), False)
    export = MapExport(tree.write(), 0.1, 1.0, 1, ((0, 0, 0), (1, 1, 1)))
    assert near_voxels(export, (0.0, 0.0, 0.0), 5.0, 10).shape == (0, 3)


def test_the_voxels_sent_are_the_nearest_that_fit_the_budget_left():
    import base64

    wall = [(3.05, y + 0.05, z - 0.05) for y in np.arange(-2.0, 2.0, 0.1)
            for z in np.arange(-3.0, -2.0, 0.1)]  # 400 voxels
    composer = ViewComposer(_settings(max_kbit_s=100000.0), 0.0)
    composer.budget.tokens = 10000.0  # the small messages, then half the rest: ~180 voxels
    voxels = _voxels(wall, here=(0.0, 0.0, -2.5))
    out = dict(composer.compose(_state(0.0, voxels=voxels, depth=None)))
    cloud = json.loads(out[m.TOPIC_VOXELS])
    sent = np.frombuffer(base64.b64decode(cloud["data"]), "<f4").reshape(-1, 3)
    assert 100 <= len(sent) < 400 and composer.dropped[m.TOPIC_VOXELS] == 0
    np.testing.assert_allclose(sent, voxels.centres[:len(sent)], atol=1e-6)  # the nearest
    assert composer.budget.tokens >= 0
