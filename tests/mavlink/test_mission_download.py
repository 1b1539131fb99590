import random

from avoidd.mavlink.codec import Codec, mavlink
from avoidd.mavlink.mission_download import DownloadState, MissionDownload
from avoidd.mavlink.mission_items import MissionItem

ITEMS = [MissionItem(seq=i, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                     command=mavlink.MAV_CMD_NAV_WAYPOINT, x=450000000 + i, y=76000000, z=5.0)
         for i in range(12)]


def _serve(requests, vehicle: Codec, items, drop):
    """A vehicle answering download requests, dropping answers for which `drop()` is true."""
    out = []
    for msg in requests:
        if drop():
            continue
        kind = msg.get_type()
        if kind == "MISSION_REQUEST_LIST":
            out.append(vehicle.mav.mission_count_encode(1, 196, len(items)))
        elif kind == "MISSION_REQUEST_INT":
            out.append(items[msg.seq].to_msg(vehicle.mav, 1, 196))
    return out


def _run(drop, items=ITEMS, retries=5, until=30.0):
    us, vehicle = Codec(1, 196), Codec(1, 1)
    dl = MissionDownload(us.mav, 1, 1, 0.0, timeout_s=0.5, retries=retries)
    t = 0.0
    while not dl.finished and t < until:
        pending = dl.poll(t)
        while pending:
            answers = _serve(pending, vehicle, items, drop)
            pending = []
            for answer in answers:
                # Through the codec both ways, as on a real link.
                for msg in us.decode(vehicle.encode(answer)):
                    pending += dl.on_message(msg, t)
        t += 0.05
    return dl


def test_download_survives_dropped_items():
    rng = random.Random(4)
    dl = _run(lambda: rng.random() < 0.3)
    assert dl.state == DownloadState.DONE
    assert dl.result() == ITEMS
    assert dl.requests_sent > len(ITEMS) + 1  # some were retried


def test_download_fails_naming_the_item_after_retries():
    answered = []

    def drop() -> bool:
        answered.append(1)
        return len(answered) > 4  # the count and items 0-2 arrive, then silence

    dl = _run(drop, retries=3)
    assert dl.state == DownloadState.FAILED
    assert dl.error == "no answer for item 3 of 12 after 4 requests"


def test_empty_mission():
    dl = _run(lambda: False, items=[])
    assert dl.state == DownloadState.DONE and dl.result() == []
