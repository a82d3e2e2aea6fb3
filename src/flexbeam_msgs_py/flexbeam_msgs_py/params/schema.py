"""The parameter schema of flexbeam and the loader of ROS 2 params files (README, "Parameters").

Every parameter is one :class:`ParameterSpec` line in ``_SPECS``: a ROS 2 parameter name of
the nodes and a ``-p NAME:=VALUE`` override of ``flexbeam``, defaulting to the paper's Tables 1
and 2 and scenario. Values resolve as schema defaults → ``model.preset``'s → params file → ``-p``.
Each model parameter has an observer mirror ``observer.<name>`` that follows the plant's value
unless given (a model mismatch).
"""

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
import math
from pathlib import Path
import re
from typing import Any, Literal

import yaml

from flexbeam_msgs_py.errors import ParameterError
from flexbeam_msgs_py.params.files import PARAMS_FILE_PRESETS, params_file_path

Kind = Literal['float', 'int', 'bool', 'str', 'float_list', 'str_list']

#: Prefix of the observer's mirrors of the model parameters.
OBSERVER_PREFIX = 'observer.'

#: Names ROS 2 gives every node; accepted in params files and ignored here.
ROS_RESERVED_NAMES = frozenset({'use_sim_time', 'start_type_description_service'})
_ROS_RESERVED_PREFIXES = ('qos_overrides.',)

# libyaml's loader where PyYAML has it (faster; only a syntax error's wording differs).
_SAFE_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)

# PyYAML resolves YAML 1.1, which reads '1e-3' as a string; ROS 2 reads it as a double.
_FLOAT_TEXT = re.compile(r'^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$')


@dataclass(frozen=True)
class ParameterSpec:
    """Declaration of one parameter (README's table is generated from these).

    ``default``: a tuple for list kinds; ``unit`` SI, ``symbol`` the paper's (either may be empty);
    ``length`` of a list; ``min``, ``max`` bounds of a number or of each element, excluded with
    ``min_exclusive``, ``max_exclusive``; ``choices`` of a ``str``; ``read_only``: fixed for a
    node's lifetime; ``model``: part of the plant model, mirrored as ``observer.<name>``.
    """

    name: str
    default: Any
    kind: Kind
    description: str
    unit: str = ''
    symbol: str = ''
    length: int | None = None
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    max_exclusive: bool = False
    choices: tuple[str, ...] = ()
    read_only: bool = False
    model: bool = False
    mirror_of: str | None = field(default=None, compare=False)

    def validate(self, value: Any) -> Any:
        """Return ``value`` as this kind (lists as tuples, ints as floats), else ParameterError."""
        if self.kind in ('float_list', 'str_list'):
            return self._validate_list(value)
        return self._validate_scalar(value, self.name)

    def describe(self) -> str:
        """One-line description with symbol, unit and rule (ROS parameter descriptors)."""
        text = self.description
        if self.symbol:
            text = f'{self.symbol}: {text}'
        if self.unit:
            text = f'{text} [{self.unit}]'
        rule = self.rule()
        return f'{text}; {rule}' if rule else text

    def rule(self) -> str:
        """Return the validation rule in words, e.g. ``> 0`` or ``one of paper, physical``."""
        parts = []
        if self.length is not None:
            parts.append(f'{self.length} values')
        if self.min is not None:
            parts.append(f'{">" if self.min_exclusive else ">="} {_number_text(self.min)}')
        if self.max is not None:
            parts.append(f'{"<" if self.max_exclusive else "<="} {_number_text(self.max)}')
        if self.choices:
            parts.append('one of ' + ', '.join(self.choices))
        return ', '.join(parts)

    def _fail(self, rule: str, value: Any, where: str | None = None) -> ParameterError:
        name = where or self.name
        return ParameterError(f'parameter {name}: {rule} (got {value!r})')

    def _validate_list(self, value: Any) -> tuple[Any, ...]:
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise self._fail(f'must be a list of {self.kind.removesuffix("_list")}', value)
        if self.length is not None and len(value) != self.length:
            raise self._fail(f'must have {self.length} values, has {len(value)}', value)
        return tuple(
            self._validate_scalar(item, f'{self.name}[{i}]') for i, item in enumerate(value)
        )

    def _validate_scalar(self, value: Any, where: str) -> Any:
        kind = self.kind.removesuffix('_list')
        if kind == 'bool':
            if not isinstance(value, bool):
                raise self._fail('must be true or false', value, where)
            return value
        if kind == 'str':
            if not isinstance(value, str):
                raise self._fail('must be a string', value, where)
            if self.choices and value not in self.choices:
                raise self._fail('must be one of ' + ', '.join(self.choices), value, where)
            return value
        if kind == 'int':
            if isinstance(value, bool) or not isinstance(value, int):
                raise self._fail('must be an integer', value, where)
            self._check_range(value, where)
            return value
        number = _as_float(value)
        if number is None:
            raise self._fail('must be a number', value, where)
        if not math.isfinite(number):
            raise self._fail('must be finite', value, where)
        self._check_range(number, where)
        return number

    def _check_range(self, number: float, where: str) -> None:
        low, high = self.min, self.max
        if low is not None and (number < low or (self.min_exclusive and number == low)):
            raise self._fail(f'must be {">" if self.min_exclusive else ">="} '
                             f'{_number_text(low)}', number, where)
        if high is not None and (number > high or (self.max_exclusive and number == high)):
            raise self._fail(f'must be {"<" if self.max_exclusive else "<="} '
                             f'{_number_text(high)}', number, where)


