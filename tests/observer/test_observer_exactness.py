"""The observer as the plant's model driven by measurements: identities and the error system.

* x̂ = x ⇒ the observer's right-hand side is the plant's (round-off).
* With the arm at rest the error system is LTI: e(t) = exp(A t) e(0), integrated exactly.
* Sampled measurements: starting at the plant state, the error stays at the sampling error,
  which is second order in the sample period.
* The printed sign of eq. 23 diverges at the rate of its unstable pole.
* Ea of eq. 35: its exact derivative is eq. 37 plus the term the proof drops.
"""

import numpy as np
from observer_scenario import PlantRecord, decay_rate, parameters, replay, simulate_plant
import pytest
from scipy.linalg import expm

from flexbeam_observer.observer import Observer
from flexbeam_sim.integrators import rk4_step
from flexbeam_sim.model import ArmBeamModel, ModelParams


@pytest.fixture(scope='module')
def model() -> ArmBeamModel:
    return ArmBeamModel(ModelParams.from_parameters(parameters()))


def _observer(model: ArmBeamModel, *overrides: str) -> Observer:
    return Observer(model, parameters(*overrides))


def _random_error(model: ArmBeamModel, rng: np.random.Generator) -> np.ndarray:
    n = model.n_modes
    return np.concatenate((0.05 * rng.normal(size=3), 1e-3 * rng.normal(size=n),
                           0.1 * rng.normal(size=3), 1e-2 * rng.normal(size=n)))


@pytest.mark.parametrize('variant', ['paper', 'injected'])
def test_observer_rhs_is_the_plant_rhs_when_states_agree(model: ArmBeamModel,
                                                         rng: np.random.Generator,
                                                         variant: str) -> None:
    # Model notes 6: with x̂ = x the injection vanishes and eqs. 23-24 are the plant's own
    # equations, so the observer is exact up to round-off.
    observer = _observer(model, f'observer.variant:={variant}')
    n = model.n_dof
    for _ in range(5):
        x = np.concatenate((rng.uniform(-np.pi, np.pi, 3), 0.02 * rng.normal(size=n - 3),
                            rng.normal(size=3), 0.2 * rng.normal(size=n - 3)))
        tau = 20.0 * rng.normal(size=3)
        plant = model.rhs(x, tau)
        mine = observer.rhs(x, x[:3], x[n:n + 3], tau)
        np.testing.assert_allclose(mine, plant, rtol=1e-12, atol=1e-12 * np.abs(plant).max())


def test_error_matrix_is_exact_for_the_affine_observer(model: ArmBeamModel,
                                                       rng: np.random.Generator) -> None:
    # g(x) − g(x̂) = A (x − x̂) holds exactly (not only to first order) for the paper
    # kinematics, for any size of error: the error system is linear.
    observer = _observer(model)
    n = model.n_dof
    theta, dtheta = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3)
    x = np.concatenate((theta, 0.01 * rng.normal(size=n - 3), dtheta,
                        0.1 * rng.normal(size=n - 3)))
    matrix = observer.error_matrix(theta, dtheta)
    tau = rng.normal(size=3)
    for scale in (1e-3, 1.0, 100.0):
        e = scale * _random_error(model, rng)
        difference = observer.rhs(x, theta, dtheta, tau) - observer.rhs(x - e, theta, dtheta, tau)
        np.testing.assert_allclose(difference, matrix @ e, rtol=1e-7,
                                   atol=1e-9 * np.abs(matrix @ e).max())


