"""The ground station's flight recorder: every frame of a connection into a ``.tlog``,
with the link's outages marked in the log itself.

When the transport goes down or comes back (USB unplugged, radio out of range), a
STATUSTEXT "VTVL LINK DOWN (reason)" / "VTVL LINK UP (reason)" from the ground station's
own IDs is written straight into the log (never sent on the link), so a replay shows
where the gap is and why. Vehicle presence changes (heartbeat timeouts) are marked the
same way with the component they concern.
"""

from __future__ import annotations

import os
from typing import Any

from groundstation.link.connection import Connection
from groundstation.link.presence import LinkEvent
from groundstation.link.tlog import TlogWriter

MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6


class GroundRecorder:
    """Record ``conn`` into ``path``; close (or use as a context manager) to flush."""

    def __init__(self, conn: Connection, path: str | os.PathLike[str]) -> None:
        self.conn = conn
        self.writer = TlogWriter(path)
        # a separate encoder: markers must not consume the link's sequence numbers
        self._marker = conn.module.MAVLink(None, srcSystem=conn.system_id,
                                           srcComponent=conn.component_id)
        self._unhook = conn.add_frame_hook(self.writer.hook)
        self._unevent = conn.on_event(self._on_event)
        self.marks: list[str] = []

    def _on_event(self, ev: LinkEvent) -> None:
        who = "" if (ev.system_id, ev.component_id) == (0, 0) else \
            f" {ev.system_id}/{ev.component_id}"
        reason = f" ({ev.reason})" if getattr(ev, "reason", "") else ""
        text = f"VTVL LINK {ev.kind.upper()}{who}{reason}"[:50]
        severity = MAV_SEVERITY_WARNING if ev.kind == "down" else MAV_SEVERITY_INFO
        msg = self._marker.statustext_encode(severity, text.encode())
        self.writer.write(msg.pack(self._marker), self.conn.clock.unix_time_us())
        self.marks.append(text)

    def close(self) -> None:
        self._unhook()
        self._unevent()
        self.writer.close()

    def __enter__(self) -> GroundRecorder:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
