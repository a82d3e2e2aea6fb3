"""Schema -> ROS 2 parameter declarations and run-time update checks (no ROS needed)."""

from pathlib import Path
import sys
from typing import Any

import pytest

from flexbeam_msgs_py.params.files import preset_params_file
from flexbeam_msgs_py.params.ros import (
    ROS_TYPES,
    DescriptorData,
    check_update,
    declaration_order,
    declare_schema,
    descriptor_data,
    ros_value,
)
from flexbeam_msgs_py.params.schema import SCHEMA, load_parameters, read_params_file

PAPER = preset_params_file('paper')


def _declare_from(given: dict[str, Any]) -> Any:
    """A stand-in for Node.declare_parameter: the override if given, else the default."""
    seen: list[tuple[str, Any, DescriptorData]] = []

    def declare(name: str, default: Any, data: DescriptorData) -> Any:
        seen.append((name, default, data))
        return given.get(name, default)

    return declare, seen


def test_declared_values_equal_load_parameters_for_the_paper_file() -> None:
    declare, seen = _declare_from(read_params_file(PAPER))
    params = declare_schema(declare)
    assert dict(params) == dict(load_parameters(PAPER))
    assert [name for name, _, _ in seen] == declaration_order(SCHEMA)
    assert sorted(name for name, _, _ in seen) == sorted(SCHEMA)


def test_presets_and_mirrors_resolve_as_the_loader_does(tmp_path: Path) -> None:
    # The observer mirror given equal to the plant's *default* must stay at that value although
    # the plant's value changes: only the declaration order (mirrors last) gets this right.
    text = PAPER.read_text(encoding='utf-8').replace(
        'flexural_rigidity: 20.0', 'flexural_rigidity: 25.0').replace(
        '    observer:\n', '    observer:\n      beam: {flexural_rigidity: 20.0, modes: 4}\n'
        '      model: {preset: physical}\n')
    path = tmp_path / 'mismatch.yaml'
    path.write_text(text, encoding='utf-8')
    declare, _ = _declare_from(read_params_file(path))
    params = declare_schema(declare)
    reference = load_parameters(path)
    assert dict(params) == dict(reference)
    assert params['beam.flexural_rigidity'] == 25.0
    assert params['observer.beam.flexural_rigidity'] == 20.0
    assert params['observer.model.beam_weight'] is True  # the observer's preset
    assert params['model.beam_weight'] is False


def test_defaults_are_typed_for_ros() -> None:
    declare, seen = _declare_from({})
    declare_schema(declare)
    for name, default, data in seen:
        kind = SCHEMA[name].kind
        assert data.type == ROS_TYPES[kind]
        if kind == 'float':
            assert type(default) is float, name  # 1000.0, not 1000: ROS 2 types are strict
        elif kind == 'float_list':
            assert isinstance(default, list), name
            assert all(type(v) is float for v in default), name
        elif kind == 'str_list':
            assert isinstance(default, list)
            assert all(isinstance(v, str) for v in default)


def test_descriptor_carries_symbol_unit_range_and_read_only() -> None:
    ei = descriptor_data(SCHEMA['beam.flexural_rigidity'])
    assert 'EI' in ei.description
    assert '[N m²]' in ei.description
    assert ei.read_only
    assert ei.floating_point_range is not None
    assert ei.floating_point_range[0] == 0.0
    assert ei.floating_point_range[1] == sys.float_info.max
    assert '> 0' in ei.additional_constraints  # exclusive bound: only in words + on-set check
    k1 = descriptor_data(SCHEMA['controller.k1'])
    assert not k1.read_only
    assert k1.floating_point_range is None
    assert '3 values' in k1.additional_constraints
    modes = descriptor_data(SCHEMA['beam.modes'])
    assert modes.integer_range is not None
    assert modes.type == ROS_TYPES['int']
    # Every physical constant of the model is read-only.
    for name in ('arm.link_lengths', 'arm.masses', 'beam.linear_density', 'beam.length',
                 'gravity', 'observer.beam.flexural_rigidity'):
        assert descriptor_data(SCHEMA[name]).read_only, name


def test_ros_value_converts_schema_values() -> None:
    assert ros_value(SCHEMA['sim.rate_hz'], 1000) == 1000.0
    assert type(ros_value(SCHEMA['sim.rate_hz'], 1000)) is float
    assert ros_value(SCHEMA['controller.k1'], (50, 20, 12)) == [50.0, 20.0, 12.0]
    assert ros_value(SCHEMA['joints'], ('a', 'b', 'c')) == ['a', 'b', 'c']
    assert ros_value(SCHEMA['beam.modes'], 8) == 8


LIVE = ('controller.k1', 'controller.timeout', 'controller.target_positions')


@pytest.mark.parametrize(('changes', 'reason'), [
    ({'controller.k1': [-1.0, 20.0, 12.0]}, 'controller.k1[0]: must be >= 0'),
    ({'controller.k1': [1.0, 2.0]}, 'must have 3 values'),
    ({'controller.timeout': 0.0}, 'must be > 0'),
    ({'controller.timeout': float('nan')}, 'must be finite'),
    ({'beam.flexural_rigidity': 30.0}, 'read-only'),
    ({'controller.k2': [1.0, 2.0, 3.0]}, 'is not applied at run time'),
    ({'no.such': 1.0}, 'unknown parameter'),
])
def test_bad_run_time_changes_are_rejected_with_a_reason(changes: dict[str, Any],
                                                         reason: str) -> None:
    params = load_parameters(PAPER)
    updated, why = check_update(params, changes, LIVE)
    assert updated is None
    assert reason in why


def test_good_run_time_change_is_accepted() -> None:
    params = load_parameters(PAPER)
    # array.array is what rclpy hands over for a DOUBLE_ARRAY set through the service.
    import array

    updated, why = check_update(params, {'controller.k1': array.array('d', [60, 21, 13]),
                                         'use_sim_time': True}, LIVE)
    assert why == ''
    assert updated is not None
    assert updated['controller.k1'] == (60.0, 21.0, 13.0)
    assert updated['controller.k2'] == params['controller.k2']
