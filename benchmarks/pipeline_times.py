"""Wall time of every DVC stage in one `dvc repro`, and the total.

    python benchmarks/pipeline_times.py                 # dvc repro (what is stale)
    python benchmarks/pipeline_times.py --force         # every stage, e.g. to time the whole cpu pipeline
    python benchmarks/pipeline_times.py -- transfer     (targets and options after -- go to dvc repro as they are)

Runs `dvc repro` from the repository root, passes its output through, and stamps the time each stage starts
(DVC prints "Running stage '<name>'" and nothing when it ends, so a stage ends when the next one starts or
when dvc exits). Prints a table of seconds and minutes per stage, grouped totals per stage family
(experts, online, transfer, report) and the whole run; exits with dvc's code.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
STAGE = re.compile(r"Running stage '([^']+)'")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--force", action="store_true", help="rerun every stage (dvc repro --force)")
    ap.add_argument("dvc_args", nargs="*", help="more arguments for dvc repro (after --)")
    args = ap.parse_args()
    cmd = ["dvc", "repro", *(["--force"] if args.force else []), *args.dvc_args]
    start = time.time()
    starts: list[tuple[str, float]] = []
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    assert proc.stdout is not None
    for line in proc.stdout:
        sys.stdout.write(line)
        match = STAGE.search(line)
        if match:
            starts.append((match.group(1), time.time()))
    rc = proc.wait()
    end = time.time()
    print(f"\n{'stage':32s} {'seconds':>8s} {'minutes':>8s}")
    families: dict[str, float] = {}
    for i, (name, t0) in enumerate(starts):
        t1 = starts[i + 1][1] if i + 1 < len(starts) else end
        families[name.split("@")[0]] = families.get(name.split("@")[0], 0.0) + (t1 - t0)
        print(f"{name:32s} {t1 - t0:8.0f} {(t1 - t0) / 60:8.1f}")
    for family, seconds in families.items():
        print(f"{'all ' + family:32s} {seconds:8.0f} {seconds / 60:8.1f}")
    print(f"{'total (dvc repro ' + ' '.join(cmd[2:]) + ')':32s} {end - start:8.0f} {(end - start) / 60:8.1f}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
