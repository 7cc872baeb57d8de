"""Shared fixtures of the package's tests: the regolith binary (the CLI the package must equal)."""
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def regolith_bin():
    path = Path(os.environ.get("REGOLITH_BIN", ROOT / "target" / "release" / "regolith"))
    if not path.exists():
        raise RuntimeError(f"{path} not found: build with `cargo build --release` or set REGOLITH_BIN")
    return path


@pytest.fixture(scope="session")
def run_cli(regolith_bin):
    """run_cli(*args) -> CompletedProcess (text), whatever the exit status."""
    def run(*args):
        return subprocess.run([str(regolith_bin), *map(str, args)], capture_output=True, text=True)
    return run
