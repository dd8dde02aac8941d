"""This process's memory: what a long live session measures and gives back.

``bench/soak.py`` and ``bench/rerun_memory.py`` read the resident set size; the live
dashboard hands glibc's free heap back to the OS now and then (``LiveDashboard``), so
RSS counts what is in use rather than what fragmentation left free.
"""

from __future__ import annotations

import ctypes
from pathlib import Path
from typing import Any

_MALLOC_TRIM: Any = None


def rss_mb() -> float:
    """This process's resident set size [MB] (Linux ``/proc``; NaN elsewhere)."""
    try:
        status = Path("/proc/self/status").read_text()
    except OSError:
        return float("nan")
    for line in status.splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def release_free_heap() -> bool:
    """glibc's ``malloc_trim(0)``: return free heap pages to the OS. False where there is
    no glibc."""
    global _MALLOC_TRIM
    if _MALLOC_TRIM is None:
        try:
            _MALLOC_TRIM = ctypes.CDLL(None).malloc_trim   # the C library in this process
        except (OSError, AttributeError):
            _MALLOC_TRIM = False
    if not _MALLOC_TRIM:
        return False
    _MALLOC_TRIM(0)
    return True
