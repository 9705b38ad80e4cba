"""The one PPO (PureJaxRL style) for discrete and continuous actions.

`make_train(cfg, env, reward_fn, max_updates)` -> pure `train(key, reward_params, env_params, num_updates, init=None)`:

* the reward is an argument: `reward_fn(reward_params, obs, action, next_obs) -> scalar`; `reward_fn=None` trains
  on the env's own reward (`reward_params` ignored, may be None); with `or_true=True` `reward_params` is `(params,
  use_true)`: a `use_true` agent trains on the env's reward, so learned and true share one vmapped program;
* `env_params` is traced, so one compiled call vmaps over environments with different physics;
* `num_updates` is traced (a `fori_loop` bound), so a growing inner loop never recompiles. Per-update metrics
  are written into arrays of static length `max_updates` (NaN past `num_updates`);
* `init` warm-starts from an `Agent` (policy/value weights + obs statistics); the optimiser and the envs start fresh;
* `critic_warmup=N`: a fresh start first runs N value-only updates (a PPO update's rollout and epochs minimising the
  critic's loss alone, on an Adam of its own; policy weights and obs statistics exactly unchanged); their env steps
  count in the metrics' `env_steps`. `freeze_obs_stats=True`: the obs statistics never change (set beforehand).

With `normalize_obs` an update adds its rollout to the statistics BEFORE its gradient steps (old log-probs recomputed
under them), so the agent carries the statistics its last step used. Bootstrapping (gymnax 1.0): `terminated` cuts
the return, `truncated` (time limit) bootstraps from the value of the real final observation, not the reset one.
"""

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import distrax
import flax
import jax
import jax.numpy as jnp
import optax

from evil.networks import ACTIVATIONS, ActorCritic
from evil.obs_stats import RunningStats
from evil.schema import at_least, one_of, positive, unit

RewardFn = Callable[[Any, jax.Array, jax.Array, jax.Array], jax.Array]


@dataclass(frozen=True)
class PPOConfig:
    """Static PPO settings. Shapes and counts are static; `lr` etc. are plain floats baked into the trace.
    Defaults and ranges in one place (`evil.schema`); params.yaml's `ppo` sections are checked against them."""

    num_envs: int = at_least(16, 1)
    num_steps: int = at_least(32, 1)
    num_minibatches: int = at_least(4, 1)
    update_epochs: int = at_least(4, 1)
    lr: float = positive(2.5e-4)
    anneal_lr: bool = False
    gamma: float = unit(0.99)
    gae_lambda: float = unit(0.95)
    clip_eps: float = positive(0.2)
    ent_coef: float = at_least(0.01, 0.0)
    vf_coef: float = at_least(0.5, 0.0)
    max_grad_norm: float = positive(0.5)
    hidden: int = at_least(64, 1)
    layers: int = at_least(2, 1)
    activation: str = one_of("tanh", ACTIVATIONS)
    normalize_obs: bool = False
    init_log_std: float = 0.0

    @property
    def steps_per_update(self) -> int:
        return self.num_envs * self.num_steps


@flax.struct.dataclass
class Agent:
    """Everything needed to act: network weights and the observation statistics they were trained with."""

    params: Any
    obs_stats: RunningStats


@flax.struct.dataclass
class TrainState:
    agent: Agent
    opt_state: Any
    env_state: Any
    obs: jax.Array
    ep_true: jax.Array  # running (unfinished) episode returns, true reward
    ep_learned: jax.Array  # running episode returns, learned reward
    update: jax.Array
    key: jax.Array


def make_network(cfg: PPOConfig, action_dim: int, discrete: bool) -> ActorCritic:
    return ActorCritic(action_dim, discrete, (cfg.hidden,) * cfg.layers, cfg.activation, cfg.init_log_std)


def env_action_info(env, env_params) -> tuple[int, bool]:
    """(action_dim, discrete) from a gymnax env's action space."""
    space = env.action_space(env_params)
    return (int(space.n), True) if hasattr(space, "n") else (int(space.shape[0]), False)


def make_policy(cfg: PPOConfig, action_dim: int, discrete: bool):
    """`policy(agent, raw_obs) -> distrax distribution` — the policy that PPO trained, for evaluation and BC."""
    network = make_network(cfg, action_dim, discrete)

    def policy(agent: Agent, obs: jax.Array) -> distrax.Distribution:
        x = agent.obs_stats.normalize(obs) if cfg.normalize_obs else obs
        return network.apply(agent.params, x)[0]

    return policy


