"""The ``flexbeam`` command-line dispatcher and the embedded SIL runner."""
