"""``cberb bag-repair``: repair a bag and say what it kept and what it could not keep."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["cmd_bag_repair"]


def cmd_bag_repair(args: argparse.Namespace) -> dict[str, Any]:
    from cberb_ros.bags.repair import repair_bag

    report = repair_bag(args.dir)
    lost, lost_from = report.messages_lost
    out = {
        "bag": str(report.path),
        "messages": dict(report.messages_per_topic),
        "message_count": report.message_count,
        "was_damaged": report.was_damaged,
        "rewritten_files": [str(p) for p in report.rewritten_files],
        "damaged_files": [str(p) for p in report.damaged_files],
        "truncations": [str(t) for t in report.truncations],
        "metadata_problem": report.metadata_problem or None,
        "files": [f.as_dict() for f in report.files],
        "messages_lost": lost,
        "messages_lost_from": lost_from,
    }
    if not args.json:
        lines: dict[str, Any] = {k: out[k] for k in ("bag", "message_count", "was_damaged")}
        lines["messages lost"] = (
            "unknown (a dropped chunk had no message index)"
            if lost is None
            else f"{sum(lost.values())}"
            + "".join(f", {t} {n}" for t, n in sorted(lost.items()))
            + f" (against {lost_from})"
        )
        if report.metadata_problem:
            lines["metadata.yaml"] = f"rebuilt ({report.metadata_problem})"
        for f in report.files:
            lines[f.path.name] = (
                ("rewritten" if f.rewritten else "intact")
                + f", {f.damaged_chunks} damaged chunk(s), "
                + (
                    "messages lost in dropped chunks: unknown"
                    if f.messages_lost is None
                    else f"{sum(f.messages_lost.values())} messages lost in dropped chunks"
                )
                + (f", {len(f.damage)} damaged range(s)" if f.damage else "")
                + (", truncated" if f.truncation else "")
            )
        return lines
    return out
