"""CartPole whose gravity is unknown: gravity (and optionally the reward) as leaves of the EvIL genome.

The genome is `{"reward": ..., "env": {"gravity": u}}`; `u` is unconstrained and the simulator sees
`gravity = to_bounded(u, low, high)` (`evil.recovery`: a scaled sigmoid into the open range (low, high), so ES
noise never leaves it). The ES, the vmapped generation and the fitness are `evil.es` unchanged: the gravity leaf
reaches each member's PPO through `genome_to_env_params`.

Fitness (`model_weight`): the members' cross-entropy on the demos (EvIL's own) plus `model_weight` x the known
simulator's one-step error on the demos' transitions at the member's gravity (`transition_error`: squared error of
the predicted next observation, each dimension divided by the demos' variance of its one-step change). With
`model_weight` 0 the fitness is the cross-entropy alone; at cpu scale that does not tell gravities apart (the
probe `population_fitness` over a gravity grid: flat within the members' noise), the transition term does.

Two reward options (`CartpoleRecoveryConfig.learn_reward`):
* False (default): the reward is CartPole's own. Every member then trains on the environment's reward
  (`KnownRewardEvil`: `evil.es.Evil` with its PPO built on the true reward) and the genome's "reward" entry is
  an empty placeholder (no ES dimensions; distillation off, nothing to distil).
* True: the reward is learned jointly, the config's reward network in the genome next to gravity (distilled when
  `evil.distill.enabled`). Sigma and the Adam step are shared by every genome coordinate (Open-ES has one std).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from gymnax.environments.classic_control.cartpole import EnvState

from evil import transitions
from evil.envs.cartpole import with_gravity
from evil.es import Evil
from evil.fitness import select_fitness
from evil.ppo import make_train
from evil.recovery import from_bounded, to_bounded

PARAM = "gravity"


def gravity_of(genome, low: float, high: float) -> jax.Array:
    """The gravity (m/s^2) a genome (or a stacked population of genomes) stands for."""
    return to_bounded(genome["env"][PARAM], low, high)


def genome_to_env_params(low: float, high: float):
    """The `genome_to_env_params` hook: the base CartPole params with the genome's gravity (derived fields kept)."""

    def hook(genome, base_env_params):
        return with_gravity(base_env_params, gravity_of(genome, low, high))

    return hook


def init_genome(init_gravity: float, low: float, high: float, reward_init=None):
    """The `init_genome` hook: gravity starts at `init_gravity` (the same for every key); the reward leaf is
    `reward_init(key)` (learned jointly) or an empty placeholder (CartPole's own reward)."""
    if not low < init_gravity < high:
        raise ValueError(f"init_gravity {init_gravity} is not inside the gravity range ({low}, {high})")
    u = from_bounded(jnp.float32(init_gravity), low, high).astype(jnp.float32)

    def init(key):
        reward = jnp.zeros((0,), jnp.float32) if reward_init is None else reward_init(key)
        return {"reward": reward, "env": {PARAM: u}}

    return init


def transition_scale(demos) -> np.ndarray:
    """Per-dimension variance of the demos' one-step change (next_obs - obs) over valid steps: the unit of
    `transition_error` (a property of the demos, the same for every member)."""
    obs, _, nxt = demos.flat()
    return np.maximum(np.var(nxt - obs, axis=0), 1e-12).astype(np.float32)


def transition_error(env, hook, scale):
    """`error(genome, data)`: mean over the demos' valid steps of the simulator's one-step squared error (per
    dimension in units of `scale`) at the genome's env params (`evil.transitions`). CartPole is deterministic: 0
    at the demos' gravity."""
    scale = jnp.asarray(scale)

    def step_error(params, o, a, n):
        state = EnvState(x=o[0], x_dot=o[1], theta=o[2], theta_dot=o[3], time=0)
        return ((env.step_env(jax.random.PRNGKey(0), state, a, params)[0] - n) ** 2 / scale).mean(-1)

    return transitions.transition_error(step_error, hook)


def gravity_fitness(cfg, spec, demos, hook, model_weight: float):
    """The members' fitness: `cfg.fitness` (cross-entropy) + `model_weight` x `transition_error`."""
    base = select_fitness(cfg.fitness, cfg.l1_lambda, spec.discrete)
    if model_weight == 0:
        return base
    error = transition_error(spec.env, hook, transition_scale(demos))
    return transitions.with_transition_error(base, error, model_weight)


