"""The ``flexbeam`` command-line dispatcher and the embedded SIL runner."""

# Imported first so that its one-BLAS-thread default is set before numpy loads.
import flexbeam_msgs_py  # noqa: F401
