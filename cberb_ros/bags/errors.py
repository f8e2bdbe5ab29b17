"""Errors of the bag layer."""

from __future__ import annotations


# To be rebased on cberb_ros.model.errors.CberbError (as `BagError(CberbError, ValueError)`)
# by the lead; ValueError keeps `except ValueError` callers and the CLI's exit-2 path working.
class BagError(ValueError):
    """A bag, MCAP file or CDR payload that cannot be read, written or encoded.

    Messages name the path (or the value) and say what is wrong with it.
    """
