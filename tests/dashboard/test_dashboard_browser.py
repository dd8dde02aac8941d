"""Real browser: headless Debian chromium (driven by playwright) opens the web viewer
that ``vtvl replay --web`` serves on 127.0.0.1, and the screenshot shows a rendered
dashboard, not a blank page. (``vtvl sim --web`` gets the same test from its owner.)"""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from groundstation.dashboard.demo_log import write_demo_tlog
from groundstation.dashboard.viewer import free_port

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
LAUNCH_ARGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
               "--disable-background-networking"]
WASM_LOAD_S = 20.0
INGEST_MAX_S = 90.0
SCREENSHOT = Path(os.environ.get("VTVL_SCREENSHOT_DIR", "/tmp")) / "vtvl_dashboard_web.png"


def _non_loopback_ip() -> str | None:
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))   # TEST-NET: nothing is sent, only routing
            ip = s.getsockname()[0]
        return None if ip.startswith("127.") else ip
    except OSError:
        return None


@pytest.fixture()
def served(tmp_path):
    tlog = tmp_path / "demo.tlog"
    write_demo_tlog(tlog, 8.0)
    web, grpc = free_port(), free_port()
    proc = subprocess.Popen(
        [sys.executable, "-c", "from groundstation.commands.main import app; app()", "replay",
         str(tlog), "--web",
         "--web-port", str(web), "--grpc-port", str(grpc), "--serve-for", "120"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    url = None
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and url is None:
        line = proc.stdout.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        m = re.search(r"web viewer: (\S+)", line)
        url = m.group(1) if m else None
    if url is None:
        proc.kill()
        pytest.fail(f"no URL printed: {proc.stderr.read()}")
    yield url, web, grpc
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()


def test_served_viewer_listens_on_loopback_only(served):
    url, web, grpc = served
    assert url.startswith(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}")
    ip = _non_loopback_ip()
    if ip is None:
        pytest.skip("no non-loopback interface to probe")
    for port in (web, grpc):
        with socket.socket() as s:
            s.settimeout(1.0)
            assert s.connect_ex((ip, port)) != 0, f"port {port} reachable on {ip}"
        with socket.socket() as s:
            s.settimeout(1.0)
            assert s.connect_ex(("127.0.0.1", port)) == 0


@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed "
                    "(apt-get install chromium; .ci/run does)")
def test_web_viewer_renders_the_dashboard(served):
    pw = pytest.importorskip("playwright.sync_api", reason="playwright (test extra) missing")
    url, _web, _grpc = served
    from PIL import Image

    def plotted_pixels(path: Path) -> tuple[int, np.ndarray]:
        """Pixels of the estimate/setpoint line colours in the plots (right part)."""
        img = np.asarray(Image.open(path).convert("RGB"), dtype=np.int32)
        plots = img[:, int(0.42 * img.shape[1]):]
        n = 0
        for rgb in ((31, 119, 180), (255, 127, 14)):
            n += int((np.abs(plots - np.array(rgb)).max(axis=2) < 40).sum())
        return n, img

    with pw.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=LAUNCH_ARGS)
        try:
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.goto(url, wait_until="load", timeout=60_000)
            page.wait_for_timeout(WASM_LOAD_S * 1000)   # the viewer's wasm loads
            # then it ingests the recording: on a loaded 2-core machine under the
            # software rasteriser that can take a while more; poll the screenshot
            deadline = time.monotonic() + INGEST_MAX_S
            while True:
                page.screenshot(path=str(SCREENSHOT))
                lines, img = plotted_pixels(SCREENSHOT)
                if lines > 2000 or time.monotonic() > deadline:
                    break
                page.wait_for_timeout(5000)
        finally:
            browser.close()
    assert img.shape[:2] == (900, 1600)
    # not blank: a blank or loading page is (nearly) one colour
    assert img.std() > 10.0, f"screenshot looks blank (std {img.std():.1f}): {SCREENSHOT}"
    colours = np.unique((img // 8).reshape(-1, 3), axis=0)
    assert len(colours) > 200, f"only {len(colours)} colours: {SCREENSHOT}"
    # and the dashboard is drawn, not just its layout: estimate and setpoint lines
    assert lines > 2000, f"no plotted lines ({lines} line pixels): {SCREENSHOT}"
