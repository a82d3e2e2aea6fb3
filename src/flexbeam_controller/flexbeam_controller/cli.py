"""``flexbeam closed-loop-poles``: poles of the linearised closed loop about θd.

The continuous loop with true states and the loop as ``flexbeam sil`` runs it (ZOH, one period
of delay), slowest first (:mod:`flexbeam_controller.design.poles`); ``flexbeam modes`` shows
them too (``MODES_EXTENSIONS``).
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
import json
from typing import Any

from flexbeam_msgs_py.params.overrides import add_parameter_options, parameters_from_args


def closed_loop_report(params: Mapping[str, Any]) -> dict[str, Any]:
    """Return the continuous and sampled closed-loop poles ([re, im] [1/s], slowest first)."""
    from flexbeam_controller.controller import Controller
    from flexbeam_controller.design.poles import closed_loop_poles, sampled_closed_loop_poles
    from flexbeam_sim.model import ArmBeamModel, ModelParams

    plant = ArmBeamModel(ModelParams.from_parameters(params))
    controller = Controller(ArmBeamModel(ModelParams.from_parameters(params, 'observer')),
                            params)
    rate = float(params['sim.rate_hz'])
    continuous = closed_loop_poles(plant, controller)
    sampled = sampled_closed_loop_poles(plant, controller, rate)
    return {
        'closed_loop_poles': [[float(p.real), float(p.imag)] for p in continuous],
        'sampled_closed_loop_poles': [[float(p.real), float(p.imag)] for p in sampled],
        'rate_hz': rate,
        'variant': str(params['controller.variant']),
    }


def format_report(report: Mapping[str, Any]) -> str:
    """Render :func:`closed_loop_report` as a two-column table."""
    lines = [f"closed-loop poles about θd ({report['variant']} law), slowest first [1/s]",
             f"{'continuous':>32}   {'sampled at ' + str(report['rate_hz']) + ' Hz, delay 1':>34}"]
    for (cr, ci), (sr, si) in zip(report['closed_loop_poles'],
                                  report['sampled_closed_loop_poles'], strict=False):
        lines.append(f'{cr:>14.4f} {ci:>+14.4f}j   {sr:>16.4f} {si:>+14.4f}j')
    return '\n'.join(lines)


def _modes_extension(params: Mapping[str, Any]) -> tuple[str, Any, str]:
    report = closed_loop_report(params)
    return 'closed_loop_poles', report['closed_loop_poles'], format_report(report)


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``closed-loop-poles``, and the closed-loop poles to ``modes``."""
    parser = subparsers.add_parser(
        'closed-loop-poles', help='poles of the linearised closed loop about θd',
        description=__doc__.split('\n', 1)[0] if __doc__ else None)
    add_parameter_options(parser)
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.set_defaults(func=run_closed_loop_poles)
    from flexbeam_sim.cli import MODES_EXTENSIONS

    if _modes_extension not in MODES_EXTENSIONS:
        MODES_EXTENSIONS.append(_modes_extension)


def run_closed_loop_poles(args: argparse.Namespace) -> int:
    """Run ``flexbeam closed-loop-poles``; return 0."""
    report = closed_loop_report(parameters_from_args(args))
    print(json.dumps(report) if args.json else format_report(report))
    return 0
