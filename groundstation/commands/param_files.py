"""Parameter files: a TOML ``[params]`` table of NAME = value (the shape of the shipped
``gnc_mirror/param_sets/*.toml``), written by ``vtvl params save`` / ``vtvl tune auto``
and read by ``vtvl params load`` and ``vtvl sim --params``."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path


class ParamFileError(ValueError):
    """A parameter file that cannot be used (one-line message)."""


def load_param_file(path: Path) -> dict[str, float]:
    try:
        data = tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise ParamFileError(f"cannot read {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParamFileError(f"{path} is not a valid TOML parameter file: {exc}") from None
    table = data.get("params")
    if not isinstance(table, dict):
        raise ParamFileError(f"{path}: no [params] table")
    out = {}
    for name, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamFileError(f"{path}: {name} is not a number")
        out[str(name)] = float(value)
    return out


def save_param_file(path: Path, params: dict[str, float], comment: str = "") -> None:
    lines = [f"# {line}" for line in comment.splitlines()] + ["", "[params]"]
    for name in sorted(params):
        v = float(params[name])
        if not math.isfinite(v):
            raise ParamFileError(f"{name} is not finite")
        lines.append(f"{name} = {v!r}")
    tmp = Path(str(path) + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)  # never leave a half-written file where the old one was
