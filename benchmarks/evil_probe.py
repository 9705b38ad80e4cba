"""Try an EvIL config on some seeds without touching the pipeline's outputs: train, then judge on every dynamics.

    python benchmarks/evil_probe.py gridworld evil.gridworld.sigma=0.1 --seeds 1 3
    python benchmarks/evil_probe.py gridworld evil.gridworld.population=64 --seeds 1
    python benchmarks/evil_probe.py gridworld evil.gridworld.restarts.count=2 --seeds 0 1 2  # overrides before --seeds

Trains EvIL (`evil.<env>` from params.yaml plus dotlist overrides) from `PRNGKey(seed)` exactly as stage
`online@<env>-evil` does, then judges the final mean reward the pipeline's way (`pipeline.judge.judge_reward`:
fresh PPO agents of `transfer.<env>`, `evaluation.episodes` episodes) on the train, validation and test dynamics.
Choose between configs on the validation numbers (`val_*`); the test ones are printed to be reported, not chosen on.
Needs the demos of `dvc repro experts@<env>`. Prints one JSON line per seed: the ES mean's fitness every 5
generations and at the end, the true reward's fitness at the last k, normalised returns and the test cross-entropy.
"""

# isort: off
import evil  # noqa: F401  (sets the safe XLA flags before jax is imported)
import pipeline  # noqa: F401  (the stages' shared compilation cache, also before jax)
# isort: on

import argparse
import json
import time
from pathlib import Path

import jax

from evil.envs import DYNAMICS, make_env_from_config
from evil.es import make_evil
from evil.io import save_reward
from evil.params import load_config
from evil.runner import selection_scores, train_evil
from pipeline.judge import demos_of, judge_key, judge_reward


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("env", help="gridworld | reacher")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--params", default="params.yaml")
    ap.add_argument("--save", metavar="DIR", help="also save each seed's final reward as DIR/seed<s>/reward")
    ap.add_argument("overrides", nargs="*", help="dotlist overrides, e.g. evil.gridworld.sigma=0.1")
    args = ap.parse_args()
    cfg = load_config(args.params, args.overrides)
    ecfg = getattr(cfg.evil, args.env)
    spec = make_env_from_config(cfg.envs, args.env)
    demos = demos_of(spec, "train", "demos")
    evil_ = make_evil(ecfg, spec, demos, spec.train_params)
    for seed in args.seeds:
        start = time.time()
        state, hist = train_evil(ecfg, spec, demos, jax.random.PRNGKey(seed), ecfg.generations, evil=evil_)
        wall = time.time() - start
        params = evil_.mean_genome(state)["reward"]
        if args.save:
            save_reward(Path(args.save) / f"seed{seed}" / "reward", evil_.reward, params, env=args.env, seed=seed)
        judged = {}
        for dyn in DYNAMICS:  # the keys of stages online (train) and transfer (val, test)
            judged[dyn] = judge_reward(cfg, spec, spec.params(dyn), dyn, evil_.reward, params, judge_key(seed, dyn))
        fitness = hist["mean_fitness"]
        row = {
            "seed": seed,
            "train_s": round(wall),
            "mean_fitness": [round(float(f), 3) for f in fitness[::5]] + [round(float(fitness[-1]), 3)],
            "true_fitness": round(float(hist["true_fitness"][-1]), 3),
            "null_fitness": round(float(hist["null_fitness"][-1]), 3),
            "train_normalized_return": round(judged["train"]["normalized_return"], 3),
            "val_normalized_return": round(judged["val"]["normalized_return"], 3),
            "val_cross_entropy": round(judged["val"]["cross_entropy"], 3),
            "test_normalized_return": round(judged["test"]["normalized_return"], 3),
            "test_cross_entropy": round(judged["test"]["cross_entropy"], 3),
        }
        if "start" in hist:  # restarts: the kept start and every start's selection score
            row["kept_start"] = int(hist["start"][0])
            row["start_scores"] = [
                round(float(x), 3) for x in selection_scores(hist["start_fitness"], ecfg.restarts.window)
            ]
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
