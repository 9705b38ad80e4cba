"""The underspecified Pointmass (issue 14) in an arena whose episode ENDS on the goal, beside the shipped re-draw.

    python benchmarks/recovery_arena.py /tmp/a1      # both arenas, the default truths
    python benchmarks/recovery_arena.py /tmp/a2 --only terminate envs.pointmass.goal_x=-0.1 envs.pointmass.goal_y=-0.2

For each arena it copies this checkout (the files git tracks, no data/ or results/) to DIR/<arena>, runs
`pipeline.experts pointmass`, both `pipeline.underspecified` stages and `pipeline.report` there with the given
params overrides, and prints the underspecified claims with their evidence. `terminate` is the copy with
`evil.envs.pointmass.EnvParams.terminate_on_goal` defaulting to True (the one line changed, asserted), so every
Pointmass set (the demos' arenas, the transfer arena, their experts and the judge) ends the episode on reaching the
goal instead of re-drawing the agent; `redraw` is the checkout as it is, the same host and overrides. This checkout,
its data/ and results/ are never touched.

Why (benchmarks/NOTES.md, recovery_probe.py): with the re-draw, the reaching step's next observation is the
re-drawn agent, so the known-structure reward -||pos' - goal|| cannot pay the reach and its agents hover outside
the goal. When the episode ends there, the reach is the last, least costly step of a walk to the goal.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_LINE = "    terminate_on_goal: bool = False"
TERMINATE_LINE = "    terminate_on_goal: bool = True"


def copy_checkout(dst: Path, terminate: bool) -> None:
    files = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        if not rel.startswith(("results/", "data/")) and (REPO / rel).is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            (dst / rel).write_bytes((REPO / rel).read_bytes())
    if terminate:
        env = dst / "evil/envs/pointmass.py"
        text = env.read_text()
        assert text.count(DEFAULT_LINE) == 1, f"{env}: expected one line starting {DEFAULT_LINE!r}"
        env.write_text(text.replace(DEFAULT_LINE, TERMINATE_LINE))


def run(dst: Path, module: str, *args: str) -> float:
    t = time.time()
    # The copy's own modules first (the checkout may be installed editable).
    out = subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=dst,
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": str(dst)},
    )
    if out.returncode != 0:
        raise SystemExit(f"{module} {' '.join(args)} failed in {dst}:\n{out.stderr[-3000:]}")
    return time.time() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", type=Path, help="where the copies go (must not exist yet)")
    ap.add_argument("--only", choices=("redraw", "terminate"), help="one arena (default: both, re-draw first)")
    ap.add_argument("overrides", nargs="*", help="params overrides for every stage, e.g. envs.pointmass.goal_x=-0.1")
    args = ap.parse_intermixed_args()
    args.dir.mkdir(parents=True, exist_ok=False)
    for arena in [args.only] if args.only else ["redraw", "terminate"]:
        dst = args.dir / arena
        copy_checkout(dst, arena == "terminate")
        times = {"experts": run(dst, "pipeline.experts", "pointmass", *args.overrides)}
        for experiment in ("obstacle", "no-obstacle"):
            times[experiment] = run(dst, "pipeline.underspecified", experiment, *args.overrides)
        run(dst, "pipeline.report")
        claims = json.loads((dst / "results/claims.json").read_text())["claims"]
        print(f"## arena {arena} ({dst}); stage seconds {json.dumps({k: round(v) for k, v in times.items()})}")
        for c in claims:
            if c["id"].startswith("underspecified"):
                print(f"- {c['id']}: {c['verdict']}: {c['evidence']}")
        for experiment in ("obstacle", "no-obstacle"):
            m = json.loads((dst / f"results/underspecified/{experiment}/metrics.json").read_text())
            seeds = [m[k] for k in m if k.startswith("seed")]
            transfer = [round(s["transfer"]["normalized_return"], 3) for s in seeds if "transfer" in s]
            goal = [round(s["goal_error"], 3) for s in seeds if "goal_error" in s]
            print(f"  {experiment}: goal error per seed {goal or '-'}; transfer per seed {transfer or '-'}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
