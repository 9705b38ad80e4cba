"""Where the test suite's time goes: its wall time and each file's share of the workers' time.

    python benchmarks/suite_times.py                 # the suite, cold (an empty compilation cache), then the table
    python benchmarks/suite_times.py --warm          # the repository's own .jax_cache (what a second run sees)
    python benchmarks/suite_times.py --log FILE      # only the table, from a saved `pytest --durations=0` output
    python benchmarks/suite_times.py -- tests/app    # arguments after `--` go to pytest

Prints the run's last line (tests and wall time), the workers' time (the sum of every test's setup, call and
teardown: with `--dist loadfile` a file runs on one worker, so the heaviest file bounds the wall time from below),
and the files heaviest first: the order `tests/conftest.py`'s HEAVIEST_FIRST should keep.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DURATION = re.compile(r"^([\d.]+)s (setup|call|teardown)\s+(\S+)", re.M)


def per_file(text: str) -> dict[str, dict[str, float]]:
    """{file: {phase: seconds}} from pytest's `--durations=0` section."""
    if "slowest durations" not in text:
        raise SystemExit("no `slowest durations` section: run pytest with --durations=0")
    out: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    for seconds, phase, node in DURATION.findall(text.split("slowest durations", 1)[1]):
        out[node.split("::")[0]][phase] += float(seconds)
    return out


def report(text: str, top: int) -> None:
    files = per_file(text)
    total = {f: sum(p.values()) for f, p in files.items()}
    summary = [line for line in text.splitlines() if re.search(r"\d+ (passed|failed)", line)]
    print(summary[-1].strip("= ") if summary else "(no summary line)")
    print(f"workers' time {sum(total.values()):.0f} s over {len(files)} files")
    print(f"{'seconds':>8} {'setup':>7} {'call':>7}  file")
    for f, t in sorted(total.items(), key=lambda kv: -kv[1])[:top]:
        print(f"{t:8.1f} {files[f]['setup']:7.1f} {files[f]['call']:7.1f}  {f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--log", type=Path, help="a saved `pytest --durations=0` output instead of a run")
    ap.add_argument("--warm", action="store_true", help="keep the repository's compilation cache")
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("pytest_args", nargs="*")
    args = ap.parse_args()
    if args.log:
        return report(args.log.read_text(), args.top)
    cmd = [sys.executable, "-m", "pytest", "-q", "--durations=0", *args.pytest_args]
    with tempfile.TemporaryDirectory() as cache:  # an empty cache: a cold run, as on a fresh clone
        env = os.environ if args.warm else {**os.environ, "JAX_COMPILATION_CACHE_DIR": cache}
        out = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True)
    report(out.stdout, args.top)
    sys.exit(out.returncode)


if __name__ == "__main__":
    main()
