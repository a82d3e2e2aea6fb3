"""``flexbeam eval`` and ``flexbeam plot``: the observer judged on a recorded bag, and the figures.

``eval`` runs the observer offline on the bag and prints the error metrics (docs/evaluation.md);
``plot`` draws Figs. 2-8 from the bag as it is. Parameters: the bag's stored ones (else the
defaults, with a warning naming them), the params file, ``-p``. User errors are `FlexbeamError`.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping, Sequence
import functools
import json
from pathlib import Path
import sys
from typing import Any

from flexbeam_bringup.progress import ProgressBar
from flexbeam_msgs_py.bag.reader import read_custom_data
from flexbeam_msgs_py.errors import FlexbeamError
from flexbeam_msgs_py.params.overrides import add_parameter_options
from flexbeam_msgs_py.params.schema import (
    Parameters,
    build_parameters,
    parse_override,
    read_params_file,
)
from flexbeam_observer.bag_series import (
    STORED_PARAMETERS_KEY,
    parse_remaps,
    parse_stored_parameters,
    read_bag,
    write_with_estimates,
)
from flexbeam_observer.evaluation import evaluate, format_table
from flexbeam_observer.sweep import DEFAULT_WORKERS, format_sweep, parse_sweep, run_sweep


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``eval`` and ``plot`` to the ``flexbeam`` dispatcher."""
    ev = subparsers.add_parser(
        'eval', help='run the observer offline on a bag and compare it with the reference',
        description=('Run the observer offline (the same Observer class as the node, with these '
                     'parameters) on the /joint_states and torque of a recorded bag, and '
                     'compare its estimates with the reference the bag holds (simulator truth '
                     'or a wrist F/T sensor): RMS, max, final, time to stay within 5 % / 1 % '
                     'of the peak error (docs/evaluation.md).'))
    ev.add_argument('bag', type=Path, help='bag directory or bare .mcap file')
    add_parameter_options(ev)
    ev.add_argument('--json', type=Path, metavar='FILE',
                    help='write the metrics as JSON to this file')
    ev.add_argument('--plots', type=Path, metavar='DIR', help='write Figs. 2-8 (offline)')
    ev.add_argument('--output-bag', type=Path, metavar='DIR',
                    help='copy of the bag with the offline estimates under '
                         '/flexbeam/offline/estimate/')
    ev.add_argument('--overwrite', action='store_true', help='replace an existing --output-bag')
    ev.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                    help='topic remapping, e.g. joint_states:=/arm/joint_states (repeatable)')
    ev.add_argument('--sweep', action='append', default=[], metavar='NAME=V1,V2,...',
                    help='evaluate several values of a parameter (repeatable: all combinations)')
    ev.add_argument('--workers', type=int, default=DEFAULT_WORKERS, help='processes for --sweep')
    ev.add_argument('--no-progress', action='store_true', help='no progress bar')
    ev.set_defaults(func=run_eval)

    plot = subparsers.add_parser(
        'plot', help="draw the paper's Figs. 2-8 from a bag of the contract as PNG files",
        description=("Draw the paper's Figs. 2-8 (joints, tip deflection, root strain, root "
                     'shear, deformation surfaces, error surface, torques) from the estimates '
                     'and truth a bag holds, as PNG files in DIR.'))
    plot.add_argument('bag', type=Path, help='bag directory or bare .mcap file')
    plot.add_argument('--out', type=Path, required=True, metavar='DIR', help='output directory')
    plot.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                      help='topic remapping')
    plot.set_defaults(func=run_plot)


def eval_parameters(
    stored: str | None, params_file: str | Path | None, overrides: Sequence[str]
) -> Parameters:
    """Build the evaluation's parameters: the bag's stored YAML (None: defaults), file, ``-p``."""
    given: dict[str, Any] = {}
    if stored:
        given.update(parse_stored_parameters(stored))
    if params_file is not None:
        given.update(read_params_file(params_file))
    for text in overrides:
        name, value = parse_override(text)
        given[name] = value
    return build_parameters(given)


#: Parameters a bag without stored ones is evaluated with, named in eval's warning: the model,
#: the rate and the observer, on which the offline estimates depend.
ASSUMED_NAMES = (
    'model.preset', 'joints', 'sim.rate_hz', 'beam.modes', 'beam.flexural_rigidity',
    'beam.linear_density', 'beam.length', 'beam.damping_ratio', 'observer.variant',
    'observer.kp', 'observer.kd', 'observer.initial_offset', 'observer.torque_source',
)


