"""Evaluation: true return over many fresh initialisations, and cross-entropy of a policy on expert (s, a).

Both work on any `EnvParams` (train or test dynamics) and are vmapped over episodes. Cross-entropy is the
categorical cross-entropy for discrete actions and the Gaussian negative log-likelihood (summed over action
dimensions) for continuous ones, averaged over the valid steps of the demonstrations.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from evil.demos import Demonstrations, policy_act_fn, rollout


def random_act_fn(env, env_params):
    space = env.action_space(env_params)

    def act(key, obs, state):
        return space.sample(key)

    return act


def episode_returns(env, env_params, act_fn, key, episodes: int = 1000, horizon: int | None = None) -> jax.Array:
    """True return of the first episode in each of `episodes` fresh environments. Pure; jit it outside.

    `horizon` defaults to `env_params.max_steps_in_episode`; pass it when the env params are traced."""
    traj = rollout(env, env_params, act_fn, key, episodes, horizon)
    return (traj.rewards * traj.mask).sum(axis=1)


def summarize(returns) -> dict:
    r = np.asarray(returns, dtype=np.float64)
    return {
        "mean": float(r.mean()),
        "std": float(r.std()),
        "se": float(r.std(ddof=1) / np.sqrt(len(r))) if len(r) > 1 else 0.0,
    }


def cross_entropy(policy, agent, obs, actions, mask) -> jax.Array:
    """Mean −log π(a|s) over the True entries of `mask`. Arrays share leading dims (e.g. [N, T])."""
    lead = mask.shape
    flat_obs = obs.reshape((-1,) + obs.shape[len(lead) :])
    flat_act = actions.reshape((-1,) + actions.shape[len(lead) :])
    logp = jax.vmap(lambda o, a: policy(agent, o).log_prob(a))(flat_obs, flat_act)
    w = mask.reshape(-1).astype(jnp.float32)
    return -(logp * w).sum() / jnp.maximum(w.sum(), 1.0)


def demos_cross_entropy(policy, agent, demos: Demonstrations) -> jax.Array:
    return cross_entropy(policy, agent, jnp.asarray(demos.obs), jnp.asarray(demos.actions), jnp.asarray(demos.mask))


def normalized_return(ret: float, random_ret: float, expert_ret: float) -> float:
    """(R − R_random) / (R_expert − R_random), with the expert of the same dynamics."""
    denom = expert_ret - random_ret
    if abs(denom) < 1e-8:
        return float("nan")
    return float((ret - random_ret) / denom)


def evaluate_policy(policy, agent, env, env_params, key, episodes: int = 1000, demos: Demonstrations | None = None):
    """Return statistics (stochastic policy, as trained) and, given demos, cross-entropy on them."""
    act = policy_act_fn(policy, agent)
    returns = jax.jit(lambda k: episode_returns(env, env_params, act, k, episodes))(key)
    out = {"return": summarize(returns)}
    if demos is not None:
        ce = jax.jit(lambda ag, o, a, m: cross_entropy(policy, ag, o, a, m))
        out["cross_entropy"] = float(ce(agent, demos.obs, demos.actions, demos.mask))
    return out
