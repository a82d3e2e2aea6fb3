"""``flexbeam sil``: plant, observer and controller in one process, in lockstep, recorded.

``flexbeam sil [--params-file F] [-p NAME:=VALUE ...] [--duration S] [--bag DIR | --no-bag]
[--overwrite] [--summary-json FILE] [--no-progress] [--plots DIR] [--stop-on-growth]`` runs
the paper's scenario (section 8 of the model notes; 10 s by default) and leaves a rosbag2 bag
(version 9, MCAP, zstd) under ``bags/`` (default ``bags/sil_<UTC date-time>``, rosbag2's own
naming pattern).

The period (docs/architecture.md §2, "One control period"): at t_k = k / sim.rate_hz the
plant's JointState carries θ(t_k), θ̇(t_k) and, as effort, the torque held over [t_k, t_{k+1}]
(the command of t_{k-1}); the observer updates from the arrays decoded from that message's
bytes (eqs. 22-25), the controller computes τ_k (eq. 51), the plant steps; so a command acts
one period after its sample. Samples k = 0 … K (K = duration · rate) are recorded: the field
topics and the plant's truth every round(sim.rate_hz / sim.field_rate_hz) periods, the rest
every period; the summary tracks |u(t,l)| and EI u'''(t,0) every period.

`ClosedLoop.run` takes the compiled loop (`flexbeam_bringup.compiled_loop`, chunks of at most
`COMPILED_CHUNK` periods or ≈ `CHUNK_WALL_S` of wall time, messages recorded in blocks of
`RECORD_BLOCK`) by ``sim.kernels`` and `compiled_loop_used`; the Python path otherwise, for the
first sample and for any period the kernel hands back. Both give the same messages byte for
byte but the truth root wrench (equal to round-off) and the same final states
(tests/bringup/test_compiled_loop.py). A subclass that must see every period in `_sample` sets
`ClosedLoop.python_loop`.

SIGINT or SIGTERM stops the loop between two periods (compiled: between two chunks); the bag
is closed with every period simulated so far, the summary says ``interrupted``, exit code 130
or 143. Before the run (`ClosedLoop.prepare`: models built, kernels loaded or compiled) the
signals keep their default action. Sustained growth of |u(t, l)| (`flexbeam_controller.growth`,
docs/controller.md "Long runs") gives one warning on stderr and a summary line; with
``--stop-on-growth`` the run stops there (bag closed, exit code 1).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator, Mapping
import contextlib
from dataclasses import dataclass
import datetime
from pathlib import Path
import signal
import sys
import time
from types import FrameType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from flexbeam_bringup.progress import ProgressBar
from flexbeam_bringup.recording import Recorder, field_stride
from flexbeam_bringup.summary import RunSummary, SummaryTracker
from flexbeam_controller.controller import Controller
from flexbeam_controller.growth import GrowthEvent
from flexbeam_msgs_py import conversions, topics
from flexbeam_msgs_py.bag import cdr_rows
from flexbeam_msgs_py.errors import FlexbeamError
from flexbeam_msgs_py.messages import message_class
from flexbeam_msgs_py.params.overrides import add_parameter_options, parameters_from_args
from flexbeam_observer.estimate import Estimate
from flexbeam_observer.observer import Observer
from flexbeam_sim.faults import FaultPipeline, JointSample
from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled
from flexbeam_sim.plant import Plant

FloatArray = NDArray[np.float64]

#: Where bags go when ``--bag`` is not given.
DEFAULT_BAG_ROOT = Path('bags')
#: Exit codes of a run stopped by a signal (128 + signal number, as shells report them).
EXIT_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}
#: Exit code of a run stopped by ``--stop-on-growth``.
EXIT_GROWTH = 1

BeamSource = Literal['observer', 'truth']
#: Periods per call of the compiled loop (a multiple of the field stride at the defaults): the
#: stop flag and the progress bar are polled between two calls.
COMPILED_CHUNK = 100
#: Wall time [s] a compiled call may last: the periods of the next call are this over the
#: last call's wall time per period (1 for the first call), at most `COMPILED_CHUNK`, so the
#: stop flag is polled at least every ≈ 0.1 s also when each period has many sub-steps.
CHUNK_WALL_S = 0.1
#: Periods whose messages the compiled loop packs and records at once (the bag writer's cost
#: per message falls with the block: docs/performance.md, "Recording").
RECORD_BLOCK = 1000


def _rows_product(matrix: FloatArray, rows: FloatArray) -> FloatArray:
    """Return A v_k for every row v_k of ``rows`` (K, N): (K, p) for A (p, N), (K,) for A (N,)."""
    return np.asarray(np.matmul(matrix, rows[:, :, None])[..., 0])


@dataclass(frozen=True)
class TruthEstimate:
    """
    The plant's true beam state in the shape of an estimate, for (51) fed with the truth.

    t [s], true θ [rad], q [m], q̇ [m/s] and F = F(θ, u''(0), u'''(0)) by force summation [N m].
    """

    t: float
    theta: FloatArray
    q: FloatArray
    dq: FloatArray
    joint_load: FloatArray


class ClosedLoop:
    """
    Plant, observer and controller of one run, stepped in lockstep (module docstring).

    ``params`` validated (``flexbeam_msgs_py.params.schema.load_parameters``); ``beam_source``:
    the controller's F̂, q̂, q̂̇ from the observer (the paper's loop) or from the plant's true
    beam state (the comparison of docs/controller.md). The observer runs and is recorded in
    both cases.
    """

    def __init__(self, params: Mapping[str, Any], beam_source: BeamSource = 'observer') -> None:
        self.params = params
        self.plant_model = ArmBeamModel(ModelParams.from_parameters(params))
        self.design_model = ArmBeamModel(ModelParams.from_parameters(params, 'observer'))
        self.plant = Plant.from_parameters(params, self.plant_model)
        self.observer = Observer(self.design_model, params)
        self.controller = Controller(self.design_model, params)
        self.faults = FaultPipeline.from_parameters(params)
        self._measurement_faults = self.faults.params.measurement_faults_on
        self._actuation_faults = self.faults.params.actuation_faults_on
        self.beam_source = beam_source
        self.joints = tuple(params['joints'])
        self.rate_hz = float(params['sim.rate_hz'])
        self.stride = field_stride(self.rate_hz, float(params['sim.field_rate_hz']))
        self.sample_points = np.linspace(0.0, self.plant_model.l,
                                         int(params['beam.sample_points']))
        self._estimate_shapes = self.design_model.shape_matrix(self.sample_points)
        self._estimate_tip = self.design_model.modes.shape(1.0)[0]
        # Plant.truth's Φ(r_k) (the same call), for the compiled loop's field rows.
        self._truth_shapes = self.plant_model.shape_matrix(self.sample_points)
        _, theta0, _ = self.plant.measurement()
        if params['sim.no_command_torque'] == 'gravity':
            self.held = self.plant_model.G(theta0)
        else:
            self.held = np.zeros(3)
        self.estimate: Estimate | None = None
        # The torque the observer's accelerations (hence F̂) used: the effort of the
        # previous sample (of this one at the first); the controller solves the k3 loop with it.
        self._estimate_torque: FloatArray | None = None
        self._last_effort: FloatArray | None = None
        self.command = self.held.copy()
        self._runner: Any = None

    #: True: every period runs in Python, through `_sample` (for a subclass that sees each).
    python_loop = False

    def prepare(self) -> None:
        """
        Load or compile the compiled loop's kernel now if `run` takes it (else do nothing).

        Seconds when numba compiles it; `run_sil` calls this before it catches the signals,
        so that Ctrl-C interrupts it. `run` prepares what is not prepared yet. The message
        classes `_sample` builds are loaded here too (without ROS, rosbags' typestore, once
        per process), not in the timed run.
        """
        message_class(topics.JOINT_STATES.type)
        if self._runner is None and self.compiled_loop_used():
            from flexbeam_bringup import compiled_loop

            self._runner = compiled_loop.PeriodRunner(self.plant, self.observer,
                                                      self.controller, self.stride,
                                                      RECORD_BLOCK)

    def steps_for(self, duration: float) -> int:
        """Return the number K of plant steps of a run of ``duration`` [s] (duration · rate)."""
        return round(duration * self.rate_hz)

    def run(
        self,
        duration: float,
        recorder: Recorder | None = None,
        progress: ProgressBar | None = None,
        should_stop: Callable[[], bool] = lambda: False,
        on_growth: Callable[[GrowthEvent], None] | None = None,
        stop_on_growth: bool = False,
        tracker: SummaryTracker | None = None,
    ) -> RunSummary:
        """
        Run the loop for ``duration`` simulated seconds, or until ``should_stop()`` is true.

        Messages are built and serialised with or without a ``recorder``. ``should_stop`` (the
        CLI's signal flag) is polled after each sample, on the compiled loop after each chunk;
        ``on_growth`` is called once at sustained growth of |u(t, l)|, and ``stop_on_growth``
        ends the run there. A ``tracker`` given (e.g. benchmarks/long_run_stability.py) brings
        its own ``on_growth``. The summary says ``interrupted`` or ``stopped_on_growth``.
        """
        if tracker is None:
            tracker = SummaryTracker(self.controller.theta_d, on_growth)
        watched = tracker
        signalled = False

        def stop() -> bool:
            # A stop asked by should_stop (a signal) takes precedence over the growth.
            nonlocal signalled
            signalled = signalled or should_stop()
            return signalled or (stop_on_growth and watched.growth is not None)

        n_steps = self.steps_for(duration)
        start = time.perf_counter()
        if self.compiled_loop_used():
            stopped = self._run_compiled(n_steps, recorder, progress, stop, tracker)
        else:
            stopped = self._run_python(n_steps, recorder, progress, stop, tracker)
        wall = time.perf_counter() - start
        if progress is not None:
            progress.close(self.plant.t)
        on_growth_stop = stopped and not signalled
        return tracker.finish(self.controller.saturation_count, wall, signalled,
                              dropped_samples=self.faults.measurement.dropped,
                              actuator_saturation_count=self.faults.actuation.saturated,
                              stopped_on_growth=on_growth_stop)

    def compiled_loop_used(self) -> bool:
        """
        Whether `run` takes the compiled loop (`ParameterError`: compiled required, unsupported).

        It supports a run with the plant's and the observer's compiled kernels, every fault
        off, ``beam_source`` 'observer' and a law of `flexbeam_controller.compiled_law.supports`.
        """
        if self.python_loop:
            return False
        reason = None
        if self.beam_source != 'observer':
            reason = 'the controller is fed by the true beam state'
        elif self._measurement_faults or self._actuation_faults:
            reason = 'faults are on'
        else:
            from flexbeam_bringup import compiled_loop

            reason = compiled_loop.unsupported(self.plant, self.observer, self.controller)
        return compiled.use_compiled(str(self.params['sim.kernels']), reason, 'loop')

    def _run_python(self, n_steps: int, recorder: Recorder | None,
                    progress: ProgressBar | None, should_stop: Callable[[], bool],
                    tracker: SummaryTracker) -> bool:
        # The reference loop: one sample and one step per iteration; True if stopped.
        for k in range(n_steps + 1):
            self._sample(k, recorder, tracker)
            if progress is not None:
                progress.update(self.plant.t)
            if k == n_steps:
                break
            if should_stop():
                # Stopped between two periods: every simulated state has been sampled.
                return True
            self._step(tracker)
        return False

    def _step(self, tracker: SummaryTracker) -> None:
        # Step 4 of the module docstring: the plant over [t_k, t_{k+1}], then τ_k is held.
        self.plant.step(self.held)
        tracker.count_step()
        # Without actuation faults the motors apply the command (a fresh array each period).
        self.held = (self.faults.actuation.apply(self.command) if self._actuation_faults
                     else self.command)

    def _run_compiled(self, n_steps: int, recorder: Recorder | None,
                      progress: ProgressBar | None, should_stop: Callable[[], bool],
                      tracker: SummaryTracker) -> bool:
        # The same periods in chunks of compiled calls (compiled_loop.PeriodRunner); the
        # first sample, and any period the kernel hands over, by the Python path. The rows of
        # up to RECORD_BLOCK periods are kept in the runner and recorded at once (and before
        # any Python-path period, so that the messages stay in time order).
        from flexbeam_bringup import compiled_loop

        self.prepare()
        runner = self._runner
        self._sample(0, recorder, tracker)
        k = 0
        rows = 0
        # Periods the next call may run (CHUNK_WALL_S): one until a call has been timed.
        budget = 1
        try:
            while True:
                if progress is not None:
                    progress.update(self.plant.t)
                if k == n_steps:
                    return False
                if should_stop():
                    return True
                # Chunks end at multiples of COMPILED_CHUNK periods (the stop polls, whatever
                # the hand-overs before them did), or sooner when periods are costly.
                count = min(COMPILED_CHUNK - k % COMPILED_CHUNK, n_steps - k, budget)
                if rows + count > RECORD_BLOCK:
                    pending, rows = rows, 0
                    self._record_rows(runner, k - pending, pending, recorder, tracker)
                held, command = self.held.copy(), self.command.copy()
                began = time.perf_counter()
                samples, reason = runner.run(k, count, held, command, rows)
                budget = _chunk_budget(samples, time.perf_counter() - began, budget)
                self.held, self.command = held, command
                if samples:
                    rows += samples
                    k += samples
                    self._hold_rows(runner, rows)
                if reason == compiled_loop.DONE:
                    continue
                pending, rows = rows, 0
                self._record_rows(runner, k - pending, pending, recorder, tracker)
                if reason == compiled_loop.BEFORE_STEP:
                    self._step(tracker)
                else:
                    tracker.count_step()
                k += 1
                self._sample(k, recorder, tracker)
        finally:
            # Every period simulated is recorded, also when a stop or an error ends the run.
            self._record_rows(runner, k - rows, rows, recorder, tracker)

    def _hold_rows(self, runner: Any, rows: int) -> None:
        # The runner's last sample as the Python path leaves it: the effort of the last two
        # samples and the estimate (what _sample reads at the next Python-path period).
        effort = runner.joint[:rows, 6:9]
        self._estimate_torque = self._last_effort if rows == 1 else effort[rows - 2].copy()
        self._last_effort = effort[rows - 1].copy()
        self.estimate = runner.estimate_at(rows - 1)

    def _record_rows(self, runner: Any, k0: int, samples: int, recorder: Recorder | None,
                     tracker: SummaryTracker) -> None:
        # The samples k0 + 1 … k0 + samples kept in the runner's first rows: the summary and,
        # with a recorder, the messages in bulk.
        if not samples:
            return
        n = self.observer.model.n_dof
        t, tm = runner.t[:samples], runner.tm[:samples]
        joint, loads = runner.joint[:samples], runner.loads[:samples]
        estimate = runner.estimate[:samples]
        tracker.observe_many(t, joint[:, 0:3], estimate[:, 0:3], loads[:, 0], loads[:, 2],
                             stepped=True)
        if recorder is None:
            return
        commands = runner.command[:samples]
        entries = [
            (topics.JOINT_STATES, t, cdr_rows.joint_state_rows(
                t, self.joints, joint[:, 0:3], joint[:, 3:6], joint[:, 6:9])),
            (topics.ESTIMATE_JOINT_STATES, tm, cdr_rows.joint_state_rows(
                tm, self.joints, estimate[:, 0:3], estimate[:, n:n + 3])),
            (topics.EFFORT_COMMAND, t, cdr_rows.effort_command_rows(commands)),
            (topics.CLOCK_TOPIC, t, cdr_rows.clock_rows(t)),
        ]
        first = (-(k0 + 1)) % self.stride
        if first < samples:
            entries.extend(self._field_entries(runner, slice(first, samples, self.stride)))
        recorder.write_block(entries)

    def _field_entries(self, runner: Any, rows: slice) -> list[tuple[topics.Topic, FloatArray,
                                                                      Any]]:
        # The six field topics of the field-rate rows, with the products of _record_fields
        # (Plant.truth's Φ(r_k) q, the design model's shapes times q̂). Stacked matmuls: numpy
        # takes the matrix-vector product of each row, so the numbers are those of one
        # `shape @ q` per row, bit for bit (a (K, N) @ (N, p) product is not).
        m, d = self.plant_model, self.observer.model
        n, nd, length = m.n_dof, d.n_dof, m.l
        t, tm = runner.t[rows], runner.tm[rows]
        x, est, loads = runner.x[rows], runner.estimate[rows], runner.loads[rows]
        shape, est_shapes = self._truth_shapes, self._estimate_shapes
        u = _rows_product(shape, x[:, 3:n])
        u_dot = _rows_product(shape, x[:, n + 3:])
        q_hat = est[:, 3:nd]
        u_hat = _rows_product(est_shapes, q_hat)
        u_hat_dot = _rows_product(est_shapes, est[:, nd + 3:2 * nd])
        tip_hat = _rows_product(self._estimate_tip, q_hat)
        size = 2 * nd
        return [
            (topics.TRUTH_BEAM, t, cdr_rows.beam_cloud_rows(t, self.sample_points, u,
                                                            u_dot)),
            (topics.TRUTH_TIP, t, cdr_rows.tip_rows(t, length, loads[:, 0])),
            (topics.TRUTH_ROOT_WRENCH, t, cdr_rows.root_wrench_rows(t, loads[:, 1],
                                                                    loads[:, 2])),
            (topics.ESTIMATE_BEAM, tm, cdr_rows.beam_cloud_rows(tm, self.sample_points,
                                                                u_hat, u_hat_dot)),
            (topics.ESTIMATE_TIP, tm, cdr_rows.tip_rows(tm, length, tip_hat)),
            (topics.ESTIMATE_ROOT_WRENCH, tm, cdr_rows.root_wrench_rows(
                tm, est[:, size + nd], est[:, size + nd + 1])),
        ]

    def _sample(self, k: int, recorder: Recorder | None, tracker: SummaryTracker) -> None:
        # Steps 1-3 of the module docstring at t_k, and the recording of that instant. The
        # full-rate messages are the nodes' typed messages (flexbeam_msgs_py.conversions);
        # the plant's truth (accelerations, root loads,
        # field) is evaluated only at the field rate unless the controller is fed with it.
        t, theta, dtheta = self.plant.measurement()
        # With every measurement fault off the pipeline returns its inputs (copied): skip it.
        sample = (self.faults.measurement.sample(t, theta, dtheta, self.held)
                  if self._measurement_faults else JointSample(t, theta, dtheta, self.held))
        measured: conversions.JointSample | None = None
        if sample is not None:
            msg = conversions.joint_state_msg(sample.t, self.joints, sample.position,
                                              sample.velocity, sample.effort)
            if recorder is not None:
                recorder.write(topics.JOINT_STATES, sample.t, msg)
            # The observer reads what a subscriber would: the arrays read from the message.
            measured = conversions.joint_state_arrays(msg, self.joints)
            effort = measured.effort if measured.effort is not None else self.held
            self.estimate = self.observer.update(measured.t, measured.position,
                                                 measured.velocity, effort)
            self._estimate_torque = effort if self._last_effort is None else self._last_effort
            self._last_effort = effort
            if recorder is not None:
                recorder.write(topics.ESTIMATE_JOINT_STATES, measured.t,
                               conversions.joint_state_msg(measured.t, self.joints,
                                                           self.estimate.theta,
                                                           self.estimate.dtheta))
        at_field = k % self.stride == 0
        truth = (self.plant.truth(self.sample_points)
                 if at_field or self.beam_source == 'truth' else None)
        if self.estimate is not None and measured is not None:
            velocity = measured.velocity if measured.velocity is not None else \
                self.estimate.dtheta
            if truth is None or self.beam_source == 'observer':
                beam: Estimate | TruthEstimate = self.estimate
                used = self._estimate_torque
            else:
                beam = self._truth_estimate(t, theta, truth.root_moment, truth.root_shear)
                used = self.plant.tau
            self.command = self.controller.torque(beam, measured.position, velocity, t=t,
                                                  estimate_torque=used)
        if recorder is not None:
            recorder.write(topics.EFFORT_COMMAND, t,
                           conversions.effort_command_msg(self.command))
            recorder.write(topics.CLOCK_TOPIC, t, conversions.clock_msg(t))
            if recorder.truth_joint_states:
                recorder.write_truth_joint_state(t, theta, dtheta, self.held)
            if truth is not None and at_field:
                self._record_fields(recorder, t, truth)
        theta_hat = None if self.estimate is None else self.estimate.theta
        if truth is None:
            # u(t, l) and EI u'''(t, 0) every period from the plant's cheap calls.
            tracker.observe(t, theta, theta_hat, self.plant.tip_deflection(),
                            self.plant.root_loads()[1])
        else:
            tracker.observe(t, theta, theta_hat, truth.tip, truth.root_shear)

    def _truth_estimate(self, t: float, theta: FloatArray, moment: float,
                        shear: float) -> TruthEstimate:
        m, x = self.plant_model, self.plant.state
        n = m.n_dof
        load = m.F(theta, moment / m.EI, shear / m.EI)
        return TruthEstimate(t=t, theta=theta, q=x[3:n].copy(), dq=x[n + 3:].copy(),
                             joint_load=load)

    def _record_fields(self, recorder: Recorder, t: float, truth: Any) -> None:
        length = self.plant_model.l
        recorder.write(topics.TRUTH_BEAM, t, conversions.beam_cloud_msg(
            t, self.sample_points, truth.u, truth.u_dot))
        recorder.write(topics.TRUTH_TIP, t, conversions.tip_msg(t, length, truth.tip))
        recorder.write(topics.TRUTH_ROOT_WRENCH, t, conversions.root_wrench_msg(
            t, truth.root_moment, truth.root_shear))
        est = self.estimate
        if est is None:
            return
        # û = Φ(r_k) q̂ and û(t, l) = Σ φ_j(1) q̂_j (Estimate.deflection, .tip_deflection) with
        # the design model's shapes evaluated once: the same products, the same numbers.
        recorder.write(topics.ESTIMATE_BEAM, est.t, conversions.beam_cloud_msg(
            est.t, self.sample_points, self._estimate_shapes @ est.q,
            self._estimate_shapes @ est.dq))
        recorder.write(topics.ESTIMATE_TIP, est.t, conversions.tip_msg(
            est.t, length, float(self._estimate_tip @ est.q)))
        recorder.write(topics.ESTIMATE_ROOT_WRENCH, est.t, conversions.root_wrench_msg(
            est.t, est.root_moment, est.root_shear))


def _chunk_budget(periods: int, wall: float, budget: int) -> int:
    # Periods of CHUNK_WALL_S at the wall time per period of the last call (kept if it ran
    # none), between 1 and COMPILED_CHUNK.
    if periods <= 0 or not wall > 0.0:
        return budget
    return max(1, min(COMPILED_CHUNK, int(CHUNK_WALL_S * periods / wall)))


def default_bag_path(now: datetime.datetime | None = None) -> Path:
    """Return ``bags/sil_YYYY_MM_DD-HH_MM_SS`` (UTC), rosbag2's default naming pattern."""
    now = now or datetime.datetime.now(datetime.UTC)
    return DEFAULT_BAG_ROOT / now.strftime('sil_%Y_%m_%d-%H_%M_%S')


class _StopFlag:
    """Set by SIGINT/SIGTERM; the loop polls it between two periods."""

    def __init__(self) -> None:
        self.signal: signal.Signals | None = None

    def __call__(self) -> bool:
        return self.signal is not None

    def handle(self, signum: int, frame: FrameType | None) -> None:
        self.signal = signal.Signals(signum)


@contextlib.contextmanager
def _signals_stop(flag: _StopFlag) -> Iterator[None]:
    previous = {sig: signal.signal(sig, flag.handle) for sig in EXIT_CODES}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _duration(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float('nan')
    if not value > 0.0 or value == float('inf'):
        msg = f'must be a positive number of seconds, got {text!r}'
        raise argparse.ArgumentTypeError(msg)
    return value


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add ``sil`` to the ``flexbeam`` dispatcher."""
    parser = subparsers.add_parser(
        'sil', help='run plant, observer and controller in lockstep and record a bag',
        description='Run the closed loop (plant → observer → controller → plant) in one '
                    'process and record every contract topic to a rosbag2 bag (MCAP, zstd).')
    add_parameter_options(parser)
    parser.add_argument('--duration', type=_duration, default=10.0, metavar='S',
                        help='simulated time [s] (default 10, the paper scenario)')
    bag = parser.add_mutually_exclusive_group()
    bag.add_argument('--bag', type=Path, default=None, metavar='DIR',
                     help='bag directory (default bags/sil_<UTC date-time>)')
    bag.add_argument('--no-bag', action='store_true', help='record nothing')
    parser.add_argument('--overwrite', action='store_true',
                        help='replace an existing bag directory')
    parser.add_argument('--summary-json', type=Path, default=None, metavar='FILE',
                        help='also write the summary as JSON to FILE')
    parser.add_argument('--no-progress', action='store_true',
                        help='no progress bar (it is drawn only on a terminal anyway)')
    parser.add_argument('--plots', type=Path, default=None, metavar='DIR',
                        help="write the paper's figures of the bag to DIR (needs matplotlib)")
    parser.add_argument('--stop-on-growth', action='store_true',
                        help='stop the run (exit code 1) when sustained growth of the tip '
                             'deflection is detected; by default it is only reported')
    parser.set_defaults(func=run_sil)


def run_sil(args: argparse.Namespace) -> int:
    """
    Run ``flexbeam sil`` with the options of :func:`register`; return the exit code.

    0; 130/143 when interrupted; 1 when ``--stop-on-growth`` stopped it.
    """
    if args.plots is not None and args.no_bag:
        # The figures are drawn from the bag: without one there is nothing to draw.
        raise FlexbeamError('--plots DIR draws the figures from the bag; it cannot be used '
                            'with --no-bag')
    params = parameters_from_args(args)
    if args.plots is not None:
        from flexbeam_observer.figures import require_matplotlib

        require_matplotlib()
    # Models built and kernels compiled under the default signal actions (module docstring):
    # Ctrl-C interrupts them at once; nothing is recorded yet.
    loop = ClosedLoop(params)
    loop.prepare()
    flag = _StopFlag()
    recorder = None
    # Signals caught from here on: one arriving while the bag is opened stops the run after
    # its first sample, with the bag closed.
    with _signals_stop(flag):
        try:
            if not args.no_bag:
                path = args.bag if args.bag is not None else default_bag_path()
                recorder = Recorder(path, overwrite=args.overwrite, joints=loop.joints,
                                    parameters_yaml=params.to_ros_yaml(),
                                    truth_joint_states=loop.faults.params.measurement_faults_on)
            progress = ProgressBar(args.duration, enabled=not args.no_progress)

            def warn(event: GrowthEvent) -> None:
                # On its own line, also when the progress bar is drawn on stderr.
                start = '\n' if progress.active else ''
                print(f'{start}flexbeam sil: warning: {event.message("|u(t,l)|", "m")}',
                      file=sys.stderr, flush=True)

            summary = loop.run(args.duration, recorder, progress, should_stop=flag,
                               on_growth=warn, stop_on_growth=args.stop_on_growth)
        finally:
            if recorder is not None:
                recorder.close()
    print(summary.table(), end='')
    if recorder is not None:
        print(f'bag: {recorder.path}')
    if args.summary_json is not None:
        args.summary_json.write_text(summary.to_json(), encoding='utf-8')
    if args.plots is not None and recorder is not None:
        from flexbeam_observer.figures import write_bag_figures

        for figure in write_bag_figures(recorder.path, args.plots):
            print(f'figure: {figure}')
    sys.stdout.flush()
    if flag.signal is not None:
        return EXIT_CODES[flag.signal]
    return EXIT_GROWTH if summary.stopped_on_growth else 0
