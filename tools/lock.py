"""Check the venv against requirements/lock.txt, or write the lock from the venv.

``python tools/lock.py LOCK`` exits 1, naming each package, where an installed
distribution is missing from the lock or installed at another version (pip's constraints
pin what the lock names but let an unnamed new dependency in unpinned).
``python tools/lock.py --write LOCK`` writes the lock from what this interpreter has.
"""

from __future__ import annotations

import argparse
import re
import sys
from importlib import metadata
from pathlib import Path

HEADER = (
    "# The environment `make setup` builds: every package at one exact version (pip"
    " constraints).\n"
    "# Python 3.11 on Linux x86_64. Refresh with `make lock` (a fresh venv, unpinned"
    " install, freeze).\n"
    "# A ROS install (rosdep, colcon) does not read this file.\n"
)
OWN = "cberb_ros"


def _key(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def installed() -> dict[str, tuple[str, str]]:
    """Installed distributions but this project: normalised name -> (name, version)."""
    out: dict[str, tuple[str, str]] = {}
    for dist in metadata.distributions():
        name = dist.metadata["Name"]
        if name and _key(name) != _key(OWN):
            out[_key(name)] = (name, dist.version)
    return out


def read_lock(path: Path) -> dict[str, str]:
    pins: dict[str, str] = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            pins[_key(name)] = version.strip()
    return pins


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("lock", type=Path)
    parser.add_argument("--write", action="store_true", help="write the lock from this venv")
    args = parser.parse_args(argv)
    have = installed()
    if args.write:
        lines = sorted(f"{n}=={v}" for n, v in have.values())
        args.lock.write_text(HEADER + "\n".join(lines) + "\n")
        print(f"{args.lock}: {len(lines)} packages")
        return 0
    pins = read_lock(args.lock)
    bad = [
        f"{name}=={version} (lock: {pins.get(key, 'not listed')})"
        for key, (name, version) in sorted(have.items())
        if pins.get(key) != version
    ]
    if bad:
        print(f"{args.lock}: installed packages the lock does not pin: " + ", ".join(bad))
        print("  run `make lock` to refresh the lock, then commit it")
        return 1
    print(f"{args.lock}: all {len(have)} installed packages match")
    return 0


if __name__ == "__main__":
    sys.exit(main())
