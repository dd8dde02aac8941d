"""The MAVLink link layer: URLs, transports, framing, clock, stats, presence, signing.

Import :class:`groundstation.link.connection.Connection` for a live or replayed link.
"""
