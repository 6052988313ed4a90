"""What the Python tests share: the binary they compare with, and a small
simulated cohort ingested by it."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("EXOBENCH_BIN", str(ROOT / "target/release/exobench"))
DATA = ROOT / "tests/data"


def exo(*args, cwd=None):
    """Runs the binary; its result, once it has exited 0."""
    r = subprocess.run([BIN, *map(str, args)], capture_output=True, text=True, cwd=cwd)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="session")
def trials(tmp_path_factory):
    """Two simulated subjects, ingested by the binary: 20 standardized runs."""
    d = tmp_path_factory.mktemp("sim")
    exo("simulate", "--subjects", "2", "--out", d / "sim")
    exo("ingest", d / "sim", "--out", d / "std")
    return d / "std"
