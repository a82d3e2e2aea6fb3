"""``flexbeam observer-poles``: eigenvalues of the observer's linearised error system.

The error equations (26)-(30) of the configured observer about the arm at rest at
``controller.target_positions``: every pole, the slowest decay rate, the 1 % time it predicts,
and the other variant's figures for comparison.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
import dataclasses
import json
import math
from typing import Any

import numpy as np

from flexbeam_observer.error_poles import ErrorPoles
from flexbeam_observer.observer import Observer, ObserverConfig
from flexbeam_sim.model import ArmBeamModel, ModelParams

VARIANTS = ('paper', 'injected')


def poles_report(params: Mapping[str, Any]) -> dict[str, Any]:
    """Return the error-system poles of the configured observer, and each variant's summary.

    ``poles`` ([re, im] [1/s], slowest first), ``slowest_decay_rate`` [1/s], ``time_to_1pct`` [s]
    (null if unstable), and the variant, sign, modes, pose [rad].
    """
    model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    config = ObserverConfig.from_parameters(params)
    by_variant: dict[str, ErrorPoles] = {}
    for variant in VARIANTS:
        observer = Observer(model, dataclasses.replace(config, variant=variant))
        by_variant[variant] = observer.error_poles()
    chosen = by_variant[config.variant]
    report = chosen.as_dict()
    report.update(
        variant=config.variant,
        injection_sign=config.injection_sign,
        modes=model.n_modes,
        pose=config.design_positions.tolist(),
        variants={
            name: {k: v for k, v in poles.as_dict().items() if k != 'poles'}
            for name, poles in by_variant.items()
        },
    )
    return report


def format_report(report: Mapping[str, Any]) -> str:
    """Render a `poles_report` as text: the summary, then one line per pole."""
    time = report['time_to_1pct']
    lines = [
        (
            f'observer error poles: variant {report["variant"]}, injection sign '
            f'{report["injection_sign"]}, N = {report["modes"]} modes, arm at rest at '
            f'θ = {report["pose"]} rad'
        ),
        f'slowest decay rate {report["slowest_decay_rate"]:.6g} 1/s; time to 1 %: '
        + (f'{time:.4g} s' if time is not None else 'never (unstable)'),
    ]
    for name, summary in report['variants'].items():
        other = summary['time_to_1pct']
        lines.append(
            f'  {name:>8}: slowest decay rate {summary["slowest_decay_rate"]:.6g} 1/s, '
            + (f'time to 1 % {other:.4g} s' if other is not None else 'unstable')
        )
    lines.append(f'{"re [1/s]":>14} {"im [1/s]":>14} {"f [Hz]":>10} {"1 % time [s]":>13}')
    for re, im in report['poles']:
        decay = math.log(100.0) / -re if re < 0.0 else math.inf
        lines.append(f'{re:>14.6g} {im:>14.6g} {abs(im) / (2 * np.pi):>10.4g} {decay:>13.4g}')
    return '\n'.join(lines)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``observer-poles`` to the ``flexbeam`` dispatcher."""
    from flexbeam_msgs_py.params.overrides import add_parameter_options

    parser = subparsers.add_parser(
        'observer-poles',
        help="poles of the observer's linearised error system about the target pose",
        description=__doc__.split('\n', 1)[0] if __doc__ else None,
    )
    add_parameter_options(parser)
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.set_defaults(func=run_observer_poles)


def run_observer_poles(args: argparse.Namespace) -> int:
    """Run ``flexbeam observer-poles``; return 0."""
    from flexbeam_msgs_py.params.overrides import parameters_from_args

    report = poles_report(parameters_from_args(args))
    print(json.dumps(report) if args.json else format_report(report))
    return 0
