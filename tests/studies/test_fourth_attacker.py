"""studies/fourth_attacker/study.py runs from its variant files, through the public API only."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).parents[2]
STUDY = ROOT / "studies" / "fourth_attacker" / "study.py"


def test_every_variant_file_is_valid(run_study):
    done = run_study("fourth_attacker", "--list")
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert len(lines) == len(list(STUDY.parent.glob("variants/*.toml"))) == 18
    assert any("4v5 vs dash power 85" in line and "pass_gain_min" in line for line in lines)


def test_a_variant_writes_its_record(tmp_path, run_study):
    done = run_study(
        "fourth_attacker",
        "bystander",
        "no_passes__zonal85",
        "--episodes",
        "1",
        "--out",
        str(tmp_path),
    )
    assert done.returncode == 0, done.stderr
    record = json.loads((tmp_path / "bystander.json").read_text())
    assert record["recorded"] == {"variant": "bystander"}
    assert len(record["4v5"]["per_type"]) == 7 and 0.0 <= record["4v5"]["goal"] <= 1.0
    record = json.loads((tmp_path / "no_passes__zonal85.json").read_text())
    assert {"4v5", "3v5"} <= set(record) and "2v2" not in record


def test_the_study_patches_no_source():
    text = STUDY.read_text()
    assert all(word not in text for word in ("inspect", "exec(", "getsource", "setattr"))
