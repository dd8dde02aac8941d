"""Parameter files: a TOML ``[params]`` table of NAME = value (the shape of the shipped
``gnc_mirror/param_sets/*.toml``), written by ``vtvl params save`` / ``vtvl tune auto``
and read by ``vtvl params load``, ``vtvl params diff``, ``vtvl sim --params`` and
``vtvl tune auto --params``.

Reading refuses, with one line, anything that is not such a file: a directory, a
device or FIFO, a file over :data:`MAX_FILE_BYTES`, bytes that are not UTF-8 (random
bytes, UTF-16 or UTF-32, whose byte-order mark is named), invalid TOML, a missing
``[params]`` table, and values that are not finite numbers. A UTF-8 byte-order mark
(some editors write one) is accepted.
"""

from __future__ import annotations

import codecs
import math
import tomllib
from pathlib import Path

from groundstation.link.tlog import read_regular_file, regular_file_problem

#: a parameter file holds about a hundred lines; anything this large is something else
MAX_FILE_BYTES = 1 << 20
_WIDE_BOMS = ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
              (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16"))


class ParamFileError(ValueError):
    """A parameter file that cannot be used (one-line message)."""


def _read_text(path: Path) -> str:
    """The file's text (UTF-8, an optional byte-order mark removed)."""
    problem = regular_file_problem(path)
    if problem is not None:
        raise ParamFileError(f"cannot read {path}: {problem}")
    size = path.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ParamFileError(f"{path} is {size} bytes: too large for a parameter file")
    try:
        raw = read_regular_file(path)
    except OSError as exc:
        raise ParamFileError(f"cannot read {path}: {exc.strerror or exc}") from None
    for bom, name in _WIDE_BOMS:
        if raw.startswith(bom):
            raise ParamFileError(f"{path} is {name} text: save it as UTF-8")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParamFileError(f"{path} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at "
                             f"offset {exc.start}): not a TOML parameter file") from None


def _number(path: Path, name: str, value: object) -> float:
    """``value`` as a finite float, or ParamFileError naming the parameter."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParamFileError(f"{path}: {name} is not a number")
    try:
        out = float(value)
    except OverflowError:
        raise ParamFileError(f"{path}: {name} is out of range") from None
    if not math.isfinite(out):
        raise ParamFileError(f"{path}: {name} = {value} is not finite")
    return out


def load_param_file(path: Path) -> dict[str, float]:
    """NAME -> value of the file's ``[params]`` table; ParamFileError (one line) when
    the file cannot be used (see the module docstring)."""
    path = Path(path)
    text = _read_text(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParamFileError(f"{path} is not a valid TOML parameter file: {exc}") from None
    except RecursionError:
        raise ParamFileError(f"{path} is not a valid TOML parameter file: nested too "
                             "deeply") from None
    table = data.get("params")
    if not isinstance(table, dict):
        raise ParamFileError(f"{path}: no [params] table")
    return {str(name): _number(path, str(name), value) for name, value in table.items()}


def save_param_file(path: Path, params: dict[str, float], comment: str = "") -> None:
    lines = [f"# {line}" for line in comment.splitlines()] + ["", "[params]"]
    for name in sorted(params):
        v = float(params[name])
        if not math.isfinite(v):
            raise ParamFileError(f"{name} is not finite")
        lines.append(f"{name} = {v!r}")
    path = Path(path)
    if path.is_dir():
        raise ParamFileError("is a directory")  # the callers say "cannot write PATH: "
    tmp = Path(str(path) + ".tmp")
    try:
        tmp.write_text("\n".join(lines) + "\n")
        tmp.replace(path)  # never leave a half-written file where the old one was
    except OSError:
        tmp.unlink(missing_ok=True)
        raise
