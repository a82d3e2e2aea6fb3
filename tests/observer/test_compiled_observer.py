"""The optional compiled observer update gives the numbers of the numpy path.

The numpy path (``FLEXBEAM_COMPILED=0``, or no numba) is the reference: J from
``ArmBeamModel.generalized_forces`` / ``force_jacobian`` and a dense solve, the step by
``scipy.linalg.expm`` of the augmented matrix, the estimate from ``accelerations`` and
``root_loads``. The kernel (``flexbeam_sim.model.compiled_observer``) evaluates the same terms
in compiled scalar code and the exponential by a Taylor action; they agree to round-off.
"""

from pathlib import Path

import numpy as np
from observer_scenario import parameters
import pytest
from scipy.linalg import expm

from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.conversions import joint_state_arrays
from flexbeam_msgs_py.errors import MessageError
from flexbeam_msgs_py.topics import JOINT_NAMES
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams, compiled
from flexbeam_sim.model.compiled_observer import update_kernel

pytest.importorskip('numba')
pytestmark = pytest.mark.skipif(
    not compiled.available(), reason='compiled kernel switched off (FLEXBEAM_COMPILED=0)'
)

PAPER_BAG = Path(__file__).resolve().parents[2] / 'bags' / 'paper'

CASES = {
    'paper': (),
    'injected': ('observer.variant:=injected',),
    'N = 3': ('beam.modes:=3',),
    'N = 16': ('beam.modes:=16',),
    'weight and damping': ('model.beam_weight:=true', 'beam.damping_ratio:=0.01'),
    'injected, weight': ('observer.variant:=injected', 'model.beam_weight:=true'),
    # Above 12 modes the products take the mode columns in lifted form.
    'N = 16, weight and damping': (
        'beam.modes:=16',
        'model.beam_weight:=true',
        'beam.damping_ratio:=0.01',
    ),
    'N = 16, injected, weight': (
        'beam.modes:=16',
        'observer.variant:=injected',
        'model.beam_weight:=true',
    ),
}


@pytest.fixture(scope='module')
def samples() -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """The first 1001 recorded /joint_states of bags/paper (t, θ, θ̇, effort)."""
    out = []
    with BagReader(PAPER_BAG) as reader:
        for _topic, _t_ns, msg in reader.messages(['/joint_states']):
            sample = joint_state_arrays(msg, JOINT_NAMES)
            assert sample.velocity is not None
            assert sample.effort is not None
            out.append((sample.t, sample.position, sample.velocity, sample.effort))
            if len(out) == 1001:
                break
    return out


def _pair(*overrides: str) -> tuple[Observer, Observer]:
    params = parameters(*overrides)
    model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    fast, reference = Observer(model, params), Observer(model, params)
    reference._kernel = None
    assert fast._kernel is not None
    return fast, reference


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize('overrides', CASES.values(), ids=CASES.keys())
def test_compiled_update_equals_the_numpy_path_over_1000_updates(samples, overrides) -> None:
    fast, reference = _pair(*overrides)
    runs: tuple[list[np.ndarray], list[np.ndarray]] = ([], [])
    for t, theta, dtheta, tau in samples:
        for run, observer in zip(runs, (fast, reference), strict=True):
            e = observer.update(t, theta, dtheta, tau)
            assert e.t == t
            assert not e.velocity_estimated
            run.append(
                np.concatenate(
                    (e.state, e.ddtheta, e.ddq, [e.root_moment, e.root_shear], e.joint_load)
                )
            )
    a, b = np.array(runs[0]), np.array(runs[1])
    # Each quantity relative to its largest value over the run (the loads cross zero).
    worst = (np.abs(a - b).max(axis=0) / np.abs(b).max(axis=0)).max()
    # Measured: ≤ 8e-16 on the final state; every output ≤ 4.6e-12 (N = 8), 9.6e-11 (N = 16;
    # 2.0e-12 with weight and damping, 2.8e-12 injected with weight).
    assert _relative(fast.state, reference.state) <= 1e-9
    assert worst <= 1e-9


