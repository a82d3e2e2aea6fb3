"""colcon test of flexbeam_observer: the installed observer's error system (eqs. 26-28)."""

from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_observer.cli import poles_report


def test_corrected_sign_converges_and_printed_sign_diverges():
    corrected = poles_report(load_parameters(None, ['beam.modes:=4']))
    printed = poles_report(
        load_parameters(None, ['beam.modes:=4', 'observer.injection_sign:=printed']))
    assert corrected['slowest_decay_rate'] > 0.0
    assert printed['slowest_decay_rate'] < 0.0
