"""Is what a stream adds to the loop's round-trip quantile larger than the measurement's own noise?

Pure statistics for bench_control_latency --stream (numpy only). The probe sends limb states in
alternating blocks, quiet (block 0, 2, 4, ...) and streaming (1, 3, 5, ...); block 2j and 2j+1 form
pair j, so a slow stretch of the machine lands on both kinds alike.
- effect: quantile of all streaming round trips minus that of all quiet ones;
- its 95 % interval: paired block bootstrap (pairs drawn with replacement, each pair's two blocks
  together, so noise correlated over neighbouring blocks stays in the interval);
- A/A control: the same statistic between the quiet blocks of even and of odd pairs, which differ in
  nothing. Its interval must contain 0, else the bootstrap understates the noise and no verdict holds.
The effect is "within noise" when its interval contains 0; the interval's upper end bounds what the
stream can add at that confidence.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

LEVEL = 95.0  # [%] two-sided interval of the bootstrap
REPS = 2000


@dataclass(frozen=True)
class Estimate:
    """A difference of quantiles [us] and its bootstrap interval."""

    value: float
    low: float
    high: float

    @property
    def contains_zero(self) -> bool:
        return self.low <= 0.0 <= self.high


def paired_blocks(counts: Sequence[int], rtt: Sequence[float], block: int, kind: int) -> dict[int, np.ndarray]:
    """Round trips grouped by pair index j (block 2j + kind), from sample numbers `counts` (the probe's
    tick count of each answered limb state) and their round trips `rtt`."""
    grouped: dict[int, list[float]] = {}
    for count, value in zip(counts, rtt, strict=True):
        index = int(count) // block
        if index % 2 == kind:
            grouped.setdefault(index // 2, []).append(float(value))
    return {j: np.asarray(v) for j, v in grouped.items()}


def by_phase(counts: Sequence[int], rtt: Sequence[float], block: int, kind: int, every: int,
             q: float) -> list[float]:
    """Quantile q of the round trips of `kind` blocks by tick since the last stream message (count % every):
    where in the stream's period a delay lands (0: the message's own tick; 1: the next, whose slack
    the controller validates it in)."""
    phases: list[list[float]] = [[] for _ in range(every)]
    for count, value in zip(counts, rtt, strict=True):
        if (int(count) // block) % 2 == kind:
            phases[int(count) % every].append(float(value))
    return [float(np.percentile(v, q)) if v else float("nan") for v in phases]


def _difference(a: list[np.ndarray], b: list[np.ndarray], q: float) -> float:
    return float(np.percentile(np.concatenate(b), q) - np.percentile(np.concatenate(a), q))


def compare(a: dict[int, np.ndarray], b: dict[int, np.ndarray], q: float, reps: int = REPS,
            seed: int = 0) -> Estimate:
    """Quantile q of b minus that of a, over the pairs both have, with its paired bootstrap interval."""
    keys = sorted(set(a) & set(b))
    if len(keys) < 4:
        raise ValueError(f"{len(keys)} complete block pairs: too few for an interval (need 4 or more)")
    xs, ys = [a[k] for k in keys], [b[k] for k in keys]
    rng = np.random.default_rng(seed)
    draws = np.empty(reps)
    for i in range(reps):
        pick = rng.integers(0, len(keys), len(keys))
        draws[i] = _difference([xs[k] for k in pick], [ys[k] for k in pick], q)
    tail = (100.0 - LEVEL) / 2.0
    low, high = np.percentile(draws, [tail, 100.0 - tail])
    return Estimate(_difference(xs, ys, q), float(low), float(high))


def split_alternate(blocks: dict[int, np.ndarray]) -> tuple[dict[int, np.ndarray], dict[int, np.ndarray]]:
    """The blocks of even and of odd pairs, re-indexed so that pair 2k and 2k+1 become pair k of each."""
    even = {j // 2: v for j, v in blocks.items() if j % 2 == 0}
    odd = {j // 2: v for j, v in blocks.items() if j % 2 == 1}
    return even, odd


@dataclass(frozen=True)
class Verdict:
    quantile: float
    effect: Estimate
    control: Estimate  # A/A: quiet vs quiet

    @property
    def calibrated(self) -> bool:
        """The A/A control shows no effect, as it must if the interval is honest."""
        return self.control.contains_zero

    @property
    def visible(self) -> bool:
        return not self.effect.contains_zero

    def line(self, what: str) -> str:
        e, c = self.effect, self.control
        q = f"p{self.quantile:g}"
        head = (f"{q}: {what} {e.value:+.0f} us (95 % [{e.low:+.0f}, {e.high:+.0f}]); "
                f"A/A quiet vs quiet {c.value:+.0f} us (95 % [{c.low:+.0f}, {c.high:+.0f}])")
        if not self.calibrated:
            return head + " -> no verdict: the A/A control shows an effect, the interval understates the noise"
        if self.visible and e.high < 0.0:
            return head + f" -> VISIBLE, lower with the stream: by {-e.high:.0f} to {-e.low:.0f} us"
        if self.visible:
            return head + f" -> VISIBLE: the stream adds {e.low:+.0f} to {e.high:+.0f} us"
        return head + f" -> within noise: not distinguishable from 0, at most {max(e.high, 0.0):+.0f} us (95 %)"


def verdict(quiet: dict[int, np.ndarray], streaming: dict[int, np.ndarray], q: float, reps: int = REPS) -> Verdict:
    even, odd = split_alternate(quiet)
    return Verdict(q, compare(quiet, streaming, q, reps), compare(even, odd, q, reps, seed=1))
