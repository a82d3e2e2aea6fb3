"""Helpers of the node tests: the paper params file and node command lines."""

from pathlib import Path

from flexbeam_msgs_py.params.files import preset_params_file

PAPER = preset_params_file('paper')


def ros_args(*overrides: str, params_file: Path = PAPER) -> list[str]:
    """Command line of a node: the paper params file, then ``-p NAME:=VALUE`` overrides."""
    args = ['node', '--ros-args', '--params-file', str(params_file)]
    for override in overrides:
        args += ['-p', override]
    return args
