"""Parameter schema, params-file loader and -p overrides (issue 2 "Parameters")."""

from pathlib import Path
import textwrap

import pytest
import yaml

from flexbeam_msgs_py.errors import ParameterError
from flexbeam_msgs_py.params.files import PARAMS_FILE_PRESETS, preset_params_file
from flexbeam_msgs_py.params.schema import (
    PRESETS,
    SCHEMA,
    Parameters,
    build_parameters,
    load_parameters,
    parse_override,
    parse_params_text,
    read_params_file,
    to_ros_yaml,
)


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'params.yaml'
    path.write_text(textwrap.dedent(text))
    return path


def test_defaults_are_the_papers_tables() -> None:
    # Paper Tables 1 and 2 and its scenario (model-notes sections 1 and 8).
    p = load_parameters()
    assert p['arm.link_lengths'] == (0.7, 0.6, 0.2)
    assert p['arm.com_distances'] == (0.35, 0.35, 0.17)
    assert p['arm.masses'] == (8.0, 8.0, 4.0)
    assert p['arm.inertias'] == (37e-5,) * 3
    assert (p['beam.flexural_rigidity'], p['beam.linear_density'], p['beam.length']) == (
        20.0, 0.5, 1.0)
    assert p['gravity'] == 9.81
    assert p['sim.initial_positions'] == (2.2, 1.7, 0.2)
    assert p['controller.target_positions'] == (2.3, 1.8, 0.1)
    assert p['controller.k1'] == (50.0, 20.0, 12.0)
    assert p['controller.k2'] == (45.0, 20.0, 9.0)
    assert p['controller.k3'] == (10.0, 10.0, 10.0)
    assert p['observer.kd'] == (37.0, 10.0, 7.0)
    assert p['observer.kp'] == (22.0, 17.0, 8.0)
    assert p['model.preset'] == 'paper'
    assert not p['model.beam_weight']
    assert p['joints'] == ('joint1', 'joint2', 'joint3')
    assert set(p) == set(SCHEMA)
    assert not any(p.explicit(name) for name in SCHEMA)


def test_every_default_satisfies_its_own_rule() -> None:
    for spec in SCHEMA.values():
        assert spec.validate(spec.default) == spec.default, spec.name


def test_ints_are_accepted_for_floats_and_converted() -> None:
    p = load_parameters(None, ['sim.rate_hz:=500', 'arm.masses:=[8, 8, 4]'])
    assert p['sim.rate_hz'] == 500.0
    assert isinstance(p['sim.rate_hz'], float)
    assert all(isinstance(m, float) for m in p['arm.masses'])


def test_exponent_without_dot_is_a_float() -> None:
    # PyYAML (YAML 1.1) reads 1e-3 as a string; ROS 2 reads it as a double.
    assert load_parameters(None, ['controller.timeout:=1e-3'])['controller.timeout'] == 1e-3


def test_override_parses_yaml_like_ros2_run() -> None:
    assert parse_override('sim.initial_positions:=[2.0,1.5,0.3]') == (
        'sim.initial_positions', [2.0, 1.5, 0.3])
    assert parse_override('model.beam_weight:=true') == ('model.beam_weight', True)
    assert parse_override('a.b:=x:=y') == ('a.b', 'x:=y')
    p = load_parameters(None, ['sim.initial_positions:=[2.0,1.5,0.3]'])
    assert p['sim.initial_positions'] == (2.0, 1.5, 0.3)
    assert p.explicit('sim.initial_positions')
    assert not p.explicit('sim.initial_velocities')


