"""Per-link statistics: rates per message type, bytes/s, sequence loss, damage, latency.

The framing loop updates the counters directly (one dict update per message keeps the
pipeline within reach of the bare parser); :meth:`LinkStats.tick` turns counts into
rates over windows of ``window_s`` of session time, and :meth:`LinkStats.snapshot`
returns a JSON-able dict.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

RATE_WINDOW_S = 1.0


class LinkStats:
    """Counters of one link.

    Attributes
    ----------
    rx_counts, tx_counts:
        Messages per message ID, received (delivered) and sent.
    rx_bytes, tx_bytes:
        Every byte read from / written to the transport.
    comp_received, comp_lost:
        Per (system_id, component_id): frames received, and frames missing from gaps in
        the 8-bit sequence number (mod 256, so more than 255 lost in a row reads short).
    bad_crc:
        Frames with a start byte and a plausible header whose checksum failed.
    bad_data:
        Damaged frames that are not a CRC failure (bad incompat flags, undecodable
        payload) plus runs of noise between frames; ``noise_bytes`` counts the bytes.
    unknown_id:
        Well-formed frames with a message ID the dialect lacks (dropped, not delivered).
    signing_rejected:
        Frames dropped because signing is on and their signature was missing or wrong.
    """

    def __init__(self, names: Mapping[int, str], window_s: float = RATE_WINDOW_S) -> None:
        self._names = names
        self.window_s = window_s
        self.rx_counts: dict[int, int] = {}
        self.tx_counts: dict[int, int] = {}
        self.rx_bytes = 0
        self.tx_bytes = 0
        self.tx_dropped_bytes = 0
        self.comp_last_seq: dict[tuple[int, int], int] = {}
        self.comp_received: dict[tuple[int, int], int] = {}
        self.comp_lost: dict[tuple[int, int], int] = {}
        self.bad_crc = 0
        self.bad_data = 0
        self.noise_bytes = 0
        self.unknown_id = 0
        self.signing_rejected = 0
        self.rtt_last_ms: float | None = None
        self.rtt_min_ms: float | None = None
        self.rtt_max_ms: float | None = None
        self._rtt_sum_ms = 0.0
        self.rtt_count = 0
        self.rates_hz: dict[int, float] = {}
        self.rx_bytes_s = 0.0
        self.tx_bytes_s = 0.0
        self._window_start_s: float | None = None
        self._window_counts: dict[int, int] = {}
        self._window_rx_bytes = 0
        self._window_tx_bytes = 0

    # -- updates -------------------------------------------------------------------
    def count_tx(self, msg_id: int, n_bytes: int) -> None:
        self.tx_counts[msg_id] = self.tx_counts.get(msg_id, 0) + 1
        self.tx_bytes += n_bytes

    def record_rtt(self, rtt_ms: float) -> None:
        """One TIMESYNC round trip [ms]."""
        self.rtt_last_ms = rtt_ms
        self.rtt_min_ms = rtt_ms if self.rtt_min_ms is None else min(self.rtt_min_ms, rtt_ms)
        self.rtt_max_ms = rtt_ms if self.rtt_max_ms is None else max(self.rtt_max_ms, rtt_ms)
        self._rtt_sum_ms += rtt_ms
        self.rtt_count += 1

    def tick(self, now_s: float) -> None:
        """Close the rate window when ``window_s`` of session time has passed."""
        if self._window_start_s is None:
            self._window_start_s = now_s
            return
        dt_s = now_s - self._window_start_s
        if dt_s < self.window_s:
            return
        prev = self._window_counts
        self.rates_hz = {k: (v - prev.get(k, 0)) / dt_s for k, v in self.rx_counts.items()}
        self.rx_bytes_s = (self.rx_bytes - self._window_rx_bytes) / dt_s
        self.tx_bytes_s = (self.tx_bytes - self._window_tx_bytes) / dt_s
        self._window_counts = dict(self.rx_counts)
        self._window_rx_bytes = self.rx_bytes
        self._window_tx_bytes = self.tx_bytes
        self._window_start_s = now_s

    # -- reading ---------------------------------------------------------------------
    @property
    def rtt_mean_ms(self) -> float | None:
        return self._rtt_sum_ms / self.rtt_count if self.rtt_count else None

    def name(self, msg_id: int) -> str:
        return self._names.get(msg_id, f"UNKNOWN_{msg_id}")

    def loss_fraction(self, system_id: int, component_id: int) -> float:
        key = (system_id, component_id)
        got = self.comp_received.get(key, 0)
        lost = self.comp_lost.get(key, 0)
        return lost / (got + lost) if got + lost else 0.0

    def snapshot(self) -> dict[str, Any]:
        """Everything as plain JSON types (message names as keys, rates in Hz)."""
        messages = {
            self.name(k): {"count": n, "rate_hz": round(self.rates_hz.get(k, 0.0), 3)}
            for k, n in sorted(self.rx_counts.items(), key=lambda kv: self.name(kv[0]))
        }
        components = {
            f"{s}/{c}": {
                "received": self.comp_received.get((s, c), 0),
                "lost": self.comp_lost.get((s, c), 0),
                "loss_fraction": round(self.loss_fraction(s, c), 6),
            }
            for (s, c) in sorted(self.comp_received)
        }
        return {
            "rx_messages": sum(self.rx_counts.values()),
            "tx_messages": sum(self.tx_counts.values()),
            "rx_bytes": self.rx_bytes,
            "tx_bytes": self.tx_bytes,
            "rx_bytes_s": round(self.rx_bytes_s, 1),
            "tx_bytes_s": round(self.tx_bytes_s, 1),
            "tx_dropped_bytes": self.tx_dropped_bytes,
            "messages": messages,
            "sent": {self.name(k): n for k, n in sorted(self.tx_counts.items())},
            "components": components,
            "bad_crc": self.bad_crc,
            "bad_data": self.bad_data,
            "noise_bytes": self.noise_bytes,
            "unknown_id": self.unknown_id,
            "signing_rejected": self.signing_rejected,
            "rtt_ms": {
                "last": self.rtt_last_ms,
                "min": self.rtt_min_ms,
                "mean": self.rtt_mean_ms,
                "max": self.rtt_max_ms,
                "count": self.rtt_count,
            },
        }
