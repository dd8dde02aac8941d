"""``vtvl stream URL`` (alias ``vtvl connect URL``): the live dashboard for any vehicle.

A Teensy over serial, the firmware's host build over UDP, a SIL vehicle: the same link
(:class:`~groundstation.link.connection.Connection`), the same dashboard
(:class:`~groundstation.dashboard.live.LiveDashboard`), the ground station's tlog
(:class:`~groundstation.link.recorder.GroundRecorder`) and the live mirror comparison
(:class:`~groundstation.dashboard.mirror_live.LiveMirror`). This module only parses the
options and wires those together.
"""

from __future__ import annotations

import json
import time
from datetime import datetime
from pathlib import Path

import typer

from groundstation.commands.errors import EXIT_TIMEOUT, EXIT_USAGE, fail

MAV_CMD_VTVL_MIRROR_MODE = 44501
MIRROR_MODES = {"lossless": 1, "decimated": 2}
_SEVERITY = ["CRITICAL", "CRITICAL", "CRITICAL", "ERROR", "WARN", "INFO", "INFO", "DEBUG"]
ALERT_CHECK_S = 0.5


def _signing_key_option():
    from groundstation.commands.vehicle_link import signing_key_option

    return signing_key_option()


def stream_command(
    url: str = typer.Argument(..., metavar="URL", help="Vehicle link: serial:/dev/ttyACM0:"
                              "115200, udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT."),
    save: Path | None = typer.Option(None, "--save", metavar="FILE.rrd",
                                     help="Also write the dashboard recording (.rrd); no "
                                          "viewer unless --web."),
    web: bool = typer.Option(False, "--web", help="Serve the web viewer on 127.0.0.1 and "
                             "print its URL (default when there is no display)."),
    web_port: int | None = typer.Option(None, "--web-port", help="Web viewer HTTP port."),
    grpc_port: int | None = typer.Option(None, "--grpc-port", help="Viewer gRPC port."),
    tlog: Path | None = typer.Option(None, "--tlog", help="Where to record the tlog "
                                     "(default runs/stream-DATE-TIME.tlog)."),
    no_mirror: bool = typer.Option(False, "--no-mirror", help="Skip the live mirror "
                                   "comparison."),
    mirror_mode: str | None = typer.Option(None, "--mirror-mode", metavar="lossless|decimated",
                                           help="Ask the vehicle for this mirror stream "
                                                "(MAV_CMD_VTVL_MIRROR_MODE) first: lossless "
                                                "over USB, decimated for slow radios."),
    mirror_rate: float = typer.Option(50.0, "--mirror-rate", min=1.0, metavar="HZ",
                                      help="HIGHRES_IMU rate of the decimated stream."),
    duration: float | None = typer.Option(None, "--duration", min=0.0, metavar="S",
                                          help="Stop after S seconds (default: Ctrl-C)."),
    wait: float = typer.Option(3.0, "--wait", min=0.1, help="Seconds to wait for the "
                               "vehicle's first message."),
    as_json: bool = typer.Option(False, "--json", help="Print the session summary as JSON."),
    signing_key_file: Path | None = _signing_key_option(),
) -> None:
    """Connect to a vehicle, show it live in the dashboard, record, mirror-check.

    Shows attitude, TVC, EDFs, sensors, PID terms, battery and link in Rerun (a native
    viewer when a display exists, else the web viewer on 127.0.0.1); STATUSTEXT, command
    results, link alerts and mirror alarms in the text log and on stderr. Runs until
    Ctrl-C or --duration, then prints messages, loss, the mirror divergence summary and
    where the tlog/.rrd are. A malformed URL or a port that cannot be opened exits 2, a
    silent vehicle 4.

    Examples:

      vtvl stream serial:/dev/ttyACM0:115200 --mirror-mode lossless

      vtvl stream udpout:127.0.0.1:14560 --web          # SIL: vtvl vehicle sil --listen ...

      vtvl connect udpin:0.0.0.0:14550 --mirror-mode decimated --mirror-rate 50

      vtvl stream udpout:127.0.0.1:14560 --duration 60 --save run.rrd --tlog run.tlog
    """
    from groundstation.commands.sitl_cmd import check_save, prepare_tlog

    check_save(save)
    if mirror_mode is not None and mirror_mode not in MIRROR_MODES:
        fail(f"--mirror-mode must be lossless or decimated, got {mirror_mode!r}")
    if mirror_mode is not None and no_mirror:
        fail("--mirror-mode needs the mirror (drop --no-mirror)")
    from groundstation.commands.vehicle_link import signing_config
    from groundstation.link.connection import GCS_HEARTBEAT_HZ, Connection
    from groundstation.link.errors import LinkError, LinkUnreachable, LinkUrlError

    signing = signing_config(signing_key_file)   # without one a signing vehicle is watched
    try:
        conn = Connection(url, heartbeat_hz=GCS_HEARTBEAT_HZ, signing=signing)
    except LinkUrlError as exc:
        fail(f"bad URL: {exc}", EXIT_USAGE)
    except LinkUnreachable as exc:
        fail(f"cannot open {url}: {exc}", EXIT_USAGE)
    except (LinkError, OSError, ValueError) as exc:
        fail(f"cannot open {url}: {exc}", EXIT_USAGE)
    tlog = prepare_tlog(tlog, datetime.now().strftime("stream-%Y%m%d-%H%M%S.tlog"))
    try:
        _session(conn, url, tlog, save=save, web=web, web_port=web_port, grpc_port=grpc_port,
                 mirror=not no_mirror, mirror_mode=mirror_mode, mirror_rate=mirror_rate,
                 duration=duration, wait=wait, as_json=as_json)
    finally:
        conn.close()


