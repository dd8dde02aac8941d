#!/usr/bin/env bash
# Create .venv (if missing) and install vtvl with its test extra, editable; then compile
# the simulator and GNC mirror (groundstation/native.py). A failed compile is reported and
# leaves the same code running as pure Python, about 3x slower.
set -euo pipefail
cd "$(dirname "$0")/.."
python3 -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test,native]"
.venv/bin/python scripts/build_native.py || true