def test_error_at_rest_is_the_matrix_exponential(model: ArmBeamModel) -> None:
    # Arm at rest at θd with τ = G(θd): the plant stays at x_eq (weightless beam, q = 0), the
    # error system is LTI and e(t) = exp(A t) e(0). Start the observer in the slowest error
    # eigenvector (beam mode 8, 3.5e3 rad/s, decay 0.131 1/s) and sample at only 100 Hz
    # (ω h = 35): the exponential step is exact, with no numerical damping of that mode.
    observer = _observer(model)
    theta_d = observer.config.design_positions
    tau = model.G(theta_d)
    x_eq = model.state(theta_d)
    np.testing.assert_allclose(model.rhs(x_eq, tau), 0.0, atol=1e-12)
    matrix = observer.error_matrix(theta_d)
    poles, vectors = np.linalg.eig(matrix)
    slowest = int(np.argmax(poles.real))
    e0 = 1e-4 * vectors[:, slowest].real / np.abs(vectors[:, slowest]).max()
    observer.reset(0.0, x_eq - e0, theta_d, np.zeros(3), tau)
    times = np.arange(1, 301) * 0.01
    errors = []
    for t in times:
        observer.update(t, theta_d, np.zeros(3), tau)
        errors.append(x_eq - observer.state)
    expected = expm(matrix * times[-1]) @ e0
    np.testing.assert_allclose(errors[-1], expected, atol=1e-9 * np.abs(e0).max())
    # The amplitude of the slowest mode decays at exactly -Re λ.
    amplitude = np.abs(np.linalg.solve(vectors, np.array(errors).T)[slowest])
    assert decay_rate(times, amplitude, 0.5, 3.0) == pytest.approx(-poles[slowest].real,
                                                                   rel=1e-3)


def test_why_not_the_plant_integrator(model: ArmBeamModel) -> None:
    # The same slowest-eigenvector error at rest, integrated by the sim's RK4 (rk4_step) with
    # the plant's sub-step rule ω h = 1 (ω = the mode's frequency, 3.5e3 rad/s): RK4 damps
    # the mode numerically at ≈ 21 1/s, 160× its true decay rate 0.131 1/s. The observer's
    # exponential step has no such damping (previous test), hence its own time stepping.
    observer = _observer(model)
    theta_d = observer.config.design_positions
    tau = model.G(theta_d)
    x_eq = model.state(theta_d)
    matrix = observer.error_matrix(theta_d)
    poles, vectors = np.linalg.eig(matrix)
    slowest = int(np.argmax(poles.real))
    omega = abs(poles[slowest].imag)
    e0 = 1e-4 * vectors[:, slowest].real / np.abs(vectors[:, slowest]).max()
    h = 1.0 / omega
    x = x_eq - e0
    steps = round(0.1 / h)
    for _ in range(steps):
        x = rk4_step(lambda y: observer.rhs(y, theta_d, np.zeros(3), tau), x, h)
    left = np.linalg.solve(vectors, x_eq - x)[slowest]
    start = np.linalg.solve(vectors, e0)[slowest]
    numerical_rate = np.log(abs(start) / abs(left)) / (steps * h)
    assert numerical_rate == pytest.approx(21.5, rel=0.1)
    assert numerical_rate > 100.0 * -poles[slowest].real


@pytest.fixture(scope='module')
def exact_start_runs() -> dict[float, float]:
    # θ̂(0) = θ(0) (offset 0), û = u = 0, θ̂̇ = θ̇ = 0: x̂(0) = x(0). Paper scenario for 0.5 s
    # at 1 and 2 kHz; largest ‖θ̃‖ over the run.
    result = {}
    for rate in (1000.0, 2000.0):
        params = parameters('observer.initial_offset:=[0.0, 0.0, 0.0]')
        plant = simulate_plant(params, 0.5, rate_hz=rate)
        run = replay(_observer(plant.model, 'observer.initial_offset:=[0.0, 0.0, 0.0]'), plant)
        assert run.error[0] == pytest.approx(np.zeros_like(run.error[0]), abs=0.0)
        result[rate] = float(run.theta.max())
    return result


def test_exact_start_stays_at_the_sampling_error(exact_start_runs: dict[float, float]) -> None:
    # The observer sees θ, θ̇ only at the samples; between them it uses their mean (midpoint),
    # a second-order approximation. The error is not round-off but this sampling error:
    # 1.0e-6 rad at 1 kHz (0.087 rad for the offset start), 2.5e-7 rad at 2 kHz (ratio 4.2).
    # (The right-hand sides agree to round-off: test_observer_rhs_is_the_plant_rhs_...)
    assert exact_start_runs[1000.0] < 1e-5
    assert exact_start_runs[1000.0] / exact_start_runs[2000.0] == pytest.approx(4.0, rel=0.25)


