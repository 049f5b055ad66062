"""Timestamp synchronisation of RGB-D + pose streams (pure Python, no ROS): live and from a bag.

A camera frame is usable only with the depth and the pose of the same instant: the RGB image, the depth
image, the pose (and, from the simulator, the semantic images) arrive on separate topics, at different
rates and out of order. Two matchers share the stamp helpers below and differ in what they may wait for:

* live (the node), :class:`FrameSynchronizer`: keeps the recent messages of every stream and emits a
  frame as soon as every stream has a message within ``tolerance_s`` of the others (the newest such set,
  pivoting on the first stream, the camera), because the agent must act on the newest frame at once.
  Messages older than ``max_age_s`` behind the newest stamp seen can no longer complete a frame in time
  and are dropped; dropped pivot messages are counted and reported by a rate-limited warning, so a stream
  that lags or stops shows up in the log instead of silently.
* from a bag, :class:`LookaheadSynchronizer` and :class:`StampIndex`: a reader can wait for later
  messages, so it keeps every depth frame and pairs it with the *nearest* partner in stamp (within the
  tolerance) rather than the first one that fits.
"""

from __future__ import annotations

import bisect
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

LOG = logging.getLogger("igv.ros.sync")


# --- stamp helpers (shared by both matchers) ------------------------------------------------------------
def check_tolerance(tolerance_s: float) -> float:
    """``tolerance_s`` as a float; a negative or NaN tolerance is a ValueError."""
    if not tolerance_s >= 0:
        raise ValueError(f"tolerance_s must be >= 0, got {tolerance_s}")
    return float(tolerance_s)


def seconds_to_ns(seconds: float) -> int:
    """A duration in seconds as integer nanoseconds (bag stamps are integers: comparisons stay exact)."""
    return int(round(seconds * 1e9))


def nearest(entries: Iterable[tuple[Any, Any]], stamp, tolerance=math.inf) -> tuple[Any, Any] | None:
    """The (stamp, item) entry closest in stamp to ``stamp`` (the first one on a tie), or None when
    there is none within ``tolerance``."""
    best = min(entries, key=lambda e: abs(e[0] - stamp), default=None)
    if best is None or abs(best[0] - stamp) > tolerance:
        return None
    return best


@dataclass(frozen=True)
class SyncedFrame:
    """One message per stream, all within the tolerance; ``stamp`` is the pivot stream's stamp."""

    stamp: float
    items: dict[str, Any]
    stamps: dict[str, float]

    def __getitem__(self, stream: str) -> Any:
        return self.items[stream]


