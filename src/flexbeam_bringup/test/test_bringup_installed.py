"""colcon test of flexbeam_bringup: the installed `flexbeam` command answers."""

import json

from flexbeam_bringup.cli import main


def test_modes_json(capsys):
    assert main(['modes', '--json', '-p', 'beam.modes:=4']) == 0
    report = json.loads(capsys.readouterr().out)
    assert len(report['clamped_hz']) == 4
    assert abs(report['clamped_hz'][0] / report['analytical_hz'][0] - 1.0) < 1e-6