def test_printed_sign_diverges_at_its_unstable_pole(paper_plant: PlantRecord) -> None:
    # Eq. 23 as printed: the error poles are +179.36, +7.32, +2.70 1/s, ... (model notes 11
    # #12). Over the first 0.15 s of the paper scenario ‖θ̃‖ grows from 0.087 rad by ~7e8,
    # at the rate of the largest pole.
    head = round(0.15 * 1000) + 1
    plant = PlantRecord(paper_plant.t[:head], paper_plant.x[:head], paper_plant.tau[:head],
                        paper_plant.model)
    observer = _observer(plant.model, 'observer.injection_sign:=printed')
    run = replay(observer, plant)
    growth = -decay_rate(run.t, run.theta, 0.08, 0.15)
    unstable = -observer.error_poles().slowest_decay_rate
    assert unstable == pytest.approx(179.357, abs=0.01)
    assert growth == pytest.approx(unstable, rel=0.10)
    assert run.theta[-1] > 1e8 * run.theta[0]


def _energy_rate(model: ArmBeamModel, observer: Observer, theta: np.ndarray,
                 dtheta: np.ndarray, e: np.ndarray) -> float:
    # dEa/dt along ė = A(θ, θ̇) e with θ moving at θ̇: Ea = ½ ẽ_vᵀ M(θ) ẽ_v + ½ q̃ᵀKq̃ + ½ θ̃ᵀkpθ̃;
    # dM/dt by complex step (the model's mass matrix accepts complex θ).
    n = model.n_dof
    zeros = np.zeros(model.n_modes)
    de = observer.error_matrix(theta, dtheta) @ e
    mass = model.mass_matrix(theta, zeros).real
    mass_rate = model.mass_matrix(theta + 1e-30j * dtheta, zeros).imag / 1e-30
    ev = e[n:]
    return float(ev @ mass @ de[n:] + 0.5 * ev @ mass_rate @ ev + model.K @ (e[3:n] * de[3:n])
                 + observer.config.kp @ (e[:3] * de[:3]))


def test_error_energy_rate_is_eq37_plus_the_dropped_term(model: ArmBeamModel,
                                                         rng: np.random.Generator) -> None:
    # Model notes 11 #17: dEa/dt = −θ̃̇ᵀ kd θ̃̇ − ρK (∫ũ̇ dr) θ̃̇ᵀ W(θ) θ̇, with ρK∫ũ̇ dr = p·q̃̇.
    # Eq. 37 (and B1-B4) drop the second term.
    observer = _observer(model)
    kd = observer.config.kd
    n = model.n_dof
    for _ in range(5):
        theta, dtheta = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3)
        e = _random_error(model, rng)
        eq37 = -e[n:n + 3] @ (kd * e[n:n + 3])
        dropped = -(model.p @ e[n + 3:]) * (e[n:n + 3] @ model.W(theta) @ dtheta)
        rate = _energy_rate(model, observer, theta, dtheta, e)
        assert rate == pytest.approx(eq37 + dropped, rel=1e-9, abs=1e-12)
        assert abs(dropped) > 1e-6 * abs(eq37)


def test_error_energy_can_increase_while_the_arm_moves(model: ArmBeamModel) -> None:
    # The dropped term is indefinite: with a small joint-rate error, a beam-rate error and the
    # arm moving, dEa/dt > 0, so eq. 37's "Ea non-increasing" is false in general. It vanishes
    # with θ̇ = 0 (arm at rest), where eq. 37 holds.
    observer = _observer(model)
    n = model.n_dof
    theta = np.array([2.3, 1.8, 0.1])
    dtheta = np.array([0.5, -0.5, 0.5])
    e = np.zeros(2 * n)
    e[n + 3:] = 0.05 * model.p / np.linalg.norm(model.p)  # p·q̃̇ > 0
    w = model.W(theta) @ dtheta
    e[n:n + 3] = -1e-3 * w / np.linalg.norm(w)  # θ̃̇ᵀ W θ̇ < 0, |θ̃̇| small
    assert _energy_rate(model, observer, theta, dtheta, e) > 0.0
    assert _energy_rate(model, observer, theta, np.zeros(3), e) <= 0.0