def _as_float(value: Any) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str) and _FLOAT_TEXT.match(value.strip()):
        return float(value)
    return None


def _number_text(number: float) -> str:
    return f'{number:g}'


_P = ParameterSpec
#: A parameter of the plant model: fixed for a node's lifetime, mirrored for the observer.
_M = partial(ParameterSpec, read_only=True, model=True)
_PRESET_NAMES = ('paper', 'physical')

#: Highest sim.rate_hz [Hz]: a period of 1 µs spans 1000 of the stamps' nanoseconds (above
#: ≈ 2 GHz consecutive stamps coincide).
MAX_RATE_HZ = 1e6
#: Bound on |θ(0)| and |θd| [rad]: one turn.
TURN = 2.0 * math.pi

# One line per parameter: adding a parameter is adding a line here.
_SPECS: tuple[ParameterSpec, ...] = (
    # Model terms (model-notes section 12). The presets below set the four switches together.
    _M('model.preset', 'paper', 'str', 'model preset: paper (printed model, typos corrected) or '
       'physical (beam weight, damping, floating frame, stiffening)', choices=_PRESET_NAMES),
    _M('model.beam_weight', False, 'bool', 'beam weight ρK g in the beam PDE and in G (G_beam)'),
    _M('model.floating_frame', False, 'bool', 'exact floating-frame velocity field: keeps the '
       'φ̇ A_e forcing and the −φ̇² u softening the paper drops (eq. 12)'),
    _M('model.geometric_stiffening', False, 'bool', 'geometric stiffening by the axial force '
       '(second-order foreshortening)'),
    # Arm and beam, paper Table 1.
    _M('arm.link_lengths', (0.7, 0.6, 0.2), 'float_list', 'link lengths', 'm', 'L1, L2, L3',
       length=3, min=0.0, min_exclusive=True),
    _M('arm.com_distances', (0.35, 0.35, 0.17), 'float_list', 'centre of mass of each link '
       'from its proximal joint', 'm', 'L1g, L2g, L3g', length=3, min=0.0),
    _M('arm.masses', (8.0, 8.0, 4.0), 'float_list', 'link masses', 'kg', 'm1, m2, m3',
       length=3, min=0.0, min_exclusive=True),
    _M('arm.inertias', (37e-5, 37e-5, 37e-5), 'float_list', 'centroidal link inertias',
       'kg m²', 'I1, I2, I3', length=3, min=0.0),
    _M('beam.flexural_rigidity', 20.0, 'float', 'flexural rigidity of the beam', 'N m²', 'EI',
       min=0.0, min_exclusive=True),
    _M('beam.linear_density', 0.5, 'float', 'mass per unit length of the beam', 'kg/m', 'ρK',
       min=0.0, min_exclusive=True),
    _M('beam.length', 1.0, 'float', 'beam length', 'm', 'l', min=0.0, min_exclusive=True),
    _M('beam.modes', 8, 'int', 'number of clamped-free modes of the semi-discretisation', '',
       'N', min=1, max=40),
    _M('beam.damping_ratio', 0.0, 'float', 'modal damping ratio of every beam mode', '', 'ζ',
       min=0.0, max=1.0, max_exclusive=True),
    _P('beam.sample_points', 21, 'int', 'points r_k along the beam in the beam field topics',
       min=2, max=1000, read_only=True),
    _M('gravity', 9.81, 'float', 'gravitational acceleration (the paper gives none)', 'm/s²',
       'g', min=0.0),
    # Simulation and scenario (paper, "Simulation").
    _P('sim.rate_hz', 1000.0, 'float', 'plant step and publish rate (at most 1 MHz: the '
       'stamps are integer nanoseconds, a period must span many)', 'Hz', min=0.0,
       min_exclusive=True, max=MAX_RATE_HZ, read_only=True),
    _P('sim.max_substeps', 1000, 'int', 'most RK4 sub-steps per plant period (the stiffest '
       'beam mode sets how many it needs; more is refused at start, as a period cannot be '
       'interrupted)', min=1, read_only=True),
    _P('sim.field_rate_hz', 100.0, 'float', 'rate of the beam field, tip and root wrench '
       'topics', 'Hz', min=0.0, min_exclusive=True, read_only=True),
    _P('sim.real_time_factor', 1.0, 'float', 'pacing of the plant node: simulated per wall '
       'time; 0 = as fast as possible in lockstep with the controller', min=0.0),
    _P('sim.start_timeout', 5.0, 'float', 'plant node: wall time it waits for a controller and '
       'an observer to be matched before its first period; 0 = none', 's',
       min=0.0, read_only=True),
    _P('sim.command_lag', 1, 'int', 'paced plant node: states that may wait for their command '
       'before it waits; 1 = the timing of flexbeam sil and lockstep (the paper law drifts off '
       'it with 2 or 3: benchmarks/command_lag.py)', 'periods', min=1, max=1000,
       read_only=True),
    _P('sim.initial_positions', (2.2, 1.7, 0.2), 'float_list', 'initial joint angles (within '
       'a turn either way: more is a unit error)', 'rad', 'θ(0)', length=3, min=-TURN,
       max=TURN, read_only=True),
    _P('sim.initial_velocities', (0.0, 0.0, 0.0), 'float_list', 'initial joint velocities',
       'rad/s', 'θ̇(0)', length=3, read_only=True),
    _P('sim.initial_tip_deflection', 0.0, 'float', 'initial tip deflection, in the first '
       "mode's shape", 'm', 'u(0,l)', read_only=True),
    _P('sim.no_command_torque', 'zero', 'str', 'torque the plant applies before the first '
       'command: zero or gravity compensation G(θ)', choices=('zero', 'gravity')),
    _P('sim.kernels', 'auto', 'str', 'compiled (numba, extra fast) or numpy path of the '
       'plant, observer and flexbeam sil loop: auto (compiled where supported, else numpy, '
       'saying why once), compiled (an error where unsupported) or numpy',
       choices=('auto', 'compiled', 'numpy'), read_only=True),
    # Observer, eqs. 22-25 and paper Table 2.
    _P('observer.kp', (22.0, 17.0, 8.0), 'float_list', 'observer position injection gains',
       'N m/rad', 'kp', length=3, min=0.0),
    _P('observer.kd', (37.0, 10.0, 7.0), 'float_list', 'observer velocity injection gains',
       'N m s/rad', 'kd', length=3, min=0.0),
    _P('observer.initial_offset', (0.05, 0.05, 0.05), 'float_list', 'initial observer error',
       'rad', 'θ̂(0) − θ(0)', length=3, read_only=True),
    _P('observer.injection_sign', 'corrected', 'str', 'sign of the output injection in '
       'eq. 23: corrected (converges) or printed (as in the paper, diverges)',
       choices=('corrected', 'printed'), read_only=True),
    _P('observer.variant', 'paper', 'str', 'observer variant: paper (eq. 23) or injected '
       '(extra injection into the beam states)', choices=('paper', 'injected'),
       read_only=True),
    _P('observer.torque_source', 'effort', 'str', 'where the observer node reads τ: '
       'JointState.effort or the command topic', choices=('effort', 'command'),
       read_only=True),
    _P('observer.velocity_filter_hz', 50.0, 'float', 'cutoff of the velocity estimate used '
       'when JointState carries positions only', 'Hz', min=0.0, min_exclusive=True,
       read_only=True),
    _P('observer.injected_decay_rate', 1.0, 'float', 'decay rate the injected variant '
       'guarantees for every error pole', '1/s', 'α', min=0.0, read_only=True),
    _P('observer.injected_measurement_weight', 1e-4, 'float', 'injected variant: LQE '
       'measurement-noise intensity (smaller = larger gains)', '', 'r', min=0.0,
       min_exclusive=True, read_only=True),
    # Controller, eq. 51 and paper Table 2.
    _P('controller.target_positions', (2.3, 1.8, 0.1), 'float_list', 'target joint angles '
       '(within a turn either way, as θ(0))', 'rad', 'θd', length=3, min=-TURN, max=TURN),
    _P('controller.k1', (50.0, 20.0, 12.0), 'float_list', 'proportional gains', 'N m/rad',
       'k1', length=3, min=0.0),
    _P('controller.k2', (45.0, 20.0, 9.0), 'float_list', 'derivative gains', 'N m s/rad',
       'k2', length=3, min=0.0),
    _P('controller.k3', (10.0, 10.0, 10.0), 'float_list', 'gains of the ‖F̂‖² ė term',
       's/(N m rad)', 'k3', length=3, min=0.0),
    _P('controller.k3_form', 'norm', 'str', 'k3 term: norm (eq. 51, ‖F̂‖² k3 ė) or '
       'componentwise (proof terms N1-N3, F̂_i² k3_i ė_i)', choices=('norm', 'componentwise')),
    _P('controller.k3_filter_hz', 2.0, 'float', 'cutoff of the low-pass on the F̂ of the k3 '
       'gain (0 = raw F̂, eq. 51)', 'Hz', 'f_c', min=0.0),
    _P('controller.torque_limits', (200.0, 200.0, 200.0), 'float_list', 'joint torque '
       'saturation (the default does not bind in the paper scenario)', 'N m', 'τ_max',
       length=3, min=0.0, min_exclusive=True),
    _P('controller.gravity', 'paper', 'str', 'gravity term: paper (G of the rigid links, '
       'A19-A21) or matched (G + the beam weight torque at the static sag; k3 then acts on the '
       'dynamic part of F̂)',
       choices=('paper', 'matched'), read_only=True),
    _P('controller.variant', 'paper', 'str', 'control law: paper (eq. 51) or damping '
       '(eq. 51 plus beam damping through the joints)', choices=('paper', 'damping'),
       read_only=True),
    _P('controller.timeout', 0.05, 'float', 'watchdog: estimates older than this give the '
       'gravity torque only', 's', min=0.0, min_exclusive=True),
    # Damping variant, defaults from benchmarks/damping_design.py. The gain lists are read-only:
    # their length must match controller.damping.modes, which a live update could break.
    _P('controller.damping.modes', 1, 'int', 'damping variant: number M of beam modes fed '
       'back (1 … beam.modes)', '', 'M', min=1, read_only=True),
    _P('controller.damping.position_gains', (-4735.132, 86.226, 40.579), 'float_list',
       'damping variant: gains on the modal coordinates q̂1 … q̂M, 3 per mode (joints 1-3 '
       'of mode 1, then mode 2, …)', 'N m/m', 'K_b,q', read_only=True),
    _P('controller.damping.velocity_gains', (20.047, -31.236, 4.0), 'float_list',
       'damping variant: gains on the modal rates dq̂1/dt … dq̂M/dt, 3 per mode (as the '
       'position gains)', 'N m s/m', 'K_b,v', read_only=True),
    _P('controller.damping.washout_hz', 0.318, 'float', 'damping variant: corner frequency '
       'of the first-order high-pass on τ_b (0 = none), keeping it off the slow rigid motion',
       'Hz', 'f_w', min=0.0),
    # Faults of a real robot between plant and loop, all off by default (flexbeam_sim.faults,
    # docs/robustness.md; realistic.yaml sets typical values).
    _P('faults.seed', 0, 'int', 'seed of the fault random streams', min=0, read_only=True),
    _P('faults.position_noise_std', (0.0, 0.0, 0.0), 'float_list', 'σ of the Gaussian noise '
       'on the measured joint angles', 'rad', 'σ_θ', length=3, min=0.0, read_only=True),
    _P('faults.velocity_noise_std', (0.0, 0.0, 0.0), 'float_list', 'σ of the Gaussian noise '
       'on the measured joint rates', 'rad/s', 'σ_θ̇', length=3, min=0.0, read_only=True),
    _P('faults.encoder_counts_per_rev', 0, 'int', 'encoder quantisation, counts per '
       'revolution (0 = off)', min=0, read_only=True),
    _P('faults.velocity_from_difference', False, 'bool', 'measured θ̇ is the backward '
       'difference of the measured θ over one period', read_only=True),
    _P('faults.measurement_delay_periods', 0, 'int', 'delay of each JointState sample, in '
       'periods 1/sim.rate_hz', min=0, max=1000, read_only=True),
    _P('faults.drop_probability', 0.0, 'float', 'probability per period that a burst of lost '
       'JointState messages starts', min=0.0, max=1.0, max_exclusive=True, read_only=True),
    _P('faults.drop_burst_length', 1, 'int', 'length of a burst of lost JointState messages, '
       'in periods (1 = independent drops)', min=1, max=100000, read_only=True),
    _P('faults.torque_delay_periods', 0, 'int', 'actuation delay of the torque command, in '
       'periods', min=0, max=1000, read_only=True),
    _P('faults.actuator_torque_limits', (0.0, 0.0, 0.0), 'float_list', 'actuator peak torque '
       '(saturation after the controller; 0 = unlimited)', 'N m', length=3, min=0.0,
       read_only=True),
    # Input validation (flexbeam_msgs_py.node.input_guard) and plant blow-up detection.
    _P('input.gap_periods', 20, 'int', 'a sample this many periods after the last one (or '
       'before it) restarts the consumer from it', min=1, read_only=True),
    _P('input.warn_interval', 1.0, 'float', 'minimum wall time between two warnings of the '
       'same kind of bad input', 's', min=0.0, read_only=True),
    _P('sim.blowup_energy_rtol', 0.05, 'float', 'plant stops when its energy exceeds the '
       'torque work by more than this fraction of the energy exchanged', min=0.0,
       min_exclusive=True, read_only=True),
    _P('sim.blowup_energy_atol', 1e-3, 'float', 'absolute part of that energy bound', 'J',
       min=0.0, min_exclusive=True, read_only=True),
    # Joint names of JointState and of the command's order.
    _P('joints', ('joint1', 'joint2', 'joint3'), 'str_list', 'joint names, in the order of θ',
       length=3, read_only=True),
)

