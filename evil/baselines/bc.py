"""Behavioural cloning with PPO's own policy network, so a BC agent is evaluated by exactly the same code.

`make_bc(cfg, ppo_cfg, spec)` returns a pure, jittable `fit(key, demos, val_demos=None) -> (agent, metrics)` for
the policy network of `ppo_cfg` (its `hidden`, `layers`, `activation`, `normalize_obs`, `init_log_std`: the
PPOConfig whose `make_policy` evaluates the agent):

* loss: mask-weighted mean of −log π(a|s) over the demonstrations' valid steps — the categorical cross-entropy
  for discrete actions, the Gaussian negative log-likelihood (summed over action dimensions, log-std learned)
  for continuous ones. It is `evil.evaluate.cross_entropy`, the number every method is compared on;
* Adam (decoupled weight decay on the actor's kernels only: biases, log-std and the unused critic are left
  alone), shuffled minibatches over the valid steps, one full pass per epoch;
* early stopping on held-out demonstrations: `val_demos` if given, else a random split of whole trajectories
  off `demos` (`val_fraction`). The returned agent holds the parameters of the epoch with the lowest validation
  loss; training stops after `patience` epochs without improvement (later epochs are skipped, metrics NaN).

Demonstrations are fixed-shape `[N, T]` arrays with a mask, so everything stays inside one compiled call:
minibatches are drawn from a permutation that puts the valid steps first in random order, and the number of
minibatches per epoch is `ceil(valid steps / batch size)` (a traced loop bound).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import optax

from evil.demos import Demonstrations
from evil.evaluate import cross_entropy
from evil.obs_stats import masked_stats
from evil.ppo import Agent, PPOConfig, init_agent, make_policy
from evil.schema import at_least, positive, unit


@dataclass(frozen=True)
class BCConfig:
    """Behavioural-cloning hyperparameters (CPU defaults that fit the small demo sets used here). The network is
    not here: it is the `PPOConfig` given to `make_bc` (in the pipeline, the judge's `transfer.<env>.ppo`)."""

    lr: float = positive(1e-3)  # Adam step size; supervised learning tolerates more than PPO's 2.5e-4
    epochs: int = at_least(200, 1)  # maximum passes over the training steps (early stopping usually ends sooner)
    batch_size: int = at_least(256, 1)  # minibatch size in (s, a) pairs (clipped to the number of demo steps)
    # decoupled (AdamW) decay on actor kernels; 0 = plain Adam, early stopping regularises
    weight_decay: float = at_least(0.0, 0.0)
    patience: int = at_least(20, 1)  # stop after this many epochs without a new best validation loss
    min_delta: float = 0.0  # an epoch is an improvement only if it beats the best val loss by more than this
    # share of trajectories held out when no `val_demos` are given (at least one)
    val_fraction: float = unit(0.2, strict_low=True)


def _flat(demos: Demonstrations):
    obs = jnp.asarray(demos.obs, jnp.float32)
    act = jnp.asarray(demos.actions)
    mask = jnp.asarray(demos.mask, bool)
    n = mask.size
    return obs.reshape((n,) + obs.shape[2:]), act.reshape((n,) + act.shape[2:]), mask.reshape(n)


def _actor_kernels(params):
    """Weight-decay mask: True on the actor's Dense kernels only."""
    flat = jax.tree_util.tree_flatten_with_path(params)[0]
    treedef = jax.tree.structure(params)
    keys = [[getattr(p, "key", None) for p in path] for path, _ in flat]
    return jax.tree.unflatten(treedef, ["actor" in k and k[-1] == "kernel" for k in keys])


def split_demos(key: jax.Array, demos: Demonstrations, val_fraction: float) -> tuple[Demonstrations, Demonstrations]:
    """Random split of whole trajectories into (train, val); at least one trajectory on each side. Jittable."""
    n = demos.num_trajectories
    if n < 2:
        raise ValueError(f"need at least 2 trajectories to hold some out for validation, got {n}")
    n_val = min(max(1, round(val_fraction * n)), n - 1)
    perm = jax.random.permutation(key, n)
    take = lambda idx: jax.tree.map(lambda x: jnp.asarray(x)[idx], demos)
    return take(perm[n_val:]), take(perm[:n_val])


def make_bc(cfg: BCConfig, ppo_cfg: PPOConfig, spec):
    """Build `fit(key, demos, val_demos=None) -> (agent, metrics)` for an `EnvSpec` and the policy network of
    `ppo_cfg` (see module docstring); with `ppo_cfg.normalize_obs` the obs statistics come from the train demos.

    metrics: `train_loss`, `val_loss` (float32[epochs]: loss on the whole train / val split after each epoch,
    NaN once stopped), `best_epoch` (index of the kept parameters), `epochs_run`, `best_val_loss`.
    """
    policy = make_policy(ppo_cfg, spec.action_dim, spec.discrete)
    if cfg.weight_decay:
        tx = optax.adamw(cfg.lr, weight_decay=cfg.weight_decay, mask=_actor_kernels)
    else:
        tx = optax.adam(cfg.lr)

    def loss(params, stats, obs, act, w):
        logp = jax.vmap(lambda o, a: policy(Agent(params, stats), o).log_prob(a))(obs, act)
        return -(logp * w).sum() / jnp.maximum(w.sum(), 1.0)

    def fit(key: jax.Array, demos: Demonstrations, val_demos: Demonstrations | None = None):
        k_split, k_init, k_epochs = jax.random.split(key, 3)
        if val_demos is None:
            demos, val_demos = split_demos(k_split, demos, cfg.val_fraction)
        obs, act, mask = _flat(demos)
        n = mask.shape[0]
        bs = min(cfg.batch_size, n)
        n_valid = mask.sum()
        num_batches = (n_valid + bs - 1) // bs
        # Pad so the last (partial) minibatch can always be sliced at full size; padding has weight 0.
        pad = math.ceil(n / bs) * bs - n
        obs, mask = jnp.pad(obs, [(0, pad)] + [(0, 0)] * (obs.ndim - 1)), jnp.pad(mask, (0, pad))
        act = jnp.pad(act, [(0, pad)] + [(0, 0)] * (act.ndim - 1))

        agent = init_agent(ppo_cfg, k_init, spec.obs_dim, spec.action_dim, spec.discrete)
        stats = masked_stats(obs, mask) if ppo_cfg.normalize_obs else agent.obs_stats
        agent = Agent(agent.params, stats)

        def full_loss(params, d):
            return cross_entropy(policy, Agent(params, stats), d.obs, d.actions, d.mask)

        def run_epoch(params, opt_state, key):
            # Valid steps first, in random order; the rest (padding) sorts to the end and is never sliced.
            order = jnp.argsort(jnp.where(mask, jax.random.uniform(key, mask.shape), 2.0))

            def step(i, carry):
                params, opt_state = carry
                idx = jax.lax.dynamic_slice_in_dim(order, i * bs, bs)
                w = mask[idx].astype(jnp.float32)
                grads = jax.grad(loss)(params, stats, obs[idx], act[idx], w)
                updates, opt_state = tx.update(grads, opt_state, params)
                return optax.apply_updates(params, updates), opt_state

            return jax.lax.fori_loop(0, num_batches, step, (params, opt_state))

        def epoch(carry, key):
            params, opt_state, best, best_val, best_epoch, since, i = carry
            active = since < cfg.patience

            def train(_):
                p, o = run_epoch(params, opt_state, key)
                return p, o, full_loss(p, demos), full_loss(p, val_demos)

            def skip(_):
                return params, opt_state, jnp.nan, jnp.nan

            params, opt_state, train_loss, val_loss = jax.lax.cond(active, train, skip, None)
            improved = active & (val_loss < best_val - cfg.min_delta)
            best = jax.tree.map(lambda b, p: jnp.where(improved, p, b), best, params)
            carry = (
                params,
                opt_state,
                best,
                jnp.where(improved, val_loss, best_val),
                jnp.where(improved, i, best_epoch),
                jnp.where(improved, 0, since + active),
                i + 1,
            )
            return carry, (train_loss, val_loss)

        params = agent.params
        # best_val starts at +inf, so the kept parameters are always some epoch's (with min_delta=0, the arg-min).
        init = (params, tx.init(params), params, jnp.asarray(jnp.inf), 0, 0, 0)
        (_, _, best, best_val, best_epoch, _, _), (train_loss, val_loss) = jax.lax.scan(
            epoch, init, jax.random.split(k_epochs, cfg.epochs)
        )
        metrics = dict(
            train_loss=train_loss,
            val_loss=val_loss,
            best_epoch=best_epoch,
            best_val_loss=best_val,
            epochs_run=jnp.sum(~jnp.isnan(val_loss)),
        )
        return Agent(best, stats), metrics

    return fit