def init_agent(cfg: PPOConfig, key: jax.Array, obs_dim: int, action_dim: int, discrete: bool) -> Agent:
    params = make_network(cfg, action_dim, discrete).init(key, jnp.zeros((obs_dim,)))
    return Agent(params=params, obs_stats=RunningStats.create(obs_dim))


def to_env_action(action: jax.Array, discrete: bool) -> jax.Array:
    # The Gaussian policy is unbounded; environments receive the action clipped to the [-1, 1] box.
    return action if discrete else jnp.clip(action, -1.0, 1.0)


@flax.struct.dataclass
class Transition:
    """One environment step of every env (arrays `[num_envs, ...]`; a rollout stacks `num_steps` of them)."""

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    reward: jax.Array  # the reward PPO learns from (learned, or the env's own)
    terminated: jax.Array  # a true terminal: the return is cut
    done: jax.Array  # terminated or truncated (time limit): the env was reset
    final_value: jax.Array  # value of the real final observation, bootstraps through truncation
    done_true: jax.Array  # true-reward return of the episode that ended here, else 0
    done_learned: jax.Array  # learned-reward return of the episode that ended here, else 0


@flax.struct.dataclass
class Batch:
    """Flattened rollout samples, what the PPO loss takes: the data, the old policy's view, GAE's estimates."""

    obs: jax.Array
    action: jax.Array
    log_prob: jax.Array
    value: jax.Array
    adv: jax.Array
    target: jax.Array


def gae(traj: Transition, last_value: jax.Array, gamma: float, gae_lambda: float) -> tuple[jax.Array, jax.Array]:
    """(advantages, value targets) of a rollout `[T, num_envs]` by GAE. The next value is 0 after a termination,
    V(final obs) after a truncation, else V(next obs) (`last_value` after the last step)."""
    next_values = jnp.concatenate([traj.value[1:], last_value[None]], axis=0)
    next_values = jnp.where(traj.done, traj.final_value, next_values)
    next_values = jnp.where(traj.terminated, 0.0, next_values)
    deltas = traj.reward + gamma * next_values - traj.value
    not_done = 1.0 - traj.done.astype(jnp.float32)

    def back(adv, x):
        adv = x[0] + gamma * gae_lambda * x[1] * adv  # x: (delta, not done)
        return adv, adv

    _, adv = jax.lax.scan(back, jnp.zeros_like(last_value), (deltas, not_done), reverse=True)
    return adv, adv + traj.value


def ppo_loss(cfg: PPOConfig, dist: distrax.Distribution, value: jax.Array, batch: Batch, value_only=False):
    """(loss, entropy) of policy `dist` and `value` on `batch`: clipped surrogate + clipped value loss - entropy.
    `value_only` (the critic warm-up): the value term alone."""
    ratio = jnp.exp(dist.log_prob(batch.action) - batch.log_prob)
    adv = (batch.adv - batch.adv.mean()) / (batch.adv.std() + 1e-8)
    pg = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - cfg.clip_eps, 1 + cfg.clip_eps) * adv).mean()
    v_clipped = batch.value + jnp.clip(value - batch.value, -cfg.clip_eps, cfg.clip_eps)
    v_loss = 0.5 * jnp.maximum((value - batch.target) ** 2, (v_clipped - batch.target) ** 2).mean()
    entropy = dist.entropy().mean()
    return (cfg.vf_coef * v_loss if value_only else pg + cfg.vf_coef * v_loss - cfg.ent_coef * entropy), entropy


@dataclass(frozen=True)
class _Setup:
    """The static pieces one `make_train` builds its program from."""

    cfg: PPOConfig
    env: Any
    reward_fn: RewardFn | None
    or_true: bool
    network: ActorCritic
    discrete: bool
    max_updates: int
    critic_warmup: int = 0
    freeze_obs_stats: bool = False

    def act(self, agent: Agent, obs: jax.Array):
        """(policy distribution, value) of `agent` at raw observations."""
        return self.network.apply(agent.params, agent.obs_stats.normalize(obs) if self.cfg.normalize_obs else obs)

    def optimizer(self, num_updates) -> optax.GradientTransformation:
        """PPO's optimiser; `num_updates=None` (the critic warm-up): never annealed."""
        cfg, lr = self.cfg, self.cfg.lr
        if cfg.anneal_lr and num_updates is not None:
            total = num_updates * cfg.update_epochs * cfg.num_minibatches
            lr = lambda count: cfg.lr * jnp.maximum(1.0 - count / total, 0.0)
        return optax.chain(optax.clip_by_global_norm(cfg.max_grad_norm), optax.adam(lr, eps=1e-5))

    def empty_metrics(self) -> dict:
        nan, zeros = jnp.full(self.max_updates, jnp.nan), jnp.zeros(self.max_updates, jnp.int32)
        return dict(true_return=nan, learned_return=nan, mean_reward=nan, entropy=nan, episodes=zeros, env_steps=zeros)


