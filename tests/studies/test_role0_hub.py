"""studies/role0_hub/study.py runs from its variant files, through the public API only."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).parents[2]
STUDY = ROOT / "studies" / "role0_hub" / "study.py"


def test_a_variant_writes_its_record_and_the_recorded_lines_cover_every_variant(
    tmp_path, run_study
):
    done = run_study("role0_hub", "hub_supports", "--episodes", "1", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "hub_supports.json").read_text())
    assert len(record["rates"]) == 8 and all(len(row) == 7 for row in record["rates"].values())
    assert set(record["margins"]) == set(record["scripted"]) and len(record["scripted"]) == 7
    assert "margins >= 0.05" in done.stdout
    recorded = [
        json.loads(line) for line in (STUDY.parent / "results.jsonl").read_text().splitlines()
    ]
    variants = {p.stem for p in (STUDY.parent / "variants").glob("*.toml")}
    assert {r["variant"] for r in recorded} == variants


def test_the_study_patches_no_source():
    text = STUDY.read_text()
    assert all(word not in text for word in ("inspect", "exec(", "getsource", "setattr"))
