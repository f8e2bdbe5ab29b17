"""Fixtures of the soak and storm tests: a probe node and a process spawner, both cleaned up."""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("rclpy")

import _rosutil

_serial = itertools.count()


class Spawner:
    """Starts console scripts on one domain; every process is stopped (SIGINT) at teardown."""

    def __init__(self, domain: int, log_dir: Path) -> None:
        self.domain = domain
        self.log_dir = log_dir
        self.procs: list[_rosutil.Proc] = []

    @staticmethod
    def namespace() -> str:
        """A namespace no other test (or concurrent run on the same domain) uses."""
        return f"/cberb_soak_{os.getpid()}_{next(_serial)}"

    def console(self, name: str, *args: str, tag: str | None = None) -> _rosutil.Proc:
        tag = tag or f"{name}_{len(self.procs)}"
        proc = _rosutil.Proc.console(name, args, self.domain, self.log_dir, tag)
        self.procs.append(proc)
        return proc

    def node(self, name: str, params: dict[str, Any], ns: str, **kw: Any) -> _rosutil.Proc:
        return self.console(name, *_rosutil.ros_args(params, ns), **kw)

    def stop_all(self) -> list[tuple[_rosutil.Proc, int]]:
        return [(p, p.stop()[0]) for p in self.procs]


@pytest.fixture
def probe() -> Iterator[_rosutil.Probe]:
    with _rosutil.Probe(_rosutil.base_domain(), "soak_probe") as p:
        yield p


@pytest.fixture
def spawn(tmp_path: Path) -> Iterator[Spawner]:
    s = Spawner(_rosutil.base_domain(), tmp_path)
    try:
        yield s
    finally:
        s.stop_all()
