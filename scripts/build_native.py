"""Compile the simulator and GNC mirror with mypyc (see groundstation/native.py).

Usage: ``.venv/bin/python scripts/build_native.py [status]``. A failed build is reported
and leaves the pure-Python code running; the exit code says which happened.
"""

from __future__ import annotations

import sys

from groundstation import native


def main(argv: list[str]) -> int:
    if argv[:1] == ["status"]:
        print(native.status)
        return 0
    try:
        native.build()
    except Exception as e:   # any build failure: the pure-Python code still runs
        print(f"vtvl: compiled build failed ({type(e).__name__}: {e}); the pure-Python "
              "simulator and GNC still work, about 3x slower", file=sys.stderr)
        return 1
    print(f"vtvl: compiled {len(native.MODULES)} modules ({native.MANIFEST.name} written)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
