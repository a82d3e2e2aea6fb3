"""The ``flexbeam`` dispatcher: registration convention, one-line errors, exit codes."""

import argparse
from pathlib import Path
import subprocess
import sys
import types

import pytest

from flexbeam_bringup import cli
from flexbeam_msgs_py.errors import ParameterError
from flexbeam_msgs_py.params.overrides import add_parameter_options, parameters_from_args


def fake_registrar(name: str, handler: object) -> types.ModuleType:
    module = types.ModuleType(name)

    def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
        parser = subparsers.add_parser('fake', help='test command')
        add_parameter_options(parser)
        parser.set_defaults(func=handler)

    module.register = register  # type: ignore[attr-defined]
    return module


@pytest.fixture
def registrars(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    names: list[str] = []
    monkeypatch.setattr(cli, 'REGISTRARS', names)
    return names


def install(monkeypatch: pytest.MonkeyPatch, registrars: list[str], handler: object) -> None:
    monkeypatch.setitem(sys.modules, 'fake_registrar', fake_registrar('fake_registrar', handler))
    registrars.append('fake_registrar')


def test_handler_gets_parameters_and_its_code_is_returned(
        monkeypatch: pytest.MonkeyPatch, registrars: list[str]) -> None:
    seen = {}

    def handler(args: argparse.Namespace) -> int:
        seen['params'] = parameters_from_args(args)
        return 3

    install(monkeypatch, registrars, handler)
    assert cli.main(['fake', '-p', 'beam.modes:=5', '--param', 'gravity:=0']) == 3
    assert seen['params']['beam.modes'] == 5
    assert seen['params']['gravity'] == 0.0


def test_flexbeam_error_is_one_line_exit_2(monkeypatch: pytest.MonkeyPatch,
                                           registrars: list[str],
                                           capsys: pytest.CaptureFixture[str]) -> None:
    install(monkeypatch, registrars, parameters_from_args)
    assert cli.main(['fake', '-p', 'beam.flexural_rigidity:=0']) == 2
    err = capsys.readouterr().err
    assert err == ('flexbeam fake: error: parameter beam.flexural_rigidity: must be > 0 '
                   '(got 0.0)\n')


def test_os_error_is_one_line(monkeypatch: pytest.MonkeyPatch, registrars: list[str],
                              capsys: pytest.CaptureFixture[str]) -> None:
    def handler(args: argparse.Namespace) -> int:
        raise FileNotFoundError(2, 'No such file or directory', 'missing.yaml')

    install(monkeypatch, registrars, handler)
    assert cli.main(['fake']) == 2
    assert capsys.readouterr().err.count('\n') == 1


def test_bad_arguments_are_one_line_exit_2(monkeypatch: pytest.MonkeyPatch,
                                           registrars: list[str],
                                           capsys: pytest.CaptureFixture[str]) -> None:
    install(monkeypatch, registrars, lambda args: 0)
    assert cli.main(['nope']) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexbeam: error: argument COMMAND: invalid choice: 'nope'")
    assert err.count('\n') == 1
    assert cli.main(['fake', '-p']) == 2
    err = capsys.readouterr().err
    assert err.startswith('flexbeam fake: error: argument -p/--param: expected one argument')
    assert err.count('\n') == 1


def test_no_command_prints_help_exit_2(registrars: list[str],
                                       capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert 'usage: flexbeam' in capsys.readouterr().err


def test_missing_registrar_is_skipped_broken_one_reported(
        monkeypatch: pytest.MonkeyPatch, registrars: list[str], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    # A registrar that exists but needs an uninstalled dependency (e.g. an extra).
    (tmp_path / 'broken_registrar.py').write_text('import flexbeam_no_such_dependency\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    install(monkeypatch, registrars, lambda args: 0)
    registrars.extend(['flexbeam_sim.not_written_yet', 'broken_registrar'])
    _, failed = cli.build_parser()
    assert list(failed) == ['broken_registrar']
    assert cli.main(['fake']) == 0
    assert cli.main(['other']) == 2
    assert 'note: broken_registrar unavailable' in capsys.readouterr().err


def test_registered_package_commands_exist() -> None:
    parser, failed = cli.build_parser()
    assert not failed
    commands = parser._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    assert 'modes' in commands


def test_console_script_prints_no_traceback() -> None:
    result = subprocess.run([sys.executable, '-m', 'flexbeam_bringup.cli', 'modes', '-p',
                             'beam.length:=-1'], capture_output=True, text=True, check=False)
    assert result.returncode == 2
    assert 'Traceback' not in result.stderr
    assert result.stderr.strip() == ('flexbeam modes: error: parameter beam.length: must be '
                                     '> 0 (got -1.0)')


def test_parameter_error_from_options_names_the_file() -> None:
    args = argparse.Namespace(params_file='/nonexistent/p.yaml', overrides=[])
    with pytest.raises(ParameterError, match=r'nonexistent/p\.yaml: cannot read'):
        parameters_from_args(args)


def test_a_command_imports_only_its_registrar() -> None:
    # `flexbeam eval` loads neither the simulator's loop nor the bag repair (start-up time);
    # `--version` still answers without a command.
    code = ('import sys; from flexbeam_bringup import cli; code = cli.main(["eval", "--help"]); '
            'print(sorted(m for m in ("flexbeam_bringup.sil", "flexbeam_msgs_py.bag.repair", '
            '"flexbeam_bringup.eval_cli") if m in sys.modules))')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                            check=False)
    assert result.stdout.splitlines()[-1] == "['flexbeam_bringup.eval_cli']"
    version = subprocess.run([sys.executable, '-m', 'flexbeam_bringup.cli', '--version'],
                             capture_output=True, text=True, check=True)
    assert version.stdout.startswith('flexbeam ')


def test_command_map_is_what_the_registrars_register() -> None:
    # cli.COMMANDS picks the registrars a command needs: it must list every command of every
    # registrar, the registrar that registers it first.
    def commands(registrars: list[str]) -> set[str]:
        parser, failed = cli.build_parser(registrars)
        assert not failed
        actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        return set(actions[0].choices)

    assert commands(list(cli.REGISTRARS)) == set(cli.COMMANDS)
    for module_name in cli.REGISTRARS:
        assert commands([module_name]) == {c for c, m in cli.COMMANDS.items()
                                           if m[0] == module_name}
    for command, modules in cli.COMMANDS.items():
        assert set(modules) <= set(cli.REGISTRARS), command
