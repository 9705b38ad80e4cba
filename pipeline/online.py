"""Stage `online@<env>-<method>`: recover a reward (EvIL, AIRL) or a policy (BC) from the train-dynamics demos.

For every seed in `seeds`, writes
  data/online/<env>-<method>/seed<s>/reward.{msgpack,json}   the recovered reward (EvIL, AIRL)
  data/online/<env>-<method>/seed<s>/agent.msgpack           the policy (BC; AIRL's generator)
and results/online/<env>-<method>/{curves.csv, metrics.json, summary_rows.json, reward_maps.npz (gridworld)}.
A recovered reward is judged the way the transfer test judges it: fresh PPO agents (`transfer.<env>`) trained
on it from scratch, their true return over `evaluation.episodes` fresh episodes and their cross-entropy on the
held-out expert rollouts of the same dynamics (`pipeline.judge`). The methods are `pipeline.methods.METHODS`.
"""

from __future__ import annotations

import functools

import numpy as np

from evil.config import Config
from evil.contract import ONLINE_ENVS
from evil.io import save_csv, save_json
from pipeline.common import RESULTS, map_seeds, run_main, write_stage_summary
from pipeline.methods import METHODS, SeedResult

TARGETS = tuple(f"{e}-{m}" for e in ONLINE_ENVS for m in METHODS)


def write_online_results(target: str, seeds, results: list[SeedResult]) -> None:
    """Merge per-seed results into results/online/<target>/{curves.csv, metrics.json, summary_rows.json}."""
    out_res = RESULTS / "online" / target
    curves = [r.curves for r in results]
    save_csv(out_res / "curves.csv", {k: np.concatenate([c[k] for c in curves]) for k in curves[0]})
    save_json(out_res / "metrics.json", {f"seed{s}": r.metrics for s, r in zip(seeds, results, strict=True)})
    write_stage_summary(out_res / "summary_rows.json", [r.row for r in results])


def run(target: str, cfg: Config) -> None:
    env, method = target.split("-")
    results = map_seeds(functools.partial(METHODS[method].seed, env, cfg), cfg.seeds)
    write_online_results(target, cfg.seeds, results)


def main(argv=None):
    run_main(run, "online", TARGETS, argv)


if __name__ == "__main__":
    main()
