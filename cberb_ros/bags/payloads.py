"""Serialised message payloads of one topic, and their conversion to one uint8 matrix.

The CDR codec and the MCAP writer both take payloads either as byte strings or as an
``(N, size)`` uint8 array (what the bulk encoders return); when every payload has the same
length, both work on the matrix form in single numpy operations.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.errors import BagError

BytesLike = bytes | bytearray | memoryview
"""One serialised message."""

Payloads = Sequence[BytesLike] | npt.NDArray[np.uint8]
"""Messages of one topic: a sequence of byte strings or an ``(N, size)`` uint8 array."""


def as_matrix(payloads: Payloads) -> npt.NDArray[np.uint8] | None:
    """The payloads as one ``(N, size)`` array, or None when their lengths differ.

    Raises:
        BagError: An array that is not 2-D uint8.
    """
    if isinstance(payloads, np.ndarray):
        if payloads.ndim != 2 or payloads.dtype != np.uint8:
            msg = f"payload array must be (N, size) uint8, got {payloads.dtype} {payloads.shape}"
            raise BagError(msg)
        return payloads
    sizes = set(map(len, payloads))
    if len(sizes) > 1:
        return None
    size = sizes.pop() if sizes else 0
    return np.frombuffer(b"".join(payloads), np.uint8).reshape(len(payloads), size)