class FrameSynchronizer:
    """Approximate-time synchroniser over named streams; ``streams[0]`` is the pivot (the camera).

    push(stream, stamp, item) stores a message and returns the completed frame, if any. Thread-safe:
    rospy calls subscriber callbacks from several threads.
    """

    def __init__(
        self,
        streams: Sequence[str],
        tolerance_s: float = 0.05,
        max_age_s: float = 1.0,
        buffer_size: int = 64,
        warn_period_s: float = 5.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if len(streams) == 0 or len(set(streams)) != len(streams):
            raise ValueError(f"streams must be distinct names, at least one, got {list(streams)}")
        check_tolerance(tolerance_s)
        if not max_age_s > tolerance_s:
            raise ValueError(f"max_age_s must exceed tolerance_s ({tolerance_s}), got {max_age_s}")
        if buffer_size < 1:
            raise ValueError(f"buffer_size must be >= 1, got {buffer_size}")
        self.streams = tuple(streams)
        self.tolerance_s = float(tolerance_s)
        self.max_age_s = float(max_age_s)
        self.warn_period_s = float(warn_period_s)
        self._clock = clock
        self._buffers: dict[str, deque[tuple[float, Any]]] = {s: deque(maxlen=buffer_size) for s in streams}
        self._newest = float("-inf")
        self._lock = threading.Lock()
        self._last_warning = float("-inf")
        self._dropped_since_warning = 0
        self.emitted = 0
        self.dropped_stale = 0  # pivot messages that aged out before a complete frame formed
        self.superseded = 0  # pivot messages skipped because a newer complete frame formed

    def push(self, stream: str, stamp: float, item: Any) -> SyncedFrame | None:
        """Adds one message; returns the newest complete frame it made possible, else None."""
        if stream not in self._buffers:
            raise KeyError(f"unknown stream {stream!r}; configured streams: {list(self.streams)}")
        stamp = float(stamp)
        with self._lock:
            buffer = self._buffers[stream]
            if buffer and stamp < buffer[-1][0]:  # out of order: keep the buffer sorted by stamp
                entries = sorted([*buffer, (stamp, item)], key=lambda e: e[0])
                buffer.clear()
                buffer.extend(entries)
            else:
                buffer.append((stamp, item))
            self._newest = max(self._newest, stamp)
            self._drop_stale()
            return self._match()

    def reset(self) -> None:
        """Forgets every buffered message (after a pause, old messages must not pair with new ones)."""
        with self._lock:
            for buffer in self._buffers.values():
                buffer.clear()
            self._newest = float("-inf")

    def _drop_stale(self) -> None:
        horizon = self._newest - self.max_age_s
        dropped = 0
        for stream, buffer in self._buffers.items():
            while buffer and buffer[0][0] < horizon:
                buffer.popleft()
                dropped += stream == self.streams[0]
        if dropped:
            self.dropped_stale += dropped
            self._dropped_since_warning += dropped
            now = self._clock()
            if now - self._last_warning >= self.warn_period_s:
                LOG.warning(
                    "dropped %d stale camera frame(s) (%d in total): no %s within %.3f s of them "
                    "before they were %.2f s old",
                    self._dropped_since_warning,
                    self.dropped_stale,
                    "/".join(self.streams[1:]) or "partner",
                    self.tolerance_s,
                    self.max_age_s,
                )
                self._last_warning = now
                self._dropped_since_warning = 0

    def _match(self) -> SyncedFrame | None:
        pivot_stream = self.streams[0]
        pivots = self._buffers[pivot_stream]
        for index in range(len(pivots) - 1, -1, -1):  # newest pivot first
            stamp, item = pivots[index]
            chosen = {pivot_stream: (stamp, item)}
            for stream in self.streams[1:]:
                buffer = self._buffers[stream]
                if not buffer:
                    return None  # a stream has nothing yet: no pivot can complete
                chosen[stream] = nearest(buffer, stamp)
            stamps = [s for s, _ in chosen.values()]
            if max(stamps) - min(stamps) <= self.tolerance_s:
                self.superseded += index  # older pivots can no longer be used: this frame is newer
                for stream, (used, _) in chosen.items():
                    buffer = self._buffers[stream]
                    while buffer and buffer[0][0] <= used:
                        buffer.popleft()
                self.emitted += 1
                return SyncedFrame(
                    stamp=stamp,
                    items={s: it for s, (_, it) in chosen.items()},
                    stamps={s: st for s, (st, _) in chosen.items()},
                )
        return None


# --- from a bag: the nearest partner, looking ahead -----------------------------------------------------
class StampIndex:
    """Stamped values sorted by stamp; ``near(ns, tol)`` is the one closest to ``ns`` within ``tol``."""

    def __init__(self, entries: list[tuple[int, Any]]) -> None:
        entries.sort(key=lambda e: e[0])
        self.stamps = [s for s, _ in entries]
        self.values = [v for _, v in entries]

    def near(self, ns: int, tol: float) -> Any | None:
        """Only the two neighbours of ``ns`` among the sorted stamps can be nearest (the earlier on a tie)."""
        i = bisect.bisect_left(self.stamps, ns)
        candidates = [(self.stamps[j], j) for j in (i - 1, i) if 0 <= j < len(self.stamps)]
        best = nearest(candidates, ns, tol)
        return None if best is None else self.values[best[1]]

    def __len__(self) -> int:
        return len(self.stamps)


class LookaheadSynchronizer:
    """Pairs each driver (depth) message with the partner topics' message nearest in stamp, looking ahead.

    Stamps are integers (nanoseconds). A driver message is decided once every partner has shown a stamp
    beyond ``stamp + tol`` (nothing closer can still come), or the bag has moved ``max_wait`` past it (a
    stalled partner must not make the reader buffer the whole bag), or the bag has ended (``finish``).
    Each decision is (stamp, {topic: message or None when no partner lies within ``tol``})."""

    def __init__(self, driver: str, partners: list[str], tol: int, max_wait: int) -> None:
        self.driver, self.partners, self.tol, self.max_wait = driver, partners, tol, max_wait
        self.pending: deque[tuple[int, Any]] = deque()
        self.buffers: dict[str, deque[tuple[int, Any]]] = {p: deque() for p in partners}
        self.latest = {p: -math.inf for p in partners}
        self.newest = -math.inf

    def push(self, topic: str, ns: int, msg) -> Iterator[tuple[int, dict[str, Any]]]:
        if topic == self.driver:
            self.pending.append((ns, msg))
        else:
            self.buffers[topic].append((ns, msg))
            self.latest[topic] = max(self.latest[topic], ns)
        self.newest = max(self.newest, ns)
        yield from self._decide(final=False)

    def finish(self) -> Iterator[tuple[int, dict[str, Any]]]:
        yield from self._decide(final=True)

    def _decide(self, final: bool) -> Iterator[tuple[int, dict[str, Any]]]:
        while self.pending:
            ns, msg = self.pending[0]
            waiting = any(self.latest[p] <= ns + self.tol for p in self.partners)
            if waiting and not final and self.newest - ns < self.max_wait:
                return
            self.pending.popleft()
            matched = {self.driver: msg}
            for p in self.partners:
                buffer = self.buffers[p]
                while buffer and buffer[0][0] < ns - self.tol:  # too old for this and every later frame
                    buffer.popleft()
                best = nearest(buffer, ns, self.tol)
                matched[p] = None if best is None else best[1]
            yield ns, matched
