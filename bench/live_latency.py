"""Live dashboard latency and CPU: a vehicle process streams ~1 kHz of telemetry over real
UDP; the ground station (this process: Connection + LiveDashboard + a Rerun .rrd sink)
logs it.

The vehicle is a separate process sending the SIL vehicle's mix at 1 kHz ticks
(HIGHRES_IMU 500 Hz, VTVL_CONTROLLER 9 records at 25 Hz, VTVL_STATE / VTVL_ACTUATORS /
VTVL_POWER 50 Hz, VTVL_TOF 30 Hz, VTVL_SETPOINT / ATTITUDE_QUATERNION /
LOCAL_POSITION_NED / SERVO_OUTPUT_RAW 10 Hz, GPS_RAW_INT 5 Hz, HEARTBEAT / SYS_STATUS
1 Hz: ~980 msg/s). Every timed message carries the sender's wall clock (same host) as
its ``time_usec``, so latency = (time the dashboard handed the sample to Rerun) -
(time the vehicle built the message), measured by the dashboard's ``logged_hook``. It
includes the UDP hop, framing, decoding, batching and ``send_columns``.

CPU: ``time.process_time()`` of this process over the run (all its threads, Rerun's
included), as a percentage of one core. Targets: p99 < 20 ms, CPU < 30 %.

Usage: ``python bench/live_latency.py [--seconds 10] [--batch-ms 10]``
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import resource
import socket
import tempfile
import time

import numpy as np


def vehicle(port: int, seconds: float, ready) -> None:
    """Send the 1 kHz mix to 127.0.0.1:port for ``seconds`` (its own process)."""
    from groundstation import dialect

    mod = dialect.load()
    mav = mod.MAVLink(None, srcSystem=1, srcComponent=1)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ready.wait()
    t0 = time.perf_counter()
    tick = 0
    q = [math.sqrt(0.5), 0.0, -math.sqrt(0.5), 0.0]

    def send(msg) -> None:
        sock.sendto(msg.pack(mav), ("127.0.0.1", port))
        mav.seq = (mav.seq + 1) % 256

    while True:
        target = t0 + tick * 1e-3
        now = time.perf_counter()
        if now - t0 >= seconds:
            break
        if target > now:
            time.sleep(target - now)
        us = time.time_ns() // 1000
        if tick % 2 == 0:
            send(mav.highres_imu_encode(us, 9.81, 0.0, 0.0, 0.01, 0.0, 0.0, 0, 0, 0, 0, 0, 0, 25,
                                        0x3F, 0))
        if tick % 20 == 0:
            send(mav.vtvl_state_encode(us, [0.0, 0.0, 0.5], [0.0] * 3, q, [0.0] * 3, 0.0, 0x1F,
                                       0, 3, 1))
        if tick % 20 == 10:
            send(mav.vtvl_actuators_encode(us, 0.01, 0.0, 0.6, 0.3, 0.3, 1510, 1500, 1600, 1300,
                                           1300, 0))
            send(mav.vtvl_power_encode(us, 32.0, 20.0))
        if tick % 40 == 5:
            for axis, loop in ((0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1), (3, 2), (4, 2),
                               (5, 2)):
                send(mav.vtvl_controller_encode(us, axis, loop, 0.1, 0.09, 0.01, 0.02, 0.0,
                                                0.0, 0.0, 0.02, 0))
        if tick % 33 == 3:
            send(mav.vtvl_tof_encode(us, 0.6, 1))
        if tick % 100 == 7:
            send(mav.vtvl_setpoint_encode(0, 0, 5, q, 0, 0, 0, 0.5, 0, 0, 0))
            send(mav.attitude_quaternion_encode((us // 1000) & 0xFFFFFFFF, 0, 0.7071, 0.7071, 0,
                                                 0, 0, 0))
            send(mav.local_position_ned_encode((us // 1000) & 0xFFFFFFFF, 0, 0, -0.5, 0, 0, 0))
            send(mav.servo_output_raw_encode(us & 0xFFFFFFFF, 0, 1600, 1510, 1500, 1300, 1300,
                                             0, 0, 0))
        if tick % 200 == 11:
            send(mav.gps_raw_int_encode(us, 3, 375665000, 1269780000, 30000, 100, 100, 0, 0, 10))
        if tick % 1000 == 13:
            send(mav.heartbeat_encode(9, 0, 129, 3, 4))
            send(mav.sys_status_encode(0, 0, 0, 0, 32000, 2000, 80, 0, 0, 0, 0, 0, 0))
        tick += 1
    sock.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--batch-ms", type=float, default=10.0)
    ap.add_argument("--link-only", action="store_true",
                    help="No dashboard: measure the link's own share of the CPU.")
    args = ap.parse_args()

    import rerun as rr

    from groundstation.dashboard.live import LiveDashboard
    from groundstation.link.connection import Connection

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    conn = Connection(f"udpin:127.0.0.1:{port}", heartbeat_hz=1.0)
    rrd = os.path.join(tempfile.mkdtemp(prefix="vtvl-bench-"), "live.rrd")
    rec = rr.RecordingStream("vtvl", recording_id="live-bench")
    rec.save(rrd)
    latencies: list[np.ndarray] = []
    timed = {"VehicleState", "Actuators", "ControllerRecord", "Imu", "TofRange", "Power", "Gnss",
             "Attitude", "LocalPosition", "ServoOutputs"}

    def hook(kind: str, veh_s: np.ndarray) -> None:
        if kind in timed:
            now = time.time()
            if kind in ("Attitude", "LocalPosition"):   # ms stamps: wall time mod 2^32 ms
                return
            if kind == "ServoOutputs":                 # 32-bit us stamps wrap
                return
            latencies.append(now - veh_s)

    dash = LiveDashboard(rec, batch_interval_s=args.batch_ms / 1e3, logged_hook=hook)
    if args.link_only:
        dash.close()
    else:
        dash.attach(conn)
    ready = mp.Event()
    proc = mp.Process(target=vehicle, args=(port, args.seconds, ready), daemon=True)
    proc.start()
    time.sleep(0.5)   # imports done in the child before the clock starts
    cpu0, wall0 = time.process_time(), time.perf_counter()
    ru0 = resource.getrusage(resource.RUSAGE_SELF)
    ready.set()
    while proc.is_alive() or time.perf_counter() - wall0 < 0.2:
        conn.poll(0.002)
        if not proc.is_alive() and time.perf_counter() - wall0 > args.seconds + 0.5:
            break
    for _ in range(20):
        conn.poll(0.002)
    dash.close()
    wall = time.perf_counter() - wall0
    cpu = time.process_time() - cpu0
    ru1 = resource.getrusage(resource.RUSAGE_SELF)
    conn.close()
    rec.flush()
    lat_ms = np.concatenate(latencies) * 1e3 if latencies else np.zeros(0)
    received = sum(conn.stats.rx_counts.values())
    print(f"live_latency: {args.seconds:.0f} s of telemetry, {received} messages received "
          f"({received / args.seconds:.0f} msg/s), {len(lat_ms)} timed samples logged, "
          f"batch interval {args.batch_ms:g} ms")
    if len(lat_ms):
        print(f"  latency send -> logged: p50 {np.percentile(lat_ms, 50):.2f} ms, "
              f"p99 {np.percentile(lat_ms, 99):.2f} ms, max {lat_ms.max():.2f} ms "
              f"(target p99 < 20 ms)")
    user = ru1.ru_utime - ru0.ru_utime
    system = ru1.ru_stime - ru0.ru_stime
    print(f"  ground station CPU: {100 * cpu / wall:.1f} % of one core over {wall:.1f} s "
          f"(user {user:.2f} s, system {system:.2f} s; target < 30 %)")
    print(f"  recording: {rrd} ({os.path.getsize(rrd) / 1e6:.1f} MB)")


if __name__ == "__main__":
    main()
