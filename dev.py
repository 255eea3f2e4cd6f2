#!/usr/bin/env python3
"""Bootstrap and run: the README's two commands.

    python3 dev.py site [wim site run options]   # set up, then run the default virtual site
    python3 dev.py test [pytest options]          # set up, then ruff, mypy and the whole test suite

Setting up means: create ``.venv`` beside this file if it is missing and install the project
into it (editable, with the test extras) whenever ``pyproject.toml`` changed since the last
install.  Only the Python standard library is used here, so this works on a machine that has
nothing but Python 3.11 and access to the package index.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
STAMP = VENV / ".dev-stamp"


def _venv_python() -> Path:
    return VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def ensure_environment() -> Path:
    """Create the virtual environment and (re)install the project when needed."""
    py = _venv_python()
    if not py.exists():
        print(f"[dev] creating {VENV}", file=sys.stderr)
        subprocess.check_call([sys.executable, "-m", "venv", str(VENV)])
    want = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    have = STAMP.read_text().strip() if STAMP.exists() else ""
    if want != have:
        print("[dev] installing the project and its dependencies", file=sys.stderr)
        subprocess.check_call([str(py), "-m", "pip", "install", "-q", "--upgrade", "pip"])
        subprocess.check_call([str(py), "-m", "pip", "install", "-q", "-e", f"{ROOT}[test]"])
        STAMP.write_text(want)
    return py


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in {"site", "test", "setup"}:
        print(__doc__, file=sys.stderr)
        return 2
    py = ensure_environment()
    cmd, rest = argv[0], argv[1:]
    if cmd == "setup":
        return 0
    if cmd == "site":
        args = rest or ["--duration", "120", "--out", str(ROOT / "out" / "site.mcap")]
        if args and not any(a == "--out" for a in args):
            args += ["--out", str(ROOT / "out" / "site.mcap")]
        (ROOT / "out").mkdir(exist_ok=True)
        return subprocess.call([str(py), "-m", "wim", "site", "run", *args], cwd=ROOT)
    return run_tests(py, rest)


STATIC_CHECKS = (
    ("ruff", ["-m", "ruff", "check", "."]),
    ("mypy", ["-m", "mypy", "station", "protocols", "sim_hw", "metrology", "wim", "sweep", "canwire", "campaign", "ops"]),
)


def run_tests(py: Path, pytest_args: list[str]) -> int:
    """Style and types first (ruff, mypy: strict on station/ and protocols/), then pytest.

    Every step runs even when an earlier one fails, so one CI run shows every problem; the exit
    status is the first failure's.
    """
    status = 0
    for name, args in STATIC_CHECKS:
        print(f"[dev] {name}", file=sys.stderr, flush=True)
        rc = subprocess.call([str(py), *args], cwd=ROOT)
        status = status or rc
    if any(a.startswith(("-m", "-n", "--numprocesses", "--dist")) for a in pytest_args):
        print("[dev] pytest", file=sys.stderr, flush=True)        # the caller chose the selection
        return status or subprocess.call([str(py), "-m", "pytest", *pytest_args], cwd=ROOT)
    # Two phases on the machine's cores: the tests that run in one process (no child processes,
    # sockets, threads or wall-clock waits: tests/conftest.py marks the others `serial`) on two
    # xdist workers, a file to a worker; then the `serial` ones alone, as before, so none of
    # them shares the machine with another test.  Both must pass.
    print("[dev] pytest: in-process tests on 2 workers", file=sys.stderr, flush=True)
    rc1 = subprocess.call([str(py), "-m", "pytest", "-n", "2", "--dist", "loadfile", "-m", "not serial",
                           *pytest_args], cwd=ROOT)
    print("[dev] pytest: serial tests", file=sys.stderr, flush=True)
    rc2 = subprocess.call([str(py), "-m", "pytest", "-m", "serial", *pytest_args], cwd=ROOT)
    return status or rc1 or rc2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
