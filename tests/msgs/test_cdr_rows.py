"""`bag.cdr_rows`: row k is byte for byte rosbags' serialisation of the builder's message."""

from collections.abc import Callable
from typing import Any

from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
import pytest

from flexbeam_msgs_py import conversions as cv
from flexbeam_msgs_py.bag import cdr_rows as cr
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.messages import rosbags_class, typestore

JOINTS = ('joint1', 'joint2', 'joint3')
R = rosbags_class
finite = st.floats(min_value=-1e300, max_value=1e300, allow_nan=False, allow_infinity=False)
# Stamps of either sign, half-nanosecond ties included (k / 2e9 s), up to ~30 years.
times = st.one_of(
    st.floats(min_value=-1e9, max_value=1e9, allow_nan=False),
    st.integers(min_value=-(10**12), max_value=10**12).map(lambda k: k / 2e9),
)
counts = st.integers(min_value=0, max_value=5)
# The cloud's x, y are float32: beyond its range the cast overflows (an error under the tests'
# strict floating point, for the single builder too).
small = st.floats(min_value=-1e30, max_value=1e30, allow_nan=False)


def stamps(k: int) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, k, elements=times)


def values(shape: tuple[int, ...]) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, shape, elements=finite)


def cdr(msg: Any) -> bytes:
    """rosbags' typestore serialisation of a message built with rosbags' classes."""
    return bytes(typestore().serialize_cdr(msg, msg.__msgtype__))


def assert_rows(rows: np.ndarray, singles: list[bytes]) -> None:
    assert rows.dtype == np.uint8
    assert rows.ndim == 2
    assert rows.flags.c_contiguous
    assert rows.shape[0] == len(singles)
    for row, single in zip(rows, singles, strict=True):
        assert row.tobytes() == single


@given(data=st.data(), k=counts, velocity=st.booleans(), effort=st.booleans())
def test_joint_state_rows_are_the_single_messages(data: st.DataObject, k: int, velocity: bool,
                                                  effort: bool) -> None:
    t = data.draw(stamps(k))
    arrays = [data.draw(values((k, 3))) for _ in range(3)]
    vel = arrays[1] if velocity else None
    eff = arrays[2] if effort else None
    rows = cr.joint_state_rows(t, JOINTS, arrays[0], vel, eff)
    assert_rows(rows, [cdr(cv.joint_state_msg(t[i], JOINTS, arrays[0][i],
                                              None if vel is None else vel[i],
                                              None if eff is None else eff[i], classes=R))
                       for i in range(k)])


@given(data=st.data(), k=counts, n=st.integers(min_value=0, max_value=4))
def test_command_and_clock_rows_are_the_single_messages(data: st.DataObject, k: int,
                                                        n: int) -> None:
    t = data.draw(stamps(k))
    tau = data.draw(values((k, n)))
    assert_rows(cr.effort_command_rows(tau), [cdr(cv.effort_command_msg(tau[i], R))
                                              for i in range(k)])
    assert_rows(cr.clock_rows(t), [cdr(cv.clock_msg(t[i], R)) for i in range(k)])


@given(data=st.data(), k=counts, p=st.integers(min_value=0, max_value=7))
def test_field_rows_are_the_single_messages(data: st.DataObject, k: int, p: int) -> None:
    t = data.draw(stamps(k))
    r = data.draw(hnp.arrays(np.float64, (p,), elements=small))
    u, u_dot = (data.draw(hnp.arrays(np.float64, (k, p), elements=small)) for _ in range(2))
    length = data.draw(finite)
    tip, moment, shear = (data.draw(values((k,))) for _ in range(3))
    assert_rows(cr.beam_cloud_rows(t, r, u, u_dot),
                [cdr(cv.beam_cloud_msg(t[i], r, u[i], u_dot[i], classes=R)) for i in range(k)])
    assert_rows(cr.tip_rows(t, length, tip), [cdr(cv.tip_msg(t[i], length, tip[i], classes=R))
                                              for i in range(k)])
    assert_rows(cr.root_wrench_rows(t, moment, shear, frame_id='wrist'),
                [cdr(cv.root_wrench_msg(t[i], moment[i], shear[i], 'wrist', R))
                 for i in range(k)])


def _first_error(calls: list[Callable[[], Any]]) -> tuple[type, str] | None:
    for call in calls:
        try:
            call()
        except (MessageError, ValueError, OverflowError) as err:
            return type(err), str(err)
    return None


def _error(call: Callable[[], Any]) -> tuple[type, str] | None:
    return _first_error([call])


bad_value = st.sampled_from([np.nan, np.inf, -np.inf])


@given(data=st.data(), k=st.integers(min_value=1, max_value=5), bad=bad_value,
       where=st.sampled_from(['t', 'position', 'velocity', 'effort']))
