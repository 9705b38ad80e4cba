"""Judging what a method recovered, the same way in stages `online` (train dynamics) and `transfer` (val, test).

A recovered reward (EvIL, AIRL) is judged by fresh PPO agents (`transfer.<env>`) trained on it from scratch: their
true return over `evaluation.episodes` fresh episodes, normalised between the random policy's and the expert's of
the same dynamics, and their cross-entropy on that expert's held-out rollouts. Every reward is rescaled first by
one rule, the same for every method (`transfer.<env>.reward_rule`; the factor is recorded as
`judge_reward_factor`). A recovered policy (BC) is judged
directly, by the same evaluator. Also here: the demos and expert references the judges read, the reward maps, the
judges' PRNG keys, and the PPO/BC/AIRL configs the stages build from the `Config` (one function each).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from evil.baselines import AIRLConfig, BCConfig, env_steps_budget
from evil.config import Config
from evil.demos import load_demos
from evil.evaluate import normalized_return
from evil.io import load_json, load_params, load_reward, save_npz
from evil.ppo import PPOConfig, init_agent
from evil.transfer import Rescaled, evaluate_agents, judge_factor, train_on_reward
from pipeline.common import DATA, RESULTS
from pipeline.reward_maps import reacher_reward_maps, reward_maps

# A judgement's key is its seed plus the offset of its dynamics (train: stage online, val and test: stage
# transfer), so a judge never shares a key with the method's own run (key = seed) or with another judge.
JUDGE_KEY_OFFSETS = {"train": 1000, "test": 2000, "val": 3000}


def judge_key(seed: int, dynamics: str) -> jax.Array:
    return jax.random.PRNGKey(JUDGE_KEY_OFFSETS[dynamics] + seed)


# ------------------------------------------------------------------------- configs built from the Config


def judge_ppo(cfg: Config, env: str) -> PPOConfig:
    """The judges' PPO (`transfer.<env>.ppo`), also the network BC fits."""
    return getattr(cfg.transfer, env).ppo


def bc_config(cfg: Config, env: str) -> BCConfig:
    """BC's hyperparameters; the network it fits is `judge_ppo`'s."""
    return getattr(cfg.baselines, env).bc


def airl_config(cfg: Config, env: str, evil_steps: int | None, horizon: int) -> tuple[AIRLConfig, PPOConfig]:
    """AIRL's config and its generator's PPO; with `match_evil_budget`, enough iterations for `evil_steps`."""
    acfg = getattr(cfg.baselines, env).airl  # an AIRLConfig, with the generator's `ppo` and `match_evil_budget`
    ppo_cfg = acfg.ppo
    if acfg.match_evil_budget and evil_steps:
        per_iter = env_steps_budget(dataclasses.replace(acfg, iterations=1), ppo_cfg, horizon)
        acfg = dataclasses.replace(acfg, iterations=max(1, math.ceil(evil_steps / per_iter)))
    return acfg, ppo_cfg


# ---------------------------------------------------------------------------------- what the judges read


def expert_reference(env: str, dynamics: str) -> tuple[float, float]:
    """(expert return, random return) on `dynamics`, from the experts stage."""
    m = load_json(RESULTS / "experts" / env / "metrics.json")[dynamics]
    return float(m["expert_return"]), float(m["random_return"])


def demos_of(env, dynamics: str, kind: str):
    """The experts stage's `demos` (what methods learn from) or `heldout` (what the judges score against).

    `env` is a name or, better, an `EnvSpec`: then the file's observation size, actions and env params are checked
    against it too; either way its env, dynamics and kind must be the ones asked for."""
    name = getattr(env, "name", env)
    spec = None if isinstance(env, str) else env
    return load_demos(DATA / "experts" / name / f"{dynamics}_{kind}", env=name, spec=spec, dynamics=dynamics, kind=kind)


# ---------------------------------------------------------------------------------------------- the judges