def assumed_parameters_warning(bag: Path, params: Parameters, given: bool) -> str:
    """Return the warning for a bag without stored parameters (``given``: options set any)."""
    source = 'schema defaults with the --params-file / -p given' if given else 'schema defaults'
    values = ', '.join(f'{name}={_text(params[name])}' for name in ASSUMED_NAMES)
    return (f'flexbeam eval: warning: {bag} stores no parameters (custom_data '
            f"'{STORED_PARAMETERS_KEY}'); the metrics hold only if the run used these "
            f"{source}: {values}; pass the run's own with --params-file")


def _text(value: Any) -> str:
    # A value as -p takes it: lists in brackets.
    if isinstance(value, list | tuple):
        return '[' + ', '.join(map(str, value)) + ']'
    return str(value)


def _setting_parameters(stored: str | None, params_file: str | Path | None,
                        overrides: tuple[str, ...], setting: Sequence[str]) -> Mapping[str, Any]:
    return eval_parameters(stored, params_file, (*overrides, *setting))


def run_eval(args: argparse.Namespace) -> int:
    """Run ``flexbeam eval``; 0 on success."""
    remaps = parse_remaps(args.remap)
    settings = parse_sweep(args.sweep)
    if settings and (args.plots is not None or args.output_bag is not None):
        msg = '--plots and --output-bag belong to one evaluation; run them without --sweep'
        raise FlexbeamError(msg)
    if args.workers < 1:
        raise FlexbeamError(f'--workers {args.workers}: need at least 1')
    if args.plots is not None:
        from flexbeam_observer.figures import require_matplotlib

        require_matplotlib()
    # The stored parameters decide the joints and the period before the messages are read.
    with_params = stored_parameters(args.bag)
    params = eval_parameters(with_params, args.params_file, args.overrides)
    contents = read_bag(
        args.bag, tuple(params['joints']), remaps, 1.0 / float(params['sim.rate_hz'])
    )
    if with_params is None:
        given = args.params_file is not None or bool(args.overrides)
        print(assumed_parameters_warning(args.bag, params, given), file=sys.stderr)
    if settings:
        build = functools.partial(_setting_parameters, with_params, args.params_file,
                                  tuple(args.overrides))
        rows = run_sweep(contents.series, build, settings, workers=args.workers)
        print(format_sweep(rows))
        if args.json is not None:
            _write_json(args.json, {'sweep': [row.as_dict() for row in rows]})
        return 0
    bar = ProgressBar(contents.series.duration, enabled=not args.no_progress)
    try:
        evaluation = evaluate(contents.series, params, progress=bar.update if bar.active else None,
                              restarts=contents.restarts, online_start=contents.online_start)
    finally:
        bar.close()
    print(format_table(evaluation))
    dropped = {reason: n for reason, n in contents.dropped.items() if n}
    if dropped:
        print(f'joint samples dropped by the input guard: {dropped}')
    if contents.bad_messages:
        print(f'messages left out (break the contract): {contents.bad_messages}')
    if args.json is not None:
        report = evaluation.as_dict()
        report['dropped_samples'] = dropped
        report['bad_messages'] = contents.bad_messages
        report['parameters_from_bag'] = with_params is not None
        _write_json(args.json, report)
    if args.plots is not None:
        from flexbeam_observer.figures import write_figures

        for path in write_figures(evaluation.series, args.plots):
            print(f'wrote {path}')
    if args.output_bag is not None:
        counts = write_with_estimates(
            args.bag, args.output_bag, evaluation.series, overwrite=args.overwrite
        )
        print(f'wrote {args.output_bag} ({sum(counts.values())} messages)')
    return 0


def stored_parameters(bag: Path) -> str | None:
    """Return the params YAML ``flexbeam sil`` stored in the bag, None if there is none."""
    # metadata.yaml only: read_bag opens the storage afterwards (and names any problem).
    return read_custom_data(bag).get(STORED_PARAMETERS_KEY)


def run_plot(args: argparse.Namespace) -> int:
    """Run ``flexbeam plot``; 0 on success."""
    from flexbeam_observer.figures import require_matplotlib, write_figures

    require_matplotlib()
    params = eval_parameters(stored_parameters(args.bag), None, ())
    contents = read_bag(args.bag, tuple(params['joints']), parse_remaps(args.remap))
    written = write_figures(contents.series, args.out)
    if not written:
        raise FlexbeamError(f'{args.bag}: nothing to plot')
    for path in written:
        print(f'wrote {path}')
    return 0


def _write_json(path: Path, data: Mapping[str, Any]) -> None:
    try:
        path.write_text(json.dumps(data, indent=2, ensure_ascii=False) + '\n', encoding='utf-8')
    except OSError as err:
        raise FlexbeamError(f'cannot write {path}: {err.strerror}') from None
