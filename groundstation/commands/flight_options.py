"""Options shared by every command that flies a scenario (``sim``, ``sitl``, ``pil``,
``hil``): declared once so their names, defaults and help never drift apart."""

from __future__ import annotations

import typer

SCENARIO = typer.Option("takeoff-hover-land", "--scenario", "-s",
                        help="Built-in scenario name or a TOML scenario file.")
DURATION = typer.Option(None, "--duration", help="Override the scenario's duration (s).")
SEED = typer.Option(0, "--seed", help="Random seed (same seed, same flight).")
HEADLESS = typer.Option(False, "--headless", help="No dashboard: fly, record, print the "
                        "metrics.")
JSON = typer.Option(False, "--json", help="Print the metrics as JSON.")
TLOG = typer.Option(None, "--tlog", help="Where to record the ground station's tlog.")
SAVE = typer.Option(None, "--save", metavar="FILE.rrd", help="The dashboard recording "
                    "(.rrd).")
SPEED = typer.Option(None, "--speed", help="Pace at X times real time (default: real "
                     "time with the dashboard, as fast as possible headless).")
