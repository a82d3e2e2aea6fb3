"""Cantilever modes: eigenvalues, closed forms, orthonormality, clamped frequencies (issue 2)."""

import numpy as np
import pytest

from flexbeam_sim.cli import TABULATED_BETA, modes_report
from flexbeam_sim.model import ArmBeamModel, CantileverModes, ModelParams


@pytest.fixture(scope='module')
def modes32() -> CantileverModes:
    return CantileverModes.first(32)


def test_betas_match_tabulated_values(modes32):
    # β_n l of 1 + cos β cosh β = 0 (tabulated to 9 digits).
    np.testing.assert_allclose(modes32.beta[:4], TABULATED_BETA, rtol=0, atol=6e-9)
    # Asymptotically β_n → (2n − 1)π/2, the error decaying like e^{-β}.
    n = np.arange(1, 33)
    assert np.all(np.abs(modes32.beta[5:] - (2 * n[5:] - 1) * np.pi / 2) < 1e-6)


def test_orthonormal_to_roundoff_for_32_modes(modes32):
    # The stable form keeps ∫φiφj = δij even where cosh − cos cancels catastrophically.
    x, w = modes32.gauss_legendre()
    phi = modes32.shape(x)
    gram = (phi * w[:, None]).T @ phi
    assert np.abs(gram - np.eye(32)).max() < 1e-12


def test_boundary_conditions_and_closed_forms(modes32):
    beta, sigma = modes32.beta, modes32.sigma
    j = np.arange(1, 33)
    np.testing.assert_allclose(modes32.shape(0.0)[0], 0.0, atol=1e-13)
    np.testing.assert_allclose(modes32.shape(0.0, 1)[0] / beta, 0.0, atol=1e-13)
    np.testing.assert_allclose(modes32.shape(1.0, 2)[0] / beta**2, 0.0, atol=1e-12)
    np.testing.assert_allclose(modes32.shape(1.0, 3)[0] / beta**3, 0.0, atol=1e-12)
    np.testing.assert_allclose(modes32.shape(1.0)[0], 2.0 * (-1.0) ** (j + 1), rtol=1e-13)
    np.testing.assert_allclose(modes32.shape(0.0, 2)[0], 2 * beta**2, rtol=1e-13)
    np.testing.assert_allclose(modes32.shape(0.0, 3)[0], -2 * sigma * beta**3, rtol=1e-13)
    x, w = modes32.gauss_legendre()
    phi = modes32.shape(x)
    np.testing.assert_allclose(w @ phi, modes32.integral(), rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose((w * x) @ phi, modes32.first_moment(), rtol=1e-11, atol=1e-14)
    # Strain energy: ∫φ''² = β⁴.
    np.testing.assert_allclose(w @ modes32.shape(x, 2) ** 2, beta**4, rtol=1e-11)


def test_fourth_derivative_is_beta4_phi(modes32):
    # φ'''' = β⁴ φ: each mode solves the beam equation.
    x = np.linspace(0, 1, 11)
    np.testing.assert_allclose(modes32.shape(x, 4), modes32.beta**4 * modes32.shape(x),
                               rtol=0, atol=1e-9 * modes32.beta.max() ** 4)


def test_clamped_frequencies_first_four_within_1e_4_at_default_n():
    model = ArmBeamModel(ModelParams())
    prm = model.params
    analytical = np.array(TABULATED_BETA) ** 2 * np.sqrt(
        prm.flexural_rigidity / (prm.linear_density * prm.beam_length**4))
    rel = np.abs(model.clamped_frequencies(np.array([2.3, 1.8, 0.1]))[:4] / analytical - 1)
    assert rel.max() < 1e-4
    report = modes_report(model, (2.3, 1.8, 0.1))
    assert np.max(np.abs(report['relative_error'][:4])) < 1e-4
    assert report['modes'] == list(range(1, 9))


def test_geometric_stiffening_raises_hanging_beam_frequency():
    # Physical preset, beam hanging: the tension −ρg(l − r) sin φ > 0 stiffens mode 1 (~1.4 %,
    # model notes 12 item 3); a beam pointing up is softened.
    model = ArmBeamModel(ModelParams.preset_params('physical'))
    down = model.clamped_frequencies(np.array([-np.pi / 2, 0.0, 0.0]))[0]
    up = model.clamped_frequencies(np.array([np.pi / 2, 0.0, 0.0]))[0]
    assert down > model.omega_clamped[0] * 1.005 > model.omega_clamped[0] > up


def test_invalid_mode_request():
    with pytest.raises(ValueError, match='n_modes'):
        CantileverModes.first(0)
    with pytest.raises(ValueError, match='derivative'):
        CantileverModes.first(2).shape(0.5, 5)


def test_gauss_legendre_nodes_shared_read_only_and_numpys():
    # The nodes are computed once per node count (model construction) and cannot be altered
    # through one model's arrays; they are numpy's leggauss mapped to [0, 1], bit for bit.
    x, w = CantileverModes.first(8).gauss_legendre()
    again = CantileverModes.first(8).gauss_legendre()
    assert again[0] is x
    assert again[1] is w
    assert not x.flags.writeable
    assert not w.flags.writeable
    nodes, weights = np.polynomial.legendre.leggauss(x.size)
    np.testing.assert_array_equal(x, 0.5 * (nodes + 1.0))
    np.testing.assert_array_equal(w, 0.5 * weights)
    assert CantileverModes.first(32).gauss_legendre()[0].size == 16 * 32
