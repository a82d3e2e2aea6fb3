"""InputGuard.admit_many: the per-sample `admit` loop, vectorised (flexbeam eval's gate)."""

import math

from hypothesis import given
from hypothesis import strategies as st
import numpy as np
import pytest

from flexbeam_msgs_py.node.input_guard import InputGuard, Verdict

from .guard_cases import JOINTS, LENGTHS, FakeClock, H
from .guard_cases import make_guard as make_gate


def make_guard(warnings: list[str]) -> InputGuard:
    # 0.3 s of wall time per clock reading: the 1 s warning rate limit suppresses some warnings.
    return make_gate(warnings, FakeClock(step=0.3))


# Stamp steps: regular, jittered, repeated, small and large steps back, gaps, non-finite.
STEPS = st.sampled_from(
    [H, H, H, H, 0.9 * H, 0.0, -H, -0.5 * H, -1.0, 0.05, 0.0215, 1.0, math.nan, math.inf]
)
VALUES = st.sampled_from([0.0, 0.1, -2.5, 999.0, 1e4, 2e5, math.nan, math.inf, -math.inf])


@st.composite
def streams(draw: st.DrawFn) -> tuple[np.ndarray, dict[str, np.ndarray], list[str]]:
    count = draw(st.integers(1, 40))
    steps = draw(st.lists(STEPS, min_size=count, max_size=count))
    stamps = 5.0 + np.cumsum(np.nan_to_num(steps, nan=H, posinf=H))
    for k, step in enumerate(steps):
        if not math.isfinite(step):
            stamps[k] = step  # a non-finite stamp itself
    widths = {'position': draw(st.sampled_from([3, 3, 3, 2])),
              'velocity': draw(st.sampled_from([3, 3, 0, 4])),
              'effort': draw(st.sampled_from([3, 3, 3, 1]))}
    arrays = {}
    for key, width in widths.items():
        block = np.zeros((count, width))
        # A few rows get hostile values (most stay clean, so runs of good samples occur).
        for k in draw(st.lists(st.integers(0, count - 1), max_size=4)):
            if width:
                block[k, draw(st.integers(0, width - 1))] = draw(VALUES)
        arrays[key] = block
    names = draw(st.sampled_from([list(JOINTS), ['joint3', 'joint1', 'joint2', 'wrist'],
                                  ['joint1', 'joint2'], ['joint1', 'joint1', 'joint2', 'joint3']]))
    return stamps, arrays, names


def one_by_one(guard: InputGuard, stamps, arrays, names, ks):
    return [guard.admit(float(stamps[k]), names=names, joints=JOINTS,
                        **{key: block[k] for key, block in arrays.items()}) for k in ks]


def state(guard: InputGuard):
    return guard.counts, guard.accepted, guard.last_time


@given(streams(), st.integers(0, 40))
def test_admit_many_equals_the_per_sample_loop(stream, split):
    stamps, arrays, names = stream
    count = stamps.size
    split = min(split, count)
    loop_warnings: list[str] = []
    loop = make_guard(loop_warnings)
    expected = one_by_one(loop, stamps, arrays, names, range(count))
    many_warnings: list[str] = []
    many = make_guard(many_warnings)
    # Two batches on the same guard: the state carries over as between two admit calls.
    first = many.admit_many(stamps[:split], names=names, joints=JOINTS,
                            **{key: block[:split] for key, block in arrays.items()})
    second = many.admit_many(stamps[split:], names=names, joints=JOINTS,
                             **{key: block[split:] for key, block in arrays.items()})
    got = [first[k] for k in range(len(first))] + [second[k] for k in range(len(second))]
    assert got == expected
    assert state(many) == state(loop)
    assert many_warnings == loop_warnings
    usable = np.concatenate((first.usable, second.usable))
    restarts = np.concatenate((first.restarts, second.restarts))
    assert usable.tolist() == [a.usable for a in expected]
    assert restarts.tolist() == [a.verdict is Verdict.RESTART for a in expected]


@given(streams())
def test_batch_then_single_sample_continue_the_same_stream(stream):
    # admit after admit_many sees the batch's last stamp (gap / repeat detection).
    stamps, arrays, names = stream
    loop, many = make_guard([]), make_guard([])
    one_by_one(loop, stamps, arrays, names, range(stamps.size))
    many.admit_many(stamps, names=names, joints=JOINTS, **arrays)
    for t in (stamps[-1], 7.0, 7.0 + H, 9.0):
        row = {key: np.zeros(3) for key in LENGTHS}
        assert many.admit(t, names=names, joints=JOINTS, **row) == loop.admit(
            t, names=names, joints=JOINTS, **row)
    assert state(many) == state(loop)


def test_clean_stream_with_a_gap_and_a_clock_reset():
    guard = make_guard([])
    t = np.concatenate((np.arange(100) * H, 0.2 + np.arange(50) * H, np.arange(10) * H))
    zeros = np.zeros((t.size, 3))
    batch = guard.admit_many(t, position=zeros, velocity=np.zeros((t.size, 0)), effort=zeros)
    assert np.flatnonzero(batch.restarts).tolist() == [100, 150]
    assert batch.usable.all()
    assert batch[100].reason == 'gap'
    assert batch[150].reason == 'clock_reset'
    assert guard.accepted == t.size
    assert guard.last_time == t[-1]
    assert guard.counts['gap'] == guard.counts['clock_reset'] == 1


def test_unstamped_batch_skips_the_time_checks():
    guard = make_guard([])
    effort = np.array([[0.0, 1.0, 2.0], [0.0, math.nan, 0.0], [3.0, 2e5, 0.0]])
    batch = guard.admit_many(None, effort=effort)
    assert [batch[k].reason for k in range(3)] == [None, 'non_finite', 'out_of_range']
    assert guard.accepted == 1
    assert guard.last_time is None


def test_rows_must_match_the_stamps():
    guard = make_guard([])
    with pytest.raises(ValueError, match='admit_many'):
        guard.admit_many(np.zeros(3), position=np.zeros((2, 3)))
    with pytest.raises(ValueError, match='admit_many'):
        guard.admit_many(np.zeros(3), position=np.zeros(3))