def test_bad_joint_state_samples_raise_the_single_builders_error(
        data: st.DataObject, k: int, bad: float, where: str) -> None:
    t = data.draw(stamps(k))
    arrays = {key: data.draw(values((k, 3))) for key in ('position', 'velocity', 'effort')}
    # One or two bad entries: the error is that of the first bad sample.
    for _ in range(data.draw(st.integers(min_value=1, max_value=2))):
        row = data.draw(st.integers(min_value=0, max_value=k - 1))
        if where == 't':
            t[row] = bad
        else:
            arrays[where][row, data.draw(st.integers(min_value=0, max_value=2))] = bad
    expected = _first_error([lambda i=i: cv.joint_state_msg(t[i], JOINTS, arrays['position'][i],
                                                            arrays['velocity'][i],
                                                            arrays['effort'][i])
                             for i in range(k)])
    assert expected is not None
    assert _error(lambda: cr.joint_state_rows(t, JOINTS, arrays['position'],
                                                  arrays['velocity'], arrays['effort'])) \
        == expected


@given(data=st.data(), k=st.integers(min_value=1, max_value=5), bad=bad_value,
       topic=st.sampled_from(['command', 'clock', 'beam', 'tip', 'wrench']))
def test_bad_samples_of_other_topics_raise_the_single_builders_error(
        data: st.DataObject, k: int, bad: float, topic: str) -> None:
    t = data.draw(stamps(k))
    # Within float32 (the cloud's x, y), as the single builder needs.
    a, b, c = (data.draw(hnp.arrays(np.float64, (k, 4), elements=small)) for _ in range(3))
    column = data.draw(st.integers(min_value=0, max_value=3))
    row = data.draw(st.integers(min_value=0, max_value=k - 1))
    target = data.draw(st.sampled_from(['t', 'a', 'b', 'c']))
    if target == 't':
        t[row] = bad
    else:
        {'a': a, 'b': b, 'c': c}[target][row, column] = bad
    r = a[0]
    single: dict[str, Callable[[int], Any]] = {
        'command': lambda i: cv.effort_command_msg(a[i]),
        'clock': lambda i: cv.clock_msg(t[i]),
        'beam': lambda i: cv.beam_cloud_msg(t[i], r, b[i], c[i]),
        'tip': lambda i: cv.tip_msg(t[i], a[i, 0], b[i, 0]),
        'wrench': lambda i: cv.root_wrench_msg(t[i], a[i, 0], b[i, 0]),
    }
    bulk: dict[str, Callable[[], Any]] = {
        'command': lambda: cr.effort_command_rows(a),
        'clock': lambda: cr.clock_rows(t),
        'beam': lambda: cr.beam_cloud_rows(t, r, b, c),
        'tip': lambda: cr.tip_rows(t, a[:, 0], b[:, 0]),
        'wrench': lambda: cr.root_wrench_rows(t, a[:, 0], b[:, 0]),
    }
    expected = _first_error([lambda i=i: single[topic](i) for i in range(k)])
    assert _error(bulk[topic]) == expected


def test_wrong_lengths_raise_the_single_builders_error() -> None:
    t = np.array([0.0, 1e-3])
    with pytest.raises(MessageError, match='JointState position needs 3 values, got 2'):
        cr.joint_state_rows(t, JOINTS, np.zeros((2, 2)))
    with pytest.raises(MessageError, match='JointState effort needs 3 values, got 4'):
        cr.joint_state_rows(t, JOINTS, np.zeros((2, 3)), None, np.zeros((2, 4)))
    with pytest.raises(MessageError, match='beam u needs 3 values, got 2'):
        cr.beam_cloud_rows(t, np.zeros(3), np.zeros((2, 2)), np.zeros((2, 3)))


def test_runner_stamps_are_exact_milliseconds() -> None:
    k = np.arange(0, 100_001, 7)
    ns = cv.seconds_to_ns_array(k / 1000.0)
    np.testing.assert_array_equal(ns, k * 1_000_000)
    assert ns.dtype == np.int64
    assert [cv.seconds_to_ns(s) for s in (k / 1000.0).tolist()] == ns.tolist()


def test_reused_stamp_buffers_give_each_calls_stamps() -> None:
    # A runner refills one preallocated stamps array per block: every call packs the stamps
    # the array holds then (stamps are cached by value, not by array).
    t = np.arange(10) / 1000.0
    for block in range(3):
        t[:] = (np.arange(10) + 10 * block) / 1000.0
        for rows in (cr.clock_rows(t), cr.joint_state_rows(t, JOINTS, np.ones((10, 3)))):
            assert [cdr(cv.clock_msg(float(s), R))[4:12] for s in t] == [
                r[4:12].tobytes() for r in rows]
