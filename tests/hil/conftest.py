"""Fixtures for the HIL/SITL tests: the firmware really compiled (once per session, by
:mod:`groundstation.hil.firmware` into a private directory so a test run never races
another build in the ignored ``firmware/teensy/build/``), and a pty null-modem.
"""

from __future__ import annotations

import os
import select
import threading
import tty
from pathlib import Path

import pytest

from groundstation.hil import firmware as fw


@pytest.fixture(scope="session")
def sitl_build(tmp_path_factory) -> fw.HostBuild:
    missing = fw.toolchain_missing()
    if missing:
        pytest.skip(f"the firmware host build needs {', '.join(missing)} (.ci/run installs them)")
    root = tmp_path_factory.mktemp("hilfw")
    try:
        return fw.build(root / "host", root / "generated", targets=("vtvl_sitl",))
    except fw.FirmwareError as exc:
        pytest.fail(f"{exc}\n{exc.output}")


class NullModem:
    """Two pty pairs with their masters cross-connected by a thread: what one slave
    writes, the other reads -- a serial cable between two programs that each open a
    tty by path (the SITL's ``--serial`` and ``vtvl hil --connect serial:``)."""

    def __init__(self) -> None:
        self._fds: list[int] = []
        self.masters: list[int] = []
        self.paths: list[str] = []
        for _ in range(2):
            m, s = os.openpty()
            tty.setraw(s)          # we keep the slave open: the master never reads EIO
            os.set_blocking(m, False)
            self._fds += [m, s]
            self.masters.append(m)
            self.paths.append(os.ttyname(s))
        self.bytes = [0, 0]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="null-modem", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        a, b = self.masters
        peer = {a: b, b: a}
        while not self._stop.is_set():
            ready, _, _ = select.select([a, b], [], [], 0.05)
            for fd in ready:
                try:
                    data = os.read(fd, 65536)
                except (BlockingIOError, OSError):
                    continue
                self.bytes[self.masters.index(fd)] += len(data)
                view = memoryview(data)
                while view:
                    try:
                        n = os.write(peer[fd], view)
                        view = view[n:]
                    except BlockingIOError:
                        select.select([], [peer[fd]], [], 0.05)
                    except OSError:
                        break

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass


@pytest.fixture
def null_modem():
    nm = NullModem()
    yield nm
    nm.close()


@pytest.fixture
def sitl_binary(sitl_build) -> Path:
    return sitl_build.sitl
