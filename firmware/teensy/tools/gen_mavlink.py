#!/usr/bin/env python3
"""Generate the MAVLink C headers from ``dialects/vtvl.xml`` into ``OUT/mavlink/``.

A thin command-line face of :func:`groundstation.dialect.generate_c_headers` (which
skips the work when its stamp matches the XML's hash), for CMake and PlatformIO.

Usage::

    python firmware/teensy/tools/gen_mavlink.py [--out firmware/teensy/generated]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[3]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO_ROOT / "firmware" / "teensy" / "generated")
    args = ap.parse_args(argv)
    if str(REPO_ROOT) not in sys.path:
        sys.path.insert(0, str(REPO_ROOT))
    from groundstation import dialect

    try:
        print(dialect.generate_c_headers(args.out.resolve()))
    except dialect.DialectError as exc:
        print(f"gen_mavlink: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
