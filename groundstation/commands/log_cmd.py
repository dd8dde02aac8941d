"""``vtvl log ...``: flight logs (``.tlog``). ``info`` here; list/download/delete of the
vehicle's on-board logs join this group later."""

from __future__ import annotations

import json
from datetime import UTC, datetime
from typing import Any

import numpy as np
import typer

from groundstation.commands.errors import fail

log_app = typer.Typer(no_args_is_help=True, help="Flight logs (.tlog).")

GAP_S = 1.0


def _utc(time_us: int) -> str:
    try:
        return datetime.fromtimestamp(time_us / 1e6, UTC).isoformat(timespec="milliseconds")
    except (OverflowError, OSError, ValueError):
        return f"{time_us} us"


def log_summary(path: str, gap_s: float = GAP_S) -> dict[str, Any]:
    """What ``vtvl log info`` shows, as a JSON-ready dict (every frame CRC-checked).

    Raises ``TlogError`` when the file is missing, unreadable or holds no record.
    """
    from groundstation import dialect
    from groundstation.link.tlog import index_tlog

    idx = index_tlog(path, warn=False, verify=True)
    names = {i: cls.msgname for i, cls in dialect.load().mavlink_map.items()}
    ids, counts = np.unique(idx.msg_id, return_counts=True)
    messages = sorted(((names[int(i)], int(c)) for i, c in zip(ids, counts, strict=True)),
                      key=lambda kv: (-kv[1], kv[0]))
    t = idx.time_us
    gaps = []
    if len(t) > 1:
        dt = np.diff(t)
        for k in np.flatnonzero(dt > gap_s * 1e6).tolist():
            gaps.append({"after_s": (int(t[k]) - int(t[0])) / 1e6,
                         "start_utc": _utc(int(t[k])), "duration_s": int(dt[k]) / 1e6})
    summary = idx.summary
    t_min = int(t.min()) if len(t) else None
    t_max = int(t.max()) if len(t) else None
    return {
        "path": str(path),
        "bytes": len(idx.data),
        "records": len(idx),
        "start_utc": _utc(t_min) if t_min is not None else None,
        "end_utc": _utc(t_max) if t_max is not None else None,
        "start_time_us": t_min,
        "end_time_us": t_max,
        "duration_s": (t_max - t_min) / 1e6 if t_min is not None else 0.0,
        "messages": dict(messages),
        "unknown_ids": {str(k): v for k, v in sorted(summary.unknown_ids.items())},
        "gaps": gaps,
        "corrupt_records": summary.corrupt_records,
        "corrupt_bytes": sum(i.skipped_bytes for i in summary.issues if i.kind == "corrupt"),
        "truncated": summary.truncated,
        "non_monotonic": summary.non_monotonic,
        "warnings": [str(i) for i in summary.issues],
    }


def render(info: dict[str, Any]) -> str:
    lines = [
        f"file:      {info['path']} ({info['bytes']} bytes)",
        f"records:   {info['records']}",
        f"time:      {info['start_utc']} .. {info['end_utc']}",
        f"duration:  {info['duration_s']:.3f} s",
        f"corrupt:   {info['corrupt_records']} ({info['corrupt_bytes']} bytes skipped)"
        f"{'  truncated last record' if info['truncated'] else ''}",
        f"non-monotonic timestamps: {info['non_monotonic']}",
        f"gaps > {GAP_S:g} s: {len(info['gaps'])}",
    ]
    for g in info["gaps"]:
        lines.append(f"  at +{g['after_s']:.3f} s ({g['start_utc']}): {g['duration_s']:.3f} s")
    lines.append(f"{'MESSAGE':28s} {'COUNT':>9s}")
    for name, count in info["messages"].items():
        lines.append(f"{name:28s} {count:9d}")
    for msg_id, count in info["unknown_ids"].items():
        lines.append(f"{'unknown id ' + msg_id:28s} {count:9d}")
    return "\n".join(lines)


@log_app.command("info")
def info_command(
    file: str = typer.Argument(..., metavar="FILE.tlog", help="The log to summarise."),
    as_json: bool = typer.Option(False, "--json", help="Print machine-readable JSON."),
) -> None:
    """Duration, message counts per type, gaps, corrupt records and time range of a log.

    A damaged log is still summarised (exit 0) with its problems on stderr; a missing
    or unreadable file exits 2.

    Example: vtvl log info flight.tlog --json
    """
    from groundstation.link.tlog import TlogError

    try:
        info = log_summary(file)
    except TlogError as exc:
        fail(str(exc))
    for text in info["warnings"]:
        typer.echo(f"vtvl: warning: {text}", err=True)
    typer.echo(json.dumps(info, indent=2) if as_json else render(info))
