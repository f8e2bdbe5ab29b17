"""Error hierarchy of cberb_ros: one root, subclasses that are also builtin errors."""

from __future__ import annotations


class CberbError(Exception):
    """Root of every error this package raises on purpose."""


class ParameterError(CberbError, ValueError):
    """A device, bias or option value is outside what the model allows."""


class PullInError(ParameterError):
    """A bias voltage at or beyond the static pull-in voltage: no equilibrium exists."""


class InversionError(CberbError, ValueError):
    """A pair of modal frequencies that no spin rate of this device produces."""


class InstabilityError(CberbError, ValueError):
    """A spin rate inside the divergence (instability) region of the model."""
