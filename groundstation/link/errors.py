"""Typed link-layer exceptions: everything above ``link/`` catches these, never a bare ``None``.

The command and parameter clients (``commands.py``, ``params.py``) add their own
``CommandRejected`` etc. on top of ``LinkError``.
"""

from __future__ import annotations


class LinkError(RuntimeError):
    """Base class of every link-layer failure."""


class LinkUrlError(LinkError, ValueError):
    """A connection string is malformed (the message is one line, fit for the user)."""


class LinkUnreachable(LinkError):
    """The transport could not be opened (connection refused, no such device, port in use)."""


class LinkTimeout(LinkError, TimeoutError):
    """Nothing matching arrived before the deadline (measured on the session clock)."""


class LinkClosed(LinkError):
    """The connection was closed, or a replayed log reached its end."""
