"""Real browser: headless Debian chromium (driven by playwright) opens the web viewer
that ``vtvl replay --web`` serves on 127.0.0.1, and the screenshot shows a rendered
dashboard, not a blank page. (``vtvl sim --web``: test_sim_web.py.)"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from browserkit import CHROMIUM, assert_rendered, screenshot_dashboard  # noqa: E402

from groundstation.dashboard.demo_log import write_demo_tlog
from groundstation.dashboard.viewer import free_port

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
    url, _web, _grpc = served
    lines, img = screenshot_dashboard(url, SCREENSHOT)
    assert_rendered(lines, img, SCREENSHOT)
