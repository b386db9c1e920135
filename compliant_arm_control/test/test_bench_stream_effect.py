"""The stream benchmark's statistics (benchmarks/stream_effect.py) on data whose answer is known: no
effect is called within noise with a calibrated A/A control, a tail shift of a tenth of the samples
is called visible, and the grouping by block pair and by tick is what the probe's layout means."""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "stream_effect.py"
_SPEC = importlib.util.spec_from_file_location("stream_effect", _PATH)
stream_effect = importlib.util.module_from_spec(_SPEC)
sys.modules.setdefault("stream_effect", stream_effect)  # (dataclasses look their module up)
_SPEC.loader.exec_module(stream_effect)

BLOCK = 50


def _run(pairs: int, extra_us: float, seed: int):
    """(counts, rtt) per kind of a probe run: lognormal round trips about 300 us; in streaming blocks
    the tick after each stream message (count % 10 == 1) late by `extra_us`."""
    rng = np.random.default_rng(seed)
    out = {0: ([], []), 1: ([], [])}
    for count in range(2 * pairs * BLOCK):
        kind = (count // BLOCK) % 2
        rtt = 300.0 * rng.lognormal(0.0, 0.4) + (extra_us if kind == 1 and count % 10 == 1 else 0.0)
        out[kind][0].append(count)
        out[kind][1].append(rtt)
    return out


def _blocks(run):
    return [stream_effect.paired_blocks(run[kind][0], run[kind][1], BLOCK, kind) for kind in (0, 1)]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_no_effect_is_within_noise_with_a_calibrated_control(seed):
    quiet, streaming = _blocks(_run(300, 0.0, seed))
    v = stream_effect.verdict(quiet, streaming, 99.0, reps=400)
    assert v.calibrated and not v.visible
    assert "within noise" in v.line("added")


def test_a_late_tick_in_ten_is_a_visible_p99_and_its_interval_brackets_the_shift():
    run = _run(300, 1000.0, 4)
    quiet, streaming = _blocks(run)
    v = stream_effect.verdict(quiet, streaming, 99.0, reps=400)
    assert v.calibrated and v.visible and v.effect.low > 0.0
    assert "VISIBLE" in v.line("added")
    p50 = stream_effect.verdict(quiet, streaming, 50.0, reps=400)
    assert p50.effect.value < v.effect.value  # the late tenth moves the tail far more than the median


def test_blocks_pair_by_index_and_ticks_by_phase():
    counts = list(range(4 * BLOCK))  # blocks 0 (quiet), 1 (streaming), 2 (quiet), 3 (streaming)
    rtt = [float(c) for c in counts]
    quiet = stream_effect.paired_blocks(counts, rtt, BLOCK, 0)
    streaming = stream_effect.paired_blocks(counts, rtt, BLOCK, 1)
    assert sorted(quiet) == sorted(streaming) == [0, 1]
    assert quiet[1][0] == 2 * BLOCK and streaming[0][0] == BLOCK
    phases = stream_effect.by_phase(counts, rtt, BLOCK, 1, 10, 0.0)  # q = 0: the smallest of each phase
    assert phases == [float(BLOCK + i) for i in range(10)]
    even, odd = stream_effect.split_alternate({j: np.array([j]) for j in range(6)})
    assert sorted(even) == sorted(odd) == [0, 1, 2] and odd[2][0] == 5


def test_too_few_pairs_for_an_interval_is_an_error_that_says_so():
    with pytest.raises(ValueError, match="too few"):
        stream_effect.compare({0: np.ones(3)}, {0: np.ones(3)}, 99.0)


def test_a_visible_decrease_is_worded_as_one():
    run = _run(300, 1000.0, 5)
    quiet, streaming = _blocks(run)
    v = stream_effect.verdict(streaming, quiet, 99.0, reps=400)  # kinds swapped: the stream "removes" the tail
    assert v.visible and v.effect.high < 0.0
    assert "lower with the stream" in v.line("added")
