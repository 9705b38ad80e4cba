"""Stage `transfer@<env>-<method>`: judge what was recovered on the VALIDATION and the TEST dynamics.

EvIL and AIRL: fresh PPO agents trained from scratch on the recovered reward in each dynamics (`transfer.<env>`),
evaluated over `evaluation.episodes` fresh episodes and against that dynamics' expert's held-out rollouts. BC: its
policy evaluated directly. Validation rows (`dynamics: "val"`: another wall layout, another torque scale) are where
choices are made; test rows are only reported. Writes results/transfer/<env>-<method>/{metrics.json,
summary_rows.json}; `metrics.json` is `{"seed<s>": test judgement, "val": {"seed<s>": val judgement}}`.
"""

from __future__ import annotations

import functools

from evil.config import Config
from evil.envs import make_env_from_config
from evil.io import load_json, save_json
from pipeline.common import DATA, RESULTS, judged_row, map_seeds, run_main, write_stage_summary
from pipeline.judge import judge_key
from pipeline.methods import METHODS
from pipeline.online import TARGETS

JUDGED_DYNAMICS = ("val", "test")


def transfer_seed(target: str, cfg: Config, seed: int) -> dict:
    """Judge one seed's recovered reward (EvIL, AIRL) or policy (BC) on the val and the test dynamics."""
    env, method = target.split("-")
    spec = make_env_from_config(cfg.envs, env)
    seed_dir = DATA / "online" / target / f"seed{seed}"
    out = {}
    for dyn in JUDGED_DYNAMICS:
        judged = METHODS[method].judge_saved(cfg, spec, spec.params(dyn), dyn, seed_dir, judge_key(seed, dyn))
        print(
            f"transfer@{target} seed {seed} ({dyn}): normalised return {judged['normalized_return']:.3f}, "
            f"CE {judged['cross_entropy']:.3f}"
        )
        out[dyn] = judged
    return out


def run(target: str, cfg: Config) -> None:
    env, method = target.split("-")
    online = load_json(RESULTS / "online" / target / "metrics.json")
    judgements = map_seeds(functools.partial(transfer_seed, target, cfg), cfg.seeds)
    rows, metrics = [], {"val": {}}
    for seed, judged in zip(cfg.seeds, judgements, strict=True):
        metrics[f"seed{seed}"] = judged["test"]
        metrics["val"][f"seed{seed}"] = judged["val"]
        steps, wall = online[f"seed{seed}"]["env_steps"], online[f"seed{seed}"]["wall_s"]
        for dyn in JUDGED_DYNAMICS:
            rows.append(judged_row("transfer", env, method, seed, dyn, judged[dyn], steps, wall))
    out = RESULTS / "transfer" / target
    save_json(out / "metrics.json", metrics)
    write_stage_summary(out / "summary_rows.json", rows)


def main(argv=None):
    run_main(run, "transfer", TARGETS, argv)


if __name__ == "__main__":
    main()
