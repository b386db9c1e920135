"""Playback scheduling for `player` (no ROS): which messages, when, at what rate, paused or not.

Pure functions and one clock class, so the timing rules of `ros2 bag play` (rosbag2_transport's
PlayerImpl and rosbag2_cpp's TimeControllerClock) are testable in microseconds:

- `PlaybackClock` maps bag time (ns, the messages' log_time) to steady time (ns of a monotonic
  clock) at a rate, and can be paused, resumed, re-rated and jumped (seek) without losing its place.
- `select_topics` applies `--topics`, `--regex`, `--exclude-regex`, `--exclude-topics` as rosbag2's
  StorageFilter does; `parse_remaps` reads `--remap old:=new`.
- `playback_window` turns `--start-offset`, `--playback-duration`, `--playback-until-*` into the
  bag-time interval to play (rosbag2's configure_play_until_timestamp).
- `wait_until` sleeps until close to a deadline, then spin-waits the rest (SpinMargin: the recent
  sleeps' overshoot when that is under 0.2 ms, else no spin): a sleep alone overshoots by 50-100 us
  on Linux and by milliseconds under load; spinning the whole wait would burn a core.
- `format_progress` is the one-line terminal status.
"""
from __future__ import annotations

import re
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

SPIN_MARGIN_NS = 200_000  # spin-wait at most the last 0.2 ms before a message is due
MIN_SPIN_NS = 50_000
MAX_SLEEP_NS = 50_000_000  # re-check pause / rate changes at least every 50 ms while waiting
NS = 1_000_000_000


class PlaybackClock:
    """Bag time <-> steady time at `rate`, pausable (rosbag2_cpp TimeControllerClock's rules).

    Every method takes the steady time `now` explicitly (ns), so tests drive it with made-up times.
    `bag_time(now)` is where playback is; `steady_time(bag_ns)` is when a message stamped bag_ns is
    due (None while paused). Changing the rate or pausing keeps the current bag time continuous.
    """

    def __init__(self, bag_start_ns: int, steady_start_ns: int, rate: float = 1.0, paused: bool = False):
        check_rate(rate)
        self._bag_ref = int(bag_start_ns)
        self._steady_ref = int(steady_start_ns)
        self._rate = float(rate)
        self._paused = bool(paused)

    @property
    def rate(self) -> float:
        return self._rate

    @property
    def paused(self) -> bool:
        return self._paused

    def bag_time(self, now: int) -> int:
        if self._paused:
            return self._bag_ref
        return self._bag_ref + int(round((now - self._steady_ref) * self._rate))

    def steady_time(self, bag_ns: int) -> int | None:
        if self._paused:
            return None
        return self._steady_ref + int(round((bag_ns - self._bag_ref) / self._rate))

    def _rebase(self, now: int) -> None:
        self._bag_ref = self.bag_time(now)
        self._steady_ref = int(now)

    def set_rate(self, rate: float, now: int) -> None:
        check_rate(rate)
        self._rebase(now)
        self._rate = float(rate)

    def pause(self, now: int) -> None:
        self._rebase(now)
        self._paused = True

    def resume(self, now: int) -> None:
        self._rebase(now)
        self._paused = False

    def jump(self, bag_ns: int, now: int) -> None:
        """Continue from bag time `bag_ns` as of `now` (seek, loop restart, play_next while paused)."""
        self._bag_ref = int(bag_ns)
        self._steady_ref = int(now)


def check_rate(rate: float) -> None:
    if not (isinstance(rate, (int, float)) and rate > 0 and rate < float("inf")):
        raise ValueError(f"rate {rate!r} must be a positive finite number")


# ------------------------------------------------------------------------------ which topics

def select_topics(topics: Iterable[str], only: Sequence[str] = (), regex: str = "",
                  exclude_regex: str = "", exclude_topics: Sequence[str] = ()) -> list[str]:
    """The topics to play, in the given order (rosbag2 StorageFilter: list OR regex, minus excludes).

    `only` and `regex` select (a topic is kept if it is in `only` or matches `regex`; neither given
    keeps all); `exclude_regex` and `exclude_topics` then remove. Regexes must match the whole name
    (std::regex_match in rosbag2). Names in `only`/`exclude_topics` may omit the leading '/'.
    """
    wanted = {_absolute(t) for t in only}
    excluded = {_absolute(t) for t in exclude_topics}
    include = re.compile(regex) if regex else None
    exclude = re.compile(exclude_regex) if exclude_regex else None
    out = []
    for t in topics:
        if (wanted or include) and not (t in wanted or (include and include.fullmatch(t))):
            continue
        if t in excluded or (exclude and exclude.fullmatch(t)):
            continue
        out.append(t)
    return out


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


def parse_remaps(rules: Sequence[str]) -> dict[str, str]:
    """`--remap old:=new ...` -> {'/old': '/new'}; a malformed rule raises ValueError naming it."""
    out = {}
    for rule in rules:
        old, sep, new = rule.partition(":=")
        if not sep or not old.strip() or not new.strip():
            raise ValueError(f"--remap rule {rule!r} is not of the form old_topic:=new_topic")
        out[_absolute(old.strip())] = _absolute(new.strip())
    return out


