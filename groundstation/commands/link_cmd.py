"""``vtvl link ...``: look at a live or replayed MAVLink link."""

from __future__ import annotations

import json
import sys
import time
from typing import Any

import typer

from groundstation.commands.errors import fail

link_app = typer.Typer(no_args_is_help=True, help="Inspect MAVLink links.")

REFRESH_S = 1.0


def _fmt_ms(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def render_table(snap: dict[str, Any]) -> str:
    """The inspector view of a :meth:`Connection.snapshot`, as plain text."""
    state = "up" if snap["transport_up"] else "DOWN"
    lines = [
        f"{snap['url']}  t={snap['elapsed_s']:.1f} s  transport {state}",
        f"{'MESSAGE':28s} {'COUNT':>9s} {'RATE_HZ':>9s}",
    ]
    for name, m in snap["messages"].items():
        lines.append(f"{name:28s} {m['count']:9d} {m['rate_hz']:9.2f}")
    lines.append(f"{'COMPONENT':10s} {'UP':4s} {'RECEIVED':>9s} {'LOST':>7s} {'LOSS_%':>7s}")
    for key, c in snap["components"].items():
        up = snap["presence"].get(key, {}).get("up")
        lines.append(
            f"{key:10s} {'yes' if up else ('no' if up is not None else '-'):4s} "
            f"{c['received']:9d} {c['lost']:7d} {100 * c['loss_fraction']:7.2f}"
        )
    rtt = snap["rtt_ms"]
    lines.append(
        f"rx {snap['rx_bytes_s'] / 1e3:.1f} kB/s  tx {snap['tx_bytes_s'] / 1e3:.1f} kB/s  "
        f"bad_crc {snap['bad_crc']}  bad_data {snap['bad_data']} ({snap['noise_bytes']} B)  "
        f"unknown_id {snap['unknown_id']}  signing_rejected {snap['signing_rejected']}"
    )
    lines.append(
        f"latency (TIMESYNC RTT) ms: last {_fmt_ms(rtt['last'])}  min {_fmt_ms(rtt['min'])}  "
        f"mean {_fmt_ms(rtt['mean'])}  max {_fmt_ms(rtt['max'])}  n={rtt['count']}"
    )
    return "\n".join(lines)


@link_app.command("inspect")
def inspect(
    url: str = typer.Argument(..., help="Connection string, e.g. udpin:127.0.0.1:14550"),
    duration: float | None = typer.Option(
        None, "--duration", min=0.0, help="Stop after S seconds."
    ),
    json_out: bool = typer.Option(False, "--json", help="Print one final JSON snapshot instead."),
) -> None:
    """Live table of message rates, sequence loss, bad data and TIMESYNC latency."""
    from groundstation.link.connection import Connection
    from groundstation.link.errors import LinkError

    try:
        conn = Connection(url)
    except LinkError as exc:
        fail(str(exc))
    live = not json_out
    clear = "\x1b[H\x1b[J" if live and sys.stdout.isatty() else ""
    t_end = None if duration is None else time.monotonic() + duration
    next_refresh = time.monotonic() + REFRESH_S
    try:
        with conn:
            while t_end is None or time.monotonic() < t_end:
                conn.poll(0.05)
                if getattr(conn.transport, "exhausted", False):
                    conn.poll(0.0)
                    break
                if live and time.monotonic() >= next_refresh:
                    next_refresh += REFRESH_S
                    typer.echo(clear + render_table(conn.snapshot()) + ("" if clear else "\n"))
            snap = conn.snapshot()
    except KeyboardInterrupt:
        snap = conn.snapshot()
    except LinkError as exc:
        fail(str(exc))
    if json_out:
        typer.echo(json.dumps(snap, indent=2, sort_keys=True))
    else:
        typer.echo(clear + render_table(snap))
