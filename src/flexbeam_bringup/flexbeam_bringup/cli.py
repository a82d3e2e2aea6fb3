"""The ``flexbeam`` command: one dispatcher, subcommands contributed by each package.

Each module of :data:`REGISTRARS` defines ``register(subparsers)``, whose parsers set ``func``
(``handler(args) -> int``; docs/architecture.md). A registrar that is not installed is skipped,
one that fails to import is reported when its command is asked for. User errors (FlexbeamError,
bad arguments, files) end in one line on stderr and exit code 2.
"""

import argparse
from collections.abc import Sequence
import importlib
import sys
from typing import NoReturn

from flexbeam_msgs_py.blas_threads import use_one_blas_thread
from flexbeam_msgs_py.errors import FlexbeamError

#: Modules whose ``register(subparsers)`` adds subcommands, lowest package first.
REGISTRARS = (
    'flexbeam_msgs_py.bag.repair',     # bag repair
    'flexbeam_sim.cli',                # modes
    'flexbeam_observer.cli',           # observer-poles
    'flexbeam_controller.cli',         # closed-loop-poles
    'flexbeam_bringup.eval_cli',       # eval, plot
    'flexbeam_bringup.sil',            # sil
)

#: The subcommands of each registrar, so that ``flexbeam COMMAND ...`` imports that module
#: only (``flexbeam eval`` then loads neither the simulator, the controller nor rosbags' bag
#: repair); no command, an option first or a name not listed here imports every registrar.
COMMANDS = {
    'bag': ('flexbeam_msgs_py.bag.repair',),
    # The controller's registrar adds the closed-loop poles to ``flexbeam modes``.
    'modes': ('flexbeam_sim.cli', 'flexbeam_controller.cli'),
    'observer-poles': ('flexbeam_observer.cli',),
    'eval': ('flexbeam_bringup.eval_cli',),
    'plot': ('flexbeam_bringup.eval_cli',),
    'closed-loop-poles': ('flexbeam_controller.cli',),
    'sil': ('flexbeam_bringup.sil',),
}

#: Exit code for usage and user errors (argparse's).
USAGE_ERROR = 2


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line: ``flexbeam sil: error: ...``."""

    def error(self, message: str) -> NoReturn:
        self.exit(USAGE_ERROR, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


class _Version(argparse.Action):
    """``--version``: the release is looked up when asked (importlib.metadata costs ≈ 0.04 s)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: object) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS,
                         help="show program's version number and exit")

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        from importlib.metadata import PackageNotFoundError, version

        release = 'unknown'
        for distribution in ('flexbeam', 'flexbeam_bringup'):  # pip install, colcon install
            try:
                release = version(distribution)
                break
            except PackageNotFoundError:
                continue
        print(f'flexbeam {release}')
        parser.exit()


def build_parser(
    registrars: Sequence[str] | None = None,
) -> tuple[argparse.ArgumentParser, dict[str, str]]:
    """Return the parser with the commands of ``registrars`` (default all), and the failed ones."""
    parser = _Parser(prog='flexbeam', description='flexbeam: arm + flexible beam SIL suite')
    parser.add_argument('--version', action=_Version)
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    failed: dict[str, str] = {}
    for module_name in REGISTRARS if registrars is None else registrars:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name is not None and module_name.startswith(err.name):
                continue  # not written (or not installed) yet
            failed[module_name] = str(err)
            continue
        except ImportError as err:
            failed[module_name] = str(err)
            continue
        module.register(subparsers)
    return parser, failed


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``flexbeam``; return the exit code (130 after Ctrl-C, at any point)."""
    # Before a command's modules load numpy (nothing above imports it).
    use_one_blas_thread()
    try:
        return _main(argv)
    except KeyboardInterrupt:
        # Ctrl-C while the command's modules are imported or its models built (numba
        # compiling): one line, as for a run stopped by the signal.
        print('flexbeam: interrupted', file=sys.stderr)
        return 130


def _main(argv: Sequence[str] | None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    modules = COMMANDS.get(words[0]) if words else None
    parser, failed = build_parser(modules)
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:
        if stop.code == USAGE_ERROR and failed:
            for module_name, reason in failed.items():
                print(f'flexbeam: note: {module_name} unavailable: {reason}', file=sys.stderr)
        return int(stop.code or 0) if not isinstance(stop.code, str) else USAGE_ERROR
    handler = getattr(args, 'func', None)
    if handler is None:
        parser.print_help(sys.stderr)
        return USAGE_ERROR
    prog = f'flexbeam {args.command}'
    try:
        code = handler(args)
    except FlexbeamError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return USAGE_ERROR
    except OSError as err:
        print(f'{prog}: error: {err}', file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        print(f'{prog}: interrupted', file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == '__main__':
    sys.exit(main())
