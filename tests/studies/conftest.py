"""Running a study's script as a user does: its own process, the repository on PYTHONPATH."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]


@pytest.fixture
def run_study():
    """``run_study("fourth_attacker", "--list")``: the study's script with these arguments."""

    def run(study: str, *args: str) -> subprocess.CompletedProcess:
        env = {"PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1", "PATH": ""}
        script = ROOT / "studies" / study / "study.py"
        return subprocess.run(
            [sys.executable, str(script), *args], capture_output=True, text=True, env=env
        )

    return run
