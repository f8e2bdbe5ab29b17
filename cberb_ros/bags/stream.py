"""A bag streamed in blocks of rows aligned by header stamp, for flat-memory analysis.

:class:`StampAligner` takes the steps of :meth:`cberb_ros.bags.reader.BagReader.iter_batches`
(one per chunk), decodes each role's messages in bulk into columns (``stamp`` plus whatever
the role's decoder returns) and hands out blocks: every row of every role whose stamp is at
or below the *frontier*, the smallest newest stamp among the roles that may still receive
messages. A row of one topic and the row of another with the same stamp therefore land in
the same block, as long as each topic's stamps rise in the order it was recorded (gyro_sim's
do: they sit on its sample grid). A block is cut when the driving role (the frequencies)
has ``block_rows`` rows below the frontier; with ``block_rows=None`` the whole bag is one
block, which is the whole-bag path the streamed one is tested against.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from cberb_ros.bags.payloads import Payloads
from cberb_ros.bags.reader import MessageBatch, ReadStep

Columns = dict[str, npt.NDArray[Any]]
"""Decoded rows of one role: equal-length arrays, ``stamp`` (int64 ns) among them."""

Decoder = Callable[[Payloads, npt.NDArray[np.int64]], Columns]
"""Payloads and log times of one topic to columns."""

# Raw messages of a role are decoded together once this many are pending.
DECODE_ROWS = 16_384


class GrowingArray:
    """A 1-D array that grows in place (amortised doubling); ``values`` is a view."""

    def __init__(self, dtype: npt.DTypeLike, capacity: int = 1024) -> None:
        self._data = np.empty(max(int(capacity), 16), dtype=dtype)
        self._n = 0

    def __len__(self) -> int:
        """Number of values."""
        return self._n

    @property
    def values(self) -> npt.NDArray[Any]:
        """The values so far (a view: copy it before extending again)."""
        return self._data[: self._n]

    def extend(self, values: npt.ArrayLike) -> None:
        """Append ``values``, converting them to the array's dtype."""
        v = np.asarray(values)
        need = self._n + v.size
        if need > self._data.size:
            grown = np.empty(max(need, int(self._data.size * 1.5) + 16), self._data.dtype)
            grown[: self._n] = self._data[: self._n]
            self._data = grown
        self._data[self._n : need] = v.ravel()
        self._n = need

    def retype(self, dtype: npt.DTypeLike) -> None:
        """Convert the stored values to ``dtype`` (to widen an integer type, say)."""
        self._data = self._data.astype(dtype)


@dataclass
class Role:
    """One topic of the stream and how to decode it."""

    topic: str
    decode: Decoder


@dataclass
class _State:
    role: Role
    pending: list[MessageBatch] = field(default_factory=list)
    pending_rows: int = 0
    columns: list[Columns] = field(default_factory=list)
    rows: int = 0
    max_stamp: int | None = None
    ended: bool = False


def _concat(parts: list[Columns]) -> Columns:
    if len(parts) == 1:
        return parts[0]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _take(cols: Columns, mask: npt.NDArray[np.bool_]) -> Columns:
    return {k: v[mask] for k, v in cols.items()}


class StampAligner:
    """Blocks of stamp-aligned rows of several roles; see the module docstring.

    Args:
        roles: Role name -> topic and decoder.
        driver: The role whose row count sets the block size.
        block_rows: Driver rows per block; None: one block at the end.
    """

    def __init__(self, roles: Mapping[str, Role], driver: str, block_rows: int | None) -> None:
        self._states = {name: _State(role) for name, role in roles.items()}
        self._by_topic = {role.topic: name for name, role in roles.items()}
        self._driver = driver
        self._block = block_rows
        self._next_attempt = block_rows or 0
        self.steps = 0
        self.blocks = 0

    def feed(self, step: ReadStep) -> Iterator[dict[str, Columns]]:
        """Take one reader step; yield the blocks it completes."""
        self.steps += 1
        for batch in step.batches:
            name = self._by_topic.get(batch.topic)
            if name is None or not len(batch):
                continue
            st = self._states[name]
            st.pending.append(batch)
            st.pending_rows += len(batch)
            if st.pending_rows >= DECODE_ROWS:
                self._decode(st)
        for topic in step.ended:
            name = self._by_topic.get(topic)
            if name is not None:
                self._states[name].ended = True
        if self._block is None:
            return
        driver = self._states[self._driver]
        if driver.rows + driver.pending_rows < self._next_attempt:
            return
        yield from self._cut(final=False)

    def finish(self) -> Iterator[dict[str, Columns]]:
        """Everything still buffered, as the last block."""
        yield from self._cut(final=True)

    # --- internals ------------------------------------------------------------------

    def _decode(self, st: _State) -> None:
        if not st.pending:
            return
        batches, st.pending, st.pending_rows = st.pending, [], 0
        log = np.concatenate([b.log_time_ns for b in batches])
        payloads = _join([b.payloads for b in batches])
        cols = st.role.decode(payloads, log)
        n = int(cols["stamp"].size)
        if n:
            st.columns.append(cols)
            st.rows += n
            top = int(cols["stamp"].max())
            st.max_stamp = top if st.max_stamp is None else max(st.max_stamp, top)

    def _frontier(self) -> float:
        tops: list[float] = []
        for st in self._states.values():
            if st.ended:
                continue
            if st.max_stamp is None:
                return -np.inf
            tops.append(st.max_stamp)
        return min(tops) if tops else np.inf

    def _cut(self, *, final: bool) -> Iterator[dict[str, Columns]]:
        for st in self._states.values():
            self._decode(st)
        frontier = np.inf if final else self._frontier()
        driver = self._states[self._driver]
        merged = {
            name: _concat(st.columns) if st.columns else None for name, st in self._states.items()
        }
        eligible = 0
        d = merged[self._driver]
        if d is not None:
            eligible = int(np.count_nonzero(d["stamp"] <= frontier))
        if not final and eligible < (self._block or 0):
            # The frontier lags (a topic behind the others): try again after more rows.
            for name, st in self._states.items():
                kept = merged[name]
                st.columns = [kept] if kept is not None else []
            self._next_attempt = driver.rows + max(1, (self._block or 0) // 2)
            return
        block: dict[str, Columns] = {}
        for name, st in self._states.items():
            cols = merged[name]
            if cols is None:
                st.columns, st.rows = [], 0
                continue
            if final:
                block[name] = cols
                st.columns, st.rows = [], 0
                continue
            inside = cols["stamp"] <= frontier
            block[name] = _take(cols, inside)
            rest = _take(cols, ~inside)
            st.columns = [rest] if rest["stamp"].size else []
            st.rows = int(rest["stamp"].size)
        self._next_attempt = driver.rows + (self._block or 0)
        if any(c["stamp"].size for c in block.values()):
            self.blocks += 1
            yield block


def _join(parts: list[Payloads]) -> Payloads:
    """Payload parts of one topic as one: an ``(N, size)`` array when they all are one."""
    if len(parts) == 1:
        return parts[0]
    if all(isinstance(p, np.ndarray) for p in parts) and len({p.shape[1] for p in parts}) == 1:  # type: ignore[union-attr]
        return np.concatenate(parts)  # type: ignore[arg-type]
    out: list[bytes] = []
    for p in parts:
        if isinstance(p, np.ndarray):
            out.extend(bytes(r) for r in p)
        else:
            out.extend(bytes(r) for r in p)
    return out


__all__ = ["DECODE_ROWS", "Columns", "Decoder", "GrowingArray", "Role", "StampAligner"]
