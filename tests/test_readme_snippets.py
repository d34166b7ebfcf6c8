"""Every ```python block of README.md and docs/**/*.md runs as written, each in a fresh
interpreter, from an empty folder (a snippet may not rely on the checkout's working directory)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"^```python\n(.*?)^```", re.DOTALL | re.MULTILINE)


def documents() -> list[Path]:
    docs = ROOT / "docs"
    return [ROOT / "README.md", *sorted(docs.rglob("*.md") if docs.is_dir() else [])]


def python_blocks(path: Path) -> list[str]:
    return BLOCK.findall(path.read_text(encoding="utf-8"))


SNIPPETS = [
    pytest.param(code, id=f"{path.relative_to(ROOT)}:{i + 1}")
    for path in documents()
    for i, code in enumerate(python_blocks(path))
]


def test_readme_shows_the_library():
    assert len(python_blocks(ROOT / "README.md")) >= 3, "README.md lost its ```python blocks"


@pytest.mark.parametrize("code", SNIPPETS)
def test_snippet_runs_as_written(code: str, tmp_path: Path):
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    env = {**os.environ, "PYTHONPATH": path}
    env.setdefault("OMP_NUM_THREADS", "2")
    done = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, f"snippet failed:\n{code}\n--- stderr ---\n{done.stderr[-3000:]}"
