"""Sweep option parsing and the observer's torque input (no simulator needed)."""

from dataclasses import replace
import io

import numpy as np
import pytest

from flexbeam_bringup.progress import ProgressBar
from flexbeam_msgs_py.errors import BagError, ParameterError
from flexbeam_observer.evaluation import torque_inputs
from flexbeam_observer.series import TimeSeries
from flexbeam_observer.sweep import parse_sweep, split_values

from .synthetic import synthetic_run


def test_list_values_stay_whole() -> None:
    assert split_values('[22, 17, 8],[44,34,16]') == ['[22, 17, 8]', '[44,34,16]']
    assert split_values('1.0, 2.0') == ['1.0', '2.0']


def test_several_sweeps_combine_as_a_product() -> None:
    settings = parse_sweep(['observer.variant=paper,injected', 'beam.modes=4,8'])
    assert settings == [
        ('observer.variant:=paper', 'beam.modes:=4'),
        ('observer.variant:=paper', 'beam.modes:=8'),
        ('observer.variant:=injected', 'beam.modes:=4'),
        ('observer.variant:=injected', 'beam.modes:=8'),
    ]
    assert parse_sweep([]) == []


@pytest.mark.parametrize('option', ['observer.kp', '=1,2', 'observer.kp=', 'observer.kp=1,,2'])
def test_malformed_sweep_is_rejected(option: str) -> None:
    with pytest.raises(ParameterError, match='expected NAME=V1,V2'):
        parse_sweep([option])


def test_command_source_takes_the_last_command_strictly_before_the_sample() -> None:
    run = synthetic_run(duration=0.05)
    t = run.joints.t
    commands = TimeSeries(t, np.arange(3.0 * t.size).reshape(t.size, 3))
    tau = torque_inputs(replace(run, command=commands), 'command')
    np.testing.assert_array_equal(tau[0], np.zeros(3))  # no command before the first sample
    np.testing.assert_array_equal(tau[1:], commands.values[:-1])


def test_missing_torque_source_is_named() -> None:
    run = synthetic_run(duration=0.05)
    no_effort = replace(run, joints=replace(run.joints, effort=None))
    with pytest.raises(BagError, match='carries no effort'):
        torque_inputs(no_effort, 'effort')
    with pytest.raises(BagError, match='no torque command topic'):
        torque_inputs(replace(run, command=None), 'command')


def test_until_cuts_every_part_at_the_same_time() -> None:
    part = synthetic_run(duration=1.0).until(0.5)
    assert part.joints.t.size == 501  # 1 kHz, both ends included
    assert part.truth_beam is not None
    assert part.truth_beam.u.shape == (51, 21)  # 100 Hz field topics; r untouched
    assert part.estimate_wrench is not None
    assert part.estimate_wrench.moment.size == 51
    assert part.duration == pytest.approx(0.5)


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_draws_on_a_terminal_only() -> None:
    tty = _Terminal()
    bar = ProgressBar(10.0, enabled=True, stream=tty)
    bar.update(5.0)
    bar.close()
    text = tty.getvalue()
    assert ' 50.0 %  t =   5.000 s' in text
    assert text.endswith('\n')
    pipe = io.StringIO()
    quiet = ProgressBar(10.0, enabled=True, stream=pipe)
    quiet.update(5.0)
    quiet.close()
    assert pipe.getvalue() == ''
    off = _Terminal()
    disabled = ProgressBar(10.0, enabled=False, stream=off)
    disabled.update(5.0)
    disabled.close()
    assert off.getvalue() == ''
