"""Command-line options shared by every ``flexbeam`` subcommand that builds a model.

``--params-file FILE`` (a ROS 2 params file, or a shipped preset by name: ``paper``,
``realistic``) and repeated ``-p NAME:=VALUE`` overrides, as ``ros2 run ... --ros-args
--params-file FILE -p NAME:=VALUE`` takes them.
"""

import argparse

from flexbeam_msgs_py.params.schema import Parameters, load_parameters


def add_parameter_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--params-file`` (→ ``args.params_file``) and ``-p`` (→ ``args.overrides``)."""
    parser.add_argument('--params-file', metavar='FILE', default=None,
                        help='ROS 2 params file, or a preset: paper, realistic (default: the '
                             'schema defaults, the paper scenario)')
    parser.add_argument('-p', '--param', dest='overrides', action='append', default=[],
                        metavar='NAME:=VALUE',
                        help='parameter override, VALUE parsed as YAML (repeatable)')


def parameters_from_args(args: argparse.Namespace, node_name: str | None = None) -> Parameters:
    """Load the parameters the options of :func:`add_parameter_options` name."""
    return load_parameters(args.params_file, args.overrides, node_name=node_name)
