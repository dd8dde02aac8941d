"""gnc_mirror is pure math: no serial, socket, rerun, typer, pymavlink or link imports."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import groundstation.gnc_mirror as pkg

BANNED_ROOTS = {"serial", "socket", "rerun", "typer", "pymavlink", "click", "asyncio",
                "select", "selectors", "http", "urllib", "requests"}
BANNED_PREFIXES = ("groundstation.link", "groundstation.commands", "groundstation.dashboard",
                   "groundstation.sim")
PKG_DIR = pathlib.Path(pkg.__file__).parent


def _imports(path: pathlib.Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:                                # relative: inside groundstation
                base = "groundstation.gnc_mirror" if node.level == 1 else "groundstation"
                yield f"{base}.{node.module}" if node.module else base
            elif node.module:
                yield node.module


def test_sources_import_nothing_banned():
    files = sorted(PKG_DIR.rglob("*.py"))
    assert len(files) >= 8
    bad = []
    for f in files:
        for name in _imports(f):
            if name.split(".")[0] in BANNED_ROOTS or name.startswith(BANNED_PREFIXES):
                bad.append(f"{f.name}: {name}")
    assert not bad, bad


def test_importing_every_module_pulls_in_nothing_banned():
    code = (
        "import importlib, pkgutil, sys\n"
        "import groundstation.gnc_mirror as g\n"
        "for m in pkgutil.walk_packages(g.__path__, 'groundstation.gnc_mirror.'):\n"
        "    try:\n"
        "        importlib.import_module(m.name)\n"
        "    except Exception:\n"   # a broken module fails its own tests; the AST check
        "        pass\n"            # above still covers its source

        "print('\\n'.join(sorted(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    # transitively, numpy/scipy may load harmless stdlib helpers (urllib.parse, select);
    # the I/O and UI stacks must stay out
    banned = {"serial", "socket", "rerun", "typer", "pymavlink", "click", "requests"}
    bad = [m for m in out if m.split(".")[0] in banned or m.startswith(BANNED_PREFIXES)]
    assert not bad, bad
