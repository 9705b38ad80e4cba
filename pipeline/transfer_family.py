"""Stage `transfer_family@<env>-<method>`: what a method recovered, judged on every member of both families.

The transfer judge, member by member and in one vmapped call per (seed, half): EvIL's and AIRL's saved rewards,
rescaled by the judge's one rule (`transfer.<env>.reward_rule`, factor from the train demos), train fresh PPO agents
(`transfer.<env>.ppo`, `families.<env>.num_updates` updates, `families.<env>.seeds` agents per member); BC's saved
policy is evaluated as it is. A member's return is normalised against its own references from stage `family@<env>`
(its oracle where the env has one, else the true-reward judge; a random policy as 0). The validation half is where
choices are made, the test half is only reported. Writes results/transfer_family/<env>-<method>/{metrics.json,
summary_rows.json (family rows), paths.npz (one episode per member and seed, `pipeline.family.paths_of`)}.
Everything it reads is checked first, the family against the one `family@<env>` judged (same members). Each
(seed, half) is kept as it finishes (`pipeline.resumable`), so a killed stage resumes with the ones it lacks.
"""

from __future__ import annotations

import functools
import itertools
import time

import jax
import jax.numpy as jnp
import numpy as np

from evil.config import Config
from evil.contract import FAMILIES, summary_doc
from evil.families import describe
from evil.family_judge import broadcast_agent, evaluate_family, train_family
from evil.io import FileFormatError, load_json, load_params, load_reward, save_json, save_npz
from evil.ppo import init_agent
from evil.transfer import Rescaled, judge_factor
from pipeline.common import DATA, RESULTS, Staging, run_main
from pipeline.family import FAMILY_ENVS, family_key, family_of, judge_settings, paths_of, rows_of, spread
from pipeline.judge import demos_of, judge_ppo
from pipeline.resumable import TaskStore, map_resumable

TARGETS = tuple(f"{env}-{method}" for env in FAMILY_ENVS for method in ("evil", "bc", "airl"))


def _saved(target: str, cfg: Config, spec, seed: int):
    """(reward_fn, reward_params) of a saved reward, or (None, agent) for BC's saved policy."""
    method = target.split("-")[1]
    seed_dir = DATA / "online" / target / f"seed{seed}"
    if method == "bc":
        ppo_cfg = judge_ppo(cfg, spec.name)
        template = init_agent(ppo_cfg, jax.random.PRNGKey(0), spec.obs_dim, spec.action_dim, spec.discrete)
        return None, load_params(seed_dir / "agent.msgpack", template)
    reward, params, _ = load_reward(seed_dir / "reward", spec=spec)
    return reward, params


def judge_half(target: str, cfg: Config, task: tuple[int, str]) -> dict:
    """One seed's reward (or policy) on every member of one half."""
    seed, half = task
    start = time.time()
    env = target.split("-")[0]
    spec, family, stacked, horizon = family_of(cfg, env, half)
    fcfg, ppo_cfg, episodes = getattr(cfg.families, env), judge_ppo(cfg, env), cfg.evaluation.episodes
    reward, saved = _saved(target, cfg, spec, seed)
    k_train, k_eval = jax.random.split(family_key(seed, half))
    factor = 1.0
    if reward is None:  # BC: its policy, in every member
        agents = broadcast_agent(saved, len(family.members))
    else:
        if getattr(cfg.transfer, env).reward_rule == "true_mean_abs":
            factor = judge_factor(reward, saved, demos_of(spec, "train", "demos"))
        scaled = (saved, jnp.asarray(factor, jnp.float32))
        agents = train_family(
            stacked, spec.env, Rescaled(reward), scaled, ppo_cfg, fcfg.num_updates, k_train, fcfg.seeds
        )
    returns, obs, mask = evaluate_family(spec, stacked, horizon, ppo_cfg, agents, k_eval, episodes)
    print(f"transfer_family@{target} seed {seed} ({half}): median return {np.median(returns):.3f}", flush=True)
    return {
        "returns": returns.mean(axis=1),
        "factor": factor,
        "paths": paths_of(env, obs[:, 0], mask[:, 0]),
        "wall_s": time.time() - start,
    }


def check_inputs(target: str, cfg: Config) -> dict:
    """The saved rewards / policies, the train demos (the reward rule's), and stage family@<env>'s references for
    exactly the members this config draws; returns members.json."""
    env = target.split("-")[0]
    path = RESULTS / "family" / env / "members.json"
    members = load_json(path)
    for half in FAMILIES:
        _, family, _, _ = family_of(cfg, env, half)
        drawn = describe(family)
        saved = members.get(half) if isinstance(members, dict) else None
        stripped = [{k: m.get(k) for k in ("member", "seed", "value", "params")} for m in saved or []]
        if stripped != drawn:
            raise FileFormatError(f"{path}: its {half} family is not the one families.{env} draws; run family@{env}")
        if not all(isinstance(m.get(k), float) for m in saved for k in ("reference_return", "random_return")):
            raise FileFormatError(f"{path}: a {half} member lacks reference_return / random_return")
    spec, _, _, _ = family_of(cfg, env, "val")
    for seed in cfg.seeds:
        _saved(target, cfg, spec, seed)
    demos_of(spec, "train", "demos")
    return members


def run(target: str, cfg: Config) -> None:
    env, method = target.split("-")
    members = check_inputs(target, cfg)
    tasks = list(itertools.product(cfg.seeds, FAMILIES))
    # What the tasks read: the saved rewards / policies and the train demos (the reward rule's factor).
    store = TaskStore.open("transfer_family", target, cfg, inputs=[DATA / "online" / target, DATA / "experts" / env])
    judged = map_resumable(functools.partial(judge_half, target, cfg), tasks, store)
    rows, metrics, paths = [], {"judge": judge_settings(cfg, env)}, {}
    for (seed, half), j in zip(tasks, judged, strict=True):
        _, family, _, _ = family_of(cfg, env, half)
        refs = [m["reference_return"] for m in members[half]]
        randoms = [m["random_return"] for m in members[half]]
        seed_rows = rows_of("transfer_family", env, method, half, family, seed, j["returns"], refs, randoms)
        rows += seed_rows
        metrics.setdefault(f"seed{seed}", {})[half] = {
            **spread([r["normalized_return"] for r in seed_rows]),
            "judge_reward_factor": j["factor"],
            "wall_s": j["wall_s"],
        }
        paths.update({f"{half}_seed{seed}_{k}": v for k, v in j["paths"].items()})
    for half in FAMILIES:  # over members, each the mean over seeds: what the claims compare
        per_member = {}
        for r in rows:
            if r["family"] == half:
                per_member.setdefault(r["member"], []).append(r["normalized_return"])
        metrics[half] = spread([np.mean(v) for v in per_member.values()])
    staging = Staging(f"transfer_family/{target}")
    out = staging.root / RESULTS / "transfer_family" / target
    save_npz(out / "paths.npz", **paths)
    save_json(out / "summary_rows.json", summary_doc([], family=rows))
    save_json(out / "metrics.json", metrics)
    staging.commit()
    store.clear()


def main(argv=None):
    run_main(run, "transfer_family", TARGETS, argv)


if __name__ == "__main__":
    main()