#: Preset defaults applied after the schema defaults (model-notes section 12).
PRESETS: Mapping[str, Mapping[str, Any]] = {
    'paper': {
        'model.beam_weight': False,
        'model.floating_frame': False,
        'model.geometric_stiffening': False,
        'beam.damping_ratio': 0.0,
    },
    # ζ = 0.005 is the low end of the 0.2-2 % modal damping measured on bare metal beams: the
    # high modes decay in seconds, the first mode's response barely changes (1/(ζω1) ≈ 9 s).
    'physical': {
        'model.beam_weight': True,
        'model.floating_frame': True,
        'model.geometric_stiffening': True,
        'beam.damping_ratio': 0.005,
    },
}


def _mirror(spec: ParameterSpec) -> ParameterSpec:
    return replace(
        spec, name=OBSERVER_PREFIX + spec.name, read_only=True, model=False, mirror_of=spec.name,
        description=f"observer's design model: {spec.description} (default: {spec.name})")


#: Every parameter by name: the ones declared above, then the observer's model mirrors.
SCHEMA: Mapping[str, ParameterSpec] = {
    spec.name: spec
    for spec in (*_SPECS, *(_mirror(s) for s in _SPECS if s.model))
}


class Parameters(Mapping[str, Any]):
    """Validated, read-only parameter values (every name of :data:`SCHEMA`), lists as tuples."""

    def __init__(self, values: Mapping[str, Any], explicit: frozenset[str]) -> None:
        self._values = dict(values)
        self._explicit = explicit

    def __getitem__(self, name: str) -> Any:
        # KeyError, as a Mapping must raise (``in`` and ``get`` rely on it).
        try:
            return self._values[name]
        except KeyError:
            raise KeyError(f'unknown parameter {name!r}') from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        given = {name: self._values[name] for name in sorted(self._explicit)}
        return f'Parameters(given={given!r})'

    def explicit(self, name: str) -> bool:
        """Whether ``name`` was given (params file, ``-p``, or an explicitly chosen preset)."""
        if name not in SCHEMA:
            raise ParameterError(f'unknown parameter {name!r}')
        return name in self._explicit

    def given(self) -> dict[str, Any]:
        """Return the explicitly given values, by name (what :meth:`updated` starts from)."""
        return {name: self._values[name] for name in self._explicit}

    def to_ros_yaml(self, node_name: str = '/**') -> str:
        """Return these parameters as a ROS 2 params file (see :func:`to_ros_yaml`)."""
        return to_ros_yaml(self, node_name)

    def updated(self, changes: Mapping[str, Any]) -> 'Parameters':
        """Return ``changes`` on the given values, mirrors and presets resolved again."""
        return build_parameters({**self.given(), **changes})


