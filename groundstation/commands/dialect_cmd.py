"""``vtvl dialect``: where the wire contract lives, its hash and its custom messages."""

from __future__ import annotations

import json

import typer

from groundstation import dialect
from groundstation.commands.errors import fail


def dialect_command(
    as_json: bool = typer.Option(False, "--json", help="Print machine-readable JSON."),
) -> None:
    """Show the MAVLink dialect's path, SHA-256 and custom messages.

    Example: vtvl dialect --json
    """
    try:
        digest = dialect.dialect_hash()
        messages = dialect.custom_messages()
    except dialect.DialectError as exc:
        fail(str(exc))
    if as_json:
        typer.echo(json.dumps({
            "path": str(dialect.DIALECT_XML),
            "sha256": digest,
            "messages": [{"id": i, "name": n} for i, n in messages],
        }, indent=2))
        return
    typer.echo(f"dialect: {dialect.DIALECT_XML}")
    typer.echo(f"sha256:  {digest}")
    for msg_id, name in messages:
        typer.echo(f"  {msg_id:6d}  {name}")
