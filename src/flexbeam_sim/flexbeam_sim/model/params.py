"""Physical and modelling parameters of the arm + beam plant (paper Tables 1-2, model notes 1)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
import math
from typing import Any

from flexbeam_msgs_py.params.schema import PRESETS as _PRESET_VALUES
from flexbeam_msgs_py.params.schema import SCHEMA

#: Model presets; what each sets lives with the parameter schema (flexbeam_msgs_py.params.schema).
PRESETS = tuple(_PRESET_VALUES)

#: Switches that a preset sets unless they are given explicitly (model notes 12; the schema's
#: ``PRESETS``, where ζ = 0.005 of 'physical' is explained).
PRESET_DEFAULTS: dict[str, dict[str, Any]] = {k: dict(v) for k, v in _PRESET_VALUES.items()}


def _default(name: str) -> Any:
    value = SCHEMA[name].default
    return tuple(float(v) for v in value) if isinstance(value, list | tuple) else value


# Defaults: the schema's (Tables 1 and 2; g = 9.81 m/s²; N = 8 modes, docs/model.md section 6).
DEFAULTS: dict[str, Any] = {
    name: _default(name)
    for name in ('model.preset', 'arm.link_lengths', 'arm.com_distances', 'arm.masses',
                 'arm.inertias', 'beam.flexural_rigidity', 'beam.linear_density',
                 'beam.length', 'beam.modes', 'gravity')
}

Triple = tuple[float, float, float]


def _triple(name: str, value: Any) -> Triple:
    values = tuple(float(v) for v in value)
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        msg = f'{name}: expected 3 finite numbers, got {value!r}'
        raise ValueError(msg)
    return values[0], values[1], values[2]


@dataclass(frozen=True)
class ModelParams:
    """Parameters of the arm + beam model, SI units (paper Tables 1-2; README, "Parameters").

    Arm L_i, L_ig [m], m_i [kg], centroidal I_i [kg m²]; beam EI [N m²], ρK [kg/m], l [m], N
    modes, modal damping ζ (force 2ζω_j m_q q̇_j); g [m/s²] along −Y; ``preset`` sets the switches.
    """

    link_lengths: Triple = DEFAULTS['arm.link_lengths']
    com_distances: Triple = DEFAULTS['arm.com_distances']
    masses: Triple = DEFAULTS['arm.masses']
    inertias: Triple = DEFAULTS['arm.inertias']
    flexural_rigidity: float = DEFAULTS['beam.flexural_rigidity']
    linear_density: float = DEFAULTS['beam.linear_density']
    beam_length: float = DEFAULTS['beam.length']
    modes: int = DEFAULTS['beam.modes']
    damping_ratio: float = 0.0
    gravity: float = DEFAULTS['gravity']
    preset: str = 'paper'
    beam_weight: bool = False
    floating_frame: bool = False
    geometric_stiffening: bool = False

    def __post_init__(self) -> None:
        checks = (
            ('beam.flexural_rigidity', self.flexural_rigidity > 0, 'must be > 0'),
            ('beam.linear_density', self.linear_density > 0, 'must be > 0'),
            ('beam.length', self.beam_length > 0, 'must be > 0'),
            ('beam.modes', self.modes >= 1, 'must be >= 1'),
            ('beam.damping_ratio', 0 <= self.damping_ratio < 1, 'must be in [0, 1)'),
            ('gravity', math.isfinite(self.gravity), 'must be finite'),
            ('arm.link_lengths', min(self.link_lengths) > 0, 'must all be > 0'),
            ('arm.masses', min(self.masses) > 0, 'must all be > 0'),
            ('arm.inertias', min(self.inertias) >= 0, 'must all be >= 0'),
            ('model.preset', self.preset in PRESETS, f'must be one of {PRESETS}'),
        )
        for name, ok, rule in checks:
            if not ok:
                msg = f'{name} {rule}'
                raise ValueError(msg)

    @classmethod
    def preset_params(cls, preset: str, **overrides: Any) -> ModelParams:
        """Build ``preset`` with the paper's physical values and field ``overrides``."""
        return cls.from_parameters({'model.preset': preset}).replace(**overrides)

    def replace(self, **changes: Any) -> ModelParams:
        """Return a copy with some fields changed (validated again)."""
        fields = {**self.__dict__, **changes}
        return ModelParams(**fields)

    @classmethod
    def from_parameters(cls, params: Mapping[str, Any], scope: str = '') -> ModelParams:
        """Read the model parameters from a flat mapping of dotted names (or a partial dict).

        Missing names take the defaults and ``model.preset``'s; ``scope`` 'observer' reads
        ``observer.<name>`` where present (the observer's own model).
        """

        def get(name: str) -> Any:
            if scope and f'{scope}.{name}' in params:
                return params[f'{scope}.{name}']
            return params.get(name, defaults[name])

        defaults = DEFAULTS
        preset = str(get('model.preset'))
        if preset not in PRESETS:
            msg = f'model.preset must be one of {PRESETS}, got {preset!r}'
            raise ValueError(msg)
        defaults = {**DEFAULTS, **PRESET_DEFAULTS[preset]}
        modes = get('beam.modes')
        if isinstance(modes, float) and not modes.is_integer():
            msg = f'beam.modes must be an integer, got {modes!r}'
            raise ValueError(msg)
        return cls(
            link_lengths=_triple('arm.link_lengths', get('arm.link_lengths')),
            com_distances=_triple('arm.com_distances', get('arm.com_distances')),
            masses=_triple('arm.masses', get('arm.masses')),
            inertias=_triple('arm.inertias', get('arm.inertias')),
            flexural_rigidity=float(get('beam.flexural_rigidity')),
            linear_density=float(get('beam.linear_density')),
            beam_length=float(get('beam.length')),
            modes=int(modes),
            damping_ratio=float(get('beam.damping_ratio')),
            gravity=float(get('gravity')),
            preset=preset,
            beam_weight=bool(get('model.beam_weight')),
            floating_frame=bool(get('model.floating_frame')),
            geometric_stiffening=bool(get('model.geometric_stiffening')),
        )
