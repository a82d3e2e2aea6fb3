"""The compiled closed loop (flexbeam_bringup.compiled_loop) gives the Python path's run.

Each case runs the same parameters twice, once as `ClosedLoop.run` chooses (the compiled loop)
and once on the Python path, and compares the recorded messages payload by payload, the
summary and the final states of plant, observer and controller. Bit for bit everywhere but the
truth's root wrench (and the summary's maximum root shear, which reads it at the field
periods): the Python path takes it from `Plant.truth` (numpy force summation), the compiled
loop from the plant kernel's compiled force summation (`Plant.root_loads`), the same numbers
to round-off (relative 1e-12 here).
"""

from collections.abc import Callable
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flexbeam_bringup import compiled_loop, sil
from flexbeam_bringup.recording import Recorder
from flexbeam_bringup.sil import ClosedLoop
from flexbeam_bringup.summary import RunSummary
from flexbeam_controller import compiled_law
from flexbeam_msgs_py import conversions, topics
from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.errors import ParameterError
from flexbeam_msgs_py.messages import deserialize
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.blowup import PlantBlowupError
from flexbeam_sim.model import compiled

pytest.importorskip('numba')

ROOT_WRENCH = topics.absolute(topics.TRUTH_ROOT_WRENCH.name)


@dataclasses.dataclass
class Result:
    loop: ClosedLoop
    summary: RunSummary
    bag: Path | None


def run(overrides: list[str], duration: float, path: Path | None, *, compiled_path: bool,
        should_stop: Callable[[ClosedLoop], bool] | None = None,
        prepare: Callable[[ClosedLoop], None] | None = None) -> Result:
    params = load_parameters(None, overrides)
    loop = ClosedLoop(params)
    if prepare is not None:
        prepare(loop)
    if compiled_path:
        assert loop.compiled_loop_used()
    else:
        loop.python_loop = True
    recorder = None
    if path is not None:
        recorder = Recorder(path, overwrite=False, joints=loop.joints,
                            parameters_yaml=params.to_ros_yaml())
    stop = (lambda: False) if should_stop is None else (lambda: should_stop(loop))
    try:
        summary = loop.run(duration, recorder, should_stop=stop)
    finally:
        if recorder is not None:
            recorder.close()
    return Result(loop, summary, path)


def both(tmp_path: Path, overrides: list[str], duration: float, bag: bool = True,
         **kwargs: object) -> tuple[Result, Result]:
    ours = run(overrides, duration, tmp_path / 'compiled' if bag else None, compiled_path=True,
               **kwargs)  # type: ignore[arg-type]
    theirs = run(overrides, duration, tmp_path / 'python' if bag else None,
                 compiled_path=False, **kwargs)  # type: ignore[arg-type]
    return ours, theirs


