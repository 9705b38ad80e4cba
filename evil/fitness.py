"""Fitness functions for the EvIL outer loop: `fitness(policy, agent, demos, genome) -> scalar`, lower is better.

`policy` is `evil.ppo.make_policy(...)`, `agent` the member's trained `Agent`, `demos` a dict of demonstration
arrays in the `[N, T, ...]` layout (`obs`, `actions`, `mask`, optionally `next_obs`), `genome` the member's genome
pytree (`{"reward": ..., ...}`). Every function is pure and vmappable over (agent, genome).

EvIL picks one by `evil.fitness` (`select_fitness`): `cross_entropy` (= `bc_cross_entropy`, the paper's),
`cross_entropy_fixed_std` or `action_mse` (continuous actions only; both still behavioural-cloning losses of the
member's policy mean), each + `l1_lambda`·‖θ_reward‖₁ when that is > 0.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import distrax
import jax
import jax.numpy as jnp

from evil.evaluate import cross_entropy

FitnessFn = Callable[[Any, Any, dict, Any], jax.Array]


def l1_norm(tree) -> jax.Array:
    """Sum of absolute values over every leaf of a pytree (weights and biases alike)."""
    return sum(jnp.abs(x).sum() for x in jax.tree.leaves(tree))


def bc_cross_entropy(policy, agent, demos: dict, genome) -> jax.Array:
    """Mean −log π(a|s) of the member's trained policy on the expert's valid (s, a) pairs."""
    return cross_entropy(policy, agent, demos["obs"], demos["actions"], demos["mask"])


def _policy_means(name: str, policy, agent, demos: dict) -> tuple[jax.Array, jax.Array, jax.Array]:
    """(policy mean, demo action, weight) per demo step, flattened; a clear error for a discrete policy."""
    lead = demos["mask"].shape
    obs = demos["obs"].reshape((-1,) + demos["obs"].shape[len(lead) :])
    actions = demos["actions"].reshape((-1,) + demos["actions"].shape[len(lead) :])
    if isinstance(policy(agent, obs[0]), distrax.Categorical):  # traced only: no cost
        raise ValueError(f"fitness {name!r} needs continuous actions (a Gaussian policy), the policy is categorical")
    means = jax.vmap(lambda o: policy(agent, o).loc)(obs)
    return means, actions, demos["mask"].reshape(-1).astype(jnp.float32)


def _masked_mean(values: jax.Array, w: jax.Array) -> jax.Array:
    return (values * w).sum() / jnp.maximum(w.sum(), 1.0)


def cross_entropy_fixed_std(policy, agent, demos: dict, genome) -> jax.Array:
    """Mean −log N(a; μ(s), diag σ₀²) on the valid (s, a): the member's policy mean μ, the std frozen at π₀'s.

    `demos["log_std"]` is π₀'s log-std (EvIL adds it). π₀ is every member's start, so σ₀ is one fixed variance for
    the whole population: a fixed-variance Gaussian NLL, i.e. a behavioural-cloning loss of the mean alone (a
    member cannot lower it by changing its std). Continuous actions only."""
    if "log_std" not in demos:
        raise ValueError("fitness 'cross_entropy_fixed_std' needs demos['log_std'] (π₀'s log-std; EvIL adds it)")
    means, actions, w = _policy_means("cross_entropy_fixed_std", policy, agent, demos)
    std = jnp.exp(demos["log_std"])
    logp = jax.vmap(lambda m, a: distrax.MultivariateNormalDiag(m, std).log_prob(a))(means, actions)
    return -_masked_mean(logp, w)


def action_mse(policy, agent, demos: dict, genome) -> jax.Array:
    """Mean over the valid steps of the mean over action dimensions of (μ(s) − a)²: the member's policy mean against
    the demo action (raw, not clipped to the env's box). Continuous actions only."""
    means, actions, w = _policy_means("action_mse", policy, agent, demos)
    return _masked_mean(((means - actions) ** 2).mean(-1), w)


def with_l1(base: FitnessFn, lam: float) -> FitnessFn:
    """`base` + λ·‖θ_reward‖₁ (the ablation that regularises inside the fitness instead of by distillation)."""

    def fitness(policy, agent, demos: dict, genome) -> jax.Array:
        return base(policy, agent, demos, genome) + lam * l1_norm(genome["reward"])

    return fitness


def cross_entropy_plus_l1(lam: float) -> FitnessFn:
    """CE + λ·‖θ_reward‖₁."""
    return with_l1(bc_cross_entropy, lam)


# Name -> builder taking keyword options; every builder returns a FitnessFn.
FITNESS_REGISTRY: dict[str, Callable[..., FitnessFn]] = {
    "bc_cross_entropy": lambda: bc_cross_entropy,
    "cross_entropy_plus_l1": lambda lam: cross_entropy_plus_l1(lam),
    "cross_entropy_fixed_std": lambda: cross_entropy_fixed_std,
    "action_mse": lambda: action_mse,
}
CONTINUOUS_ONLY = ("cross_entropy_fixed_std", "action_mse")


def get_fitness(name: str, **options) -> FitnessFn:
    """Build a registered fitness function by name, e.g. `get_fitness("cross_entropy_plus_l1", lam=1e-3)`."""
    if name not in FITNESS_REGISTRY:
        raise ValueError(f"unknown fitness {name!r}; valid names: {sorted(FITNESS_REGISTRY)}")
    try:
        return FITNESS_REGISTRY[name](**options)
    except TypeError as exc:
        raise ValueError(f"fitness {name!r}: bad options {options}: {exc}") from exc


def select_fitness(name: str, l1_lambda: float = 0.0, discrete: bool = False) -> FitnessFn:
    """EvIL's fitness for config value `evil.fitness` (`cross_entropy` is `bc_cross_entropy`), + `l1_lambda`·‖θ‖₁
    when > 0. A continuous-only option for an env with `discrete` actions is a ValueError naming it."""
    if discrete and name in CONTINUOUS_ONLY:
        raise ValueError(f"evil.fitness={name!r} needs continuous actions; this env's actions are discrete")
    base = get_fitness("bc_cross_entropy" if name == "cross_entropy" else name)
    return with_l1(base, l1_lambda) if l1_lambda > 0 else base
