"""Errors of the node layer."""

from __future__ import annotations

from ..model.errors import ParameterError

__all__ = ["StartupError"]


class StartupError(ParameterError):
    """A start-up parameter the node refuses; main() prints it on one line and exits 2."""
