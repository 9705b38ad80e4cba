"""Stage `transfer@<env>-<method>`: judge what was recovered on the VALIDATION and the TEST dynamics.

EvIL and AIRL: fresh PPO agents trained from scratch on the recovered reward in each dynamics (`transfer.<env>`),
evaluated over `evaluation.episodes` fresh episodes and against that dynamics' expert's held-out rollouts. BC: its
policy evaluated directly. Validation rows (`dynamics: "val"`: another wall layout, another torque scale) are where
choices are made; test rows are only reported. Writes results/transfer/<env>-<method>/{metrics.json,
summary_rows.json}; `metrics.json` is `{"seed<s>": test judgement, "val": {"seed<s>": val judgement}}`.
Everything it reads (what each seed saved, the online metrics, demos and expert references) is checked before any
judge trains (`check_inputs`); each seed's judgement is kept as it finishes (`pipeline.resumable`: a killed stage
resumes with the seeds it lacks), and the two files are moved into place together once every seed is judged.
"""

from __future__ import annotations

import functools

import jax

from evil.config import Config
from evil.envs import make_env_from_config
from evil.io import FileFormatError, load_json, load_params, load_reward, save_json
from evil.ppo import init_agent
from pipeline.common import DATA, RESULTS, Staging, judged_row, run_main, write_stage_summary
from pipeline.judge import judge_key, judge_ppo
from pipeline.methods import METHODS
from pipeline.online import TARGETS, check_judge_inputs
from pipeline.resumable import TaskStore, map_resumable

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


def check_inputs(target: str, cfg: Config) -> dict:
    """Read and check everything the stage will read, before any judge trains; returns the online metrics."""
    env, method = target.split("-")
    spec = make_env_from_config(cfg.envs, env)
    path = RESULTS / "online" / target / "metrics.json"
    online = load_json(path)
    for seed in cfg.seeds:
        entry = online.get(f"seed{seed}") if isinstance(online, dict) else None
        if not isinstance(entry, dict) or not {"env_steps", "wall_s"} <= set(entry):
            raise FileFormatError(f"{path}: no env_steps / wall_s for seed{seed}; run online@{target} for it")
        seed_dir = DATA / "online" / target / f"seed{seed}"
        if method == "bc":  # a policy, loaded as its judge loads it; the others saved a reward
            ppo_cfg = judge_ppo(cfg, env)
            template = init_agent(ppo_cfg, jax.random.PRNGKey(0), spec.obs_dim, spec.action_dim, spec.discrete)
            load_params(seed_dir / "agent.msgpack", template)
        else:
            load_reward(seed_dir / "reward", spec=spec)
    check_judge_inputs(spec, JUDGED_DYNAMICS)
    return online


def run(target: str, cfg: Config) -> None:
    env, method = target.split("-")
    online = check_inputs(target, cfg)
    # What the judges read: the saved reward / policy, the expert's demos and references (evil.transfer's checks).
    inputs = [DATA / "online" / target, DATA / "experts" / env, RESULTS / "experts" / env]
    store = TaskStore.open("transfer", target, cfg, inputs=inputs)
    judgements = map_resumable(functools.partial(transfer_seed, target, cfg), cfg.seeds, store)
    rows, metrics = [], {"val": {}}
    for seed, judged in zip(cfg.seeds, judgements, strict=True):
        metrics[f"seed{seed}"] = judged["test"]
        metrics["val"][f"seed{seed}"] = judged["val"]
        steps, wall = online[f"seed{seed}"]["env_steps"], online[f"seed{seed}"]["wall_s"]
        for dyn in JUDGED_DYNAMICS:
            rows.append(judged_row("transfer", env, method, seed, dyn, judged[dyn], steps, wall))
    staging = Staging(f"transfer/{target}")
    out = staging.root / RESULTS / "transfer" / target
    save_json(out / "metrics.json", metrics)
    write_stage_summary(out / "summary_rows.json", rows)
    staging.commit()
    store.clear()


def main(argv=None):
    run_main(run, "transfer", TARGETS, argv)


if __name__ == "__main__":
    main()
