"""More seeds of the online methods than the pipeline runs, judged as the pipeline judges them: a diagnostic of
how far three seeds carry a claim, never a pipeline result.

    python benchmarks/more_seeds.py gridworld /tmp/more --seeds 11 12 13 14
    python benchmarks/more_seeds.py gridworld /tmp/more --seeds 11 --methods bc

For each seed and method (in the order evil, airl, bc, so AIRL gets the EvIL budget of the same seed) it runs the
pipeline's own code: `pipeline.online.run_seed` (stage `online@<env>-<method>`, train dynamics) and
`pipeline.transfer.transfer_seed` (stage `transfer`: the validation and test dynamics, `judge_key(seed, dynamics)`).
Prints one JSON line per (method, seed), beside the stages' own progress lines: normalised return and cross-entropy
on train, val and test, and the wall times.

It works in DIR, never in this checkout: DIR/data/experts and DIR/results/experts link to the checkout's (the
experts stage must have run), DIR/results/online/<env>-evil/metrics.json starts as a copy of the committed one
and gets each new EvIL seed's env steps (where AIRL reads its budget), and the saved rewards, policies and
checkpoints stay under DIR. Run the methods of one seed in one call, or EvIL before AIRL: AIRL without an EvIL
entry for its seed trains its configured iterations, not EvIL's budget, and says so.
"""

from __future__ import annotations

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
import pipeline  # noqa: F401  (the stages' shared compilation cache, also before jax)
# isort: on

import argparse
import json
import os
import shutil
import time
from pathlib import Path

from evil.io import load_json, save_json
from evil.params import load_config
from pipeline.online import run_seed
from pipeline.transfer import transfer_seed

REPO = Path(__file__).resolve().parent.parent
ORDER = ("evil", "airl", "bc")


def prepare(work: Path, env: str) -> Path:
    """DIR with links to the checkout's experts and a private copy of EvIL's online metrics; returns the latter."""
    for part in ("data/experts", "results/experts"):
        link = work / part
        if not link.exists():
            if not (REPO / part / env).is_dir():
                raise SystemExit(f"{REPO / part / env} is missing: run `dvc repro experts@{env}` first")
            link.parent.mkdir(parents=True, exist_ok=True)
            link.symlink_to(REPO / part, target_is_directory=True)
    metrics = work / "results" / "online" / f"{env}-evil" / "metrics.json"
    if not metrics.exists():
        metrics.parent.mkdir(parents=True, exist_ok=True)
        committed = REPO / "results" / "online" / f"{env}-evil" / "metrics.json"
        if committed.exists():
            shutil.copyfile(committed, metrics)
        else:
            save_json(metrics, {})
    return metrics


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("env", help="gridworld | reacher")
    ap.add_argument("dir", type=Path, help="the working folder (created; the checkout is never written)")
    ap.add_argument("--seeds", type=int, nargs="+", required=True)
    ap.add_argument("--methods", nargs="+", choices=ORDER, default=list(ORDER))
    ap.add_argument("--params", type=Path, default=REPO / "params.yaml")
    args = ap.parse_args()
    cfg = load_config(args.params)
    args.dir.mkdir(parents=True, exist_ok=True)
    evil_metrics = prepare(args.dir.resolve(), args.env)
    os.chdir(args.dir)  # the stages' paths (data/, results/, checkpoints/) are relative: they resolve in DIR
    for seed in args.seeds:
        for method in (m for m in ORDER if m in args.methods):
            start = time.time()
            result = run_seed(method, args.env, cfg, Path(), seed)
            if method == "evil":
                doc = load_json(evil_metrics)
                doc[f"seed{seed}"] = {"env_steps": result.metrics["env_steps"]}
                save_json(evil_metrics, doc)
            row = {"method": method, "seed": seed, "fit_s": round(time.time() - start),
                   "env_steps": result.metrics.get("env_steps"), "train": result.metrics["normalized_return"],
                   "train_ce": result.metrics["cross_entropy"]}  # fmt: skip
            for dyn, judged in transfer_seed(f"{args.env}-{method}", cfg, seed).items():
                row[dyn], row[f"{dyn}_ce"] = judged["normalized_return"], judged["cross_entropy"]
            row["wall_s"] = round(time.time() - start)
            print(json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()}), flush=True)


if __name__ == "__main__":
    main()