def payloads(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    by_topic: dict[str, list[tuple[int, bytes]]] = {}
    for topic, t_ns, data in BagReader(bag).raw_messages():
        by_topic.setdefault(topic, []).append((t_ns, bytes(data)))
    return by_topic


def assert_same_bags(ours: Path, theirs: Path) -> None:
    a, b = payloads(ours), payloads(theirs)
    assert a.keys() == b.keys()
    for topic in a:
        assert [t for t, _ in a[topic]] == [t for t, _ in b[topic]], topic
        if topic != ROOT_WRENCH:
            assert a[topic] == b[topic], topic
            continue
        wrench = [[conversions.root_wrench_values(deserialize(
            data, topics.TRUTH_ROOT_WRENCH.type)) for _, data in rows] for rows in (a[topic],
                                                                                   b[topic])]
        for mine, reference in zip(*wrench, strict=True):
            assert mine.t == reference.t
            np.testing.assert_allclose([mine.moment, mine.shear],
                                       [reference.moment, reference.shear], rtol=1e-12,
                                       atol=1e-15)


def assert_same_summary(ours: RunSummary, theirs: RunSummary) -> None:
    mine, reference = dataclasses.asdict(ours), dataclasses.asdict(theirs)
    for name in ('real_time_factor', 'max_root_shear_n'):
        mine.pop(name), reference.pop(name)
    assert mine == reference
    assert ours.max_root_shear_n == pytest.approx(theirs.max_root_shear_n, rel=1e-12)


def assert_same_states(ours: ClosedLoop, theirs: ClosedLoop) -> None:
    np.testing.assert_array_equal(ours.plant.state, theirs.plant.state)
    assert (ours.plant.t, ours.plant._steps) == (theirs.plant.t, theirs.plant._steps)
    np.testing.assert_array_equal(ours.plant.tau, theirs.plant.tau)
    a, b = ours.plant.blowup, theirs.plant.blowup
    assert (a._work, a._abs_work, a._steps) == (b._work, b._abs_work, b._steps)
    for name in ('_x', '_theta', '_dtheta', '_tau'):
        np.testing.assert_array_equal(getattr(ours.observer, name),
                                      getattr(theirs.observer, name))
    assert ours.observer.t == theirs.observer.t
    fa, fb = ours.observer._filter, theirs.observer._filter
    assert fa is not None
    assert fb is not None
    assert (fa._y, fa._v, fa._position, fa._dt) == (fb._y, fb._v, fb._position, fb._dt)
    np.testing.assert_array_equal(compiled_law.law_state(ours.controller),
                                  compiled_law.law_state(theirs.controller))
    for name in ('held', 'command', '_last_effort', '_estimate_torque'):
        np.testing.assert_array_equal(getattr(ours, name), getattr(theirs, name))
    assert ours.estimate is not None
    assert theirs.estimate is not None
    for name in ('theta', 'dtheta', 'q', 'dq', 'ddtheta', 'ddq', 'joint_load'):
        np.testing.assert_array_equal(getattr(ours.estimate, name),
                                      getattr(theirs.estimate, name))
    assert ours.estimate.t == theirs.estimate.t


def assert_same_run(ours: Result, theirs: Result) -> None:
    assert_same_summary(ours.summary, theirs.summary)
    assert_same_states(ours.loop, theirs.loop)
    if ours.bag is not None and theirs.bag is not None:
        assert_same_bags(ours.bag, theirs.bag)


@pytest.mark.parametrize(('overrides', 'duration'), [
    ([], 0.6),
    (['controller.variant:=damping'], 0.4),
    (['observer.variant:=injected', 'controller.k3_form:=componentwise'], 0.3),
    (['observer.beam.modes:=4', 'controller.k3:=[0.0, 0.0, 0.0]'], 0.3),
])
def test_compiled_loop_records_the_python_run(tmp_path: Path, overrides: list[str],
                                              duration: float) -> None:
    ours, theirs = both(tmp_path, overrides, duration)
    assert_same_run(ours, theirs)
    assert ours.summary.steps == round(duration * 1000)
    assert not ours.summary.interrupted


def test_several_record_blocks(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Blocks of 250 periods (1000 by default): recorded after 200, 400, 600 periods and at
    # the end; the same bag.
    monkeypatch.setattr(sil, 'RECORD_BLOCK', 250)
    ours, theirs = both(tmp_path, [], 0.65)
    assert_same_run(ours, theirs)


def test_stopped_between_chunks(tmp_path: Path) -> None:
    # The compiled loop polls between its 100-period chunks, the Python path every period:
    # stopping at a chunk boundary (t = 0.2 s) gives the same run, every period recorded.
    def stop(loop: ClosedLoop) -> bool:
        return loop.plant.t >= 0.2 - 1e-12

    ours, theirs = both(tmp_path, [], 0.5, should_stop=stop)
    assert ours.summary.interrupted
    assert theirs.summary.interrupted
    assert ours.summary.steps == 200
    assert_same_run(ours, theirs)
    counts = BagReader(tmp_path / 'compiled').message_counts
    assert counts[topics.absolute(topics.JOINT_STATES.name)] == 201


def test_costly_periods_shorten_the_chunks(tmp_path: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    # A wall budget below one period's cost: every compiled call runs one period, so the stop
    # flag is polled after each (not after 100, issue 14 item 4) and the run stops where the
    # Python path stops, with the same messages.
    monkeypatch.setattr(sil, 'CHUNK_WALL_S', 1e-12)

    def stop(loop: ClosedLoop) -> bool:
        return loop.plant.t >= 0.0305

    ours, theirs = both(tmp_path, [], 0.1, should_stop=stop)
    assert ours.summary.steps == theirs.summary.steps == 31
    assert_same_run(ours, theirs)


def test_chunk_budget_follows_the_wall_time_per_period() -> None:
    assert sil._chunk_budget(10, 1.0, 5) == 1                     # 0.1 s per period
    assert sil._chunk_budget(40, 0.2, 5) == 20                    # 5 ms per period
    assert sil._chunk_budget(100, 1e-3, 1) == sil.COMPILED_CHUNK  # capped
    assert sil._chunk_budget(0, 0.0, 7) == 7                      # nothing timed


def test_unsupported_runs_take_the_python_path(capsys: pytest.CaptureFixture[str],
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    # sim.kernels auto: the Python path, saying why once; compiled: a one-line error.
    faults = ['faults.position_noise_std:=[1e-4, 1e-4, 1e-4]']
    monkeypatch.setattr(compiled, '_FALLBACKS_SAID', set())  # said once per process
    capsys.readouterr()
    for _ in range(2):
        assert not ClosedLoop(load_parameters(None, faults)).compiled_loop_used()
    assert capsys.readouterr().err == (
        'flexbeam: sim.kernels auto: numpy loop: faults are on\n')
    assert not ClosedLoop(load_parameters(None, []), beam_source='truth').compiled_loop_used()
    assert not ClosedLoop(load_parameters(None, ['controller.gravity:=matched'])
                          ).compiled_loop_used()
    strict = ClosedLoop(load_parameters(None, [*faults, 'sim.kernels:=compiled']))
    with pytest.raises(ParameterError, match=r'^parameter sim\.kernels: compiled loop '
                       r'unavailable: faults are on$'):
        strict.compiled_loop_used()
    # A subclass or a spy that must see every period sets python_loop.
    spied = ClosedLoop(load_parameters(None, []))
    calls = []
    original = spied.controller.torque

    def spy(*args: Any, **kwargs: Any) -> np.ndarray:
        calls.append(kwargs['t'])
        return original(*args, **kwargs)

    spied.controller.torque = spy  # type: ignore[method-assign]
    spied.python_loop = True
    assert not spied.compiled_loop_used()
    spied.run(0.01)
    assert len(calls) == 11
    loop = ClosedLoop(load_parameters(None, ['sim.kernels:=numpy']))
    assert loop.plant.integrator.kernel is None
    assert loop.observer._kernel is None
    assert not loop.compiled_loop_used()
    summary = loop.run(0.02)
    assert summary.steps == 20


def test_nonfinite_estimate_is_handed_over(tmp_path: Path) -> None:
    # An observer started far off overflows: every sample with a non-finite output is the
    # Python path's (Observer.update, then Controller.torque's fallback), in both runs alike.
    def prepare(loop: ClosedLoop) -> None:
        n = loop.observer.model.n_dof
        x = np.zeros(2 * n)
        x[:3] = loop.plant.state[:3]
        x[3:n] = 1e300
        loop.observer.reset(-1e-3, x, loop.plant.state[:3], np.zeros(3), loop.held)

    with np.errstate(all='ignore'):
        ours, theirs = both(tmp_path, [], 0.05, bag=False, prepare=prepare)
    # F̂ overflowed (the law fell back to PD + G): those samples were the Python path's.
    assert ours.loop.controller.nonfinite_count > 0
    assert ours.loop.controller.nonfinite_count == theirs.loop.controller.nonfinite_count
    assert ours.summary.steps == theirs.summary.steps == 50
    assert_same_states(ours.loop, theirs.loop)


def test_blowup_raises_at_the_same_period() -> None:
    # The monitor's E(0) taken with the arm hanging down: the first energy check (period 10)
    # finds energy the torques did not supply; the kernel hands that step to Plant.step,
    # which raises as the Python path does.
    loops: list[ClosedLoop] = []

    def prepare(loop: ClosedLoop) -> None:
        x = loop.plant.state.copy()
        x[:3] = (-np.pi / 2, 0.0, 0.0)
        loop.plant.blowup.start(0.0, x)
        loops.append(loop)

    errors = []
    for compiled_path in (True, False):
        with pytest.raises(PlantBlowupError) as info:
            run([], 0.3, None, compiled_path=compiled_path, prepare=prepare)
        errors.append(str(info.value))
    assert errors[0] == errors[1]
    assert 'at t = 0.010000 s' in errors[0]
    ours, theirs = loops
    np.testing.assert_array_equal(ours.plant.state, theirs.plant.state)
    assert ours.plant._steps == theirs.plant._steps == 10


def test_runner_hands_over_before_the_first_filter_update() -> None:
    # After the first sample the velocity filter has no transition yet: the kernel stops
    # after the first step, before the sample, with the plant stepped and the rest untouched.
    loop = ClosedLoop(load_parameters(None, []))
    runner = compiled_loop.PeriodRunner(loop.plant, loop.observer, loop.controller,
                                        loop.stride, 10)
    loop.run(0.0)
    observer_x = loop.observer.state
    held, command = loop.held.copy(), loop.command.copy()
    samples, reason = runner.run(0, 10, held, command)
    assert (samples, reason) == (0, compiled_loop.BEFORE_SAMPLE)
    assert loop.plant._steps == 1
    np.testing.assert_array_equal(held, loop.command)
    np.testing.assert_array_equal(loop.observer.state, observer_x)
