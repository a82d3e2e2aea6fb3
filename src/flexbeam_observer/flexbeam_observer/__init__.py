"""The flexbeam observer of eqs. 22-25 (output-injection sign corrected)."""

# Imported first so that its one-BLAS-thread default is set before numpy loads.
import flexbeam_msgs_py  # noqa: F401
