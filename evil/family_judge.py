"""The transfer judge over a whole dynamics family in one compiled call (issue 19).

`train_family` trains `seeds` fresh PPO agents on a reward in every member (vmapped over seeds, then members);
`evaluate_family` gives each agent's mean true return over fresh episodes in its own member, with one episode's
observations kept (the agent's path); `reference_family` gives each member's random-policy return and, where the
env has one (`family_oracle`), its oracle's. Env params are arguments, never constants: every member, every reward
and every seed share one program per (PPO config, env, reward function, length).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from evil.demos import policy_act_fn, rollout
from evil.evaluate import random_act_fn
from evil.oracles import oracle_act_fn
from evil.ppo import PPOConfig, make_policy, make_train
from evil.reacher_oracle import reacher_oracle_act_fn


def _members(stacked) -> int:
    return int(jax.tree.leaves(stacked)[0].shape[0])


def member_keys(key, members: int, seeds: int) -> jax.Array:
    """A [members, seeds] grid of keys: member m's agents get the same keys whatever reward they train on."""
    return jax.vmap(lambda m: jax.random.split(jax.random.fold_in(key, m), seeds))(jnp.arange(members))


@functools.cache
def _trainer(ppo_cfg: PPOConfig, env, reward_fn, num_updates: int):
    train = make_train(ppo_cfg, env, reward_fn, max_updates=num_updates)
    seeds = jax.vmap(lambda k, rp, ep: train(k, rp, ep, num_updates)[0].agent, in_axes=(0, None, None))
    return jax.jit(jax.vmap(seeds, in_axes=(0, None, 0)))


def train_family(stacked, env, reward_fn, reward_params, ppo_cfg: PPOConfig, num_updates: int, key, seeds: int):
    """Agents [members, seeds, ...] trained on `reward_fn(reward_params, ...)` (None: the env's own reward)."""
    run = _trainer(ppo_cfg, env, reward_fn, int(num_updates))
    return run(member_keys(key, _members(stacked), seeds), reward_params, stacked)


@functools.cache
def _evaluator(ppo_cfg: PPOConfig, env, action_dim: int, discrete: bool, episodes: int, horizon: int):
    policy = make_policy(ppo_cfg, action_dim, discrete)

    def one(agent, key, env_params):
        traj = rollout(env, env_params, policy_act_fn(policy, agent), key, episodes, horizon)
        returns = (traj.rewards * traj.mask).sum(axis=1)
        return returns.mean(), traj.obs[0], traj.mask[0]  # and the first episode, for the path

    seeds = jax.vmap(one, in_axes=(0, 0, None))
    return jax.jit(jax.vmap(seeds, in_axes=(0, 0, 0)))


def evaluate_family(spec, stacked, horizon: int, ppo_cfg: PPOConfig, agents, key, episodes: int):
    """(returns [members, seeds], first-episode obs [members, seeds, T, obs], mask [members, seeds, T])."""
    run = _evaluator(ppo_cfg, spec.env, spec.action_dim, spec.discrete, int(episodes), int(horizon))
    seeds = int(jax.tree.leaves(agents)[0].shape[1])
    returns, obs, mask = run(agents, member_keys(key, _members(stacked), seeds), stacked)
    return np.asarray(returns), np.asarray(obs), np.asarray(mask)


def broadcast_agent(agent, members: int):
    """One agent (BC's policy) as the [members, 1, ...] batch `evaluate_family` takes: the same policy everywhere."""
    return jax.tree.map(lambda x: jnp.broadcast_to(x, (members, 1, *x.shape)), agent)


def family_oracle(spec, env_params):
    """The env's oracle `act_fn` under (traced) `env_params`: evil.oracles' (Gridworld, Pointmass) or Reacher's
    (evil.reacher_oracle); None where there is none (CartPole: the true-reward judge is then the reference)."""
    if spec.name == "reacher":
        return reacher_oracle_act_fn(env_params)
    return oracle_act_fn(spec, env_params)


@functools.cache
def _reference(spec, episodes: int, horizon: int):
    def one(key, env_params):
        k_rand, k_oracle = jax.random.split(key)

        def mean_return(act_fn, k):
            traj = rollout(spec.env, env_params, act_fn, k, episodes, horizon)
            return (traj.rewards * traj.mask).sum(axis=1).mean()

        oracle = family_oracle(spec, env_params)
        random = mean_return(random_act_fn(spec.env, env_params), k_rand)
        return random, (mean_return(oracle, k_oracle) if oracle is not None else jnp.nan)

    return jax.jit(jax.vmap(one))


def reference_family(spec, stacked, horizon: int, key, episodes: int):
    """(random-policy return [members], oracle return [members], NaN where the env has no oracle)."""
    keys = jax.random.split(key, _members(stacked))
    random, oracle = _reference(spec, int(episodes), int(horizon))(keys, stacked)
    return np.asarray(random), np.asarray(oracle)
