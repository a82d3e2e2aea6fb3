"""The flexbeam controller: the observer-based joint law of eq. 51 and variants."""

# Imported first so that its one-BLAS-thread default is set before numpy loads.
import flexbeam_msgs_py  # noqa: F401
