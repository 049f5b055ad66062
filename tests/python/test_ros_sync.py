"""FrameSynchronizer (live): frames form only from messages within the tolerance, in any arrival order;
stale messages are dropped, counted and reported by a rate-limited warning. StampIndex and
LookaheadSynchronizer (bags): the nearest partner within the tolerance, decided once nothing nearer can
come."""

from __future__ import annotations

import logging
import math

import pytest

from igv.ros.sync import FrameSynchronizer, LookaheadSynchronizer, StampIndex


class ManualClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _sync(**kwargs) -> FrameSynchronizer:
    return FrameSynchronizer(["rgb", "depth", "pose"], **{"tolerance_s": 0.02, "max_age_s": 0.5, **kwargs})


def test_a_frame_forms_when_every_stream_is_within_tolerance():
    sync = _sync()
    assert sync.push("rgb", 1.000, "rgb1") is None
    assert sync.push("depth", 1.010, "depth1") is None
    frame = sync.push("pose", 0.995, "pose1")
    assert frame is not None
    assert frame.stamp == 1.000 and frame["rgb"] == "rgb1" and frame["depth"] == "depth1"
    assert frame.stamps == {"rgb": 1.000, "depth": 1.010, "pose": 0.995}
    assert sync.emitted == 1


def test_messages_farther_apart_than_the_tolerance_do_not_pair():
    sync = _sync()
    sync.push("rgb", 1.00, "rgb")
    sync.push("depth", 1.00, "depth")
    assert sync.push("pose", 1.03, "late pose") is None  # 30 ms > 20 ms
    assert sync.push("pose", 1.015, "pose") is not None  # out of order, but within tolerance


def test_the_closest_pose_is_chosen_among_several():
    sync = _sync(tolerance_s=0.05)
    for i in range(10):  # odometry at 100 Hz before the images arrive
        sync.push("pose", 0.96 + 0.01 * i, f"pose{i}")
    sync.push("depth", 1.003, "depth")
    frame = sync.push("rgb", 1.0, "rgb")
    assert frame is not None and frame["pose"] == "pose4"  # 1.00 exactly
    # Poses up to the used one are consumed; later ones stay for the next frame.
    sync.push("rgb", 1.05, "rgb2")
    frame2 = sync.push("depth", 1.05, "depth2")
    assert frame2 is not None and frame2["pose"] == "pose9"


def test_the_newest_complete_frame_wins_and_older_pivots_are_counted_superseded():
    sync = _sync()
    sync.push("pose", 1.0, "p1")
    sync.push("pose", 1.1, "p2")
    sync.push("rgb", 1.0, "rgb1")
    sync.push("rgb", 1.1, "rgb2")
    sync.push("depth", 1.0, "d1")  # completes frame 1.0 first ...
    frame = sync.push("depth", 1.1, "d2")  # ... then 1.1
    assert frame["rgb"] == "rgb2"
    assert sync.emitted == 2 and sync.superseded == 0
    sync.push("rgb", 1.2, "rgb3")
    sync.push("rgb", 1.3, "rgb4")
    sync.push("pose", 1.3, "p4")
    frame = sync.push("depth", 1.3, "d4")
    assert frame["rgb"] == "rgb4" and sync.superseded == 1  # rgb3 can no longer be used


def test_stale_messages_are_dropped_counted_and_warned_about_at_a_limited_rate(caplog):
    clock = ManualClock()
    sync = _sync(warn_period_s=10.0, clock=clock)
    with caplog.at_level(logging.WARNING, logger="igv.ros.sync"):
        sync.push("rgb", 1.0, "never paired")
        sync.push("depth", 1.0, "d")
        sync.push("rgb", 1.6, "new")  # 0.6 s newer: the 1.0 messages are older than max_age_s
        assert sync.dropped_stale == 1
        clock.now = 1.0
        sync.push("rgb", 2.2, "newer")  # drops "new" as well
        assert sync.dropped_stale == 2
        warnings = [r for r in caplog.records if "stale" in r.getMessage()]
        assert len(warnings) == 1  # the second drop came within warn_period_s
        clock.now = 11.0
        sync.push("rgb", 2.8, "newest")
        warnings = [r for r in caplog.records if "stale" in r.getMessage()]
        assert len(warnings) == 2 and "3 in total" in warnings[-1].getMessage()
    # The dropped depth cannot pair with a later rgb any more.
    assert sync.push("pose", 2.8, "p") is None
    assert sync.push("depth", 2.8, "d") is not None


def test_optional_semantic_streams_must_all_be_present():
    sync = FrameSynchronizer(["rgb", "depth", "pose", "instance", "category"], tolerance_s=0.0)
    for stream in ("rgb", "depth", "pose", "instance"):
        assert sync.push(stream, 5.0, stream) is None
    frame = sync.push("category", 5.0, "category")
    assert frame is not None and set(frame.items) == {"rgb", "depth", "pose", "instance", "category"}


def test_reset_forgets_buffered_messages():
    sync = _sync()
    sync.push("rgb", 1.0, "rgb")
    sync.push("depth", 1.0, "depth")
    sync.reset()
    assert sync.push("pose", 1.0, "pose") is None


def test_bad_arguments_are_rejected_with_their_names():
    with pytest.raises(ValueError, match="distinct"):
        FrameSynchronizer(["rgb", "rgb"])
    with pytest.raises(ValueError, match="max_age_s"):
        FrameSynchronizer(["rgb"], tolerance_s=0.5, max_age_s=0.1)
    with pytest.raises(KeyError, match="'odom'"):
        _sync().push("odom", 0.0, None)


# --- from a bag: the nearest partner, looking ahead ------------------------------------------------------
def test_stamp_index_gives_the_nearest_value_within_the_tolerance_earlier_on_a_tie():
    index = StampIndex([(30, "c"), (10, "a"), (20, "b")])  # any order in
    assert [index.near(ns, 4) for ns in (9, 16, 24, 31)] == ["a", "b", "b", "c"]
    assert index.near(15, 5) == "a"  # 10 and 20 are both 5 away
    assert index.near(15, 4) is None and index.near(100, 69) is None
    assert index.near(1000, math.inf) == "c" and len(index) == 3


def test_lookahead_pairs_the_nearest_partner_not_the_first_within_tolerance():
    sync = LookaheadSynchronizer("depth", ["rgb"], tol=10, max_wait=1000)
    assert list(sync.push("depth", 100, "d100")) == []
    assert list(sync.push("rgb", 92, "far")) == []  # within tolerance, but a nearer one may come
    assert list(sync.push("rgb", 103, "near")) == []  # still not beyond 100 + 10
    assert list(sync.push("rgb", 111, "late")) == [(100, {"depth": "d100", "rgb": "near"})]


def test_lookahead_gives_up_on_a_stalled_partner_and_flushes_at_the_end():
    sync = LookaheadSynchronizer("depth", ["rgb"], tol=10, max_wait=50)
    assert list(sync.push("depth", 100, "a")) == []
    assert list(sync.push("depth", 150, "b")) == [(100, {"depth": "a", "rgb": None})]  # 50 past: decided
    assert list(sync.finish()) == [(150, {"depth": "b", "rgb": None})]
