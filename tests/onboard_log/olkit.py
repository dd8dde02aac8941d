"""Shared helpers: a live SIL vehicle with a card stand-in, driven over real UDP."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from groundstation.gnc_mirror.params import ParamTable
from groundstation.link.commands import CommandClient
from groundstation.link.connection import Connection
from groundstation.sil.serve import ServedVehicle, ServeOptions

CAL_TIME_S = 0.5
SPEED = 3.0


class Live:
    def __init__(self, sd_dir: Path | None, *, params: dict[str, float] | None = None,
                 capacity: int | None = None, speed: float = SPEED,
                 ground_tlog: Path | None = None) -> None:
        table = ParamTable({"CAL_TIME": CAL_TIME_S, **(params or {})})
        self.served = ServedVehicle("udpin:127.0.0.1:0", options=ServeOptions(
            speed=speed, params=table, sd_dir=sd_dir, sd_capacity_bytes=capacity))
        self.port = self.served.conn.local_address[1]
        self.served.start()
        self.gcs = Connection(f"udpout:127.0.0.1:{self.port}", heartbeat_hz=5.0)
        self.writer = None
        if ground_tlog is not None:
            from groundstation.link.tlog import TlogWriter

            self.writer = TlogWriter(ground_tlog)
            self.gcs.add_frame_hook(self.writer.hook)
        self.texts: list[str] = []
        self.named: dict[str, int] = {}
        self.sys_status: Any = None
        self.gcs.subscribe(self._on)
        self.gcs.wait_for(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1,
                          5.0)
        self.cmd = CommandClient(self.gcs)

    def _on(self, m: Any) -> None:
        t = m.get_type()
        if t == "STATUSTEXT":
            self.texts.append(m.text)
        elif t == "NAMED_VALUE_INT":
            self.named[m.name] = m.value
        elif t == "SYS_STATUS":
            self.sys_status = m

    @property
    def vehicle(self):
        return self.served.vehicle

    @property
    def logger(self):
        return self.vehicle.onboard_log.logger

    def wait_sim(self, t_s: float, wall_s: float = 20.0) -> None:
        deadline = time.monotonic() + wall_s
        while self.vehicle.t_s < t_s and time.monotonic() < deadline:
            self.gcs.poll(0.02)
        assert self.vehicle.t_s >= t_s, "the SIL vehicle stalled"

    def wait_for(self, cond, wall_s: float = 10.0) -> None:
        deadline = time.monotonic() + wall_s
        while not cond() and time.monotonic() < deadline:
            self.gcs.poll(0.02)
        assert cond()

    def fly_one_log(self, armed_s: float = 1.0) -> Path:
        """Calibrate, arm, stay armed ``armed_s`` (sim), disarm; the closed log's path."""
        self.wait_sim(CAL_TIME_S + 0.3)
        n = len(self.logger.files)
        assert self.cmd.arm(timeout_s=1.0).accepted
        self.wait_sim(self.vehicle.t_s + armed_s)
        assert self.cmd.disarm(timeout_s=1.0).accepted
        self.wait_for(lambda: len(self.logger.files) == n + 1 and self.logger.current is None)
        assert self.logger.wait_idle()
        card = self.vehicle.onboard_log.card
        return card.log_dir / self.logger.files[-1]

    def close(self) -> None:
        self.gcs.close()
        if self.writer is not None:
            self.writer.close()
        self.served.stop()
