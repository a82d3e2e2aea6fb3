"""ModelParams: defaults, presets, observer scope and validation."""

import math

import pytest

from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.model import ModelParams


def test_defaults_are_paper_tables():
    p = ModelParams.from_parameters({})
    assert p.link_lengths == (0.7, 0.6, 0.2)
    assert p.com_distances == (0.35, 0.35, 0.17)
    assert p.masses == (8.0, 8.0, 4.0)
    assert p.inertias == (37e-5, 37e-5, 37e-5)
    assert (p.flexural_rigidity, p.linear_density, p.beam_length) == (20.0, 0.5, 1.0)
    assert p.modes == 8
    assert p.preset == 'paper'
    assert not (p.beam_weight)
    assert not (p.floating_frame)
    assert not (p.geometric_stiffening)
    assert p.damping_ratio == 0.0


def test_physical_preset_switches_and_independent_override():
    p = ModelParams.from_parameters({'model.preset': 'physical'})
    assert p.beam_weight
    assert p.floating_frame
    assert p.geometric_stiffening
    assert p.damping_ratio == 0.005
    q = ModelParams.from_parameters({'model.preset': 'physical', 'model.floating_frame': False})
    assert q.beam_weight
    assert not q.floating_frame


def test_loader_and_plain_dict_agree():
    params = load_parameters(None, ['model.preset:=physical', 'beam.modes:=12'])
    from_loader = ModelParams.from_parameters(params)
    plain = ModelParams.from_parameters({'model.preset': 'physical', 'beam.modes': 12})
    assert from_loader == plain


def test_observer_scope_reads_mirrors():
    params = {'beam.flexural_rigidity': 20.0, 'observer.beam.flexural_rigidity': 22.0,
              'beam.modes': 8, 'observer.model.preset': 'physical'}
    plant = ModelParams.from_parameters(params)
    obs = ModelParams.from_parameters(params, scope='observer')
    assert plant.flexural_rigidity == 20.0
    assert obs.flexural_rigidity == 22.0
    assert obs.modes == 8
    assert obs.preset == 'physical'
    assert obs.beam_weight
    assert plant.preset == 'paper'
    assert not plant.beam_weight


@pytest.mark.parametrize(('name', 'value', 'match'), [
    ('beam.flexural_rigidity', 0.0, 'beam.flexural_rigidity must be > 0'),
    ('beam.flexural_rigidity', math.nan, 'beam.flexural_rigidity must be > 0'),
    ('beam.length', -1.0, 'beam.length must be > 0'),
    ('beam.linear_density', 0.0, 'beam.linear_density must be > 0'),
    ('beam.modes', 0, 'beam.modes must be >= 1'),
    ('beam.modes', 2.5, 'beam.modes must be an integer'),
    ('beam.damping_ratio', -0.1, r'beam.damping_ratio must be in \[0, 1\)'),
    ('arm.link_lengths', [0.7, 0.6], 'arm.link_lengths: expected 3 finite numbers'),
    ('arm.masses', [8.0, math.nan, 4.0], 'arm.masses: expected 3 finite numbers'),
    ('arm.masses', [8.0, -1.0, 4.0], 'arm.masses must all be > 0'),
    ('gravity', math.inf, 'gravity must be finite'),
    ('model.preset', 'hifi', 'model.preset must be one of'),
])
def test_bad_values_name_parameter_and_rule(name, value, match):
    with pytest.raises(ValueError, match=match):
        ModelParams.from_parameters({name: value})