@pytest.mark.parametrize(('override', 'match'), [
    ('beam.flexural_rigidity:=0', r'beam\.flexural_rigidity: must be > 0'),
    ('beam.flexural_rigidity:=-20', r'beam\.flexural_rigidity: must be > 0'),
    ('beam.length:=0', r'beam\.length: must be > 0'),
    ('beam.linear_density:=-1', r'beam\.linear_density: must be > 0'),
    ('arm.masses:=[8, 8]', r'arm\.masses: must have 3 values, has 2'),
    ('arm.masses:=[8, 0, 4]', r'arm\.masses\[1\]: must be > 0'),
    ('gravity:=.nan', r'gravity: must be finite'),
    ('arm.inertias:=[1, .nan, 1]', r'arm\.inertias\[1\]: must be finite'),
    ('beam.flexural_rigidity:=.inf', r'beam\.flexural_rigidity: must be finite'),
    ('beam.flexual_rigidity:=20', (r"unknown parameter 'beam\.flexual_rigidity'.*did you mean "
                                   r"'beam\.flexural_rigidity'")),
    ('model.preset:=exact', r'model\.preset: must be one of paper, physical'),
    ('beam.modes:=0', r'beam\.modes: must be >= 1'),
    ('beam.modes:=41', r'beam\.modes: must be <= 40'),
    ('beam.modes:=8.5', r'beam\.modes: must be an integer'),
    ('beam.sample_points:=1', r'beam\.sample_points: must be >= 2'),
    ('model.beam_weight:=1', r'model\.beam_weight: must be true or false'),
    ('gravity:=heavy', r'gravity: must be a number'),
    ('gravity:=true', r'gravity: must be a number'),
    ('arm.masses:=8', r'arm\.masses: must be a list'),
    ('joints:=[joint1, joint1, joint3]', r'joints: names must be distinct'),
    ('sim.real_time_factor:=-1', r'sim\.real_time_factor: must be >= 0'),
    ('beam.damping_ratio:=1', r'beam\.damping_ratio: must be < 1'),
    ('sim.field_rate_hz:=2000', r'sim\.field_rate_hz: must be <= sim\.rate_hz'),
    ('arm.com_distances:=[0.35, 0.35, 0.3]', r'arm\.com_distances: each must be <= the link'),
    ('observer.beam.flexural_rigidity:=0', r'observer\.beam\.flexural_rigidity: must be > 0'),
    ('beam.modes', r'expected NAME:=VALUE'),
    ('beam.modes:=', r'beam\.modes: override has no value'),
    ('beam.modes:=[1', r'beam\.modes: value .* is not valid YAML'),
    # Named here, not later by the effect ("sample time 0.0 s is not after the previous
    # sample", "the integration step is too long"): issue 14, item 8.
    ('sim.rate_hz:=1e12', r'sim\.rate_hz: must be <= 1e\+06'),
    ('sim.initial_positions:=[1e300, 0, 0]', r'sim\.initial_positions\[0\]: must be <= 6\.28'),
    ('controller.target_positions:=[0, -7, 0]',
     r'controller\.target_positions\[1\]: must be >= -6\.28'),
])
def test_bad_value_names_parameter_and_rule(override: str, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        load_parameters(None, [override])


def test_parameter_error_is_a_value_error() -> None:
    with pytest.raises(ValueError, match=r'beam\.length'):
        load_parameters(None, ['beam.length:=-1'])


def test_physical_preset_sets_its_terms_and_file_and_override_win(tmp_path: Path) -> None:
    p = load_parameters(None, ['model.preset:=physical'])
    for name, value in PRESETS['physical'].items():
        assert p[name] == value
        assert p.explicit(name)
    assert p['beam.damping_ratio'] == 0.005
    path = write(tmp_path, """
        /**:
          ros__parameters:
            model: {preset: physical, geometric_stiffening: false}
            beam: {damping_ratio: 0.01}
    """)
    p = load_parameters(path, ['beam.damping_ratio:=0.02'])
    assert p['model.beam_weight']
    assert not p['model.geometric_stiffening']
    assert p['beam.damping_ratio'] == 0.02


def test_observer_mirrors_follow_the_plant_unless_given() -> None:
    p = load_parameters(None, ['beam.flexural_rigidity:=25', 'beam.modes:=12'])
    assert p['observer.beam.flexural_rigidity'] == 25.0
    assert p['observer.beam.modes'] == 12
    assert not p.explicit('observer.beam.modes')
    p = load_parameters(None, ['beam.flexural_rigidity:=25',
                               'observer.beam.flexural_rigidity:=22'])
    assert (p['beam.flexural_rigidity'], p['observer.beam.flexural_rigidity']) == (25.0, 22.0)
    assert p['observer.gravity'] == p['gravity']


def test_observer_preset_applies_to_the_observer_only() -> None:
    # Model mismatch: a physical plant observed with the paper's model.
    p = load_parameters(None, ['model.preset:=physical', 'observer.model.preset:=paper'])
    assert p['model.beam_weight']
    assert p['beam.damping_ratio'] == 0.005
    assert not p['observer.model.beam_weight']
    assert p['observer.beam.damping_ratio'] == 0.0
    # Without its own preset the observer mirrors the physical plant.
    p = load_parameters(None, ['model.preset:=physical'])
    assert p['observer.model.beam_weight']
    assert p['observer.model.preset'] == 'physical'


def test_params_file_nested_and_dotted_names(tmp_path: Path) -> None:
    path = write(tmp_path, """
        /**:
          ros__parameters:
            beam:
              modes: 10
            sim.rate_hz: 2000.0
            use_sim_time: true
            qos_overrides./clock.subscription.depth: 1
    """)
    p = load_parameters(path)
    assert p['beam.modes'] == 10
    assert p['sim.rate_hz'] == 2000.0
    assert 'use_sim_time' not in p


def test_params_file_node_sections_merge_wildcard_then_node(tmp_path: Path) -> None:
    path = write(tmp_path, """
        /flexbeam/plant:
          ros__parameters:
            beam: {modes: 12}
        /**:
          ros__parameters:
            beam: {modes: 6, length: 1.2}
        observer:
          ros__parameters:
            beam: {modes: 4}
    """)
    plant = load_parameters(path, node_name='plant')
    assert (plant['beam.modes'], plant['beam.length']) == (12, 1.2)
    observer = load_parameters(path, node_name='/observer')
    assert observer['beam.modes'] == 4
    other = load_parameters(path, node_name='controller')
    assert other['beam.modes'] == 6
    with pytest.raises(ParameterError, match=r'beam\.modes differs between sections'):
        load_parameters(path)


@pytest.mark.parametrize(('text', 'match'), [
    ('[1, 2]\n', 'top level must map node names'),
    ('/**:\n  beam: {modes: 3}\n', 'has no ros__parameters'),
    ('/**:\n  ros__parameters: [1]\n', 'ros__parameters must be a map'),
    ('/**:\n  ros__parameters: {beam: {modes: [}\n', 'not valid YAML'),
    ('/**:\n  ros__parameters: {bogus: 1}\n', "unknown parameter 'bogus'"),
])
def test_bad_params_file(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        load_parameters(path)


def test_params_text_as_stored_in_a_bag() -> None:
    text = to_ros_yaml(load_parameters(None, ['beam.modes:=5']))
    given = parse_params_text(text, source="bag custom_data 'flexbeam.parameters'")
    assert build_parameters(given)['beam.modes'] == 5
    with pytest.raises(ParameterError, match=r"^bag custom_data '[^']*': top level"):
        parse_params_text('[1]', source="bag custom_data 'flexbeam.parameters'")


def test_params_file_not_utf8_is_one_parameter_error(tmp_path: Path) -> None:
    path = tmp_path / 'latin1.yaml'
    text = '/**:\n  ros__parameters:\n    gravity: 9.81  # g in m/s²\n'
    path.write_bytes(text.encode('latin-1'))
    with pytest.raises(ParameterError, match=r'latin1\.yaml: not UTF-8 text \(byte 53'):
        load_parameters(path)


def test_missing_params_file(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match=r'params file .*nope\.yaml: cannot read'):
        load_parameters(tmp_path / 'nope.yaml')


def test_empty_params_file_gives_defaults(tmp_path: Path) -> None:
    path = tmp_path / 'empty.yaml'
    path.write_text('')
    assert dict(load_parameters(path)) == dict(load_parameters())


def test_dump_reads_back_equal(tmp_path: Path) -> None:
    p = load_parameters(None, ['model.preset:=physical', 'observer.beam.modes:=4',
                               'sim.initial_positions:=[2, 1.5, 0.3]'])
    path = tmp_path / 'dump.yaml'
    path.write_text(to_ros_yaml(p))
    again = load_parameters(path)
    assert dict(again) == dict(p)
    assert again.explicit('observer.beam.modes')
    assert not again.explicit('observer.beam.length')


def test_dump_writes_floats_as_floats() -> None:
    # ROS 2 rejects an integer for a double parameter: 1000 must be written 1000.0.
    tree = yaml.safe_load(to_ros_yaml(load_parameters()))['/**']['ros__parameters']
    assert isinstance(tree['sim']['rate_hz'], float)
    assert all(isinstance(v, float) for v in tree['arm']['masses'])
    assert isinstance(tree['beam']['modes'], int)


def test_paper_yaml_matches_the_schema_one_to_one() -> None:
    given = read_params_file('paper')  # the preset, by name
    expected = {name: spec.default for name, spec in SCHEMA.items() if spec.mirror_of is None}
    assert set(given) == set(expected)
    for name, value in given.items():
        assert SCHEMA[name].validate(value) == expected[name], name
    assert dict(load_parameters('paper')) == dict(load_parameters())


def test_paper_yaml_is_the_generated_dump() -> None:
    # Regenerate with: python tools/param_table.py --write
    text = preset_params_file('paper').read_text()
    body = ''.join(line + '\n' for line in text.splitlines() if not line.startswith('#'))
    assert body == to_ros_yaml(load_parameters())


def test_updated_reresolves_mirrors() -> None:
    p = load_parameters(None, ['beam.modes:=6'])
    q = p.updated({'beam.modes': 10, 'controller.k1': [1, 2, 3]})
    assert q['observer.beam.modes'] == 10
    assert q['controller.k1'] == (1.0, 2.0, 3.0)
    assert p['beam.modes'] == 6
    with pytest.raises(ParameterError, match=r'controller\.k1'):
        p.updated({'controller.k1': [1, 2]})


def test_parameters_is_read_only_mapping() -> None:
    p = build_parameters({})
    assert isinstance(p, Parameters)
    with pytest.raises(TypeError):
        p['gravity'] = 1.0  # type: ignore[index]
    with pytest.raises(KeyError, match="unknown parameter 'nope'"):
        p['nope']
    assert 'nope' not in p
    with pytest.raises(ParameterError, match="unknown parameter 'nope'"):
        p.explicit('nope')


def test_describe_names_symbol_unit_and_rule() -> None:
    text = SCHEMA['beam.flexural_rigidity'].describe()
    assert text.startswith('EI: ')
    assert '[N m²]' in text
    assert '> 0' in text
    assert 'one of paper, physical' in SCHEMA['model.preset'].describe()


@pytest.mark.parametrize('name', PARAMS_FILE_PRESETS)
def test_params_text_same_document_with_either_yaml_loader(name, monkeypatch):
    # parse_params_text uses libyaml's loader where available: the same values as PyYAML's
    # pure-Python SafeLoader (the only difference is a syntax error's wording).
    from flexbeam_msgs_py.params import schema as parameters

    text = preset_params_file(name).read_text()
    fast = parse_params_text(text)
    monkeypatch.setattr(parameters, '_SAFE_LOADER', yaml.SafeLoader)
    slow = parse_params_text(text)
    assert fast == slow
    assert {k: type(v) for k, v in fast.items()} == {k: type(v) for k, v in slow.items()}
    with pytest.raises(ParameterError, match='not valid YAML'):
        parse_params_text('/**:\n  ros__parameters: {beam: [}\n')