def test_position_only_and_printed_sign(samples) -> None:
    # Position-only input (the velocity filter feeds θ̇) and the diverging printed sign,
    # whose right-hand side column dominates the exponential's norm after ~0.07 s.
    for overrides, velocity in (((), False), (('observer.injection_sign:=printed',), True)):
        fast, reference = _pair(*overrides)
        for t, theta, dtheta, tau in samples[:151]:
            rate = dtheta if velocity else None
            a = fast.update(t, theta, rate, tau)
            b = reference.update(t, theta, rate, tau)
            assert _relative(a.state, b.state) <= 1e-9
            assert a.velocity_estimated is (not velocity)
    assert np.abs(reference.state).max() > 1e3  # it did diverge


@pytest.mark.parametrize('modes', [4, 8, 16, 32])
@pytest.mark.parametrize('variant', ['paper', 'injected'])
def test_one_step_equals_scipy_expm(modes: int, variant: str, rng: np.random.Generator) -> None:
    # One exponential step from random states against x̂ + [expm(B)]_{:, last} built from the
    # numpy Jacobian, B = [[hJ, hg], [0, 0]]; non-uniform h up to 10 ms (ω h = 35 at N = 8).
    fast, reference = _pair(f'beam.modes:={modes}', f'observer.variant:={variant}')
    n = fast.model.n_dof
    worst = 0.0
    for h in (2.5e-4, 1e-3, 1e-2):
        for _ in range(3):
            x = np.concatenate(
                (
                    rng.uniform(-np.pi, np.pi, 3),
                    0.01 * rng.normal(size=n - 3),
                    rng.normal(size=3),
                    0.1 * rng.normal(size=n - 3),
                )
            )
            theta0, theta1 = x[:3] + 0.05 * rng.normal(size=3), x[:3] + 0.05 * rng.normal(size=3)
            dtheta0, dtheta1 = x[n : n + 3] + rng.normal(size=3), rng.normal(size=3)
            tau0 = 20.0 * rng.normal(size=3)
            fast.reset(0.0, x, theta0, dtheta0, tau0)
            fast.update(h, theta1, dtheta1, np.zeros(3))
            jac, g0 = reference._jacobian(
                x, 0.5 * (theta0 + theta1), 0.5 * (dtheta0 + dtheta1), tau0
            )
            augmented = np.zeros((2 * n + 1, 2 * n + 1))
            augmented[:-1, :-1] = h * jac
            augmented[:-1, -1] = h * g0
            step = expm(augmented)[:-1, -1]
            worst = max(worst, _relative(fast.state - x, step))
    # Measured: 2.0e-15 (N = 4) to 7.0e-13 (N = 32) (the session-2 kernel: 2.7e-15 to
    # 7.3e-13): the exponential's conditioning on the round-off differences of J (Schur vs
    # dense solve) and the Taylor sums.
    assert worst <= 1e-12


def test_a_long_interval_takes_the_numpy_path(samples) -> None:
    # Beyond 0.1 s the Taylor products would grow with h; the numpy path takes that step (the
    # same code in both observers: equal bit for bit), the kernel the next 1 ms one.
    fast, reference = _pair()
    (t0, *first), (t1, *second), (_, *third) = samples[:3]
    for observer in (fast, reference):
        observer.update(t0, *first)
        observer.update(t1 + 5.0, *second)
    np.testing.assert_array_equal(fast.state, reference.state)
    for observer in (fast, reference):
        observer.update(t1 + 5.001, *third)
    assert _relative(fast.state, reference.state) <= 1e-9


def test_kernel_is_optional(monkeypatch: pytest.MonkeyPatch) -> None:
    params = parameters()
    model = ArmBeamModel(ModelParams.from_parameters(params))
    monkeypatch.setenv('FLEXBEAM_COMPILED', '0')
    assert Observer(model, params)._kernel is None
    monkeypatch.delenv('FLEXBEAM_COMPILED')
    # Floating-frame / stiffening terms: g is not affine, the numpy path differences it.
    physical = ArmBeamModel(
        ModelParams.from_parameters(parameters('model.preset:=physical'), scope='observer')
    )
    assert update_kernel(physical, 1.0, np.ones(3), np.ones(3), None, np.zeros(3)) is None
    assert Observer(physical, parameters('model.preset:=physical'))._kernel is None


def test_estimates_do_not_share_memory(samples) -> None:
    fast, _ = _pair()
    first = fast.update(*samples[0])
    kept = first.state.copy()
    second = fast.update(*samples[1])
    np.testing.assert_array_equal(first.state, kept)
    assert not np.shares_memory(first.theta, second.theta)
    assert not np.shares_memory(second.theta, fast._x)


