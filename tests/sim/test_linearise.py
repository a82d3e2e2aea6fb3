"""linearise(): A and B of the model about an equilibrium, against the modal analysis."""

import numpy as np

from flexbeam_sim.cli import coupled_free_frequencies
from flexbeam_sim.model import ArmBeamModel, ModelParams, linearise


def test_free_arm_linearisation_has_coupled_frequencies_and_rigid_modes():
    # g = 0, τ = 0: every pose is an equilibrium. A = [[0, I], [−M⁻¹K̄, 0]] with
    # K̄ = diag(0, K): three double zero eigenvalues (rigid arm) and ±iω_j of the coupled modes.
    model = ArmBeamModel(ModelParams(modes=4, gravity=0.0))
    pose = np.array([2.3, 1.8, 0.1])
    a, b = linearise(model, model.state(pose), np.zeros(3))
    eig = np.linalg.eigvals(a)
    omega = np.sort(np.abs(eig.imag))[::2]
    np.testing.assert_allclose(omega[3:], coupled_free_frequencies(model, pose), rtol=1e-6)
    np.testing.assert_allclose(np.abs(eig.real), 0.0, atol=1e-6)
    # B = [0; M(x)⁻¹ [I; 0]].
    n = model.n_dof
    mass = model.mass_matrix(pose, np.zeros(model.n_modes))
    np.testing.assert_allclose(b[:n], 0.0, atol=1e-12)
    np.testing.assert_allclose(b[n:], np.linalg.inv(mass)[:, :3], rtol=1e-7, atol=1e-9)


def test_hanging_arm_is_a_stable_pendulum():
    # Arm hanging straight down, gravity on, no damping: all eigenvalues on the imaginary axis.
    model = ArmBeamModel(ModelParams(modes=2))
    a, _ = linearise(model, model.state(np.array([-np.pi / 2, 0.0, 0.0])), np.zeros(3))
    eig = np.linalg.eigvals(a)
    assert np.abs(eig.real).max() < 1e-5 * np.abs(eig).max()
    assert np.sort(np.abs(eig.imag))[0] > 1.0
