"""An evolved potential-based shaping term that makes a recovered reward faster to learn (the paper's Appendix C.1
item 2, a non-differentiable objective; issue 16 item 5).

Given a recovered reward r (EvIL's or AIRL's), ES searches a potential Φ(s), an MLP of the observation, and agents
learn from the shaped reward ``r'(s, a, s') = r(s, a, s') + γ Φ(s') − Φ(s)`` (`ShapedReward`). Potential-based
shaping leaves the optimal policies of every MDP unchanged (Ng, Harada and Russell, 1999), so the search may only
change how *fast* r is learned, never *what* is learned — provided Φ is 0 at terminal states: with γ < 1 any
other terminal value acts as a terminal bonus γΦ(s_T) that can change the optimal policy. A reward function sees no
termination flag, so `ShapedReward` takes the env's `terminal` predicate of the next observation (`terminal_of(spec)`)
and uses Φ(s') = 0 where it holds. Truncation (the time limit) is no terminal state: Φ(s') stays, as the agent's
critic bootstraps there. `terminal_of` knows Gridworld (terminal once goal 2's channel is cleared: both goals found)
and Reacher (never terminates); for other envs it returns None (terminal states not recognisable from the
observation alone: Pointmass's `terminate_on_goal` and CartPole's thresholds live in their EnvParams), and the
guarantee then holds only if the env never terminates or Φ is 0 over its terminal states.

The fitness of a potential is the area under the learning curve of a fresh agent trained on r' (`learning_curve`:
PPO continued chunk by chunk, the agent scored after every chunk; the area is the mean score). What scores the
agent is r itself (``"reward"``: the mean return of r over fresh episodes, negated so that lower is better) or the
cross-entropy on the expert's demos (``"cross_entropy"``) — never the environment's true reward, which a
recovered reward's user does not have. The curve also carries ``"true_return"`` from the same episodes, for
reporting only: `ShapingConfig` and `ShapingSearch` refuse it as a fitness. Φ starts at exactly 0 (a zero output
layer): generation 0's mean is the unshaped reward. Every member of a generation trains from the same key, as in
EvIL. Everything is pure and jittable; `ShapingSearch.generation` is one compiled call over the population
(vmapped).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from evil.demos import Demonstrations, policy_act_fn, rollout
from evil.envs import gridworld
from evil.evaluate import cross_entropy
from evil.networks import ACTIVATIONS, activation_fn, orthogonal
from evil.ppo import PPOConfig, make_policy, make_train
from evil.schema import at_least, even, one_of, positive
from evil.strategies import make_strategy

FITNESS_MEASURES = ("reward", "cross_entropy")  # what a search may optimise: never the env's true reward


@dataclass(frozen=True)
class ShapingConfig:
    population: int = even(16)
    generations: int = at_least(10, 1)
    sigma: float = positive(0.05)
    lr: float = positive(0.05)
    num_updates: int = at_least(100, 1)  # the learning curve's length in PPO updates
    every: int = at_least(10, 1)  # score the agent after every `every` updates (the curve's resolution)
    episodes: int = at_least(32, 1)  # fresh episodes per score ("reward")
    measure: str = one_of("reward", FITNESS_MEASURES)
    hidden: int = at_least(32, 1)
    layers: int = at_least(1, 1)
    activation: str = one_of("tanh", ACTIVATIONS)


class PotentialNet(nn.Module):
    """Φ(s): an MLP of the observation whose output layer starts at zero, so a fresh Φ is exactly no shaping."""

    hidden: int
    layers: int
    activation: str = "tanh"

    @nn.compact
    def __call__(self, obs):
        x, act = obs, activation_fn(self.activation)
        for _ in range(self.layers):
            x = act(nn.Dense(self.hidden, kernel_init=orthogonal(jnp.sqrt(2.0)))(x))
        return nn.Dense(1, kernel_init=nn.initializers.zeros)(x)[..., 0]


@dataclass(frozen=True)
class GridworldTerminal:
    """Gridworld's terminal predicate of an observation: goal 2's channel is cleared (both goals found)."""

    def __call__(self, obs):
        return jnp.max(obs.reshape(-1, gridworld.NUM_CHANNELS)[:, gridworld.GOAL2]) < 0.5


def never_terminal(obs):
    """The predicate of an env that never terminates (only truncates)."""
    return jnp.zeros((), bool)


def terminal_of(spec):
    """`spec`'s terminal predicate of a next observation (obs -> bool, hashable), or None where it is not known from
    the observation alone (see the module docstring)."""
    return {"gridworld": GridworldTerminal(), "reacher": never_terminal}.get(getattr(spec, "name", None))


@dataclass(frozen=True)
class ShapedReward:
    """r' = r + γΦ(s') − Φ(s), with params ``(reward_params, potential_params)``: a `reward_fn` for `make_train`.

    Φ(s') is 0 where `terminal(s')` holds (None: never zeroed)."""

    reward: Any  # the recovered reward: reward(params, obs, action, next_obs) -> scalar (hashable)
    potential: PotentialNet
    gamma: float
    terminal: Any = None  # terminal(next_obs) -> bool (hashable), e.g. `terminal_of(spec)`

    def __call__(self, params, obs, action, next_obs):
        reward_params, phi = params
        after = self.potential.apply(phi, next_obs)
        if self.terminal is not None:
            after = jnp.where(self.terminal(next_obs), 0.0, after)
        shaping = self.gamma * after - self.potential.apply(phi, obs)
        return self.reward(reward_params, obs, action, next_obs) + shaping


def make_shaped(reward, cfg: ShapingConfig, ppo: PPOConfig, terminal=None) -> ShapedReward:
    """The shaped reward of `reward` with `cfg`'s potential network, at the agents' own discount `ppo.gamma`, Φ zeroed
    where `terminal` (the env's predicate, `terminal_of`) holds."""
    return ShapedReward(reward, PotentialNet(cfg.hidden, cfg.layers, cfg.activation), float(ppo.gamma), terminal)


def learning_curve(
    shaped: ShapedReward,
    ppo: PPOConfig,
    spec,
    env_params,
    reward_params,
    phi,
    key,
    num_updates: int,
    every: int,
    demos: Demonstrations | None = None,
    episodes: int = 32,
    horizon: int | None = None,
):
    """One fresh agent trained on the shaped reward, scored after every `every` of its `num_updates` PPO updates.

    Returns (scores, env steps at each score): `scores` maps each measure to its curve [num_updates // every], lower
    is better: "reward" -(mean return of the *unshaped* r) over `episodes` fresh episodes, "true_return" -(their
    mean true return; for reporting only, from the same episodes), "cross_entropy" on `demos` (present when demos
    are given). `horizon`: the episodes' length, needed when `env_params` are traced (default: their episode
    length). Pure; jit it outside."""
    chunks = num_updates // every
    if chunks < 1:
        raise ValueError(f"num_updates={num_updates} is shorter than one scoring interval every={every}")
    train = make_train(ppo, spec.env, shaped, max_updates=chunks * every)
    policy = make_policy(ppo, spec.action_dim, spec.discrete)
    params = (reward_params, phi)
    k_train, k_score = jax.random.split(key)

    def score(agent, k):
        traj = rollout(spec.env, env_params, policy_act_fn(policy, agent), k, episodes, horizon)
        recovered = jax.vmap(jax.vmap(lambda o, a, n: shaped.reward(reward_params, o, a, n)))(
            traj.obs, traj.actions, traj.next_obs
        )
        ret = lambda r: -jnp.mean(jnp.sum(r * traj.mask, axis=1))
        out = {"reward": ret(recovered), "true_return": ret(traj.rewards)}
        if demos is not None:
            out["cross_entropy"] = cross_entropy(policy, agent, demos.obs, demos.actions, demos.mask)
        return out

    def chunk(state, c):
        state, _ = train(k_train, params, env_params, (c + 1) * every, init=state, horizon=chunks * every)
        return state, score(state.agent, jax.random.fold_in(k_score, c))

    first = train.init_state(k_train, env_params)
    _, scores = jax.lax.scan(chunk, first, jnp.arange(chunks))
    steps = (jnp.arange(chunks) + 1) * every * ppo.steps_per_update
    return scores, steps


@jax.tree_util.register_dataclass
@dataclasses.dataclass
class SearchState:
    es_state: Any
    generation: jax.Array


class ShapingSearch:
    """Open-ES over Φ's weights for one recovered reward on one env's (train) dynamics.

    `init(key)`, `generation(state, key) -> (state, row)` (jitted: ask, every member's learning curve from ONE
    training key, tell; `row` = fitness per member, the ES mean's area and its curve at the same key), `mean_phi`.
    Its shaped reward zeroes Φ at `spec`'s terminal states (`terminal_of`)."""

    def __init__(self, cfg: ShapingConfig, ppo: PPOConfig, spec, env_params, reward, reward_params=None, demos=None):
        if cfg.measure not in FITNESS_MEASURES:
            raise ValueError(f"shaping fitness {cfg.measure!r} is not allowed: it must not read the true reward")
        if cfg.measure == "cross_entropy" and demos is None:
            raise ValueError("shaping fitness 'cross_entropy' needs the expert's demos")
        self.cfg, self.ppo, self.spec, self.env_params = cfg, ppo, spec, env_params
        self.reward_params, self.demos = reward_params, demos
        self.shaped = make_shaped(reward, cfg, ppo, terminal_of(spec))  # Φ = 0 at the env's terminal states
        phi0 = self.shaped.potential.init(jax.random.PRNGKey(0), jnp.zeros(spec.obs_dim))
        flat, self.unravel = ravel_pytree(phi0)
        self.phi0 = phi0
        self.strategy, self.es_params = make_strategy("open_es", cfg.population, flat, cfg.sigma, cfg.lr)
        self.flat0 = flat
        self.generation = jax.jit(self._generation)

    def curve(self, phi, key, env_params=None):
        """`learning_curve` of Φ = `phi` on the search's reward, PPO, demos and (unless given) env params."""
        return learning_curve(
            self.shaped,
            self.ppo,
            self.spec,
            self.env_params if env_params is None else env_params,
            self.reward_params,
            phi,
            key,
            self.cfg.num_updates,
            self.cfg.every,
            self.demos,
            self.cfg.episodes,
            int(self.env_params.max_steps_in_episode),  # concrete: other env params may be traced
        )

    def init(self, key) -> SearchState:
        es_state = self.strategy.init(key, self.flat0, self.es_params)  # Φ = 0: the unshaped reward
        return SearchState(es_state, jnp.asarray(0, jnp.int32))

    def mean_phi(self, state: SearchState):
        return self.unravel(self.strategy.get_mean(state.es_state))

    def _generation(self, state: SearchState, key):
        k_ask, k_train, k_tell = jax.random.split(jax.random.fold_in(key, state.generation), 3)
        population, es_state = self.strategy.ask(k_ask, state.es_state, self.es_params)
        area = lambda flat: self.curve(self.unravel(flat), k_train)[0][self.cfg.measure].mean()
        fitness = jax.vmap(area)(population)
        es_state, _ = self.strategy.tell(k_tell, population, fitness, es_state, self.es_params)
        mean_curve = self.curve(self.unravel(self.strategy.get_mean(es_state)), k_train)[0][self.cfg.measure]
        row = {"fitness": fitness, "mean_area": mean_curve.mean(), "mean_curve": mean_curve}
        return SearchState(es_state, state.generation + 1), row


def steps_to(curve, steps, threshold: float):
    """Env steps at which a curve of *higher-is-better* values first reaches `threshold` (NaN: never)."""
    reached = curve >= threshold
    first = jnp.argmax(reached)
    return jnp.where(jnp.any(reached), steps[first], jnp.nan)