def _sequential(observer: Observer, samples, restarts, velocity: bool) -> np.ndarray:
    rows = []
    for k, (t, theta, dtheta, tau) in enumerate(samples):
        rate = dtheta if velocity else None
        if k in restarts:
            observer.restart(t, theta, rate)
            rows.append(np.concatenate((observer.state, [0.0, 0.0])))
        else:
            e = observer.update(t, theta, rate, tau)
            rows.append(np.concatenate((e.state, [e.root_moment, e.root_shear])))
    return np.array(rows)


@pytest.mark.parametrize('velocity', [True, False], ids=['velocity', 'position only'])
@pytest.mark.parametrize('compiled_path', [True, False], ids=['compiled', 'numpy'])
def test_update_many_equals_update_sample_by_sample(samples, velocity, compiled_path) -> None:
    # 300 samples in two calls, a restart in each, the beam at every 10th sample: the same
    # estimates and the same final state bit for bit as one update (or restart) per sample.
    batch, single = _pair()
    if compiled_path:
        single, _ = _pair()
    else:
        batch._kernel = None
    part = samples[:300]
    restarts = {0, 57, 210}
    expected = _sequential(single, part, restarts, velocity)
    n, size = batch._n, 2 * batch._n
    t, theta, dtheta, tau = (np.array(column) for column in zip(*part, strict=True))
    mask = np.arange(300) % 10 == 3
    mask[[57, 210]] = True  # restart samples too: their root loads are 0
    got = []
    for lo, hi in ((0, 150), (150, 300)):
        result = batch.update_many(
            t[lo:hi],
            theta[lo:hi],
            dtheta[lo:hi] if velocity else None,
            tau[lo:hi],
            restarts=[k - lo for k in restarts if lo <= k < hi],
            field_mask=mask[lo:hi],
        )
        got.append(result)
        np.testing.assert_array_equal(result.field_index, np.flatnonzero(mask[lo:hi]))
    np.testing.assert_array_equal(batch.state, single.state)
    for (lo, hi), result in zip(((0, 150), (150, 300)), got, strict=True):
        rows = expected[lo:hi]
        np.testing.assert_array_equal(result.theta, rows[:, :3])
        np.testing.assert_array_equal(result.dtheta, rows[:, n : n + 3])
        flagged = rows[mask[lo:hi]]
        np.testing.assert_array_equal(result.q, flagged[:, 3:n])
        np.testing.assert_array_equal(result.dq, flagged[:, n + 3 : size])
        np.testing.assert_array_equal(result.root_moment, flagged[:, size])
        np.testing.assert_array_equal(result.root_shear, flagged[:, size + 1])
    assert (batch.take_notice() is None) == velocity


def test_update_many_takes_any_array_layout(samples) -> None:
    # Column-major inputs (the layout bag_series' columns may have) and row-major ones: the
    # same estimates bit for bit.
    t, theta, dtheta, tau = (np.array(column) for column in zip(*samples[:120], strict=True))
    mask = np.arange(120) % 7 == 2
    results = []
    for layout in (np.ascontiguousarray, np.asfortranarray):
        observer, _ = _pair()
        results.append(observer.update_many(
            t, layout(theta), layout(dtheta), layout(tau), restarts=[40], field_mask=mask
        ))
    for name in ('theta', 'dtheta', 'q', 'dq', 'root_moment', 'root_shear'):
        np.testing.assert_array_equal(getattr(results[0], name), getattr(results[1], name))


def test_update_many_rejects_a_bad_sample_and_changes_nothing(samples) -> None:
    observer, _ = _pair()
    observer.update(*samples[0])
    before = observer.state
    t, theta, dtheta, tau = (np.array(column) for column in zip(*samples[1:6], strict=True))
    theta[3, 1] = np.nan
    with pytest.raises(MessageError, match='sample 3: position must be finite'):
        observer.update_many(t, theta, dtheta, tau)
    theta[3, 1] = 0.0
    t[2] = t[1]
    with pytest.raises(MessageError, match='sample 2: time'):
        observer.update_many(t, theta, dtheta, tau)
    with pytest.raises(MessageError, match=r'effort must have shape \(5, 3\)'):
        observer.update_many(t, theta, dtheta, tau[:4])
    np.testing.assert_array_equal(observer.state, before)


