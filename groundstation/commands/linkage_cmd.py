"""``vtvl linkage``: the TVC four-bar's design optimiser and its servo-to-gimbal table."""

from __future__ import annotations

import json
import math
import struct
import zlib
from dataclasses import asdict
from pathlib import Path

import typer

from groundstation.commands.errors import fail

linkage_app = typer.Typer(
    help="TVC crank-rocker linkage: the paper's optimiser (Fig. 9) and kinematics.",
    no_args_is_help=True,
)

PAPER_COUPLER_MM = 142.8088
PAPER_CRANK_CENTER_DEG = -164.94


@linkage_app.command("optimize")
def optimize_command(
    as_json: bool = typer.Option(False, "--json", help="Print machine-readable JSON."),
) -> None:
    """Re-run the paper's Nelder-Mead design: coupler L2 and crank centre phi0.

    Example: vtvl linkage optimize --json
    """
    from groundstation.gnc_mirror.linkage import optimize_linkage

    d = optimize_linkage()
    data = asdict(d)
    data["paper_coupler_mm"] = PAPER_COUPLER_MM
    data["paper_crank_center_deg"] = PAPER_CRANK_CENTER_DEG
    data["residuals_deg"] = {
        "center": d.center_error_deg,
        "swing_up": abs(d.swing_up_deg) - 20.0,
        "swing_down": abs(d.swing_down_deg) - 20.0,
    }
    if as_json:
        typer.echo(json.dumps(data, indent=2))
        return
    typer.echo("TVC four-bar design (Nelder-Mead, paper Fig. 9; start L2 = "
               f"{d.start_coupler_mm:g} mm, phi0 = {d.start_crank_center_deg:g} deg)")
    typer.echo(f"  coupler L2            {d.coupler_mm:12.4f} mm   (paper {PAPER_COUPLER_MM} mm)")
    typer.echo(f"  crank centre phi0     {d.crank_center_deg:12.4f} deg  "
               f"(paper {PAPER_CRANK_CENTER_DEG} deg)")
    typer.echo(f"  assembly branch       {d.branch:+12d}")
    typer.echo(f"  rocker centre         {d.rocker_center_deg:12.6f} deg  "
               f"(residual {d.center_error_deg:.2e} deg)")
    typer.echo(f"  swing up / down       {d.swing_up_deg:+.6f} / {d.swing_down_deg:+.6f} deg")
    typer.echo(f"  objective             {d.objective_deg2:.3e} deg^2 after {d.iterations} "
               f"iterations, {d.evaluations} evaluations, converged={d.converged}")


@linkage_app.command("table")
def table_command(
    as_json: bool = typer.Option(False, "--json", help="Print machine-readable JSON."),
    step_deg: float = typer.Option(5.0, "--step", help="Servo angle step, degrees."),
    plot: Path | None = typer.Option(None, "--plot",  # noqa: B008
                                     help="Also write a PNG plot here."),
) -> None:
    """Servo (crank) angle -> gimbal angle over the +-60 deg stroke, and the error of the
    paper's proportional assumption.

    Example: vtvl linkage table --plot linkage.png
    """
    from groundstation.gnc_mirror.linkage import linear_deviation_deg, servo_gimbal_table

    if not (math.isfinite(step_deg) and 0.1 <= step_deg <= 60.0):
        fail(f"--step must be between 0.1 and 60 degrees, got {step_deg}")
    if plot is not None and plot.suffix.lower() != ".png":
        fail(f"--plot writes PNG; give a .png file name, got {plot}")
    if plot is not None and not plot.parent.exists():
        fail(f"--plot: directory {plot.parent} does not exist")
    rows = servo_gimbal_table(step_deg=step_deg)
    dev = linear_deviation_deg()
    if plot is not None:
        fine = servo_gimbal_table(step_deg=0.5)
        try:
            plot.write_bytes(_plot_png(fine))
        except OSError as exc:
            fail(f"--plot: cannot write {plot}: {exc.strerror}")
    if as_json:
        typer.echo(json.dumps({"rows": [asdict(r) for r in rows],
                               "max_linear_error_deg": dev,
                               "plot": str(plot) if plot else None}, indent=2))
        return
    typer.echo(f"{'servo deg':>10} {'gimbal deg':>11} {'linear deg':>11} {'error deg':>10}")
    for r in rows:
        typer.echo(f"{r.servo_deg:10.2f} {r.gimbal_deg:11.4f} {r.linear_deg:11.4f} "
                   f"{r.error_deg:+10.4f}")
    typer.echo(f"max |error| of the straight line: {dev:.3f} deg "
               f"({100 * dev / 20.0:.1f} % of the +-20 deg range)")
    if plot is not None:
        typer.echo(f"plot written to {plot}")


# ------------------------------------------------------------------ a tiny PNG plotter
# matplotlib is not a dependency of this project; a line plot of two curves does not
# need it: rasterise on an RGB canvas and write the PNG with zlib.

def _png_bytes(width: int, height: int, pixels: bytearray) -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))
    raw = b"".join(b"\x00" + bytes(pixels[y * width * 3:(y + 1) * width * 3])
                   for y in range(height))
    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def _plot_png(rows, width: int = 640, height: int = 400) -> bytes:
    """Gimbal angle (blue), straight line (grey) and 10x its error (red) vs servo angle."""
    px = bytearray(b"\xff" * (width * height * 3))
    m = 40
    x0, x1, y0, y1 = -60.0, 60.0, -22.0, 22.0

    def to_px(x: float, y: float) -> tuple[int, int]:
        return (int(round(m + (x - x0) / (x1 - x0) * (width - 2 * m))),
                int(round(height - m - (y - y0) / (y1 - y0) * (height - 2 * m))))

    def put(x: int, y: int, rgb) -> None:
        if 0 <= x < width and 0 <= y < height:
            i = 3 * (y * width + x)
            px[i:i + 3] = bytes(rgb)

    def line(a, b, rgb, thick: int = 1) -> None:
        (ax, ay), (bx, by) = to_px(*a), to_px(*b)
        n = max(abs(bx - ax), abs(by - ay), 1)
        for k in range(n + 1):
            x = ax + (bx - ax) * k / n
            y = ay + (by - ay) * k / n
            for dx in range(-(thick // 2), thick // 2 + 1):
                for dy in range(-(thick // 2), thick // 2 + 1):
                    put(int(round(x)) + dx, int(round(y)) + dy, rgb)

    grid = (225, 225, 225)
    for gx in range(-60, 61, 20):
        line((gx, y0), (gx, y1), grid)
    for gy in range(-20, 21, 10):
        line((x0, gy), (x1, gy), grid)
    line((x0, 0.0), (x1, 0.0), (120, 120, 120))
    line((0.0, y0), (0.0, y1), (120, 120, 120))
    for a, b in zip(rows, rows[1:], strict=False):
        line((a.servo_deg, a.linear_deg), (b.servo_deg, b.linear_deg), (160, 160, 160))
        line((a.servo_deg, a.gimbal_deg), (b.servo_deg, b.gimbal_deg), (30, 80, 200), 3)
        line((a.servo_deg, 10 * a.error_deg), (b.servo_deg, 10 * b.error_deg),
             (210, 40, 40), 2)
    return _png_bytes(width, height, px)