def build_parameters(given: Mapping[str, Any]) -> Parameters:
    """Validate given values (by dotted name) and resolve defaults, presets and mirrors."""
    checked: dict[str, Any] = {}
    for name, value in given.items():
        if _is_ros_reserved(name):
            continue
        spec = SCHEMA.get(name)
        if spec is None:
            raise ParameterError(f'unknown parameter {name!r}{_suggestion(name)}')
        checked[name] = spec.validate(value)
    plant = _resolve_scope(checked, '')
    observer = _resolve_scope(checked, OBSERVER_PREFIX, fallback=plant)
    values = {name: spec.default for name, spec in SCHEMA.items()}
    values.update(checked)
    values.update(plant)
    values.update(observer)
    explicit = set(checked)
    for prefix in ('', OBSERVER_PREFIX):
        if prefix + 'model.preset' in checked:
            explicit.update(prefix + name for name in PRESETS[values[prefix + 'model.preset']])
    params = Parameters(values, frozenset(explicit))
    _check_consistency(params)
    return params


def _resolve_scope(
    checked: Mapping[str, Any], prefix: str, fallback: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    # The plant scope: default -> preset -> given. The observer scope: plant value -> the
    # observer's own preset (if given) -> given; the observer's preset applies only when set.
    model_names = [spec.name for spec in _SPECS if spec.model]
    if fallback is None:
        values = {name: SCHEMA[name].default for name in model_names}
        preset = checked.get('model.preset', values['model.preset'])
        values.update(PRESETS[preset])
    else:
        values = {name: fallback[name] for name in model_names}
        if prefix + 'model.preset' in checked:
            values.update(PRESETS[checked[prefix + 'model.preset']])
    values.update({name: checked[prefix + name] for name in model_names
                   if prefix + name in checked})
    return {prefix + name: value for name, value in values.items()}


def _check_consistency(params: Parameters) -> None:
    # Rules between parameters; each names the parameters involved.
    if params['sim.field_rate_hz'] > params['sim.rate_hz']:
        raise ParameterError(
            'parameter sim.field_rate_hz: must be <= sim.rate_hz '
            f'(got {params["sim.field_rate_hz"]!r} > {params["sim.rate_hz"]!r})')
    joints = params['joints']
    if len(set(joints)) != len(joints):
        raise ParameterError(f'parameter joints: names must be distinct (got {list(joints)!r})')
    for scope in ('', OBSERVER_PREFIX):
        lengths, coms = params[scope + 'arm.link_lengths'], params[scope + 'arm.com_distances']
        if any(c > length for c, length in zip(coms, lengths, strict=True)):
            raise ParameterError(
                f'parameter {scope}arm.com_distances: each must be <= the link length in '
                f'{scope}arm.link_lengths (got {list(coms)!r} > {list(lengths)!r})')


def _is_ros_reserved(name: str) -> bool:
    return name in ROS_RESERVED_NAMES or name.startswith(_ROS_RESERVED_PREFIXES)


def _suggestion(name: str) -> str:
    import difflib  # only on the error path

    close = difflib.get_close_matches(name, list(SCHEMA), n=1)
    return f'; did you mean {close[0]!r}?' if close else ''


def parse_override(text: str) -> tuple[str, Any]:
    """Parse one ``NAME:=VALUE`` override; VALUE is YAML, as in ``ros2 run --ros-args -p``.

    >>> parse_override('sim.initial_positions:=[2.0, 1.5, 0.3]')
    ('sim.initial_positions', [2.0, 1.5, 0.3])
    """
    name, sep, raw = text.partition(':=')
    name = name.strip()
    if not sep or not name:
        raise ParameterError(f'override {text!r}: expected NAME:=VALUE')
    if not raw.strip():
        raise ParameterError(f'parameter {name}: override has no value ({text!r})')
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as err:
        raise ParameterError(f'parameter {name}: value {raw!r} is not valid YAML') from err
    return name, value


def read_params_file(path: str | Path, node_name: str | None = None) -> dict[str, Any]:
    """Read a ROS 2 params file, or a preset by name (``params_file_path``), into dotted names."""
    path = params_file_path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as err:
        raise ParameterError(f'params file {path}: cannot read ({err.strerror}; presets: '
                             f'{", ".join(PARAMS_FILE_PRESETS)})') from None
    except UnicodeDecodeError as err:
        raise ParameterError(f'params file {path}: not UTF-8 text (byte {err.start}: '
                             f'{err.reason})') from None
    return parse_params_text(text, node_name, source=f'params file {path}')


def parse_params_text(
    text: str, node_name: str | None = None, source: str = 'params text',
) -> dict[str, Any]:
    """Parse the text of a ROS 2 params file into dotted names (values not yet validated).

    Top-level node keys (``/**``, ``plant``, ``/ns/plant``) hold ``ros__parameters``. With
    ``node_name``: the ``/**`` sections, then this node's; without: every section, and two that
    disagree are an error. ``source`` names the text in errors (e.g. a bag's ``custom_data``).
    """
    try:
        document = yaml.load(text, Loader=_SAFE_LOADER)
    except yaml.YAMLError as err:
        raise ParameterError(f'{source}: not valid YAML ({err})') from None
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise ParameterError(f'{source}: top level must map node names to sections')
    wildcard: list[tuple[str, dict[str, Any]]] = []
    named: list[tuple[str, dict[str, Any]]] = []
    for key, section in document.items():
        if not isinstance(section, dict) or 'ros__parameters' not in section:
            raise ParameterError(f'{source}: section {key!r} has no ros__parameters map')
        target = wildcard if str(key) in ('/**', '**') else named
        if target is named and node_name is not None and not _names_node(str(key), node_name):
            continue
        target.append((str(key), _flatten(section['ros__parameters'], '', source)))
    merged: dict[str, Any] = {}
    for _key, values in wildcard:
        merged.update(values)
    origin: dict[str, str] = {}
    for key, values in named:
        for name, value in values.items():
            if node_name is None and name in origin and merged[name] != value:
                raise ParameterError(
                    f'{source}: parameter {name} differs between sections '
                    f'{origin[name]!r} and {key!r}; pass the node name')
            merged[name] = value
            origin[name] = key
    return merged


def _names_node(key: str, node_name: str) -> bool:
    # '/ns/plant', 'plant' and '/**/plant' all name the node 'plant'.
    return key.strip('/').split('/')[-1] == node_name.strip('/').split('/')[-1]


def _flatten(tree: Any, prefix: str, source: str) -> dict[str, Any]:
    if not isinstance(tree, dict):
        raise ParameterError(f'{source}: ros__parameters must be a map')
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(value, name + '.', source))
        else:
            flat[name] = value
    return flat