class KnownRewardEvil(Evil):
    """EvIL whose members train on the environment's own reward: the genome's "reward" entry is ignored by PPO.
    Everything else (ask, vmapped members, fitness, tell, diagnostics, chunks) is `Evil`'s own."""

    def __init__(self, cfg, spec, demos, env_params=None, **options):
        if cfg.distill.enabled and cfg.distill.steps > 0:
            raise ValueError("recovery.cartpole.evil.distill.enabled must be false with learn_reward: false")
        if cfg.restarts.count > 1 and cfg.restarts.mirror:
            raise ValueError("recovery.cartpole.evil.restarts.mirror negates a reward: not with learn_reward: false")
        super().__init__(cfg, spec, demos, env_params, **options)
        inner = dict(
            max_updates=cfg.inner.max, critic_warmup=cfg.critic_warmup, freeze_obs_stats=cfg.obs_stats == "demos"
        )
        # reward_fn=None: PPO learns from the env's reward. Traced at the first generation, after this assignment.
        self.train = make_train(self.ppo, spec.env, None, **inner)
        self._train_or_true = self.train  # the diagnostics' "true" agent is the same agent


def make_gravity_evil(rcfg, spec, demos) -> Evil:
    """EvIL for `recovery.cartpole` (`evil.config.CartpoleRecoveryConfig`) on CartPole `spec` from `demos`."""
    ecfg, low, high = rcfg.evil, rcfg.gravity_low, rcfg.gravity_high
    hook = genome_to_env_params(low, high)
    options = dict(genome_to_env_params=hook, fitness_fn=gravity_fitness(ecfg, spec, demos, hook, rcfg.model_weight))
    if rcfg.learn_reward:
        genome = init_genome(rcfg.init_gravity, low, high, ecfg.reward.build(spec).init)
        return Evil(ecfg, spec, demos, spec.train_params, init_genome=genome, **options)
    genome = init_genome(rcfg.init_gravity, low, high)
    return KnownRewardEvil(ecfg, spec, demos, spec.train_params, init_genome=genome, **options)


def population_fitness(evil: Evil, gravities, low: float, high: float, key, num_inner: int) -> np.ndarray:
    """Fitness of each gravity in `gravities` with the initial genome's other leaves, every member trained from
    one key and π₀ (the identifiability check: how the cross-entropy varies with gravity alone)."""
    state = evil.init(jax.random.split(key)[0])
    mean = evil.mean_genome(state)
    g = jnp.asarray(gravities, jnp.float32)
    pop = jax.tree.map(lambda x: jnp.broadcast_to(x, g.shape + x.shape), mean)
    pop = {**pop, "env": {PARAM: from_bounded(g, low, high).astype(jnp.float32)}}
    fit = jax.jit(evil.evaluate_population)(state, pop, key, jnp.int32(num_inner))[0]
    return np.asarray(fit)


def recover_gravity(rcfg, spec, demos, key, evil: Evil | None = None, on_generation=None):
    """Run EvIL on the gravity genome (`evil.runner.train_evil`, one generation per chunk so the ES mean's
    gravity is read after every generation) -> (gravity per generation, metric rows, final state)."""
    from evil.runner import train_evil

    ecfg = rcfg.evil
    if ecfg.chunk != 1:
        raise ValueError(
            f"recovery.cartpole.evil.chunk must be 1 (the trajectory has a row per generation), got {ecfg.chunk}"
        )
    if ecfg.restarts.count != 1:
        raise ValueError(f"recovery.cartpole.evil.restarts.count must be 1, got {ecfg.restarts.count}")
    evil = evil or make_gravity_evil(rcfg, spec, demos)
    gravity = np.full(ecfg.generations, np.nan, np.float32)

    def on_chunk(done, rows, state):
        gravity[done - 1] = float(gravity_of(evil.mean_genome(state), rcfg.gravity_low, rcfg.gravity_high))
        if on_generation is not None:
            on_generation(done, float(gravity[done - 1]), rows)

    state, hist = train_evil(ecfg, spec, demos, key, ecfg.generations, on_chunk=on_chunk, evil=evil)
    return gravity, hist, state
