"""The portable core cross-compiles for the Teensy 4.1's Cortex-M7 without warnings."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

FW = Path(__file__).resolve().parents[2] / "firmware" / "teensy"


@pytest.mark.skipif(shutil.which("arm-none-eabi-g++") is None,
                    reason="arm-none-eabi-g++ not installed (Debian gcc-arm-none-eabi, "
                           "libnewlib-arm-none-eabi, libstdc++-arm-none-eabi-newlib; "
                           ".ci/run installs them)")
def test_core_cross_compiles_for_cortex_m7(tmp_path, capsys):
    proc = subprocess.run(
        ["make", "-C", str(FW), "target-check", f"BUILD={tmp_path / 'build'}",
         f"GEN={tmp_path / 'gen'}"],
        capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "warning" not in proc.stderr.lower()
    m = re.search(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+[0-9a-f]+\s+\S*target_image\.elf$",
                  proc.stdout, re.M)
    assert m, proc.stdout
    text, data, bss = (int(x) for x in m.groups())
    assert 0 < text < 8 * 1024 * 1024          # Teensy 4.1: 8 MB flash
    assert data + bss < 512 * 1024             # well inside the 512 KB tightly coupled RAM
    with capsys.disabled():
        print(f"\ncore on Cortex-M7: flash {text + data} B, RAM {data + bss} B "
              f"(text {text}, data {data}, bss {bss})")