def load_parameters(
    params_file: str | Path | None = None,
    overrides: Sequence[str] = (),
    node_name: str | None = None,
) -> Parameters:
    """Load parameters: defaults, preset, ``params_file`` (for ``node_name``), ``overrides``."""
    given = read_params_file(params_file, node_name) if params_file is not None else {}
    for text in overrides:
        name, value = parse_override(text)
        given[name] = value
    return build_parameters(given)


def to_ros_yaml(params: Parameters, node_name: str = '/**') -> str:
    """Dump as a ROS 2 params file: floats as floats, observer mirrors only when given."""
    tree: dict[str, Any] = {}
    for name, spec in SCHEMA.items():
        if spec.mirror_of and not params.explicit(name):
            continue
        node = tree
        *parents, leaf = name.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        value = params[name]
        node[leaf] = list(value) if isinstance(value, tuple) else value
    document = {node_name: {'ros__parameters': tree}}
    return yaml.dump(document, Dumper=_ParamsDumper, sort_keys=False, allow_unicode=True,
                     width=99)


class _ParamsDumper(yaml.SafeDumper):
    """Block-style maps with flow-style lists, as ROS 2 params files are usually written."""


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    return dumper.represent_sequence('tag:yaml.org,2002:seq', data, flow_style=True)


_ParamsDumper.add_representer(list, _represent_list)


def markdown_table() -> str:
    """Return the README's parameter table: name, type, default, unit, symbol, meaning."""
    rows = ['| name | type | default | unit | symbol | meaning |', '|---|---|---|---|---|---|']
    for spec in SCHEMA.values():
        if spec.mirror_of:
            continue
        default = ', '.join(map(str, spec.default)) if isinstance(spec.default, tuple) else (
            str(spec.default).lower() if isinstance(spec.default, bool) else str(spec.default))
        meaning = spec.description + (f' ({spec.rule()})' if spec.rule() else '')
        rows.append(f'| `{spec.name}` | {spec.kind} | {default} | {spec.unit} | '
                    f'{spec.symbol} | {meaning} |')
    mirrored = ', '.join(f'`{s.name}`' for s in _SPECS if s.model)
    rows.append('')
    rows.append("The observer's design model has a mirror `observer.<name>` of each of "
                f"{mirrored}; a mirror not given takes the plant's value.")
    return '\n'.join(rows) + '\n'
