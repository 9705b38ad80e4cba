"""benchmarks/compare_outputs.py: two runs' outputs compared as numbers, timings aside."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "compare_outputs.py"


def write_run(root: Path, wall: float, value: float, extra: bool = False) -> Path:
    (root / "stage").mkdir(parents=True)
    doc = {"seed0": {"return": value, "wall_s": wall, "train_s": wall, "nested": [{"judge_s": wall, "x": 1}]}}
    (root / "stage" / "metrics.json").write_text(json.dumps(doc))
    (root / "stage" / "curves.csv").write_text(f"step,fitness,wall_s\n1,{value},{wall}\n")
    np.savez(root / "stage" / "paths.npz", xy=np.array([value, np.nan], np.float32))
    (root / "stage" / "notes.txt").write_text("same bytes")
    if extra:
        (root / "stage" / "new.json").write_text("{}")
    return root


def compare(old: Path, new: Path, *more: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(old), str(new), *more], capture_output=True, text=True)


def test_a_rerun_whose_clocks_moved_compares_equal(tmp_path):
    out = compare(write_run(tmp_path / "a", 1.0, 0.5), write_run(tmp_path / "b", 9.0, 0.5))
    assert out.returncode == 0, out.stdout
    assert "4 of 4 files the same numbers" in out.stdout


def test_a_moved_number_is_named_in_every_kind_of_file(tmp_path):
    out = compare(write_run(tmp_path / "a", 1.0, 0.5), write_run(tmp_path / "b", 1.0, 0.25, extra=True))
    assert out.returncode == 1
    lines = set(out.stdout.splitlines())
    for name in ("metrics.json", "curves.csv", "paths.npz"):
        assert f"DIFFERS stage/{name}" in lines, out.stdout
    assert "DIFFERS stage/notes.txt" not in lines and "EXTRA stage/new.json" in lines
    (tmp_path / "b" / "stage" / "notes.txt").unlink()
    out = compare(tmp_path / "a", tmp_path / "b", "--skip", "new.json")
    assert "MISSING stage/notes.txt" in out.stdout and "EXTRA" not in out.stdout
