"""``cberb demo``: the main job on its embedded default (what ``make demo`` runs)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .figures import reproduction_table, write_figures
from .model import DeviceParameters


def run_demo(args: argparse.Namespace) -> dict[str, Any]:
    out = Path(args.out)
    device = DeviceParameters()
    rows = reproduction_table(device)
    files = write_figures(out / "figures", device, progress=not args.json)
    return {"rows": rows, "figures": [str(f) for f in files]}


def register(sub: Any, common: argparse.ArgumentParser) -> None:
    """Add the ``demo`` subcommand to the ``cberb`` parser."""
    p = sub.add_parser("demo", parents=[common], help="reproduction table, figures, live nodes")
    p.add_argument("--out", default="demo_output", metavar="DIR", help="output directory")
    p.set_defaults(handler=run_demo)
