"""The optional compiled observer update gives the numbers of the numpy path.

The numpy path (``sim.kernels:=numpy``) is the reference: J from
``ArmBeamModel.generalized_forces`` / ``force_jacobian`` and a dense solve, the step by
``scipy.linalg.expm`` of the augmented matrix, the estimate from ``accelerations`` and
``root_loads``. The kernel (``flexbeam_observer.compiled``) evaluates the same terms with the
model kernel and the exponential by a Taylor action; they agree to round-off.
"""

from pathlib import Path

import numpy as np
from observer_scenario import parameters
import pytest
from scipy.linalg import expm

from flexbeam_msgs_py.bag.reader import BagReader
from flexbeam_msgs_py.conversions import joint_state_arrays
from flexbeam_msgs_py.errors import MessageError, ParameterError
from flexbeam_msgs_py.topics import JOINT_NAMES
from flexbeam_observer import compiled as observer_kernel
from flexbeam_observer.compiled import update_kernel
from flexbeam_observer.observer import Observer
from flexbeam_sim.model import ArmBeamModel, ModelParams
from flexbeam_sim.model.compiled import unpack

pytest.importorskip('numba')

PAPER_BAG = Path(__file__).resolve().parents[2] / 'bags' / 'paper'

CASES = {
    'paper': (),
    'injected': ('observer.variant:=injected',),
    'N = 3': ('beam.modes:=3',),
    'N = 16': ('beam.modes:=16',),
    'weight and damping': ('model.beam_weight:=true', 'beam.damping_ratio:=0.01'),
    'injected, weight': ('observer.variant:=injected', 'model.beam_weight:=true'),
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
    # The compiled observer and the numpy one (sim.kernels) on one model.
    params = parameters(*overrides, 'sim.kernels:=compiled')
    model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    fast = Observer(model, params)
    reference = Observer(model, parameters(*overrides, 'sim.kernels:=numpy'))
    assert fast._kernel is not None
    assert reference._kernel is None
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


def test_kernels_option_and_capability_check(capsys: pytest.CaptureFixture[str]) -> None:
    params = parameters('sim.kernels:=numpy')
    model = ArmBeamModel(ModelParams.from_parameters(params))
    assert Observer(model, params)._kernel is None
    assert Observer(model, parameters())._kernel is not None
    # Floating-frame / stiffening terms: g is not affine, the numpy path differences it; auto
    # falls back and says so once, compiled refuses in one line.
    physical = ArmBeamModel(
        ModelParams.from_parameters(parameters('model.preset:=physical'), scope='observer')
    )
    capsys.readouterr()
    for _ in range(2):
        assert update_kernel(physical, 1.0, np.ones(3), np.ones(3), None, np.zeros(3)) is None
    said = capsys.readouterr().err
    assert said.count('\n') <= 1
    assert Observer(physical, parameters('model.preset:=physical'))._kernel is None
    with pytest.raises(ParameterError, match=r'sim\.kernels: compiled observer unavailable'):
        update_kernel(physical, 1.0, np.ones(3), np.ones(3), None, np.zeros(3), 'compiled')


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
        _, batch = _pair()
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
    # The compiled loop calls `update_into(…, work)`: the same numbers as `ObserverKernel.many`
    # (the same kernel) whatever the work array held before (it is scratch only).
    from numba import njit

    fast, _ = _pair(*overrides)
    kernel = fast._kernel
    assert kernel is not None
    rows, x0 = _kernel_samples(fast, samples, 60)
    n = fast.model.n_dof
    outs = np.empty((len(rows), 3 * n + 5))
    kernel.many(rows, x0, outs)
    update_into = observer_kernel.compile_kernels()['update_into']

    @njit
    def loop(pack, lgain, scale, rows, x, outs, work, fill):  # type: ignore[no-untyped-def]
        state = x.copy()
        for k in range(rows.shape[0]):
            work[:] = fill
            update_into(pack, lgain, scale, rows[k], state, outs[k], work)
            state[:] = outs[k, : state.shape[0]]

    size = observer_kernel.compile_kernels()['work_size'](n - 3)
    for fill in (np.nan, 0.0):
        got = np.empty_like(outs)
        loop(kernel.pack, kernel.lgain, kernel.scale, rows, x0, got, np.empty(size), fill)
        np.testing.assert_array_equal(got, outs)


@pytest.mark.parametrize('modes', [4, 8, 32])
@pytest.mark.parametrize('variant', ['paper', 'injected'])
def test_augmented_block_is_the_balanced_augmented_matrix(modes, variant, rng) -> None:
    # `_augmented` keeps the dense rows of T⁻¹ B T column by column (the dynamic rows, or all
    # rows for the injected variant) and the kinematic rows' two entries apart; assembled, they
    # are the numpy path's B = [[hJ, hg], [0, 0]] balanced by the kernel's fixed T, and the
    # column norms it returns are that matrix's.
    compiled = observer_kernel.compile_kernels()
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
    r0, stride = compiled['_layout'](nm, variant == 'injected')
    block = np.full(stride * width, np.nan)
    kin = np.full(size, np.nan)
    norm, last = compiled['_augmented'](
        kernel.pack,
        unpack(kernel.pack[observer_kernel._HEAD :]),
        kernel.lgain,
        x,
        h,
        theta,
        dtheta,
        tau,
        kernel.scale,
        np.empty(observer_kernel._RQ + nm),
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
    t = kernel.scale
    expected = expected * t[None, :] / t[:, None]
    assert _relative(got, expected) <= 1e-13
    sums = np.abs(got).sum(axis=0)
    assert norm == pytest.approx(sums[:size].max(), rel=1e-13)
    assert last == pytest.approx(sums[size], rel=1e-13)
