"""L1-regularised supervised distillation of a learned reward (the step after every ES update in Algorithm 1).

A fresh copy θᴰ, initialised at `init_params` (in EvIL: the new ES mean itself), is fitted by Adam or by plain
(sub)gradient steps (`optimizer="sgd"`, Algorithm 1 as written) to
    mean_{s ∈ demo states} (R_target(s) − R_θᴰ(s))² + l1 · ‖θᴰ‖₁.
Started at the target, the squared error is zero at first, so the L1 term shrinks the weights and the fit term
only pulls back where the shrinkage changes the reward on the states the expert visits. With sgd a weight the fit
does not need shrinks by exactly lr·l1 per step; Adam normalises the step, so such a weight moves by about lr per
step whatever l1 is (L1 then only decides the direction, hardly the amount).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax

from evil.demos import Demonstrations
from evil.fitness import l1_norm
from evil.rewards import LearnedReward

OPTIMIZERS = {"adam": optax.adam, "sgd": optax.sgd}


def demo_features(reward: LearnedReward, demos: Demonstrations) -> tuple[jax.Array, jax.Array]:
    """Reward inputs for the demo states and their weights (the mask), flattened to `[M, input_dim]`, `[M]`.

    A state-only reward sees both the observations and the next observations (the reward is a function of the
    state it lands in, and the first state of each trajectory only appears as `obs`). A state-action reward sees
    (obs, action). Padding keeps a weight of 0 so the shapes stay static.
    """
    obs, act, nxt = jnp.asarray(demos.obs), jnp.asarray(demos.actions), jnp.asarray(demos.next_obs)
    mask = jnp.asarray(demos.mask).astype(jnp.float32).reshape(-1)
    flat = lambda x: x.reshape((-1,) + x.shape[2:])
    if reward.state_action:
        return reward.features(flat(obs), flat(act), flat(nxt)), mask
    return jnp.concatenate([flat(obs), flat(nxt)]), jnp.concatenate([mask, mask])


def weighted_mse(reward: LearnedReward, params_a, params_b, states, weights) -> jax.Array:
    diff = reward.values(params_a, states) - reward.values(params_b, states)
    return (weights * diff**2).sum() / jnp.maximum(weights.sum(), 1.0)


def distill(
    reward: LearnedReward,
    target_params,
    init_params,
    states: jax.Array,
    steps: int,
    lr: float,
    l1: float,
    weights: jax.Array | None = None,
    optimizer: str = "adam",
):
    """Fit θᴰ (from `init_params`) to `target_params` on `states` with an L1 penalty. Pure and jittable.

    `steps` is static (a `lax.scan` length); `lr` and `l1` may be traced. `weights` (default: all ones) weights
    each row of `states`, so padded demo steps can be passed with weight 0. `optimizer`: "adam" or "sgd" (static).
    Returns `(params, info)` with `l1_before` (‖init‖₁), `l1_after`, `mse` (weighted, on `states`, after) and
    `mse_before`.
    """
    states = jnp.asarray(states)
    weights = jnp.ones(states.shape[0]) if weights is None else jnp.asarray(weights, jnp.float32)
    target_params = jax.lax.stop_gradient(target_params)
    if optimizer not in OPTIMIZERS:
        raise ValueError(f"unknown distillation optimizer {optimizer!r}; valid names: {list(OPTIMIZERS)}")
    tx = OPTIMIZERS[optimizer](lr)

    def loss(params):
        return weighted_mse(reward, params, target_params, states, weights) + l1 * l1_norm(params)

    def step(carry, _):
        params, opt_state = carry
        grads = jax.grad(loss)(params)
        updates, opt_state = tx.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), None

    (params, _), _ = jax.lax.scan(step, (init_params, tx.init(init_params)), None, length=int(steps))
    info = dict(
        l1_before=l1_norm(init_params),
        l1_after=l1_norm(params),
        mse_before=weighted_mse(reward, init_params, target_params, states, weights),
        mse=weighted_mse(reward, params, target_params, states, weights),
    )
    return params, info


def relative_error(reward: LearnedReward, params, target_params, states, weights=None) -> float:
    """‖R_θ − R_target‖₂ / ‖R_target − mean R_target‖₂ on the (weighted) states: host-side diagnostic.

    Centred in the denominator because a reward is only defined up to a constant for the policy it induces,
    so the spread of the target on the demo states is the scale the error is compared with.
    """
    w = np.ones(len(states)) if weights is None else np.asarray(weights, np.float64)
    a = np.asarray(reward.values(params, states), np.float64)
    b = np.asarray(reward.values(target_params, states), np.float64)
    mean_b = (w * b).sum() / w.sum()
    return float(np.sqrt((w * (a - b) ** 2).sum() / (w * (b - mean_b) ** 2).sum()))