def _fresh_state(s: _Setup, key, env_params, agent: Agent | None, tx) -> TrainState:
    """A new run: fresh envs and optimiser; a fresh agent unless one is given (a warm start)."""
    key, k_init, k_reset = jax.random.split(key, 3)
    if agent is None:
        obs_dim = int(s.env.observation_space(s.env.default_params).shape[0])
        agent = init_agent(s.cfg, k_init, obs_dim, s.network.action_dim, s.discrete)
    obs, env_state = jax.vmap(s.env.reset, in_axes=(0, None))(jax.random.split(k_reset, s.cfg.num_envs), env_params)
    zeros = jnp.zeros(s.cfg.num_envs)
    return TrainState(agent, tx.init(agent.params), env_state, obs, zeros, zeros, jnp.asarray(0, jnp.int32), key)


def _rollout_step(s: _Setup, reward_params, env_params, state: TrainState, _) -> tuple[TrainState, Transition]:
    """One step of every env under the current policy; episode returns are tracked and reset on `done`."""
    key, k_act, k_step = jax.random.split(state.key, 3)
    dist, value = s.act(state.agent, state.obs)
    action = dist.sample(seed=k_act)
    log_prob = dist.log_prob(action)
    obs2, env_state, true_r, term, trunc, info = jax.vmap(s.env.step, in_axes=(0, 0, 0, None))(
        jax.random.split(k_step, s.cfg.num_envs), state.env_state, to_env_action(action, s.discrete), env_params
    )
    final_obs = info["final_observation"]
    reward = true_r
    if s.reward_fn is not None:
        params, use_true = reward_params if s.or_true else (reward_params, False)
        learned = jax.vmap(s.reward_fn, in_axes=(None, 0, 0, 0))(params, state.obs, action, final_obs)
        reward = jnp.where(use_true, true_r, learned)  # exact either way: a select, not a blend
    done = jnp.logical_or(term, trunc)
    ep_true, ep_learned = state.ep_true + true_r, state.ep_learned + reward
    # Value of the real final observation, used to bootstrap through time-limit truncation.
    _, final_value = s.act(state.agent, final_obs)
    done_returns = jnp.where(done, ep_true, 0.0), jnp.where(done, ep_learned, 0.0)
    transition = Transition(state.obs, action, log_prob, value, reward, term, done, final_value, *done_returns)
    reset = lambda x: jnp.where(done, 0.0, x)
    state = state.replace(key=key, env_state=env_state, obs=obs2, ep_true=reset(ep_true), ep_learned=reset(ep_learned))
    return state, transition


def _minibatch_update(s: _Setup, tx, stats: RunningStats, value_only: bool, carry, batch: Batch):
    """One gradient step -> ((params, opt_state), entropy); `value_only`: on the critic's loss and weights alone."""
    params, opt_state = carry
    fit = params["params"]["critic"] if value_only else params
    full = lambda fit: {**params, "params": {**params["params"], "critic": fit}} if value_only else fit
    loss_fn = lambda fit: ppo_loss(s.cfg, *s.act(Agent(full(fit), stats), batch.obs), batch, value_only)
    (_, entropy), grads = jax.value_and_grad(loss_fn, has_aux=True)(fit)
    updates, opt_state = tx.update(grads, opt_state, fit)
    return (full(optax.apply_updates(fit, updates)), opt_state), entropy


