"""``vtvl vehicle sil``: run only the SIL vehicle for any MAVLink ground station."""

from __future__ import annotations

from pathlib import Path

import typer

from groundstation.commands.errors import fail

vehicle_app = typer.Typer(no_args_is_help=True, help="Run a simulated vehicle.")


@vehicle_app.command("sil")
def sil(
    listen: str = typer.Option("udpin:127.0.0.1:14560", "--listen", help="Transport URL the "
                               "vehicle answers on (udpin/udpout/tcpin/pty)."),
    speed: float = typer.Option(1.0, "--speed", help="Times real time (1 = real time)."),
    seed: int = typer.Option(0, "--seed"),
    duration: float | None = typer.Option(None, "--duration", help="Stop after this many "
                                          "simulated seconds (default: until Ctrl-C)."),
    link_kind: str = typer.Option("usb", "--link-kind", help="usb or radio: SETUP_SIGNING "
                                  "is accepted over usb only."),
    storage: Path | None = typer.Option(None, "--storage", help="Directory standing in for "
                                        "the vehicle's EEPROM (signing key and timestamp)."),
    sd_dir: Path | None = typer.Option(None, "--sd-dir", help="Directory standing in for "
                                       "the vehicle's SD card (on-board logs; created "
                                       "if missing)."),
    sd_size_mb: float | None = typer.Option(None, "--sd-size-mb", min=0.001,
                                            help="The stand-in card's size [MB] "
                                                 "(default: unbounded)."),
) -> None:
    """Run the SIL vehicle on the pad, paced at real time, until Ctrl-C.

    Any MAVLink ground station can connect: ours, MAVProxy or QGroundControl can list and
    set parameters and arm it.

    Examples:
      vtvl vehicle sil --listen udpin:127.0.0.1:14560
      (then: vtvl arm --connect udpout:127.0.0.1:14560)
      vtvl vehicle sil --listen udpout:127.0.0.1:14550  # QGroundControl's default port
      vtvl vehicle sil --listen pty:/tmp/vtvl-sim       # a simulated serial device
    """
    from groundstation.link.errors import LinkError
    from groundstation.sil.serve import ServedVehicle, ServeOptions

    if not speed > 0:
        fail("--speed must be positive")
    if link_kind not in ("usb", "radio"):
        fail("--link-kind must be usb or radio")
    if sd_dir is not None:
        try:
            sd_dir.mkdir(parents=True, exist_ok=True)   # the card is inserted
        except OSError as exc:
            fail(f"--sd-dir {sd_dir}: {exc.strerror or exc}")
    try:
        served = ServedVehicle(listen, options=ServeOptions(
            speed=speed, seed=seed, duration_s=duration, link_kind=link_kind,
            storage_dir=storage, sd_dir=sd_dir,
            sd_capacity_bytes=None if sd_size_mb is None else int(sd_size_mb * 1e6)))
    except LinkError as exc:
        fail(str(exc))
    typer.echo(f"SIL vehicle (sysid 1) on {listen}; Ctrl-C to stop", err=True)
    try:
        served.run()
    except KeyboardInterrupt:
        typer.echo("stopped", err=True)
