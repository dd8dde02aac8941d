"""PlatformIO pre-build step: generate the MAVLink C headers, vtvl_params.h, vtvl_vehicle.h.

Runs inside PlatformIO's SCons (``Import("env")``); calls the same two generators as
the host CMake build, with the Python given by $VTVL_PYTHON or the repository's .venv.
"""

import os
import subprocess
import sys
from pathlib import Path

Import("env")  # noqa: F821  (provided by PlatformIO)

FW_DIR = Path(env.subst("$PROJECT_DIR")).resolve()  # noqa: F821
REPO_ROOT = FW_DIR.parents[1]
venv_python = REPO_ROOT / ".venv" / "bin" / "python"
default_python = str(venv_python) if venv_python.exists() else sys.executable
python = os.environ.get("VTVL_PYTHON") or default_python
for script in ("gen_mavlink.py", "gen_params.py", "gen_vehicle.py"):
    subprocess.run([python, str(FW_DIR / "tools" / script), "--out", str(FW_DIR / "generated")],
                   check=True, cwd=REPO_ROOT)
