"""One-line user errors with meaningful exit codes (never a traceback for a user mistake)."""

from __future__ import annotations

from typing import NoReturn

import typer

EXIT_USAGE = 2      # bad input: malformed URL, missing file, unreachable port
EXIT_REFUSED = 3    # the vehicle refused (COMMAND_ACK denied, parameter rejected)
EXIT_TIMEOUT = 4    # no answer from the vehicle in time


def fail(message: str, code: int = EXIT_USAGE) -> NoReturn:
    """Print ``vtvl: error: message`` on stderr and exit with ``code``."""
    typer.echo(f"vtvl: error: {message}", err=True)
    raise typer.Exit(code)
