"""The baselines' side of stages `online@<env>-{bc,airl}` and `transfer@<env>-bc`.

BC fits the transfer network (`transfer.<env>.ppo`'s policy) to the train demos with early stopping on a held-out
split; its policy is judged directly. AIRL (Fu et al. 2018) recovers a state-only g; with
`baselines.<env>.airl.match_evil_budget` it gets the same number of environment steps as EvIL consumed for the same
seed (read from results/online/<env>-evil/metrics.json), and g is judged like EvIL's reward: fresh PPO agents
trained on it from scratch.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import time

import jax
import numpy as np

from evil.baselines import AIRLConfig, BCConfig, env_steps_budget, make_airl, make_bc
from evil.baselines.airl import g_network
from evil.config import Config
from evil.envs import make_env_from_config
from evil.evaluate import normalized_return
from evil.io import load_json, load_params, save_params, save_reward
from evil.ppo import init_agent
from evil.transfer import evaluate_agents
from pipeline.common import DATA, RESULTS, Progress, judged_row, map_seeds
from pipeline.online import demos_of, expert_reference, judge_reward, write_online_results, write_reward_maps


def bc_config(cfg: Config, env: str) -> BCConfig:
    b = getattr(cfg.baselines, env).bc
    return BCConfig.from_ppo(getattr(cfg.transfer, env).ppo.build(), **dataclasses.asdict(b))


def judge_bc_policy(cfg: Config, spec, env_params, dynamics, seed_dir, key) -> dict:
    bcfg = bc_config(cfg, spec.name)
    ppo_cfg = bcfg.ppo_config()
    template = init_agent(ppo_cfg, jax.random.PRNGKey(0), spec.obs_dim, spec.action_dim, spec.discrete)
    agent = load_params(seed_dir / "agent.msgpack", template)
    heldout = demos_of(spec.name, dynamics, "heldout")
    # The judge's own evaluator (one program for every seed and dynamics), on a batch of one agent.
    batch = jax.tree.map(lambda x: x[None], agent)
    returns, ces = evaluate_agents(spec, env_params, ppo_cfg, batch, key, cfg.evaluation.episodes, heldout)
    ret, ce = float(returns[0]), float(ces[0])
    expert_r, random_r = expert_reference(spec.name, dynamics)
    return {"return": ret, "normalized_return": normalized_return(ret, random_r, expert_r), "cross_entropy": ce}


def airl_config(cfg: Config, env: str, evil_steps: int | None, horizon: int) -> tuple[AIRLConfig, object]:
    a = dataclasses.asdict(getattr(cfg.baselines, env).airl)
    ppo_cfg = getattr(cfg.baselines, env).airl.ppo.build()
    match = a.pop("match_evil_budget")
    a.pop("ppo")
    acfg = AIRLConfig(**a)
    if match and evil_steps:
        per_iter = env_steps_budget(dataclasses.replace(acfg, iterations=1), ppo_cfg, horizon)
        acfg = dataclasses.replace(acfg, iterations=max(1, math.ceil(evil_steps / per_iter)))
    return acfg, ppo_cfg


def baseline_seed(env: str, method: str, cfg: Config, seed: int) -> dict:
    """One seed of `online@<env>-<method>` (BC or AIRL): fit, save, judge. Returns metrics, summary row, curves."""
    spec = make_env_from_config(cfg.envs, env)
    demos = demos_of(env, "train", "demos")
    target = f"{env}-{method}"
    out_data, out_res = DATA / "online" / target, RESULTS / "online" / target
    key = jax.random.PRNGKey(seed)
    start = time.time()
    if method == "bc":
        bcfg = bc_config(cfg, env)
        agent, m = jax.jit(make_bc(bcfg, spec))(key, demos)
        wall = time.time() - start
        save_params(out_data / f"seed{seed}" / "agent.msgpack", agent)
        judged = judge_bc_policy(
            cfg, spec, spec.train_params, "train", out_data / f"seed{seed}", jax.random.PRNGKey(1000 + seed)
        )
        env_steps = 0  # BC never touches the environment
        n = int(m["epochs_run"])
        curves = {
            "seed": np.full(n, seed),
            "step": np.arange(1, n + 1),
            "env_steps": np.zeros(n),
            "cross_entropy": np.asarray(m["val_loss"])[:n],
            "true_return": np.full(n, np.nan),
            "train_loss": np.asarray(m["train_loss"])[:n],
        }
        extra = {"best_epoch": int(m["best_epoch"]), "best_val_loss": float(m["best_val_loss"])}
    else:
        evil_metrics = load_json(RESULTS / "online" / f"{env}-evil" / "metrics.json")
        evil_steps = evil_metrics.get(f"seed{seed}", {}).get("env_steps")
        horizon = int(spec.train_params.max_steps_in_episode)
        acfg, ppo_cfg = airl_config(cfg, env, evil_steps, horizon)
        print(
            f"online@{target} seed {seed}: {acfg.iterations} iterations, budget "
            f"{env_steps_budget(acfg, ppo_cfg, horizon)} env steps (EvIL used {evil_steps})",
            file=sys.stderr,
        )
        g_params, agent, m = jax.jit(make_airl(acfg, ppo_cfg, spec, horizon))(key, demos, spec.train_params)
        wall = time.time() - start
        g = dataclasses.replace(g_network(acfg, spec), scale=acfg.reward_scale)
        save_reward(out_data / f"seed{seed}" / "reward", g, g_params, env=env, method="airl", seed=seed)
        save_params(out_data / f"seed{seed}" / "agent.msgpack", agent)
        judged = judge_reward(cfg, spec, spec.train_params, "train", g, g_params, jax.random.PRNGKey(1000 + seed))
        env_steps = int(np.asarray(m["env_steps"])[-1])
        n = acfg.iterations
        curves = {
            "seed": np.full(n, seed),
            "step": np.arange(1, n + 1),
            "env_steps": np.asarray(m["env_steps"]),
            "cross_entropy": np.full(n, np.nan),
            "true_return": np.asarray(m["policy_return"]),
            "disc_loss": np.asarray(m["disc_loss"]),
        }
        extra = {"iterations": acfg.iterations, "evil_env_steps": evil_steps}
        write_reward_maps(spec, g, g_params, out_res / f"reward_maps_seed{seed}.npz")
    Progress(1, f"online@{target} seed {seed}").update(1, f"normalised return {judged['normalized_return']:.3f}")
    return {
        "metrics": {**judged, "env_steps": env_steps, "wall_s": wall, **extra},
        "row": judged_row("online", env, method, seed, "train", judged, env_steps, wall),
        "curves": curves,
    }


def run_baseline(env: str, method: str, cfg: Config) -> None:
    results = map_seeds(functools.partial(baseline_seed, env, method, cfg), cfg.seeds)
    write_online_results(f"{env}-{method}", cfg.seeds, results)
