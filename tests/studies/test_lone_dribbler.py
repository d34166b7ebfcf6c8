"""studies/lone_dribbler/study.py runs from its variant files, through the public API only."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).parents[2]
STUDY = ROOT / "studies" / "lone_dribbler" / "study.py"


def test_a_variant_writes_its_record_and_the_recorded_lines_cover_every_variant(
    tmp_path, run_study
):
    done = run_study("lone_dribbler", "press_dash100", "--episodes", "2", "--out", str(tmp_path))
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "press_dash100.json").read_text())
    assert 0 <= record["alone"] <= 1 and 0 <= record["own_share"] <= 1
    for key in ("with_types", "scripted", "down_one"):
        assert len(record[key]) == 7 and all(0 <= r <= 1 for r in record[key].values())
    recorded = [
        json.loads(line) for line in (STUDY.parent / "results.jsonl").read_text().splitlines()
    ]
    variants = {p.stem for p in (STUDY.parent / "variants").glob("*.toml")}
    assert {r["variant"] for r in recorded} == variants


def test_an_unknown_variant_is_named(tmp_path, run_study):
    done = run_study("lone_dribbler", "no_such_variant", "--episodes", "1", "--out", str(tmp_path))
    assert done.returncode != 0 and "no_such_variant" in done.stderr


def test_the_study_patches_no_source():
    text = STUDY.read_text()
    assert all(word not in text for word in ("inspect", "exec(", "getsource", "setattr"))