def _kernel_samples(observer: Observer, samples, count: int) -> tuple[np.ndarray, np.ndarray]:
    # The kernel's (count, 19) sample rows and the state they start from, as `update` builds
    # them (bags/paper gives θ̇, so the rows are the recorded samples).
    observer.update(*samples[0])
    x0 = observer.state
    rows = []
    for t, theta, dtheta, tau in samples[1 : count + 1]:
        observer.update(t, theta, dtheta, tau)
        rows.append(observer._sample.copy())
    return np.array(rows), x0


@pytest.mark.parametrize(
    'overrides',
    [(), ('observer.variant:=injected',), ('beam.modes:=32',)],
    ids=['paper', 'injected', 'N = 32'],
)
def test_single_update_and_work_array_equal_the_batch(samples, overrides) -> None:
    # compiled-loop inlines `_update(pack, lgain, scale, sample, x, out)` (its own work
    # array) or `_update_into(…, work)`: the same numbers as `ObserverKernel.many` bit for
    # bit, whatever the work array held before (it is scratch only).
    from numba import njit

    from flexbeam_sim.model import compiled_observer

    fast, _ = _pair(*overrides)
    kernel = fast._kernel
    assert kernel is not None
    rows, x0 = _kernel_samples(fast, samples, 60)
    n = fast.model.n_dof
    outs = np.empty((len(rows), 3 * n + 5))
    kernel.many(rows, x0, outs)
    update, update_into = compiled_observer._update, compiled_observer._update_into

    @njit
    def loop(pack, lgain, scale, rows, x, outs, work):  # type: ignore[no-untyped-def]
        state = x.copy()
        for k in range(rows.shape[0]):
            if work.shape[0] == 0:
                update(pack, lgain, scale, rows[k], state, outs[k])
            else:
                work[:] = np.nan
                update_into(pack, lgain, scale, rows[k], state, outs[k], work)
            state[:] = outs[k, : state.shape[0]]

    size = compiled_observer._work_size(n - 3)
    for work in (np.empty(0), np.empty(size)):
        got = np.empty_like(outs)
        loop(kernel._pack, kernel._lgain, kernel._scale, rows, x0, got, work)
        np.testing.assert_array_equal(got, outs)


@pytest.mark.parametrize('modes', [4, 8, 32])
@pytest.mark.parametrize('variant', ['paper', 'injected'])
def test_augmented_block_is_the_balanced_augmented_matrix(modes, variant, rng) -> None:
    # `_augmented` keeps the dense rows of T⁻¹ B T column by column (the dynamic rows, or all
    # rows for the injected variant) and the kinematic rows' two entries apart; assembled, they
    # are the numpy path's B = [[hJ, hg], [0, 0]] balanced by the kernel's fixed T, and the
    # column norms it returns are that matrix's.
    from flexbeam_sim.model import compiled_observer

    fast, reference = _pair(f'beam.modes:={modes}', f'observer.variant:={variant}')
    kernel = fast._kernel
    assert kernel is not None
    n, nm = fast.model.n_dof, fast.model.n_modes
    size, width = 2 * n, 2 * n + 1
    x = np.concatenate(
        (
            rng.uniform(-np.pi, np.pi, 3),
            0.01 * rng.normal(size=nm),
            rng.normal(size=3),
            0.1 * rng.normal(size=nm),
        )
    )
    theta, dtheta, tau = x[:3] + 0.05 * rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    h = 1e-3
    r0, stride = compiled_observer._layout(nm, variant == 'injected')
    block = np.full(stride * width, np.nan)
    kin = np.full(size, np.nan)
    norm, last = compiled_observer._augmented(
        kernel._pack,
        kernel._lgain,
        nm,
        x,
        h,
        theta,
        dtheta,
        tau,
        kernel._scale,
        np.empty(64 + nm),
        np.empty(nm),
        block,
        kin,
        np.empty(size),
    )
    got = np.zeros((width, width))
    columns = block.reshape(width, stride)
    got[r0:size] = columns[:, : size - r0].T
    assert not np.any(columns[:, size - r0 :])  # the padding rows are zero
    if r0:
        got[np.arange(n), n + np.arange(n)] = kin[:n]
        got[:n, size] = kin[n:]
    jac, g0 = reference._jacobian(x, theta, dtheta, tau)
    expected = np.zeros((width, width))
    expected[:size, :size] = h * jac
    expected[:size, size] = h * g0
    t = kernel._scale
    expected = expected * t[None, :] / t[:, None]
    assert _relative(got, expected) <= 1e-13
    sums = np.abs(got).sum(axis=0)
    assert norm == pytest.approx(sums[:size].max(), rel=1e-13)
    assert last == pytest.approx(sums[size], rel=1e-13)


