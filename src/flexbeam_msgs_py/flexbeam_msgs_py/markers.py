"""Beam shape u(t,r) as a ``visualization_msgs/msg/MarkerArray`` for RViz and Foxglove.

The plant draws the true shape and the observer its estimate on the same topic, in two marker
namespaces (``truth``, ``estimate``), so a viewer shows both over the arm of the URDF. Each is
a LINE_STRIP through the points (r_k, u(t,r_k), 0) in ``beam_root`` (x along the undeformed
beam, y = deflection), frame-locked, so it moves with the arm through TF.
"""

from typing import Any

from flexbeam_msgs_py.conversions import BeamField, stamp_from_seconds
from flexbeam_msgs_py.messages import message_class, uint8_array
from flexbeam_msgs_py.qos import DEFAULT
from flexbeam_msgs_py.topics import BEAM_FRAME, Topic

BEAM_MARKERS = Topic(
    'flexbeam/beam_markers',
    'visualization_msgs/msg/MarkerArray',
    DEFAULT,
    'field',
    'true (ns truth) and estimated (ns estimate) beam shape u(t,r) as line strips, beam_root',
)

#: Marker namespace of the plant's true shape.
TRUTH = 'truth'
#: Marker namespace of the observer's estimated shape.
ESTIMATE = 'estimate'

# RGBA per namespace: truth green, estimate orange (readable on RViz's grey and Foxglove's
# dark background).
_COLORS = {TRUTH: (0.1, 0.8, 0.2, 1.0), ESTIMATE: (1.0, 0.55, 0.0, 1.0)}

#: Line width of the strips [m].
LINE_WIDTH = 0.01

# visualization_msgs/msg/Marker constants.
_LINE_STRIP, _ADD = 4, 0


def beam_markers(field: BeamField, namespace: str) -> Any:
    """Return a MarkerArray of one line strip through (r_k, u(t,r_k)) of ``field``.

    One ADD marker in ``namespace`` (truth or estimate: its colour), stamped t, frame
    ``beam_root``, lifetime 0 (until replaced).
    """
    if namespace not in _COLORS:
        raise ValueError(f'marker namespace must be one of {sorted(_COLORS)}, got {namespace!r}')
    cls = message_class
    header = cls('std_msgs/msg/Header')(stamp=stamp_from_seconds(field.t), frame_id=BEAM_FRAME)
    point = cls('geometry_msgs/msg/Point')
    red, green, blue, alpha = _COLORS[namespace]
    marker_cls = cls('visualization_msgs/msg/Marker')
    # Every field given: rosbags' classes have no defaults.
    marker = marker_cls(
        header=header, ns=namespace, id=0, type=_LINE_STRIP, action=_ADD,
        pose=cls('geometry_msgs/msg/Pose')(
            position=point(x=0.0, y=0.0, z=0.0),
            orientation=cls('geometry_msgs/msg/Quaternion')(x=0.0, y=0.0, z=0.0, w=1.0)),
        scale=cls('geometry_msgs/msg/Vector3')(x=LINE_WIDTH, y=0.0, z=0.0),
        color=cls('std_msgs/msg/ColorRGBA')(r=red, g=green, b=blue, a=alpha),
        lifetime=cls('builtin_interfaces/msg/Duration')(sec=0, nanosec=0), frame_locked=True,
        points=[point(x=float(r), y=float(u), z=0.0) for r, u in zip(field.r, field.u,
                                                                      strict=True)],
        colors=[], texture_resource='', uv_coordinates=[], text='', mesh_resource='',
        texture=cls('sensor_msgs/msg/CompressedImage')(header=header, format='',
                                                       data=uint8_array(marker_cls, b'')),
        mesh_file=cls('visualization_msgs/msg/MeshFile')(filename='',
                                                         data=uint8_array(marker_cls, b'')),
        mesh_use_embedded_materials=False,
    )
    return cls('visualization_msgs/msg/MarkerArray')(markers=[marker])
