"""The vehicle's signing key and timestamp, persisted like the firmware's EEPROM record.

MAVLink 2 signing (https://mavlink.io/en/guide/message_signing.html): the vehicle must
never reuse a timestamp after a reboot, so the last one is stored and the next boot starts
past it (and past the wall clock). The key arrives in SETUP_SIGNING over USB while
disarmed; an all-zero key turns signing off. The file is written atomically with mode
0600; it is the only place the key is kept (never in a tlog).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from groundstation.link.signing import KEY_LEN_BYTES, signing_timestamp_now

#: a reboot resumes this far past the stored timestamp (10 us units): covers the time
#: between the last periodic save and the power loss
RESUME_MARGIN = 60 * 100_000


@dataclass
class SigningRecord:
    key: bytes
    timestamp: int


class SigningStore:
    """Key + last timestamp in ``path`` (JSON, hex key)."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    def load(self) -> SigningRecord | None:
        try:
            data = json.loads(self.path.read_text())
            key = bytes.fromhex(data["key"])
            ts = int(data["timestamp"])
        except FileNotFoundError:
            return None
        except (OSError, ValueError, KeyError, TypeError):
            return None  # an unreadable record means "not provisioned", never a crash
        if len(key) != KEY_LEN_BYTES:
            return None
        return SigningRecord(key, ts)

    def save(self, record: SigningRecord | None) -> None:
        if record is None:
            self.path.unlink(missing_ok=True)
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as f:
            json.dump({"key": record.key.hex(), "timestamp": int(record.timestamp)}, f)
        os.replace(tmp, self.path)


def resume_timestamp(stored: int) -> int:
    """First timestamp after a reboot: past the stored one and not behind the wall clock."""
    return max(stored + RESUME_MARGIN, signing_timestamp_now())
