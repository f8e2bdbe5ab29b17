"""Errors of the bag layer."""

from __future__ import annotations

from cberb_ros.model.errors import CberbError


class BagError(CberbError, ValueError):
    """A bag, MCAP file or CDR payload that cannot be read, written or encoded.

    Messages name the path (or the value) and say what is wrong with it.
    """
