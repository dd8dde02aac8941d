"""CLI plumbing shared by the commands that talk to a vehicle (arm, params, tune ...).

One place turns link failures into the CLI's one-line errors and exit codes
(:mod:`groundstation.commands.errors`): a malformed URL or a transport that cannot be
opened is a usage error (2), a vehicle refusal is 3, silence is 4. Nothing here knows a
command's meaning; the command modules call :class:`~groundstation.link.commands.CommandClient`
and :class:`~groundstation.link.params.ParamClient` through it.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import typer

from groundstation.commands.errors import EXIT_REFUSED, EXIT_TIMEOUT, EXIT_USAGE, fail
from groundstation.link.connection import GCS_HEARTBEAT_HZ

#: where ``vtvl vehicle sil --listen`` answers by default
DEFAULT_CONNECT = "udpout:127.0.0.1:14560"
CONNECT_ENV = "VTVL_CONNECT"
#: how long to wait for the first message from the vehicle [s, wall]
ANSWER_WAIT_S = 3.0
VEHICLE_SYSID = 1

CONNECT_HELP = ("Vehicle link URL: udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT, "
                "tcpin:HOST:PORT, serial:/dev/ttyACM0:115200, pty:PATH (env VTVL_CONNECT).")


def connect_option() -> Any:
    """The ``--connect URL`` option every vehicle command takes."""
    return typer.Option(DEFAULT_CONNECT, "--connect", "-c", envvar=CONNECT_ENV,
                        help=CONNECT_HELP, show_envvar=False)


def json_option() -> Any:
    return typer.Option(False, "--json", help="Print machine-readable JSON on stdout.")


def timeout_option(default: float = 1.0) -> Any:
    return typer.Option(default, "--timeout", min=0.05,
                        help="Seconds to wait for each answer before re-sending "
                             "(3 re-sends).")


@contextmanager
def vehicle_connection(url: str, *, wait_s: float | None = None,
                       heartbeat_hz: float = GCS_HEARTBEAT_HZ) -> Iterator[Any]:
    """Open ``url`` as a ground station and wait until the vehicle answers.

    Exits with a one-line error: 2 for a malformed URL or a transport that cannot be
    opened, 4 when nothing from system 1 arrives within ``wait_s`` (default
    :data:`ANSWER_WAIT_S`).
    """
    if wait_s is None:
        wait_s = ANSWER_WAIT_S
    from groundstation.link.connection import Connection
    from groundstation.link.errors import LinkError, LinkTimeout, LinkUnreachable, LinkUrlError

    try:
        conn = Connection(url, heartbeat_hz=heartbeat_hz)
    except LinkUrlError as exc:
        fail(f"bad --connect URL: {exc}", EXIT_USAGE)
    except LinkUnreachable as exc:
        fail(f"cannot open {url}: {exc}", EXIT_USAGE)
    except (LinkError, OSError, ValueError) as exc:
        fail(f"cannot open {url}: {exc}", EXIT_USAGE)
    try:
        try:
            # our first poll sends a heartbeat: a udpin vehicle learns our address from it
            # and starts streaming, so any message from it means it is there
            conn.wait_for(lambda m: m.get_srcSystem() == VEHICLE_SYSID, wait_s,
                          wall_timeout_s=wait_s)
        except LinkTimeout:
            fail(f"no answer from a vehicle on {url} within {wait_s:g} s (is it running? "
                 "e.g. `vtvl vehicle sil --listen udpin:127.0.0.1:14560`)", EXIT_TIMEOUT)
        yield conn
    finally:
        conn.close()


def report_command(label: str, call: Callable[[], Any], as_json: bool,
                   extra: dict[str, Any] | None = None, *, quiet: bool = False) -> Any:
    """Run one acknowledged command and print its outcome.

    Accepted: ``label: accepted`` (or a JSON object). Refused: the vehicle's reason on
    stderr, exit 3. No final ACK: exit 4. A bad argument the client rejects before
    sending (ValueError): exit 2. ``quiet``: print nothing on success (the caller
    reports once it has the whole outcome).
    """
    from groundstation.link.commands import CommandRejected, CommandTimeout, MavResult

    try:
        res = call()
    except CommandRejected as exc:
        name = exc.result.name if isinstance(exc.result, MavResult) else str(exc.result)
        reason = exc.reason or "the vehicle sent no reason"
        if as_json:
            typer.echo(json.dumps({"command": label, "accepted": False, "result": name,
                                   "reason": exc.reason, **(extra or {})}))
        fail(f"{label} refused ({name}): {reason}", EXIT_REFUSED)
    except CommandTimeout as exc:
        if as_json:
            typer.echo(json.dumps({"command": label, "accepted": False, "result": "TIMEOUT",
                                   "reason": str(exc), **(extra or {})}))
        fail(f"{label}: {exc}", EXIT_TIMEOUT)
    except ValueError as exc:
        fail(f"{label}: {exc}", EXIT_USAGE)
    if quiet:
        return res
    if as_json:
        typer.echo(json.dumps({"command": label, "accepted": True, "result": "ACCEPTED",
                               "reason": None, "attempts": res.attempts,
                               "elapsed_s": round(res.elapsed_s, 4), **(extra or {})}))
    else:
        tries = "" if res.attempts == 1 else f" after {res.attempts} attempts"
        typer.echo(f"{label}: accepted{tries}")
    return res