def _session(conn, url: str, tlog: Path, *, save, web, web_port, grpc_port, mirror: bool,
             mirror_mode: str | None, mirror_rate: float, duration: float | None,
             wait: float, as_json: bool) -> None:
    from groundstation.dashboard import paths as P
    from groundstation.dashboard.live import LiveDashboard
    from groundstation.dashboard.mirror_live import LiveMirror
    from groundstation.dashboard.viewer import ViewerError, open_dashboard
    from groundstation.link import codec
    from groundstation.link.alerts import LinkAlerts
    from groundstation.link.errors import LinkTimeout
    from groundstation.link.recorder import GroundRecorder
    from groundstation.link.statustext import StatusTextAssembler

    def say(level: str, text: str) -> None:
        typer.echo(f"[{level.lower()}] {text}", err=True)

    recorder = GroundRecorder(conn, tlog)
    try:
        conn.wait_for(lambda m: m.get_srcSystem() == 1, wait, wall_timeout_s=wait)
    except LinkTimeout:
        recorder.close()
        tlog.unlink(missing_ok=True)   # nothing was recorded
        fail(f"no answer from a vehicle on {url} within {wait:g} s (is it running?)",
             EXIT_TIMEOUT)
    try:
        dash = open_dashboard(save=save, web=web, viewer=None if save is None else web,
                              grpc_port=grpc_port, web_port=web_port)
    except (ViewerError, OSError) as exc:
        recorder.close()
        fail(f"cannot start the viewer: {exc}")
    live = LiveDashboard(dash.rec)
    unsubs = [live.attach(conn)]
    mirror_cmp = None
    if mirror:
        mirror_cmp = LiveMirror(live, on_text=lambda lv, t: say(lv, t), vehicle_system=1)
        unsubs.append(mirror_cmp.attach(conn))
    texts = StatusTextAssembler()

    def on_text(msg) -> None:
        if msg.get_type() != "STATUSTEXT":
            return
        s = codec.decode(msg)
        for sev, text in texts.feed(msg.get_srcSystem(), s.severity, s.text, s.id,
                                    s.chunk_seq, time.monotonic()):
            say(_SEVERITY[min(max(sev, 0), 7)], f"vehicle: {text}")
    unsubs.append(conn.subscribe(on_text))
    alerts = LinkAlerts(conn)

    def on_alert(a) -> None:
        level = {"critical": "ERROR", "warning": "WARN"}.get(a.severity, "INFO")
        say(level, f"link: {a.text}")
        live.log_event(f"link: {a.text}", level)
    alerts.on_alert(on_alert)
    if dash.url:
        typer.echo(f"web viewer: {dash.url}  (serving on 127.0.0.1)", err=True)
    typer.echo(f"streaming from {url}: tlog {tlog}" + (f", recording {save}" if save else "")
               + ("; Ctrl-C to stop" if duration is None else f"; for {duration:g} s"),
               err=True)
    if mirror:
        # the mirror learns the vehicle's parameters from PARAM_VALUE: ask for them all
        conn.send(conn.mav.param_request_list_encode(1, 1))
    if mirror_mode is not None:
        _ask_mirror_mode(conn, live, mirror_mode, mirror_rate, say)
    t0 = time.monotonic()
    next_check = t0
    interrupted = False
    try:
        while duration is None or time.monotonic() - t0 < duration:
            conn.poll(0.02)
            if time.monotonic() >= next_check:
                next_check = time.monotonic() + ALERT_CHECK_S
                alerts.check()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for u in unsubs:
            u()
        alerts.close()
        summary = mirror_cmp.close() if mirror_cmp is not None else None
        live.close()
        recorder.close()
        if dash.viewer is not None and not dash.viewer.web_port:
            dash.close()
        else:
            dash.stop_viewer()
            dash.close()
    _report(conn, url, tlog, save, summary, time.monotonic() - t0, interrupted, dash.url,
            as_json, P)


