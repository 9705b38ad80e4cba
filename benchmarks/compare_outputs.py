"""Are two runs' outputs the same numbers? Every file under OLD against the same path under NEW.

    cp -r results data /tmp/before && dvc repro ... && python benchmarks/compare_outputs.py /tmp/before/results results
    python benchmarks/compare_outputs.py OLD NEW --skip provenance.json checkpoints

What "the same" means per kind, so a rerun of unchanged code compares equal although its clocks moved:
* `.json`: equal after dropping every key that is a timing (`*_s`, `*_s_se`, `wall_s*`), at any depth;
* `.csv`: the same header and rows after dropping timing columns (same rule), as text (no float re-parsing);
* `.npz`: the same array names, dtypes and values (NaN equal to NaN);
* anything else: byte for byte.
Prints one line per file that differs (`DIFFERS`), is missing from NEW (`MISSING`) or only in NEW (`EXTRA`), then a
count; exits 1 if any, 0 if every file matches. `--skip` leaves out paths containing any given fragment.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np


def is_timing(key: str) -> bool:
    return key.endswith("_s") or key.endswith("_s_se") or key.startswith("wall_s")


def without_timings(doc):
    if isinstance(doc, dict):
        return {k: without_timings(v) for k, v in doc.items() if not is_timing(k)}
    if isinstance(doc, list):
        return [without_timings(v) for v in doc]
    return doc


def csv_rows(path: Path) -> list[dict]:
    with path.open(newline="") as handle:
        return [{k: v for k, v in row.items() if not is_timing(k)} for row in csv.DictReader(handle)]


def same(old: Path, new: Path) -> bool:
    if old.suffix == ".json":
        return without_timings(json.loads(old.read_text())) == without_timings(json.loads(new.read_text()))
    if old.suffix == ".csv":
        return csv_rows(old) == csv_rows(new)
    if old.suffix == ".npz":
        with np.load(old, allow_pickle=False) as a, np.load(new, allow_pickle=False) as b:
            if sorted(a.files) != sorted(b.files):
                return False
            return all(a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=True) for k in a.files)
    return old.read_bytes() == new.read_bytes()


def compare(old_root: Path, new_root: Path, skip: tuple[str, ...] = ()) -> tuple[int, list[str]]:
    """(files compared, problem lines)."""
    kept = lambda root: {p.relative_to(root) for p in root.rglob("*") if p.is_file()}
    old_files = {p for p in kept(old_root) if not any(s in str(p) for s in skip)}
    new_files = {p for p in kept(new_root) if not any(s in str(p) for s in skip)}
    problems = [f"MISSING {p}" for p in sorted(old_files - new_files)]
    problems += [f"DIFFERS {p}" for p in sorted(old_files & new_files) if not same(old_root / p, new_root / p)]
    problems += [f"EXTRA {p}" for p in sorted(new_files - old_files)]
    return len(old_files), problems


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--skip", nargs="*", default=[], help="leave out paths containing any of these fragments")
    args = ap.parse_args(argv)
    for root in (args.old, args.new):
        if not root.is_dir():
            ap.error(f"{root} is not a folder")
    n, problems = compare(args.old, args.new, tuple(args.skip))
    for line in problems:
        print(line)
    bad = sum(not line.startswith("EXTRA") for line in problems)
    print(f"{n - bad} of {n} files the same numbers; {len(problems) - bad} only in {args.new}")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
