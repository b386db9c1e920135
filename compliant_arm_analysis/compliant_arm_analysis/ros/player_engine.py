"""The playback engine of `player`: a reader thread fills a buffer with the bag's raw messages, the
playback thread publishes each when due and answers the controls (pause, resume, rate, play-next,
burst, seek, stop) that the services, the parameter and the keyboard send from other threads.

The requests that touch the buffer (play_next, burst, seek) are queued and run on the playback
thread, as rosbag2's PlayerImpl takes over its main play loop for them; pause / resume / rate only
change the clock, under a lock, and wake the playback thread."""
from __future__ import annotations

import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ..playback_schedule import NS, PlaybackClock, SpinMargin, Window, check_rate, wait_until
from ..player_source import BagSource, Raw, StopReading

REQUEST_TIMEOUT_S = 30.0  # a service caller waits at most this long for the playback thread


@dataclass
class _Request:
    action: Callable[[], Any]
    failed: Any
    done: threading.Event = field(default_factory=threading.Event)
    result: Any = None


class Player:
    """Publishes `window` of a bag's records on time; controls from any thread."""

    def __init__(self, source: BagSource, publishers: dict[str, Any], window: Window, rate: float = 1.0,
                 paused: bool = False, loop: bool = False, delay_s: float = 0.0, read_ahead: int = 1000):
        self.source, self.publishers, self.window = source, publishers, window
        self.loop, self.delay_s, self.read_ahead = loop, delay_s, read_ahead
        self.clock = PlaybackClock(window.start_ns, time.monotonic_ns(), rate, paused)
        self.lock = threading.Lock()
        self.wake = threading.Event()
        self.stopped = False
        self.published = 0
        self._requests: deque[_Request] = deque()
        self._buffer: deque[tuple[int, Any, bytes, str]] = deque()  # (log_time, publish_raw, data, topic)
        self._generation: object | None = None  # the reader that may fill the buffer
        self._reader: threading.Thread | None = None
        self._reader_done = threading.Event()
        self._margin = SpinMargin()

    # ------------------------------------------------------------------ controls (any thread)
    def end_ns(self) -> int:
        return self.source.end_ns if self.window.stop_ns is None else min(self.window.stop_ns, self.source.end_ns)

    def now_bag(self) -> int:
        """Bag time of the playback, held at the window's start during --delay and at its end after."""
        with self.lock:
            t = self.clock.bag_time(time.monotonic_ns())
        return max(self.window.start_ns, min(t, self.end_ns()))

    def set_paused(self, paused: bool) -> None:
        with self.lock:
            (self.clock.pause if paused else self.clock.resume)(time.monotonic_ns())
        self.wake.set()

    def toggle_paused(self) -> None:
        self.set_paused(not self.clock.paused)

    def set_rate(self, rate: float) -> None:
        check_rate(rate)
        with self.lock:
            self.clock.set_rate(rate, time.monotonic_ns())
        self.wake.set()

    def play_next(self) -> bool:
        """Publish the next message now (only while paused, as rosbag2); True when one was published."""
        return self.burst(1) == 1

    def burst(self, count: int) -> int:
        """Publish the next `count` messages (0: all that remain) at once, only while paused; how many."""
        if count < 0:
            raise ValueError(f"burst count {count} is negative")
        if not self.clock.paused:
            return 0
        return self._ask(lambda: self._burst(count), 0)

    def seek(self, bag_ns: int) -> bool:
        """Continue from bag time `bag_ns` (a time before the window's start means its start); False, and
        nothing changes, when it is after the window's end."""
        return self._ask(lambda: self._seek(int(bag_ns)), False)

    def stop(self) -> None:
        self.stopped = True
        self.wake.set()

    def _ask(self, action: Callable[[], Any], failed: Any) -> Any:
        request = _Request(action, failed)
        with self.lock:
            self._requests.append(request)
        self.wake.set()
        if not request.done.wait(REQUEST_TIMEOUT_S):
            return failed
        return request.result

    # ------------------------------------------------------------------ playback (one thread)
    def run(self) -> None:
        """Play the window once, or forever with --loop, until stop()."""
        try:
            while not self.stopped:
                self._play_pass()
                if not self.loop:
                    break
        finally:
            self.stopped = True
            self._serve_requests()  # a caller still waiting gets its 'failed' answer

    def _play_pass(self) -> None:
        self._start_reader(self.window)
        self._wait_for_read_ahead()  # before the clock starts: opening the bag and decompressing its
        # first chunks would otherwise make the first messages late
        with self.lock:
            self.clock.jump(self.window.start_ns, time.monotonic_ns() + int(self.delay_s * NS))
        try:
            while not self.stopped and self._head_ready():
                if wait_until(self._head_deadline, self.wake, margin=self._margin):
                    self._publish_due()
                else:
                    self.wake.clear()
                    self._serve_requests()
        finally:
            self._stop_reader()

    def _head_deadline(self) -> int | None:
        with self.lock:
            return self.clock.steady_time(self._buffer[0][0])

    def _publish_due(self) -> None:
        """Publish every buffered message due by now: one clock reading for the lot, so a loop that fell
        behind catches up at the cost of publish alone."""
        with self.lock:
            due = None if self.clock.paused else self.clock.bag_time(time.monotonic_ns())
        if due is None:
            return
        buffer, wake, publish = self._buffer, self.wake, self._publish
        while buffer and buffer[0][0] <= due and not wake.is_set():
            publish(buffer.popleft())

    def _publish(self, item: tuple[int, Any, bytes, str]) -> None:
        try:
            item[1](item[2])
            self.published += 1
        except Exception as exc:  # a failed publish skips one message, as rosbag2 does
            print(f"player: failed to publish on {item[3]}: {exc}", file=sys.stderr)

    def _serve_requests(self) -> None:
        while True:
            with self.lock:
                if not self._requests:
                    return
                request = self._requests.popleft()
            request.result = request.failed if self.stopped else request.action()
            request.done.set()

    def _burst(self, count: int) -> int:
        published = 0
        while self.clock.paused and not self.stopped and (count == 0 or published < count) and self._head_ready():
            item = self._buffer.popleft()
            self._publish(item)
            published += 1
            with self.lock:
                self.clock.jump(item[0], time.monotonic_ns())
        return published

    def _seek(self, bag_ns: int) -> bool:
        if bag_ns > self.end_ns():
            return False
        bag_ns = max(bag_ns, self.window.start_ns)
        self._stop_reader()
        self._start_reader(Window(bag_ns, self.window.stop_ns))
        self._wait_for_read_ahead()
        with self.lock:
            self.clock.jump(bag_ns, time.monotonic_ns())
        return True

    # ------------------------------------------------------------------ reading ahead
    def _start_reader(self, window: Window) -> None:
        """Read `window` into the buffer on a thread of its own (chunk decoding holds the interpreter in
        steps of well under a millisecond; main() makes the switch interval 0.5 ms)."""
        generation = self._generation = object()
        done = self._reader_done = threading.Event()
        buffer, limit = self._buffer, self.read_ahead
        # the publisher handle's publish_raw: rclpy's Publisher.publish adds a handle context and two type
        # checks, a fifth of the cost of publishing a JointState (18 against 23 us of CPU measured here)
        publish = {topic: publisher.handle.publish_raw for topic, publisher in self.publishers.items()}

        def deliver(batch: list[Raw]) -> None:
            if self._generation is not generation:
                raise StopReading
            buffer.extend([(t, publish[topic], data, topic) for t, topic, data in batch])
            while len(buffer) >= limit:
                if self._generation is not generation:
                    raise StopReading
                time.sleep(0.001)

        def read() -> None:
            try:
                self.source.read(list(publish), window, deliver)
            except Exception as exc:  # a bag that breaks mid-read ends the playback, said on stderr
                print(f"player: reading the bag failed: {exc}", file=sys.stderr)
            finally:
                done.set()

        self._reader = threading.Thread(target=read, name="bag reader", daemon=True)
        self._reader.start()

    def _stop_reader(self) -> None:
        self._generation = None
        if self._reader is not None:
            self._reader.join()
        self._buffer.clear()

    def _wait_for_read_ahead(self) -> None:
        while len(self._buffer) < self.read_ahead and not self._reader_done.is_set() and not self.stopped:
            time.sleep(0.001)

    def _head_ready(self) -> bool:
        """True once the next record is buffered; False at the end of the window (or on stop)."""
        while not self._buffer:
            if self._reader_done.is_set() and not self._buffer:
                return False
            if self.stopped:
                return False
            time.sleep(0.0001)
        return True
