"""The bulk readers on a topic's (K, L) uint8 rows give what they give on bytes per message.

`flexbeam_eval`'s read passes `mcap_read.TopicMessages.rows()` (no bytes object per message)
to `cdr.*_columns` and `conversions.*_decoders`; the reference is the same call on the list of
bytes, and for the beam the message-by-message reader `conversions.beam_cloud_arrays`.
"""

import math

import numpy as np
import pytest

from flexbeam_msgs_py import cdr, conversions
from flexbeam_msgs_py.errors import MessageError

JOINTS = ('joint1', 'joint2', 'joint3')
K = 12


def as_list(rows: np.ndarray) -> list[bytes]:
    return [row.tobytes() for row in rows]


def outcome(decode):
    try:
        value = decode()
    except MessageError as err:
        return 'error', str(err)
    return value


def assert_same(a, b) -> None:
    if isinstance(a, tuple) and a and a[0] == 'error':
        assert a == b
    elif hasattr(a, '__dataclass_fields__'):
        for name in a.__dataclass_fields__:
            assert_same(getattr(a, name), getattr(b, name))
    elif a is None or b is None:
        assert a is b
    else:
        np.testing.assert_array_equal(a, b)


@pytest.fixture
def joint_rows() -> np.ndarray:
    t = 1e-3 * np.arange(K)
    rng = np.random.default_rng(1)
    position, velocity, effort = (rng.normal(size=(K, 3)) for _ in range(3))
    position[4, 1] = math.nan  # a row the rules drop
    velocity[7] = math.nan  # a row the rules read as no velocity
    sec, nanosec = np.zeros(K, dtype=np.int64), (t * 1e9).astype(np.int64)
    return cdr.joint_state_rows(sec, nanosec, 'base_link', JOINTS, [position, velocity, effort])


def test_joint_state_columns_and_decoders_same_on_rows(joint_rows):
    listed = as_list(joint_rows)
    got, want = cdr.joint_state_columns(joint_rows), cdr.joint_state_columns(listed)
    assert got is not None
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)
    for joints in (JOINTS, ('joint3', 'joint1', 'joint2'), ('joint1', 'joint4')):
        for a, b in zip(conversions.joint_state_decoders(joint_rows, joints),
                        conversions.joint_state_decoders(listed, joints), strict=True):
            assert_same(outcome(a), outcome(b))


def test_other_columns_and_decoders_same_on_rows():
    sec, nanosec = np.zeros(K, dtype=np.int64), np.arange(K, dtype=np.int64) * 1_000_000
    tau = np.arange(3.0 * K).reshape(K, 3)
    tau[2] = math.nan  # no command
    tau[5, 1] = math.nan  # a broken command
    values = np.arange(6.0 * K).reshape(K, 6)
    values[3, 1] = math.nan
    values[8, 5] = math.inf
    cases = [
        (cdr.float64_multi_array_rows(tau), cdr.float64_multi_array_columns,
         lambda m: conversions.effort_command_decoders(m, 3)),
        (cdr.point_stamped_rows(sec, nanosec, 'beam_root', values[:, :3]),
         cdr.point_stamped_columns, conversions.tip_decoders),
        (cdr.wrench_stamped_rows(sec, nanosec, 'beam_root', values),
         cdr.wrench_stamped_columns, conversions.root_wrench_decoders),
    ]
    for rows, columns, decoders in cases:
        listed = as_list(rows)
        got, want = columns(rows), columns(listed)
        assert got is not None
        for a, b in zip(got if isinstance(got, tuple) else [got],
                        want if isinstance(want, tuple) else [want], strict=True):
            np.testing.assert_array_equal(a, b)
        for a, b in zip(decoders(rows), decoders(listed), strict=True):
            assert_same(outcome(a), outcome(b))


def test_beam_columns_are_the_message_by_message_reader():
    t = 1e-2 * np.arange(K)
    r = np.linspace(0.0, 0.6, 7)
    u = np.sin(np.outer(t + 1.0, r))
    u_dot = np.cos(np.outer(t, r))
    rows = conversions.beam_cloud_cdr_rows(t, r, u, u_dot)
    # u(t_3, r_2) made NaN in the bytes (the builder refuses NaN).
    at = rows[3].tobytes().index(np.float64(u[3, 2]).tobytes())
    rows[3, at:at + 8] = np.frombuffer(np.float64(math.nan).tobytes(), dtype=np.uint8)
    columns = conversions.beam_cloud_columns(rows)
    assert columns is not None
    assert columns.finite.tolist() == [k != 3 for k in range(K)]
    decoded = [outcome(d) for d in conversions.beam_cloud_decoders(as_list(rows))]
    for k in range(K):
        field = decoded[k]
        if k == 3:
            assert field[0] == 'error'
            continue
        assert_same(field, conversions.BeamField(columns.t[k], columns.r[k], columns.u[k],
                                                 columns.u_dot[k]))
    for a, b in zip(conversions.beam_cloud_decoders(rows), decoded, strict=True):
        assert_same(outcome(a), b)
    assert conversions.beam_cloud_columns(rows[:0]) is None


def test_uniform_rows_checks_the_fixed_bytes_of_an_array(joint_rows):
    variable = [(4, 8)]
    assert cdr.uniform_rows(joint_rows, variable) is None  # the doubles differ
    same = np.repeat(joint_rows[:1], 3, axis=0)
    same[1, 5] ^= 0xFF  # inside the stamp: may differ
    assert cdr.uniform_rows(same, variable) is same
    same[2, 20] ^= 0xFF  # a fixed byte (the frame id)
    assert cdr.uniform_rows(same, variable) is None
    assert cdr.uniform_rows(list(same[:2]), variable) is not None
    with pytest.raises(ValueError, match='2-D uint8'):
        cdr.uniform_rows(joint_rows.astype(np.int16), variable)
