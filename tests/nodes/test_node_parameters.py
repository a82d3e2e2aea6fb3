"""Each node declares the schema's parameters from the params file, typed, with descriptors."""

from collections.abc import Callable
from pathlib import Path
from typing import Any

from node_helpers import PAPER, ros_args
import pytest
import ros_double

from flexbeam_controller.controller_node import ControllerNode
from flexbeam_msgs_py.errors import ParameterError
from flexbeam_msgs_py.params.schema import SCHEMA, load_parameters, read_params_file
from flexbeam_observer.observer_node import ObserverNode
from flexbeam_sim.plant_node import PlantNode

NODES: dict[str, Callable[[], Any]] = {
    'plant': PlantNode, 'observer': ObserverNode, 'controller': ControllerNode}


@pytest.mark.parametrize('name', sorted(NODES))
def test_parameters_match_the_params_file_one_to_one(name: str, start_ros: Any) -> None:
    start_ros()
    wrapper = NODES[name]()
    node = wrapper.base.node
    declared = {n for n in SCHEMA if node.has_parameter(n)}
    assert declared == set(SCHEMA)  # every schema name, nothing else but use_sim_time
    assert node.has_parameter('use_sim_time')
    reference = load_parameters(PAPER)
    in_file = read_params_file(PAPER)
    for pname, spec in SCHEMA.items():
        value = node.get_parameter(pname).value
        expected = reference[pname]
        assert (tuple(value) if spec.kind.endswith('_list') else value) == expected, pname
        if pname in in_file:  # the file's own value reached the node unchanged
            assert value == (list(in_file[pname]) if spec.kind.endswith('_list')
                             else in_file[pname]), pname
        descriptor = node.describe_parameter(pname)
        assert descriptor.read_only == spec.read_only, pname
        assert descriptor.description == spec.describe(), pname
    assert dict(wrapper.base.params) == dict(reference)


def test_node_name_sections_and_overrides_apply(tmp_path: Path, start_ros: Any) -> None:
    text = PAPER.read_text(encoding='utf-8') + (
        'controller:\n  ros__parameters:\n    controller:\n      k1: [60.0, 21.0, 13.0]\n')
    path = tmp_path / 'sections.yaml'
    path.write_text(text, encoding='utf-8')
    start_ros('controller.timeout:=0.1', params_file=path)
    controller = ControllerNode()
    plant = PlantNode()
    assert controller.base.params['controller.k1'] == (60.0, 21.0, 13.0)
    assert plant.base.params['controller.k1'] == (50.0, 20.0, 12.0)  # section of another node
    assert controller.base.params['controller.timeout'] == 0.1
    assert controller.watchdog.timeout == 0.1


def test_an_integer_for_a_float_parameter_is_a_clear_error(tmp_path: Path,
                                                           start_ros: Any) -> None:
    # ROS 2 reads 1000 as INTEGER; a DOUBLE parameter refuses it at declaration.
    path = tmp_path / 'ints.yaml'
    path.write_text(PAPER.read_text(encoding='utf-8').replace('rate_hz: 1000.0', 'rate_hz: 1000'),
                    encoding='utf-8')
    start_ros(params_file=path)
    with pytest.raises(ParameterError, match=r'sim\.rate_hz.*decimal point'):
        PlantNode()


def test_main_reports_a_bad_parameter_in_one_line(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from flexbeam_sim.plant_node import main

    path = tmp_path / 'bad.yaml'
    path.write_text(PAPER.read_text(encoding='utf-8').replace(
        'flexural_rigidity: 20.0', 'flexural_rigidity: -20.0'), encoding='utf-8')
    assert main(ros_args(params_file=path)) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith('error: parameter beam.flexural_rigidity')
    assert '\n' not in err
    assert not ros_double.graph().initialized  # rclpy.try_shutdown() ran


def _set(node: Any, name: str, value: Any) -> Any:
    from rclpy.parameter import Parameter

    return node.set_parameters([Parameter(name, value=value)])[0]


def test_controller_gains_and_target_change_at_run_time(start_ros: Any) -> None:
    start_ros()
    wrapper = ControllerNode()
    node = wrapper.base.node
    result = _set(node, 'controller.k1', [60.0, 21.0, 13.0])
    assert result.successful, result.reason
    assert list(wrapper.controller.k1) == [60.0, 21.0, 13.0]
    assert _set(node, 'controller.target_positions', [2.0, 1.5, 0.0]).successful
    assert list(wrapper.controller.theta_d) == [2.0, 1.5, 0.0]
    assert _set(node, 'controller.timeout', 0.2).successful
    assert wrapper.watchdog.timeout == 0.2


@pytest.mark.parametrize(('name', 'value', 'reason'), [
    ('controller.k1', [-1.0, 20.0, 12.0], 'must be >= 0'),
    ('controller.k1', [1.0, 2.0], 'must have 3 values'),
    ('controller.k1', 5.0, 'Wrong parameter type'),  # rclpy's own type check
    ('controller.timeout', 0.0, 'must be > 0'),
    ('beam.flexural_rigidity', 30.0, 'read-only'),  # rclpy's descriptor check
    ('sim.real_time_factor', 2.0, 'not applied at run time'),
])
def test_bad_run_time_changes_are_rejected_with_a_reason(name: str, value: Any, reason: str,
                                                         start_ros: Any) -> None:
    start_ros()
    wrapper = ControllerNode()
    before = dict(wrapper.base.params)
    result = _set(wrapper.base.node, name, value)
    assert not result.successful
    assert reason in result.reason
    assert dict(wrapper.base.params) == before
    assert list(wrapper.controller.k1) == [50.0, 20.0, 12.0]


def test_plant_real_time_factor_changes_at_run_time(start_ros: Any) -> None:
    start_ros()
    wrapper = PlantNode()
    assert _set(wrapper.base.node, 'sim.real_time_factor', 0.0).successful
    assert wrapper.pacer.lockstep
    assert not _set(wrapper.base.node, 'controller.k1', [1.0, 1.0, 1.0]).successful


def test_the_plant_node_refuses_a_beam_too_stiff_for_its_rate(
        capsys: pytest.CaptureFixture[str]) -> None:
    # The bound lives where the plant is built (Plant.from_parameters): the node inherits it.
    from flexbeam_sim.plant_node import main

    assert main(ros_args('beam.length:=0.001')) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith('error: parameter sim.max_substeps')
    assert '\n' not in err
