"""Offline evaluation of the observer (eqs. 22-25) on a recorded run (docs/evaluation.md).

The recorded /joint_states (θ, θ̇, τ) go through the same `Observer` the node and ``flexbeam sil``
run, built from the evaluation's parameters; θ̂, dθ̂/dt, û(t,r), û(t,l), EI û''(t,0), EI û'''(t,0)
are compared with the run's reference: the simulator's truth topics or a wrist force/torque
sensor (root loads only). θ̃ uses the true joint states when recorded, else the measured ones.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
import itertools
from typing import Any
import unicodedata

import numpy as np
from numpy.typing import NDArray

from flexbeam_msgs_py.errors import BagError
from flexbeam_observer.bag_series import ESTIMATE_CONTROL, OnlineStart
from flexbeam_observer.metrics import ErrorMetrics, beam_rms, error_metrics
from flexbeam_observer.observer import Observer
from flexbeam_observer.series import (
    BeamSeries,
    JointSeries,
    RunSeries,
    TimeSeries,
    WrenchSeries,
    beam_error,
)
from flexbeam_sim.model import ArmBeamModel, ModelParams

ProgressCallback = Callable[[float], None]
"""Called with the simulated time reached [s] while the observer runs."""


@dataclass(frozen=True)
class Evaluation:
    """Result of one offline evaluation, and `as_dict` for JSON.

    ``reference``: ``'simulator'``, ``'force/torque sensor'`` or ``'none'``; ``series``: the run
    with the offline estimates; ``online_difference``: the largest |offline − online| per
    estimate; ``start``: how the offline observer started and why it cannot match the online one.
    """

    reference: str
    metrics: tuple[ErrorMetrics, ...]
    series: RunSeries
    online_difference: dict[str, float]
    velocity_estimated: bool
    start: str = ''
    started_online: bool = False

    def as_dict(self) -> dict[str, Any]:
        """Return the evaluation as a JSON-ready dict."""
        return {
            'reference': self.reference,
            'duration_s': self.series.duration,
            'joint_samples': int(self.series.joints.t.size),
            'velocity_estimated': self.velocity_estimated,
            'metrics': {m.name: m.as_dict() for m in self.metrics},
            'online_offline_max_difference': self.online_difference,
            'offline_start': 'online estimate' if self.started_online else 'fresh',
            'offline_start_note': self.start,
        }


def torque_inputs(series: RunSeries, source: str) -> NDArray[np.float64]:
    """Return the τ_k [N m] (n, 3) given to the observer with each joint sample k.

    ``source`` ``effort``: the sample's own effort; ``command``: the last command stamped before
    it (zero before the first). BagError if the source is not in the bag.
    """
    joints = series.joints
    if source == 'effort':
        if joints.effort is None:
            msg = ('observer.torque_source is effort but /joint_states carries no effort; '
                   'use -p observer.torque_source:=command')
            raise BagError(msg)
        return joints.effort
    if series.command is None:
        msg = ('observer.torque_source is command but the bag has no torque command topic; '
               'use -p observer.torque_source:=effort')
        raise BagError(msg)
    index = np.searchsorted(series.command.t, joints.t, side='left') - 1
    torque = np.zeros((joints.t.size, 3))
    known = index >= 0
    torque[known] = series.command.values[index[known]]
    return torque


def field_times(series: RunSeries) -> NDArray[np.float64]:
    """Stamps [s] of the offline beam estimate: the bag's beam topics', else every joint sample."""
    recorded = _recorded_beam(series)
    return series.joints.t if recorded is None else recorded.t


def _recorded_beam(series: RunSeries) -> BeamSeries | None:
    return series.truth_beam if series.truth_beam is not None else series.estimate_beam


def run_observer(
    series: RunSeries,
    params: Mapping[str, Any],
    sample_points: NDArray[np.float64] | None = None,
    progress: ProgressCallback | None = None,
    restarts: Sequence[int] = (),
    start: OnlineStart | None = None,
) -> RunSeries:
    """Run the observer over the recorded joint states and return its estimates.

    The observer reads its own ``observer.*`` parameters and model mirrors. ``sample_points``:
    the r_k of û(t,r_k) [m] (default the bag's beam topics', else ``beam.sample_points`` over the
    observer's beam); ``progress`` gets the simulated time reached [s]; at the joint samples in
    ``restarts`` (`bag_series.BagContents.restarts`) it restarts from the measurement as the node
    does (θ̂ = θ, dθ̂/dt = θ̇, û = 0). With ``start`` (``start.index`` must be 0) sample 0 is that
    online estimate and state (its root loads from the bag's online root wrench at that stamp,
    else the fields begin at the next field stamp); without, eqs. 22-25 start at sample 0.
    Returns ``series`` with every estimate replaced: joints at every joint sample, beam, tip
    and root wrench at :func:`field_times`.
    """
    model_params = ModelParams.from_parameters(params, scope='observer')
    model = ArmBeamModel(model_params)
    observer = Observer(model, params)
    joints = series.joints
    torque = torque_inputs(series, str(params['observer.torque_source']))
    recorded = _recorded_beam(series)
    if sample_points is not None:
        r = np.asarray(sample_points, dtype=np.float64)
    else:
        r = (np.linspace(0.0, model_params.beam_length, int(params['beam.sample_points']))
             if recorded is None else recorded.r)
    if start is not None and start.index != 0:
        msg = f'run_observer starts at sample 0, the online start is at sample {start.index}'
        raise ValueError(msg)
    # Φ(r) and φ(1) once, for the products of Estimate.deflection / .tip_deflection.
    shapes = model.shape_matrix(np.atleast_1d(np.asarray(r, dtype=float)))
    tip_row = model.modes.shape(1.0)[0]
    wanted = field_times(series)
    first_loads = None if start is None else _loads_at(series.estimate_wrench, joints.t[0])
    if start is not None and first_loads is None:
        # The online root loads at the start sample are not in the bag (they need the torque
        # held before it): the field estimates begin at the next field stamp.
        wanted = wanted[wanted > joints.t[0]]
    n = joints.t.size
    theta_hat = np.empty((n, 3))
    dtheta_hat = np.empty((n, 3))
    # Each field stamp equals one joint stamp in a bag of the contract; a field stamp between
    # joint samples takes the estimate of the last joint sample at or before it.
    field_index = np.clip(np.searchsorted(joints.t, wanted, side='right') - 1, 0, n - 1)
    at_field = np.zeros(n, dtype=bool)
    at_field[field_index] = True
    # The whole run in one update_many call, or in 50 batches so that a progress display moves.
    bounds = [0, n] if progress is None else np.linspace(0, n, 51).astype(int).tolist()
    beam = []
    if start is not None:
        # Sample 0 is the online estimate; the updates begin with sample 1.
        e = start.estimate
        observer.reset(float(joints.t[0]), start.state, joints.position[0],
                       None if joints.velocity is None else joints.velocity[0], torque[0])
        theta_hat[0], dtheta_hat[0] = e.theta, e.dtheta
        if at_field[0] and first_loads is not None:
            beam.append((np.zeros(1, dtype=np.intp), e.q[None, :], e.dq[None, :],
                         np.array([first_loads[0]]), np.array([first_loads[1]])))
        bounds = [max(1, k) for k in bounds]
    for begin, stop in itertools.pairwise(bounds):
        if stop <= begin:
            continue
        batch = observer.update_many(
            joints.t[begin:stop],
            joints.position[begin:stop],
            None if joints.velocity is None else joints.velocity[begin:stop],
            torque[begin:stop],
            restarts=[k - begin for k in restarts if begin <= k < stop],
            field_mask=at_field[begin:stop],
        )
        theta_hat[begin:stop] = batch.theta
        dtheta_hat[begin:stop] = batch.dtheta
        beam.append((batch.field_index + begin, batch.q, batch.dq, batch.root_moment,
                     batch.root_shear))
        if progress is not None:
            progress(float(joints.t[stop - 1] - joints.t[0]))
    if progress is not None:
        progress(series.duration)
    index, q, dq, moment, shear = (np.concatenate(parts) for parts in zip(*beam, strict=True))
    # Φ(r) q̂ per row by a stacked matmul: the numbers of `shapes @ row`, which the runner
    # records (one (M, N) @ (N, p) product would differ at round-off).
    u_rows = _row_products(shapes, q)
    u_dot_rows = _row_products(shapes, dq)
    tip_rows = _row_products(tip_row[None, :], q)[:, 0]
    # The restart state: û = 0 and no root loads, as Observer.restart leaves it.
    restart_rows = np.isin(index, np.asarray(restarts, dtype=np.intp))
    for values in (u_rows, u_dot_rows, tip_rows, moment, shear):
        values[restart_rows] = 0.0
    row = np.searchsorted(index, field_index)
    u, u_dot, tip = u_rows[row], u_dot_rows[row], tip_rows[row]
    return replace(
        series,
        estimate_joints=JointSeries(joints.t, theta_hat, dtheta_hat, None),
        estimate_beam=BeamSeries(wanted, r, u, u_dot),
        estimate_tip=TimeSeries(wanted, tip),
        estimate_wrench=WrenchSeries(wanted, moment[row], shear[row]),
    )


def _input_differences(joint_t: NDArray[np.float64], estimate: JointSeries | None,
                       since: float) -> str:
    # Why an observer started from the online estimate still differs from it: the joint
    # samples from ``since`` on that one side has and the other not (to the shorter's end).
    if estimate is None or not estimate.t.size:
        return ''
    end = min(joint_t[-1], estimate.t[-1])
    ours = joint_t[(joint_t >= since) & (joint_t <= end)]
    theirs = estimate.t[(estimate.t >= since) & (estimate.t <= end)]
    unanswered = np.setdiff1d(ours, theirs).size
    unrecorded = np.setdiff1d(theirs, ours).size
    text = ''
    if unanswered:
        text += (f"; offline vs online: {unanswered} of the bag's {ours.size} joint samples "
                 f'have no online estimate (the online observer did not get them, or '
                 f'restarted there, or the recorder lost the estimate): where it did not get '
                 f"them, its inputs differ from the bag's")
    if unrecorded:
        text += (f'; offline vs online: the bag lacks {unrecorded} joint samples the online '
                 f'observer answered (the recorder lost them)')
    return text


def _loads_at(wrench: WrenchSeries | None, t: float) -> tuple[float, float] | None:
    # (EI û''(t,0), EI û'''(t,0)) of the online root wrench stamped t, None if it has none.
    if wrench is None:
        return None
    hit = np.flatnonzero(wrench.t == t)
    return None if not hit.size else (float(wrench.moment[hit[0]]), float(wrench.shear[hit[0]]))


def _row_products(matrix: NDArray[np.float64], rows: NDArray[np.float64]) -> NDArray[np.float64]:
    """``matrix @ rows[k]`` for every row k, shape (M, p), the numbers of one call per row."""
    products: NDArray[np.float64] = np.matmul(matrix, rows[:, :, None])[:, :, 0]
    return products


def reference_kind(series: RunSeries) -> str:
    """Which reference the run holds: ``'simulator'``, ``'force/torque sensor'`` or ``'none'``."""
    if series.truth_beam is not None or series.truth_tip is not None:
        return 'simulator'
    if series.truth_wrench is not None:
        return 'force/torque sensor'
    return 'none'


def compare(series: RunSeries) -> tuple[ErrorMetrics, ...]:
    """Metrics of the series' estimates (online, or offline from :func:`run_observer`).

    θ̃, dθ̃/dt, then with a reference ũ(t,l), EI ũ''(t,0), EI ũ'''(t,0) and ‖ũ(t,·)‖/√l at the
    reference's stamps, the estimate interpolated linearly in time (exact at shared stamps).
    """
    out: list[ErrorMetrics] = []
    estimate = series.estimate_joints
    if estimate is None:
        return ()
    # The true error in a clean simulation, the residual on a robot.
    reference = series.truth_joints if series.truth_joints is not None else series.joints
    theta_hat = _interp_rows(reference.t, estimate.t, estimate.position)
    out.append(error_metrics('θ̃ = θ̂ − θ', 'rad', reference.t, theta_hat - reference.position))
    if reference.velocity is not None and estimate.velocity is not None:
        dtheta_hat = _interp_rows(reference.t, estimate.t, estimate.velocity)
        out.append(error_metrics('dθ̃/dt', 'rad/s', reference.t, dtheta_hat - reference.velocity))
    truth_tip = series.truth_tip
    if truth_tip is None and series.truth_beam is not None:
        truth_tip = TimeSeries(series.truth_beam.t, series.truth_beam.u[:, -1])
    if truth_tip is not None and series.estimate_tip is not None:
        hat = np.interp(truth_tip.t, series.estimate_tip.t, series.estimate_tip.values)
        out.append(error_metrics('ũ(t,l)', 'm', truth_tip.t, hat - truth_tip.values))
    wrench, wrench_hat = series.truth_wrench, series.estimate_wrench
    if wrench is not None and wrench_hat is not None:
        moment = np.interp(wrench.t, wrench_hat.t, wrench_hat.moment)
        shear = np.interp(wrench.t, wrench_hat.t, wrench_hat.shear)
        out.append(error_metrics("EI ũ''(t,0)", 'N m', wrench.t, moment - wrench.moment))
        out.append(error_metrics("EI ũ'''(t,0)", 'N', wrench.t, shear - wrench.shear))
    if series.truth_beam is not None and series.estimate_beam is not None:
        field = beam_rms(series.truth_beam.r, beam_error(series.truth_beam, series.estimate_beam))
        out.append(error_metrics('‖ũ(t,·)‖/√l', 'm', series.truth_beam.t, field))
    return tuple(out)


def _interp_rows(
    t: NDArray[np.float64], tp: NDArray[np.float64], values: NDArray[np.float64]
) -> NDArray[np.float64]:
    if tp.shape == t.shape and np.array_equal(tp, t):
        return values
    return np.column_stack([np.interp(t, tp, values[:, i]) for i in range(values.shape[1])])


def online_difference(online: RunSeries, offline: RunSeries) -> dict[str, float]:
    """Largest |offline − online| per estimate at shared stamps (round-off for one `Observer`)."""
    out: dict[str, float] = {}
    pairs: Sequence[tuple[str, Any, Any, Callable[[Any], NDArray[np.float64]]]] = (
        ('θ̂ [rad]', online.estimate_joints, offline.estimate_joints, lambda s: s.position),
        ('dθ̂/dt [rad/s]', online.estimate_joints, offline.estimate_joints, lambda s: s.velocity),
        ('û(t,r) [m]', online.estimate_beam, offline.estimate_beam, lambda s: s.u),
        ('∂û/∂t(t,r) [m/s]', online.estimate_beam, offline.estimate_beam, lambda s: s.u_dot),
        ('û(t,l) [m]', online.estimate_tip, offline.estimate_tip, lambda s: s.values),
        ("EI û''(t,0) [N m]", online.estimate_wrench, offline.estimate_wrench, lambda s: s.moment),
        ("EI û'''(t,0) [N]", online.estimate_wrench, offline.estimate_wrench, lambda s: s.shear),
    )
    for name, a, b, get in pairs:
        if a is None or b is None or get(a) is None or get(b) is None:
            continue
        va = np.asarray(get(a))
        vb = np.asarray(get(b))
        ia: NDArray[np.intp] | slice
        ib: NDArray[np.intp] | slice
        if a.t.shape == b.t.shape and np.array_equal(a.t, b.t):
            # The same stamps (a clean bag: every sample on both sides): no search needed.
            ia = ib = slice(None)
            shared = a.t.size
        else:
            # Not assumed unique: two observers publishing (or a repeated stamp) give an
            # estimate topic its stamps twice; the first of each is compared.
            common, ia, ib = np.intersect1d(a.t, b.t, return_indices=True)
            shared = common.size
        if shared == 0 or va.shape[1:] != vb.shape[1:]:
            continue
        out[name] = float(np.max(np.abs(vb[ib] - va[ia])))
    return out


def evaluate(
    series: RunSeries,
    params: Mapping[str, Any],
    progress: ProgressCallback | None = None,
    restarts: Sequence[int] = (),
    online_start: OnlineStart | None = None,
) -> Evaluation:
    """Run the observer offline on a recorded run and compare it with the run's reference.

    With ``online_start`` (`bag_series.BagContents.online_start`) it starts from that online
    estimate, leaving out the samples before, so that the two compare like with like.
    """
    model = ModelParams.from_parameters(params, scope='observer')
    start, note = _start(series, params, model.modes, online_start)
    if start is not None and start.index:
        t0 = float(series.joints.t[start.index])
        restarts = [k - start.index for k in restarts if k > start.index]
        series = series.since(t0)
        start = OnlineStart(0, start.estimate)
    offline = run_observer(series, params, progress=progress, restarts=restarts, start=start)
    return Evaluation(
        reference=reference_kind(series),
        metrics=compare(offline),
        series=offline,
        online_difference=online_difference(series, offline),
        velocity_estimated=series.joints.velocity is None,
        start=note,
        started_online=start is not None,
    )


def _start(series: RunSeries, params: Mapping[str, Any], n_modes: int,
           online: OnlineStart | None) -> tuple[OnlineStart | None, str]:
    # The online start to use (None: fresh) and the line that says how the offline observer
    # started, or why it differs from the online one (empty: nothing to say).
    joints = series.joints
    if online is not None:
        t = float(joints.t[online.index])
        modes = online.estimate.q.size
        if modes != n_modes:
            return None, (f'offline vs online: the online estimate ({ESTIMATE_CONTROL}) has '
                          f'{modes} beam modes, the offline observer beam.modes = {n_modes}: '
                          f'started afresh at the first sample, t = {joints.t[0]:.6f} s')
        note = f'offline observer started from the online estimate at t = {t:.6f} s'
        if online.index:
            note += (f' ({ESTIMATE_CONTROL}); the {online.index} joint samples before it, '
                     f'without an online estimate, are left out')
        if joints.velocity is None:
            note += ("; the bag has no joint velocities and the velocity filter's state is not "
                     'in it: the offline filter starts at rest there, so θ̇ and the '
                     'estimates differ from the online ones until it settles')
        return online, note + _input_differences(joints.t, series.estimate_joints, t)
    estimate = series.estimate_joints
    if estimate is None or not estimate.t.size:
        return None, ''
    # A fresh start matches the online observer only if that one started at this sample too
    # (its estimate there is the initial condition θ̂ = θ + observer.initial_offset).
    fresh = joints.position[0] + np.asarray(params['observer.initial_offset'], dtype=float)
    if estimate.t[0] == joints.t[0] and np.allclose(estimate.position[0], fresh,
                                                    rtol=0.0, atol=1e-12):
        return None, ''
    return None, (f"offline vs online: the offline observer starts afresh at the bag's first "
                  f'sample, t = {joints.t[0]:.6f} s, where the online one had been running '
                  f'(the recording started late), and the bag has no {ESTIMATE_CONTROL} '
                  f'to start from')


def display_width(text: str) -> int:
    """Terminal columns of ``text``: combining marks (the hat of θ̂, the tilde of θ̃) take none."""
    return sum(0 if unicodedata.combining(char) else 1 for char in text)


def text_table(rows: Sequence[Sequence[str]]) -> list[str]:
    """Left-aligned columns, two spaces apart, a rule under the first row."""
    widths = [max(display_width(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = [
        '  '.join(
            cell + ' ' * (w - display_width(cell)) for cell, w in zip(row, widths, strict=True)
        ).rstrip()
        for row in rows
    ]
    lines.insert(1, '  '.join('-' * w for w in widths))
    return lines


def format_table(evaluation: Evaluation) -> str:
    """Format the metrics as a plain-text table for the terminal."""
    rows = [('quantity', 'unit', 'RMS', 'max', 'final', 't 5% [s]', 't 1% [s]')]
    rows += [(m.name, m.unit, f'{m.rms:.3e}', f'{m.max:.3e}', f'{m.final:.3e}',
              _time(m.t_5pct), _time(m.t_1pct)) for m in evaluation.metrics]
    lines = text_table(rows)
    notes = [(f'reference: {evaluation.reference}; {evaluation.series.joints.t.size} joint '
              f'samples over {evaluation.series.duration:.3f} s; settling times are to 5 % / '
              f'1 % of the peak error')]
    if evaluation.reference != 'simulator' and evaluation.series.truth_joints is None:
        notes.append('θ̃ and dθ̃/dt are measurement residuals (estimate − measured joint state)')
    if evaluation.velocity_estimated:
        notes.append('the bag has no joint velocities: the observer estimated θ̇ itself')
    if evaluation.online_difference:
        worst = max(evaluation.online_difference.values())
        notes.append(f'offline vs online estimates in the bag: max difference {worst:.2e}')
    if evaluation.start:
        notes.append(evaluation.start)
    return '\n'.join(lines + notes)


def _time(value: float | None) -> str:
    return 'not reached' if value is None else f'{value:.3f}'
