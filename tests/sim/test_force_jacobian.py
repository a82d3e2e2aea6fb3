"""ArmBeamModel.force_jacobian against differences of generalized_forces (it is affine)."""

import numpy as np
import pytest

from flexbeam_sim.model import ArmBeamModel, ModelParams


@pytest.mark.parametrize('switches', [{}, {'beam_weight': True, 'damping_ratio': 0.01}])
def test_force_jacobian_matches_differences(rng: np.random.Generator, switches: dict) -> None:
    model = ArmBeamModel(ModelParams().replace(**switches))
    n = model.n_modes
    theta_c, dtheta_c = rng.uniform(-np.pi, np.pi, 3), rng.normal(size=3)
    q, dtheta, dq = 0.01 * rng.normal(size=n), rng.normal(size=3), 0.1 * rng.normal(size=n)
    tau = rng.normal(size=3)

    def r(q_: np.ndarray, dth_: np.ndarray, dq_: np.ndarray) -> np.ndarray:
        blocks = model.generalized_forces(rng.normal(size=3), q_, dth_, dq_, tau,
                                          theta_c=theta_c, dtheta_c=dtheta_c)
        return np.concatenate((blocks[2], blocks[3]))

    d_q, d_dth, d_dq = model.force_jacobian(theta_c, dtheta_c)
    base = r(q, dtheta, dq)
    # r is affine, so unit differences are exact up to round-off.
    for j in range(n):
        e = np.eye(n)[j]
        np.testing.assert_allclose(r(q + e, dtheta, dq) - base, d_q[:, j], atol=1e-9)
        np.testing.assert_allclose(r(q, dtheta, dq + e) - base, d_dq[:, j], atol=1e-9)
    for j in range(3):
        np.testing.assert_allclose(r(q, dtheta + np.eye(3)[j], dq) - base, d_dth[:, j],
                                   atol=1e-9)


def test_force_jacobian_refuses_the_nonlinear_terms() -> None:
    model = ArmBeamModel(ModelParams().replace(floating_frame=True))
    with pytest.raises(ValueError, match='affine'):
        model.force_jacobian(np.zeros(3), np.zeros(3))
