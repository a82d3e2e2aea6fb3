"""The URDF parses, is one tree from ``world`` to ``beam_root``, and has the paper's arm."""

from pathlib import Path
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from flexbeam_msgs_py.params.schema import load_parameters

URDF = Path(__file__).parents[2] / 'src' / 'flexbeam_sim' / 'urdf' / 'flexbeam.urdf'
PARAMS = load_parameters(None)


@pytest.fixture(scope='module')
def robot() -> ET.Element:
    root = ET.parse(URDF).getroot()
    assert root.tag == 'robot'
    return root


def _xyz(element: ET.Element | None) -> np.ndarray:
    assert element is not None
    return np.array([float(v) for v in element.get('xyz', '0 0 0').split()])


def test_joint_tree_is_a_chain_to_beam_root(robot: ET.Element) -> None:
    links = {link.get('name') for link in robot.findall('link')}
    joints = robot.findall('joint')
    children = [j.find('child').get('link') for j in joints]  # type: ignore[union-attr]
    parents = {j.find('child').get('link'): j.find('parent').get('link')  # type: ignore[union-attr]
               for j in joints}
    assert len(children) == len(set(children))  # each link has one parent
    assert set(children) | {'world'} == links  # one root, every link reached
    chain = ['beam_root']
    while chain[-1] in parents:
        chain.append(parents[chain[-1]])
    assert chain[::-1] == ['world', 'base_link', 'link1', 'link2', 'link3', 'beam_root']


def test_joints_are_revolute_about_z_named_as_the_parameter(robot: ET.Element) -> None:
    revolute = [j for j in robot.findall('joint') if j.get('type') == 'revolute']
    assert tuple(j.get('name') for j in revolute) == PARAMS['joints']
    for joint in revolute:
        np.testing.assert_array_equal(_xyz(joint.find('axis')), [0.0, 0.0, 1.0])
        limit = joint.find('limit')
        assert limit is not None
        assert float(limit.get('effort', 'nan')) == PARAMS['controller.torque_limits'][0]


def test_link_lengths_masses_and_beam_match_the_paper(robot: ET.Element) -> None:
    joints = {j.get('name'): j for j in robot.findall('joint')}
    offsets = [_xyz(joints[name].find('origin'))[0] for name in ('joint2', 'joint3',
                                                                  'beam_clamp')]
    assert tuple(offsets) == PARAMS['arm.link_lengths']  # L1, L2, L3 (Table 1)
    links = {link.get('name'): link for link in robot.findall('link')}
    for i, name in enumerate(('link1', 'link2', 'link3')):
        inertial = links[name].find('inertial')
        assert inertial is not None
        mass = inertial.find('mass')
        assert mass is not None
        assert float(mass.get('value', 'nan')) == PARAMS['arm.masses'][i]
        assert _xyz(inertial.find('origin'))[0] == PARAMS['arm.com_distances'][i]
    beam = links['beam_root']
    box = beam.find('visual/geometry/box')
    assert box is not None
    assert float(box.get('size', '').split()[0]) == PARAMS['beam.length']
    beam_mass = beam.find('inertial/mass')
    assert beam_mass is not None
    assert float(beam_mass.get('value', 'nan')) == (
        PARAMS['beam.linear_density'] * PARAMS['beam.length'])


def test_base_is_the_vertical_plane(robot: ET.Element) -> None:
    # The paper's Y (up) must be world z: rotation by +90 deg about x.
    joint = next(j for j in robot.findall('joint') if j.get('name') == 'world_to_base')
    origin = joint.find('origin')
    assert origin is not None
    roll, pitch, yaw = (float(v) for v in origin.get('rpy', '').split())
    assert (roll, pitch, yaw) == (np.pi / 2, 0.0, 0.0)
