"""``vtvl params``: the flight software's parameter table.

Only ``defaults`` for now; issue 5 adds ``list/get/set/save/load/diff`` against a vehicle
to this same group (one ``typer.Typer``, one command function per verb).
"""

from __future__ import annotations

import json

import typer

from groundstation.commands.errors import fail

params_app = typer.Typer(help="Flight-software parameters (gains, limits, rates).",
                         no_args_is_help=True)


@params_app.command("defaults")
def defaults_command(
    as_json: bool = typer.Option(False, "--json", help="Print machine-readable JSON."),
    param_set: str = typer.Option("default", "--set",
                                  help="Named parameter set to show (default, paper)."),
) -> None:
    """Print the parameter table: index, name, value, range, unit, description.

    Example: vtvl params defaults --set paper
    """
    from groundstation.gnc_mirror.params import PARAM_DEFS, PARAM_SETS, ParamTable

    if param_set not in PARAM_SETS:
        fail(f"unknown parameter set {param_set!r}; known: {', '.join(sorted(PARAM_SETS))}")
    table = ParamTable.from_set(param_set)
    rows = [{"index": d.index, "name": d.name, "value": table[d.name], "default": d.default,
             "min": d.min, "max": d.max, "unit": d.unit, "type": d.type,
             "armed_ok": d.armed_ok, "description": d.description} for d in PARAM_DEFS]
    if as_json:
        typer.echo(json.dumps({"set": param_set, "params": rows}, indent=2))
        return
    typer.echo(f"{'idx':>4} {'name':<16} {'value':>11} {'min':>9} {'max':>9} {'unit':<11} "
               "description")
    for r in rows:
        mark = "*" if r["value"] != r["default"] else " "
        lock = "" if r["armed_ok"] else " [disarmed only]"
        typer.echo(f"{r['index']:>4} {r['name']:<16} {r['value']:>10.6g}{mark} "
                   f"{r['min']:>9.4g} {r['max']:>9.4g} {r['unit']:<11} "
                   f"{r['description']}{lock}")
    if param_set != "default":
        typer.echo(f"* differs from the default (set {param_set!r})")
