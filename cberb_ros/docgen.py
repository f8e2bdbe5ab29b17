"""Tables in the docs that restate code, regenerated from it: ``python -m cberb_ros.docgen``.

Each generated block sits between ``<!-- generated: NAME -->`` and ``<!-- end: NAME -->``
lines; ``--check`` exits 1 (naming the file and block) where a block differs from what
the code says, which ``test/test_docs.py`` runs. ``make docs`` rewrites them.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from pathlib import Path

from .launching import argument_table
from .robot.settings import robot_parameter_table
from .sensor.settings import parameter_table

__all__ = ["BLOCKS", "FILES", "main", "render"]

BLOCKS: dict[str, Callable[[], str]] = {
    "parameters": lambda: parameter_table(),
    "parameters-detailed": lambda: parameter_table(detailed=True),
    "robot-parameters": robot_parameter_table,
    "launch-gyro-sim": lambda: argument_table("gyro_sim.launch.py"),
    "launch-replay": lambda: argument_table("replay.launch.py"),
}
FILES = ("README.md", "docs/nodes.md")

_BLOCK = re.compile(
    r"(?P<open><!-- generated: (?P<name>[a-z0-9-]+) -->\n)"
    r"(?P<body>.*?)"
    r"(?P<close><!-- end: (?P=name) -->)",
    re.S,
)


def render(text: str) -> str:
    """``text`` with every generated block replaced by what the code says now."""

    def one(m: re.Match[str]) -> str:
        name = m.group("name")
        if name not in BLOCKS:
            raise KeyError(f"unknown generated block {name!r}; known: {', '.join(BLOCKS)}")
        return m.group("open") + BLOCKS[name]() + m.group("close")

    return _BLOCK.sub(one, text)


def blocks(text: str) -> list[str]:
    """Names of the generated blocks in ``text``."""
    return [m.group("name") for m in _BLOCK.finditer(text)]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m cberb_ros.docgen", description=__doc__)
    parser.add_argument("--check", action="store_true", help="report drift, write nothing")
    parser.add_argument("--root", default=".", help="project root (default: .)")
    args = parser.parse_args(argv)
    stale = []
    for rel in FILES:
        path = Path(args.root) / rel
        text = path.read_text(encoding="utf-8")
        new = render(text)
        if new != text:
            stale.append(rel)
            if not args.check:
                path.write_text(new, encoding="utf-8")
    if args.check and stale:
        print(
            f"generated tables out of date in {', '.join(stale)}; run `make docs`", file=sys.stderr
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
