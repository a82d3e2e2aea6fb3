"""Typed errors of flexbeam, one hierarchy for every package.

Each subclasses a built-in as well, so callers that only know ``ValueError`` or ``OSError``
still catch them. The ``flexbeam`` CLI turns any ``FlexbeamError`` into one line on stderr.
"""


class FlexbeamError(Exception):
    """Base class of every error flexbeam raises on purpose."""


class ParameterError(FlexbeamError, ValueError):
    """A parameter name, value, params file or ``-p NAME:=VALUE`` override is invalid."""


class MessageError(FlexbeamError, ValueError):
    """A message does not satisfy the contract (NaN, wrong length, missing joint, ...)."""


class BagError(FlexbeamError, OSError):
    """A rosbag2 bag cannot be written or read (missing, corrupt, wrong topic or type)."""
