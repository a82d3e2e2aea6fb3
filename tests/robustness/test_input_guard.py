"""The input guard: hostile samples are dropped or restart, counted, warned at a bounded rate."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.node.input_guard import DROP_REASONS, InputGuard, Verdict

from .guard_cases import JOINTS, FakeClock, H, make_guard


def good(guard: InputGuard, t: float):
    return guard.admit(
        t,
        names=list(JOINTS),
        joints=JOINTS,
        position=np.zeros(3),
        velocity=np.zeros(3),
        effort=np.zeros(3),
    )


@pytest.mark.parametrize(
    ('field', 'value', 'reason'),
    [
        ('position', [0.0, math.nan, 0.0], 'non_finite'),
        ('velocity', [math.inf, 0.0, 0.0], 'non_finite'),
        ('effort', [0.0, 0.0, -math.inf], 'non_finite'),
        ('position', [0.0, 0.0], 'wrong_length'),
        ('velocity', [0.0, 1e4, 0.0], 'out_of_range'),
        ('effort', [1e300, 0.0, 0.0], 'out_of_range'),
        ('effort', [[0.0, 0.0, 0.0]], 'wrong_length'),
        ('position', 'abc', 'malformed'),
        ('position', [0.0, None, 'x'], 'malformed'),
    ],
)
def test_bad_arrays_are_dropped_with_their_reason(field, value, reason):
    warnings: list[str] = []
    guard = make_guard(warnings)
    arrays = {'position': np.zeros(3), 'velocity': np.zeros(3), 'effort': np.zeros(3)}
    arrays[field] = value
    admission = guard.admit(0.0, **arrays)
    assert admission.verdict is Verdict.DROP
    assert admission.reason == reason
    assert guard.counts[reason] == 1
    assert guard.accepted == 0
    assert len(warnings) == 1
    assert reason in warnings[0]


def test_empty_velocity_is_allowed_where_optional():
    guard = make_guard()
    assert guard.admit(0.0, position=np.zeros(3), velocity=[], effort=np.zeros(3)).usable
    assert guard.admit(H, position=np.zeros(3), velocity=[], effort=[]).reason == 'wrong_length'


@pytest.mark.parametrize(
    ('names', 'reason'),
    [
        (['joint1', 'joint2'], 'missing_joint'),
        (['joint1', 'joint2', 'joint2', 'joint3'], 'duplicate_joint'),
        (['joint3', 'jointX', 'joint1'], 'missing_joint'),
        (5, 'malformed'),
    ],
)
def test_missing_and_duplicated_joint_names_are_dropped(names, reason):
    guard = make_guard()
    admission = guard.admit(0.0, names=names, joints=JOINTS, position=np.zeros(3))
    assert (admission.verdict, admission.reason) == (Verdict.DROP, reason)


def test_extra_joints_in_any_order_are_fine():
    guard = make_guard()
    names = ['wrist', 'joint3', 'joint1', 'gripper', 'joint2']
    assert guard.admit(0.0, names=names, joints=JOINTS, position=np.zeros(3)).usable


def test_time_checks_repeat_backwards_gap_and_clock_reset():
    guard = make_guard()
    assert good(guard, 1.0).verdict is Verdict.ACCEPT
    assert good(guard, 1.0).reason == 'time_repeated'
    assert good(guard, 1.0 - 5 * H).reason == 'time_backwards'  # reordered: dropped
    assert good(guard, 1.0 + H).verdict is Verdict.ACCEPT
    assert good(guard, 1.0 + 21 * H).verdict is Verdict.ACCEPT  # exactly 20 periods later
    gap = good(guard, 1.0 + 50 * H)
    assert (gap.verdict, gap.reason) == (Verdict.RESTART, 'gap')
    reset = good(guard, 0.0)  # new time base
    assert (reset.verdict, reset.reason) == (Verdict.RESTART, 'clock_reset')
    assert good(guard, H).verdict is Verdict.ACCEPT
    assert guard.last_time == H
    for stamp in (math.nan, math.inf, 'noon', None):
        if stamp is None:
            continue
        assert good(guard, stamp).reason == 'bad_stamp'
    counts = guard.counts
    assert counts['time_repeated'] == counts['time_backwards'] == counts['gap'] == 1
    assert counts['clock_reset'] == 1
    assert counts['bad_stamp'] == 3
    assert guard.dropped == 5
    assert guard.accepted == 6


def test_unstamped_messages_skip_the_time_checks():
    guard = InputGuard('plant command', {'effort': 3}, H, warn=lambda _: None)
    for _ in range(3):
        assert guard.admit(None, effort=np.ones(3)).verdict is Verdict.ACCEPT


def test_warnings_are_rate_limited_per_reason_and_say_how_many_were_suppressed():
    warnings: list[str] = []
    clock = FakeClock()
    guard = make_guard(warnings, clock)
    for k in range(1000):
        clock.now = k * 1e-3  # 1000 bad samples within one second of wall time
        guard.admit(k * H, position=[math.nan] * 3)
        guard.admit(k * H, position=[0.0])
    assert len(warnings) == 2  # one per reason
    clock.now = 1.5
    guard.admit(2.0, position=[math.nan] * 3)
    assert len(warnings) == 3
    assert '999 similar suppressed' in warnings[-1]
    assert '1001 so far' in warnings[-1]
    assert guard.counts['non_finite'] == 1001
    assert guard.counts['wrong_length'] == 1000


def test_convert_turns_conversion_errors_into_counted_drops():
    guard = make_guard()

    def broken(exc: Exception):
        def decode():
            raise exc

        return decode

    assert guard.convert(lambda: 42) == 42
    assert guard.convert(broken(MessageError('joint joint2 missing from JointState'))) is None
    assert guard.convert(broken(MessageError('position has NaN'))) is None
    assert guard.convert(broken(MessageError('duplicate joint name joint1'))) is None
    assert guard.convert(broken(AttributeError('no attribute position'))) is None
    assert guard.convert(broken(IndexError('index 3 out of range'))) is None
    counts = guard.counts
    assert counts['missing_joint'] == counts['non_finite'] == counts['duplicate_joint'] == 1
    assert counts['malformed'] == 2
    with pytest.raises(KeyboardInterrupt):  # programming errors and signals are not swallowed
        guard.convert(broken(KeyboardInterrupt()))


hostile_number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.text(max_size=3),
    st.none(),
    st.booleans(),
)
hostile_array = st.one_of(
    st.lists(hostile_number, max_size=6),
    st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
    st.lists(st.lists(st.floats(), max_size=3), max_size=3),
    hostile_number,
)
hostile_names = st.one_of(
    st.none(),
    st.lists(st.sampled_from([*JOINTS, 'jointX', '', 'JOINT1']), max_size=6),
    st.integers(),
)
hostile_stamp = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-5, 5), st.text(max_size=2)
)


@settings(max_examples=150)
@given(
    st.lists(
        st.tuples(hostile_stamp, hostile_names, hostile_array, hostile_array, hostile_array),
        min_size=1,
        max_size=30,
    )
)
def test_hostile_samples_never_raise_and_usable_means_valid(samples):
    guard = make_guard()
    last = None
    for stamp, names, position, velocity, effort in samples:
        admission = guard.admit(
            stamp, names=names, joints=JOINTS, position=position, velocity=velocity, effort=effort
        )
        if admission.usable:
            pos = np.asarray(position, dtype=np.float64)
            assert pos.shape == (3,)
            assert np.all(np.isfinite(pos))
            assert math.isfinite(float(stamp))
            if admission.verdict is Verdict.ACCEPT and last is not None:
                assert 0.0 < float(stamp) - last <= 20.5 * H
            last = float(stamp)
        else:
            assert admission.reason in DROP_REASONS
    assert guard.accepted + guard.dropped == len(samples)
