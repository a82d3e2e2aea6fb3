"""The flexbeam plant: planar three-link arm holding a clamped Euler–Bernoulli beam.

The model (``flexbeam_sim.model``) is the only place the dynamics live.
"""