def _reference_module():  # type: ignore[no-untyped-def]
    # A fresh copy of compiled_observer, never compiled: its `_dense_rows` and `_accumulate`
    # are the plain-Python references (the compiled module's are the LLVM intrinsics).
    import importlib.util

    from flexbeam_sim.model import compiled_observer

    spec = importlib.util.spec_from_file_location('reference_observer', compiled_observer.__file__)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_vector_intrinsics_equal_their_references(rng) -> None:
    # `_dense_rows` (rows of a column-major block times v·factor, four columns per addition),
    # `_accumulate` (y += t, max |t|) and `_kinematic_rows` as vector intrinsics: bit for bit
    # their Python references for every stride, column count and length remainder, offsets
    # in the arrays, the entries outside left alone; the product is the matrix-vector product
    # (numpy) to round-off, and a NaN in t reaches y but not the maximum.
    from numba import njit

    from flexbeam_sim.model import compiled_observer

    compiled_observer._compiled()
    dense_rows, accumulate = compiled_observer._dense_rows, compiled_observer._accumulate
    kinematic_rows = compiled_observer._kinematic_rows
    reference = _reference_module()

    @njit
    def dense(block, stride, count, v, voff, factor, rows, roff):  # type: ignore[no-untyped-def]
        dense_rows(block, stride, count, v, voff, factor, rows, roff)

    @njit
    def acc(y, t, toff, n):  # type: ignore[no-untyped-def]
        return accumulate(y, t, toff, n)

    @njit
    def kinematic(kin, nd, v, voff, factor, tail, out, ooff):  # type: ignore[no-untyped-def]
        kinematic_rows(kin, nd, v, voff, factor, tail, out, ooff)

    for stride in (4, 8, 12, 16, 20, 24, 28):
        for count in range(1, 32):
            block = rng.normal(size=count * stride + 3)
            v = rng.normal(size=count + 5)
            factor = float(rng.uniform(0.01, 1.0))
            got = np.full(stride + 9, np.nan)
            want = got.copy()
            dense(block, stride, count, v, 2, factor, got, 5)
            reference._dense_rows(block, stride, count, v, 2, factor, want, 5)
            np.testing.assert_array_equal(got, want)
            matrix = block[: count * stride].reshape(count, stride).T
            product = matrix @ (v[2 : 2 + count] * factor)
            np.testing.assert_allclose(got[5 : 5 + stride], product, rtol=1e-13, atol=1e-13)
    for n in range(12):
        t = rng.normal(size=n + 3)
        if n > 4:
            t[n - 2] = np.nan
        y = rng.normal(size=n + 1)
        y_ref = y.copy()
        peak = acc(y, t, 3, n)
        assert peak == reference._accumulate(y_ref, t, 3, n)
        np.testing.assert_array_equal(y, y_ref)
        finite = np.abs(t[3 : 3 + n])
        assert peak == (np.nanmax(finite) if n > 0 and not np.isnan(finite).all() else 0.0)
    for nd in range(1, 20):
        kin = rng.normal(size=2 * nd)
        v = rng.normal(size=2 * nd + 4)
        factor, tail = float(rng.uniform(0.01, 1.0)), float(rng.normal())
        got = np.full(nd + 6, np.nan)
        want = got.copy()
        kinematic(kin, nd, v, 3, factor, tail, got, 4)
        reference._kinematic_rows(kin, nd, v, 3, factor, tail, want, 4)
        np.testing.assert_array_equal(got, want)
        expected = kin[:nd] * v[3 + nd : 3 + 2 * nd] * factor + kin[nd:] * tail
        np.testing.assert_allclose(got[4 : 4 + nd], expected, rtol=1e-14, atol=1e-14)
