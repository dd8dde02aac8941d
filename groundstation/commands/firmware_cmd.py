"""``vtvl firmware gen|build``: the firmware's generated headers and host targets."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from groundstation.commands.errors import fail

firmware_app = typer.Typer(no_args_is_help=True, help="Generate the firmware's headers and "
                           "build its host targets (SITL, unit tests, Teensy-layer check).")


@firmware_app.command("gen")
def gen(
    out: Path | None = typer.Option(None, "--out", help="Output directory (default "
                                    "firmware/teensy/generated)."),
) -> None:
    """Generate the MAVLink C headers (from dialects/vtvl.xml) and vtvl_params.h (from
    the GNC mirror's parameter table).

    Example: vtvl firmware gen
    """
    from groundstation.hil import firmware as fw

    try:
        path = fw.generate(out)
    except fw.FirmwareError as exc:
        fail(str(exc))
    typer.echo(f"generated: {path}")


@firmware_app.command("build")
def build(
    build_dir: Path | None = typer.Option(None, "--build-dir", help="Build directory "
                                          "(default firmware/teensy/build/host)."),
    generated: Path | None = typer.Option(None, "--generated", help="Generated headers "
                                          "directory (default firmware/teensy/generated)."),
    target: list[str] | None = typer.Option(None, "--target", "-t", help="Host target; "
                                            "repeat for several (default: all)."),
    jobs: int = typer.Option(2, "--jobs", "-j", min=1, help="Parallel compile jobs."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    verbose: bool = typer.Option(False, "--verbose", "-v", help="Show the commands run."),
) -> None:
    """Build the host targets with CMake (incremental: only what changed is rebuilt).

    Targets: vtvl_sitl (the SITL process), vtvl_host_tests (unit tests),
    teensy_layer_check (the Teensy layer against the Arduino stand-in). The Teensy 4.1
    image itself is built with PlatformIO (see the README).

    Examples:
      vtvl firmware build
      vtvl firmware build --target vtvl_sitl --json
    """
    from groundstation.hil import firmware as fw

    targets = tuple(target) if target else fw.HOST_TARGETS
    unknown = [t for t in targets if t not in fw.HOST_TARGETS]
    if unknown:
        fail(f"unknown target {unknown[0]!r}; known: {', '.join(fw.HOST_TARGETS)}")
    log = (lambda line: typer.echo(line, err=True)) if verbose else None
    try:
        b = fw.build(build_dir, generated, targets=targets, jobs=jobs, log=log)
    except fw.FirmwareError as exc:
        if exc.output and verbose:
            typer.echo(exc.output, err=True)
        fail(str(exc))
    info = {"build_dir": str(b.build_dir), "generated_dir": str(b.generated_dir),
            "targets": {t: str(b.exe(t)) for t in targets if b.exe(t).exists()},
            "sitl": str(b.sitl) if b.sitl.exists() else None,
            "sitl_sha256": b.sha256 or None, "rebuilt": b.rebuilt}
    if as_json:
        typer.echo(json.dumps(info, indent=2))
        return
    for t, path in info["targets"].items():
        typer.echo(f"  {t:20s} {path}")
    if b.sha256:
        typer.echo(f"  vtvl_sitl sha256      {b.sha256}"
                   + ("" if b.rebuilt else "  (up to date)"))
