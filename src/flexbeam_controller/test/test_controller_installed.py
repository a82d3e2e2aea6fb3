"""colcon test of flexbeam_controller: the installed eq. 51 holds the arm at the target."""

import numpy as np

from flexbeam_controller.controller import Controller
from flexbeam_msgs_py.params.schema import load_parameters
from flexbeam_sim.model import ArmBeamModel, ModelParams


def test_torque_at_rest_on_target_is_gravity_compensation():
    params = load_parameters(None, [])
    model = ArmBeamModel(ModelParams.from_parameters(params, scope='observer'))
    controller = Controller(model, params)
    theta_d = np.asarray(params['controller.target_positions'])
    n = model.n_modes
    tau = controller.law(theta_d, np.zeros(3), np.zeros(n), np.zeros(n), np.zeros(3))
    # e = 0, ė = 0, F̂ = 0: eq. 51 reduces to τ = G(θd) (A19-A21).
    np.testing.assert_allclose(tau, model.G(theta_d), rtol=1e-12, atol=1e-12)
