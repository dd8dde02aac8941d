"""Build the PIL image once per session into a private directory; boot QEMU per test.

Skipped (with the reason) only when qemu-system-arm or the arm-none-eabi toolchain is
missing; .ci/run installs both.
"""

from __future__ import annotations

import pytest

from groundstation.pil import image as img
from groundstation.pil.qemu import QemuPil, qemu_missing


@pytest.fixture(scope="session")
def pil_image(tmp_path_factory) -> img.PilImage:
    if qemu_missing():
        pytest.skip("qemu-system-arm is not installed (Debian qemu-system-arm; .ci/run "
                    "installs it)")
    missing = img.toolchain_missing()
    if missing:
        pytest.skip("the PIL image needs " + ", ".join(missing) + " (Debian "
                    "gcc-arm-none-eabi libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib)")
    try:
        return img.build(tmp_path_factory.mktemp("pil") / "build")
    except img.FirmwareError as exc:
        pytest.fail(f"{exc}\n{exc.output}")


@pytest.fixture(params=["pty", "tcp"])
def pil(request, pil_image):
    """A booted PIL image on each link; yields the QemuPil (its .conn is the GCS side)."""
    q = QemuPil(pil_image.elf, link=request.param).start()
    try:
        yield q
    finally:
        q.close()
