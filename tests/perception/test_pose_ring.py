import multiprocessing as mp

from avoidd.perception.pose_ring import PoseRing, PoseSample


def _sample(i: int) -> PoseSample:
    return PoseSample(float(i), (i, 2.0 * i, -3.0), 0.1, 0.2, 0.3)


def test_reader_gets_each_sample_once_in_order():
    ring = PoseRing(slots=16)
    for i in range(5):
        ring.write(_sample(i))
    assert [s.t_s for s in ring.read_new()] == [0, 1, 2, 3, 4]
    assert ring.read_new() == []
    ring.write(_sample(5))
    assert ring.read_new() == [_sample(5)]


def test_a_reader_that_falls_behind_loses_the_oldest_and_counts_them():
    ring = PoseRing(slots=8)
    for i in range(20):
        ring.write(_sample(i))
    got = [s.t_s for s in ring.read_new()]
    assert got == [float(i) for i in range(13, 20)]  # one slot is kept free for the writer
    assert ring.lost == 13


def _child(ring: PoseRing, out) -> None:
    out.send(([s.t_s for s in ring.read_new()], ring.autopilot_offset_s))


def test_shared_with_a_spawned_process():
    ctx = mp.get_context("spawn")
    ring = PoseRing(slots=32, ctx=ctx)
    for i in range(10):
        ring.write(_sample(i))
    assert ring.autopilot_offset_s is None
    ring.autopilot_offset_s = 12.5
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_child, args=(ring, child))
    proc.start()
    assert parent.recv() == ([float(i) for i in range(10)], 12.5)
    proc.join(10)
    assert proc.exitcode == 0



def test_the_jump_epoch_goes_through():
    ring = PoseRing(slots=8)
    ring.write(PoseSample(1.0, (0.0, 0.0, 0.0), 0.0, 0.0, 0.0, epoch=3))
    assert [s.epoch for s in ring.read_new()] == [3]
