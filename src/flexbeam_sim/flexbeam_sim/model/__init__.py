"""The arm + beam model: the only place the dynamics live (model notes 1-5, 12).

``ModelParams`` holds the parameters, ``ArmBeamModel`` the equations of motion and the paper's
terms M, C, f, F, G (Appendix A, corrected), ``CantileverModes`` the clamped-free modes.
"""

from flexbeam_sim.model.arm_beam import ArmBeamModel, KernelConstants
from flexbeam_sim.model.linearise import linearise
from flexbeam_sim.model.modes import CantileverModes, cantilever_betas
from flexbeam_sim.model.params import DEFAULTS, PRESET_DEFAULTS, PRESETS, ModelParams

__all__ = [
    'DEFAULTS',
    'PRESETS',
    'PRESET_DEFAULTS',
    'ArmBeamModel',
    'CantileverModes',
    'KernelConstants',
    'ModelParams',
    'cantilever_betas',
    'linearise',
]
