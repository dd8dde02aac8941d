"""Headless Debian chromium, driven by playwright, looking at a served web viewer.

``playwright install`` cannot download browsers here: Debian's chromium binary is used
(``executable_path``) with a software rasteriser; the viewer's wasm takes ~20 s to load.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
LAUNCH_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               "--disable-background-networking"]
WASM_LOAD_S = 20.0
INGEST_MAX_S = 90.0
#: estimate (blue) and setpoint (orange) line colours of the plots
LINE_RGB = ((31, 119, 180), (255, 127, 14))


def plotted_pixels(path: Path) -> tuple[int, np.ndarray]:
    """Pixels of the plot line colours in the right part (the time series)."""
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB"), dtype=np.int32)
    plots = img[:, int(0.42 * img.shape[1]):]
    n = 0
    for rgb in LINE_RGB:
        n += int((np.abs(plots - np.array(rgb)).max(axis=2) < 40).sum())
    return n, img


def screenshot_dashboard(url: str, path: Path, min_lines: int = 2000) -> tuple[int, np.ndarray]:
    """Open ``url``, wait for the wasm, then poll screenshots until lines are plotted."""
    pw = pytest.importorskip("playwright.sync_api", reason="playwright (test extra) missing")
    with pw.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=LAUNCH_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.goto(url, wait_until="load", timeout=60_000)
            page.wait_for_timeout(WASM_LOAD_S * 1000)
            deadline = time.monotonic() + INGEST_MAX_S
            while True:
                page.screenshot(path=str(path))
                lines, img = plotted_pixels(path)
                if lines > min_lines or time.monotonic() > deadline:
                    return lines, img
                page.wait_for_timeout(5000)
        finally:
            browser.close()


def assert_rendered(lines: int, img: np.ndarray, path: Path, min_lines: int = 2000) -> None:
    """A rendered dashboard: not blank, many colours, plotted estimate/setpoint lines."""
    assert img.shape[:2] == (900, 1600)
    assert img.std() > 10.0, f"screenshot looks blank (std {img.std():.1f}): {path}"
    colours = np.unique((img // 8).reshape(-1, 3), axis=0)
    assert len(colours) > 200, f"only {len(colours)} colours: {path}"
    assert lines > min_lines, f"no plotted lines ({lines} line pixels): {path}"