def judge_reward(cfg: Config, spec, env_params, dynamics, reward_fn, reward_params, key) -> dict:
    """Fresh PPO agents on a reward under `env_params`: mean return, normalised return, CE on held-out demos.

    Every reward is first rescaled by the same rule (`transfer.<env>.reward_rule`, `evil.transfer.judge_factor`,
    measured on the train demos, so one reward gets one factor on every dynamics); the factor is recorded."""
    tcfg = getattr(cfg.transfer, spec.name)
    ppo_cfg = judge_ppo(cfg, spec.name)
    k_train, k_eval = jax.random.split(key)
    factor = 1.0
    if tcfg.reward_rule == "true_mean_abs":
        factor = judge_factor(reward_fn, reward_params, demos_of(spec, "train", "demos"))
    scaled = (reward_params, jnp.asarray(factor, jnp.float32))
    agents, _ = train_on_reward(
        spec, env_params, Rescaled(reward_fn), scaled, ppo_cfg, tcfg.num_updates, k_train, tcfg.seeds
    )
    heldout = demos_of(spec, dynamics, "heldout")
    returns, ces = evaluate_agents(spec, env_params, ppo_cfg, agents, k_eval, cfg.evaluation.episodes, heldout)
    expert_r, random_r = expert_reference(spec.name, dynamics)
    return {
        "return": float(returns.mean()),
        "return_per_ppo_seed": returns.tolist(),
        "normalized_return": normalized_return(float(returns.mean()), random_r, expert_r),
        "cross_entropy": float(np.mean(ces)),
        "judge_env_steps": int(tcfg.seeds * tcfg.num_updates * ppo_cfg.steps_per_update),
        "judge_updates": int(tcfg.num_updates),
        "judge_reward_rule": tcfg.reward_rule,
        "judge_reward_factor": factor,
    }


def judge_policy(cfg: Config, spec, env_params, dynamics, seed_dir: Path, key) -> dict:
    """BC's saved policy (`<seed_dir>/agent.msgpack`) under `env_params`: return, normalised return, CE."""
    ppo_cfg = judge_ppo(cfg, spec.name)
    template = init_agent(ppo_cfg, jax.random.PRNGKey(0), spec.obs_dim, spec.action_dim, spec.discrete)
    agent = load_params(seed_dir / "agent.msgpack", template)
    heldout = demos_of(spec, dynamics, "heldout")
    # The judge's own evaluator (one program for every seed and dynamics), on a batch of one agent.
    batch = jax.tree.map(lambda x: x[None], agent)
    returns, ces = evaluate_agents(spec, env_params, ppo_cfg, batch, key, cfg.evaluation.episodes, heldout)
    ret, ce = float(returns[0]), float(ces[0])
    expert_r, random_r = expert_reference(spec.name, dynamics)
    return {"return": ret, "normalized_return": normalized_return(ret, random_r, expert_r), "cross_entropy": ce}


def judge_saved_reward(cfg: Config, spec, env_params, dynamics, seed_dir: Path, key) -> dict:
    """`judge_reward` on the reward a method saved in `<seed_dir>/reward.{msgpack,json}`."""
    reward, params, _ = load_reward(seed_dir / "reward", spec=spec)
    return judge_reward(cfg, spec, env_params, dynamics, reward, params, key)


def write_reward_maps(spec, reward, params, path, demos=None) -> None:
    """The reward maps, and (given the train demos) both rewards at the demos' own transitions, so the app can
    give the Pearson correlation on the states the expert actually visits (`demo_learned`, `demo_true`)."""
    maps = reward_maps(spec, reward, params) if spec.name == "gridworld" else reacher_reward_maps(reward, params)
    if demos is not None:
        obs, act, nxt = demos.flat()
        mask = np.asarray(demos.mask).reshape(-1)
        learned = jax.jit(jax.vmap(lambda o, a, n: reward(params, o, a, n)))(obs, act, nxt)
        maps["demo_learned"] = np.asarray(learned, np.float64)
        maps["demo_true"] = np.asarray(demos.rewards, np.float64).reshape(-1)[mask]
    save_npz(path, **maps)
