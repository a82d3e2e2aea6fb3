"""The joint-state gate of the guard tests: 1 kHz, three joints, a controllable clock."""

from flexbeam_msgs_py.node.input_guard import InputGuard

H = 1e-3
JOINTS = ('joint1', 'joint2', 'joint3')
LENGTHS = {'position': 3, 'velocity': 3, 'effort': 3}


class FakeClock:
    """Wall clock of the warning rate limit: ``now``, advanced by ``step`` per reading [s]."""

    def __init__(self, step: float = 0.0) -> None:
        self.now = 0.0
        self.step = step

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def make_guard(warnings: list[str] | None = None, clock: FakeClock | None = None) -> InputGuard:
    """The observer node's gate for /joint_states, warnings into ``warnings``."""
    sink = [] if warnings is None else warnings
    return InputGuard(
        'test /joint_states',
        LENGTHS,
        H,
        optional=frozenset({'velocity'}),
        gap_periods=20,
        warn_interval=1.0,
        warn=sink.append,
        clock=clock or FakeClock(),
    )
