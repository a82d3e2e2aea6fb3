"""The beam MarkerArray: a frame-locked line strip through (r_k, u(t,r_k), 0) in beam_root."""

import numpy as np
import pytest

from flexbeam_msgs_py.conversions import BeamField, stamp_to_ns
from flexbeam_msgs_py.markers import ESTIMATE, TRUTH, beam_markers
from flexbeam_msgs_py.messages import deserialize, serialize


@pytest.mark.parametrize('namespace', [TRUTH, ESTIMATE])
def test_marker_follows_the_field(namespace: str) -> None:
    r = np.linspace(0.0, 1.0, 21)
    u = 0.01 * (r / 1.0) ** 2  # any shape: the strip must pass through every sample
    array = beam_markers(BeamField(t=1.25, r=r, u=u, u_dot=np.zeros_like(r)), namespace)
    # Survives CDR: a viewer gets what was built.
    array = deserialize(serialize(array, 'visualization_msgs/msg/MarkerArray'),
                        'visualization_msgs/msg/MarkerArray')
    (marker,) = array.markers
    assert marker.ns == namespace
    assert marker.type == 4  # LINE_STRIP
    assert marker.header.frame_id == 'beam_root'
    assert stamp_to_ns(marker.header.stamp) == 1_250_000_000
    assert marker.frame_locked
    assert marker.pose.orientation.w == 1.0
    np.testing.assert_array_equal([p.x for p in marker.points], r)
    np.testing.assert_array_equal([p.y for p in marker.points], u)
    assert all(p.z == 0.0 for p in marker.points)


def test_unknown_namespace_is_refused() -> None:
    r = np.zeros(2)
    with pytest.raises(ValueError, match='namespace'):
        beam_markers(BeamField(t=0.0, r=r, u=r, u_dot=r), 'other')