def _ask_mirror_mode(conn, live, mode: str, rate_hz: float, say) -> None:
    """MAV_CMD_VTVL_MIRROR_MODE; a refusal or silence is reported, not fatal."""
    from groundstation.link.commands import CommandClient, CommandRejected, CommandTimeout

    client = CommandClient(conn)
    label = f"mirror mode {mode}" + (f" at {rate_hz:g} Hz" if mode == "decimated" else "")
    try:
        client.command_long(MAV_CMD_VTVL_MIRROR_MODE, MIRROR_MODES[mode],
                            rate_hz if mode == "decimated" else 0.0, timeout_s=0.5)
        say("INFO", f"{label}: accepted")
        live.log_command_result(f"{label}: accepted")
    except CommandRejected as exc:
        text = f"{label}: refused ({exc.reason or 'no reason given'})"
        say("WARN", text)
        live.log_command_result(text, ok=False)
    except CommandTimeout:
        say("WARN", f"{label}: no answer (the vehicle keeps its current stream)")
        live.log_command_result(f"{label}: no answer", ok=False)
    finally:
        client.close()


def _report(conn, url, tlog, save, summary, elapsed_s, interrupted, web_url, as_json,
            P) -> None:
    snap = conn.stats.snapshot()
    comps = {k: v for k, v in snap["components"].items() if not k.startswith("255/")}
    got = sum(c["received"] for c in comps.values())
    lost = sum(c["lost"] for c in comps.values())
    loss_pct = 100.0 * lost / (got + lost) if got + lost else 0.0
    info = {
        "url": url, "duration_s": round(elapsed_s, 3), "interrupted": interrupted,
        "messages": snap["rx_messages"], "lost": lost, "loss_pct": round(loss_pct, 3),
        "by_type": {k: v["count"] for k, v in snap["messages"].items()},
        "mirror": summary.as_dict() if summary is not None else None,
        "tlog": str(tlog), "rrd": str(save) if save is not None else None, "url_viewer": web_url,
    }
    if as_json:
        typer.echo(json.dumps(info, indent=2))
        return
    typer.echo(f"streamed {elapsed_s:.1f} s from {url}: {snap['rx_messages']} messages, "
               f"{lost} lost ({loss_pct:.2f} %)")
    typer.echo(summary.line() if summary is not None else "mirror: off (--no-mirror)")
    typer.echo(f"tlog: {tlog}")
    if save is not None:
        typer.echo(f"recording: {save}")
