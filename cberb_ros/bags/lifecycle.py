"""``with`` support shared by the bag reader and writer."""

from __future__ import annotations

from types import TracebackType
from typing import Literal, Self

__all__ = ["Closing"]


class Closing:
    """Closes on leaving a ``with`` block, after an error too, and never swallows it.

    The writer's ``close`` is its ``finish``: what was recorded stays a valid bag.
    """

    def close(self) -> None:
        """Release what is held (subclasses)."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> Literal[False]:
        self.close()
        return False