def check_regex(pattern: str, option: str) -> None:
    try:
        re.compile(pattern)
    except re.error as exc:
        raise ValueError(f"{option} {pattern!r} is not a valid regular expression: {exc}") from None


# ------------------------------------------------------------------------------ what interval

@dataclass(frozen=True)
class Window:
    """Bag-time interval to play: [start_ns, stop_ns] (stop_ns None: to the end)."""

    start_ns: int
    stop_ns: int | None

    def contains(self, t_ns: int) -> bool:
        return t_ns >= self.start_ns and (self.stop_ns is None or t_ns <= self.stop_ns)


def playback_window(bag_start_ns: int, start_offset_s: float = 0.0, playback_duration_s: float = -1.0,
                    playback_until_ns: int = -1) -> Window:
    """rosbag2's rules: start at bag start + offset; stop at the later of start + duration and the
    until-timestamp where either is given (a negative value disables it; duration 0 plays nothing)."""
    if start_offset_s < 0:
        raise ValueError(f"--start-offset {start_offset_s} must not be negative")
    start = bag_start_ns + int(round(start_offset_s * NS))
    if playback_duration_s < 0 and playback_until_ns < 0:
        return Window(start, None)
    from_duration = -1
    if playback_duration_s == 0:
        from_duration = start - 1  # nothing is played
    elif playback_duration_s > 0:
        from_duration = start + int(round(playback_duration_s * NS))
    return Window(start, max(from_duration, playback_until_ns))


def until_timestamp_ns(until_sec: float = -1.0, until_nsec: int = -1) -> int:
    """`--playback-until-sec` / `--playback-until-nsec` (since the epoch) -> ns, -1 when neither."""
    if until_sec is not None and until_sec >= 0:
        return int(round(until_sec * NS))
    if until_nsec is not None and until_nsec >= 0:
        return int(until_nsec)
    return -1


# ------------------------------------------------------------------------------ how to wait

class SpinMargin:
    """How long before a deadline to stop sleeping and start spinning: the 90th percentile of the
    recent sleeps' overshoot plus 20 us, at least MIN_SPIN_NS; no spinning at all once that exceeds
    SPIN_MARGIN_NS. On a quiet machine a sleep overshoots by ~60 us, and an 80 us spin makes the
    message punctual for ~10 % of a core at 1 kHz. On a loaded one sleeps overshoot by milliseconds,
    which no short spin fixes, and a thread that spins is one the scheduler preempts: measured at
    load 14-16 on 2 cores, rate 5 (25 000 messages/s), sleep-only waits gave a p99 of 17-64 ms where
    spinning the last 0.5 ms gave 220-1100 ms."""

    def __init__(self, history: int = 64):
        self._samples = [0] * history
        self._i = 0
        self.value = MIN_SPIN_NS

    def record(self, overshoot_ns: int) -> None:
        self._samples[self._i] = max(0, int(overshoot_ns))
        self._i = (self._i + 1) % len(self._samples)
        if self._i % 8 == 0:
            wanted = sorted(self._samples)[int(0.9 * (len(self._samples) - 1))] + 20_000
            self.value = max(MIN_SPIN_NS, wanted) if wanted <= SPIN_MARGIN_NS else 0


def wait_until(deadline: Callable[[], int | None], wake: threading.Event,
               now: Callable[[], int] = time.monotonic_ns, idle: Callable[[int], bool] | None = None,
               margin: SpinMargin | None = None) -> bool:
    """Return True at the steady time `deadline()` (ns), False when `wake` is set first.

    `deadline()` is re-read after every wake-up (pause / rate changes move it; None = paused, wait
    for `wake`). While more than the spin margin remains, `idle(ns_left)` may do useful work (read
    ahead) and returns whether it did some; otherwise the wait sleeps on `wake` until the margin,
    then spins on `now()`.
    """
    margin = margin or SpinMargin()
    while True:
        if wake.is_set():
            return False
        target = deadline()
        if target is None:  # paused: read ahead, else wait for a control change
            if idle is not None and idle(MAX_SLEEP_NS):
                continue
            wake.wait(MAX_SLEEP_NS / NS)
            continue
        t = now()
        left = target - t
        if left <= 0:
            return True
        spin = margin.value
        if left > spin:
            if idle is not None and idle(left - spin):
                continue
            nap = min(left - spin, MAX_SLEEP_NS)
            wake.wait(nap / NS)
            margin.record(now() - t - nap)
            continue
        while now() < target:
            pass
        return True


# ------------------------------------------------------------------------------ what to show

def format_progress(position_s: float, duration_s: float, rate: float, paused: bool) -> str:
    """`[RUNNING]  Bag Time   12.345 / 60.000 s  Rate 1.00` (rosbag2 prints a similar status line)."""
    state = "PAUSED " if paused else "RUNNING"
    return f"[{state}]  Bag Time {position_s:9.3f} / {duration_s:.3f} s  Rate {rate:.2f}"