def _update_epoch(s: _Setup, tx, stats: RunningStats, value_only: bool, flat: Batch, carry, key):
    """One pass over the rollout in shuffled minibatches -> ((params, opt_state), entropy per minibatch)."""
    n, m = s.cfg.steps_per_update, s.cfg.num_minibatches
    perm = jax.random.permutation(key, n)
    batches = jax.tree.map(lambda x: x[perm].reshape((m, n // m) + x.shape[1:]), flat)
    return jax.lax.scan(functools.partial(_minibatch_update, s, tx, stats, value_only), carry, batches)


def _metrics_row(s: _Setup, traj: Transition, entropy, i) -> dict:
    n_done = traj.done.sum()
    per_episode = lambda total: jnp.where(n_done > 0, total.sum() / jnp.maximum(n_done, 1), jnp.nan)
    steps = (s.critic_warmup + i + 1) * s.cfg.steps_per_update  # the critic warm-up's rollouts included
    row = dict(true_return=per_episode(traj.done_true), learned_return=per_episode(traj.done_learned))
    return row | dict(mean_reward=traj.reward.mean(), entropy=entropy.mean(), episodes=n_done, env_steps=steps)


def _update(s: _Setup, tx, reward_params, env_params, i, carry, value_only=False):
    """PPO update `i`: a rollout, GAE, `update_epochs` epochs of minibatch steps; its metrics go to row `i`.
    `value_only`: a critic warm-up step (`state.opt_state` is then the critic's; obs statistics stay)."""
    cfg = s.cfg
    state, metrics = carry
    rollout_step = functools.partial(_rollout_step, s, reward_params, env_params)
    state, traj = jax.lax.scan(rollout_step, state, None, cfg.num_steps)
    _, last_value = s.act(state.agent, state.obs)
    adv, target = gae(traj, last_value, cfg.gamma, cfg.gae_lambda)
    flat = Batch(traj.obs, traj.action, traj.log_prob, traj.value, adv, target)
    flat = jax.tree.map(lambda x: x.reshape((-1,) + x.shape[2:]), flat)
    key, k_epochs = jax.random.split(state.key)
    # Statistics advance BEFORE the gradient steps; the ratio's old log-probs and the value clip's centre follow them.
    update_stats = cfg.normalize_obs and not (s.freeze_obs_stats or value_only)
    stats = state.agent.obs_stats.update(traj.obs) if update_stats else state.agent.obs_stats
    if update_stats:
        dist, value = s.act(Agent(state.agent.params, stats), flat.obs)
        flat = flat.replace(log_prob=dist.log_prob(flat.action), value=value)
    (params, opt_state), entropy = jax.lax.scan(
        functools.partial(_update_epoch, s, tx, stats, value_only, flat),
        (state.agent.params, state.opt_state),
        jax.random.split(k_epochs, cfg.update_epochs),
    )
    state = state.replace(agent=Agent(params, stats), opt_state=opt_state, key=key, update=state.update + 1)
    metrics = jax.tree.map(lambda buf, x: buf.at[i].set(x), metrics, _metrics_row(s, traj, entropy, i))
    return state, metrics


def make_train(
    cfg: PPOConfig, env, reward_fn=None, max_updates=100, or_true=False, critic_warmup=0, freeze_obs_stats=False
):
    """Build the pure train function (see module docstring). `env` is a gymnax Environment."""
    if (n := cfg.num_envs * cfg.num_steps) % cfg.num_minibatches:
        raise ValueError(f"num_envs*num_steps={n} is not divisible by num_minibatches={cfg.num_minibatches}")
    action_dim, discrete = env_action_info(env, env.default_params)
    network = make_network(cfg, action_dim, discrete)
    s = _Setup(cfg, env, reward_fn, or_true, network, discrete, max_updates, int(critic_warmup), freeze_obs_stats)

    def train(key, reward_params, env_params, num_updates, init: Agent | TrainState | None = None, horizon=None):
        """`init`: None (fresh agent), an `Agent` (warm start: fresh optimiser and envs), or a `TrainState`
        (exact continuation of a chunked run: updates `init.update .. num_updates-1`; `key` is then unused).
        `horizon`: the update count the learning-rate annealing runs over (default `num_updates`)."""
        num_updates = jnp.asarray(num_updates, jnp.int32)
        tx = s.optimizer(num_updates if horizon is None else jnp.asarray(horizon, jnp.int32))
        if not isinstance(init, TrainState):  # a fresh start (a continuation was warmed up in its first chunk)
            init = _fresh_state(s, key, env_params, init, tx)
            if critic_warmup:  # value-only updates on an Adam of the critic's own; PPO's optimiser stays fresh
                warm_tx = s.optimizer(None)
                warm = init.replace(opt_state=warm_tx.init(init.agent.params["params"]["critic"]))
                warm_up = functools.partial(_update, s, warm_tx, reward_params, env_params, value_only=True)
                warm = jax.lax.fori_loop(0, s.critic_warmup, warm_up, (warm, s.empty_metrics()))[0]
                init = warm.replace(opt_state=init.opt_state, update=init.update)
        last = jnp.minimum(num_updates, max_updates)
        update = functools.partial(_update, s, tx, reward_params, env_params)
        return jax.lax.fori_loop(init.update, last, update, (init, s.empty_metrics()))

    # For chunked host loops: the starting state (no critic warm-up) and the empty metrics, without a training.
    train.init_state = lambda key, env_params, agent=None: _fresh_state(s, key, env_params, agent, s.optimizer(1))
    train.empty_metrics = s.empty_metrics
    return train
