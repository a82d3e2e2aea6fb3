"""The flexbeam plant: planar three-link arm holding a clamped Euler–Bernoulli beam.

The model (``flexbeam_sim.model``) is the only place the dynamics live.
"""

# Imported first so that its one-BLAS-thread default is set before numpy loads.
import flexbeam_msgs_py  # noqa: F401
