"""colcon test of flexbeam_sim: the installed model reproduces the clamped-beam frequencies."""

import numpy as np

from flexbeam_sim.model import ArmBeamModel, ModelParams


def test_first_clamped_frequency_is_analytical():
    model = ArmBeamModel(ModelParams())
    # ω1 = (β1 l)² √(EI / (ρK l⁴)), β1 l = 1.87510407 (clamped-free beam).
    analytical = 1.87510407**2 * np.sqrt(20.0 / 0.5)
    assert abs(model.omega_clamped[0] / analytical - 1.0) < 1e-6
