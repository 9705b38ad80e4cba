"""Offline EvIL's pieces (issue 15; the paper's section 3.2 "Offline EvIL", Fig. 2, Appendix C.4 and D.2): EvIL with
no access to the environment, only the expert's trajectories, learning the reward inside a LEARNED environment
(`evil.envs.learned`) whose model is either evolved by the same ES (its decoder weights are the genome's
`"dynamics"` leaf, reaching the env through `genome_to_env_params`) or fit by supervised learning and frozen.

* `GoalDistanceRewardConfig`: variant 2a's partly known reward, r(s') = f(||pos' - goal'||), an MLP f of the one
  scalar distance between the agent and the goal of the observation ([agent_x, agent_y, goal_x, goal_y]); it
  stands in for `EvilConfig.reward` as `evil.recovery`'s goal rewards do, and distils like the full reward MLP.
* `model_mse_fitness`: variant 2c's joint objective, the members' fitness plus `weight` x the evolved model's
  one-step MSE on the demo transitions (what a supervised fit would minimise), in units of the demos' own mean
  squared step (1: the error of predicting no motion), so the weight means the same whatever the state's scale.
* `evolved_model_hooks`: the init genome and `genome_to_env_params` of variants 2a-2c.

An evolved model is the deterministic MLP kind: ES evolves the decoder alone, and a VAE's latent means nothing
without the encoder that gives it its posterior (no ES gradient trains one), while its starts would have to be
evolved from nothing; the MLP environment starts where the data starts.
"""

from __future__ import annotations

from dataclasses import dataclass

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from evil.envs.learned import TransitionModel, with_decoder
from evil.networks import ACTIVATIONS, MLP
from evil.rewards import LearnedReward
from evil.schema import at_least, one_of

EVOLVED, FITTED, ONLINE = ("2a", "2b", "2c"), ("2d", "2e"), "2f"


class GoalDistanceMLP(nn.Module):
    """r = f(d), d the distance between the observation's agent (x[:2]) and goal (x[2:4]); f an MLP of one input."""

    hidden: tuple[int, ...] = (16,)
    activation: str = "tanh"
    init_scale: float = 1.0

    @nn.compact
    def __call__(self, x):
        d = jnp.linalg.norm(x[..., :2] - x[..., 2:4], axis=-1, keepdims=True)
        return MLP(self.hidden, 1, self.activation, out_scale=self.init_scale)(d)[..., 0]


@dataclass(frozen=True)
class GoalDistanceRewardConfig:
    """Stands in for `EvilConfig.reward`: `build(spec)` gives r(s') = f(||pos' - goal'||) as a `LearnedReward`."""

    hidden: int = at_least(16, 1)
    layers: int = at_least(1, 0)
    activation: str = one_of("tanh", ACTIVATIONS)
    init_scale: float = at_least(1.0, 0.0)

    def build(self, spec):
        if spec.obs_dim < 4:
            raise ValueError(
                f"a goal-distance reward needs [agent_x, agent_y, goal_x, goal_y], env {spec.name!r} "
                f"has observations of size {spec.obs_dim}"
            )
        net = GoalDistanceMLP((self.hidden,) * self.layers, self.activation, self.init_scale)
        return LearnedReward(net, spec.obs_dim, spec.action_dim, spec.discrete, False)


def step_scale(demos) -> float:
    """The demos' mean squared step |s' - s|^2 per dimension (floored): the unit of 2c's model error, so 1 is the
    error of a model that predicts no motion at all and 0 a perfect one, whatever the state's scale."""
    obs, _, nxt = demos.flat()
    return float(max(np.mean((nxt - obs) ** 2), 1e-8))


def model_mse(model: TransitionModel, decoder, data: dict, scale) -> jax.Array:
    """The model's one-step squared error on the demo transitions of `data` (EvIL's demo dict), per dimension, over
    `scale`."""
    obs, act, nxt, mask = data["obs"], data["actions"], data["next_obs"], data["mask"]
    lead = mask.shape
    flat = lambda x: x.reshape((-1,) + x.shape[len(lead) :])
    keys = jax.random.split(jax.random.PRNGKey(0), flat(obs).shape[0])  # the MLP model ignores them (no latent)
    pred = jax.vmap(model.step, in_axes=(None, 0, 0, 0))(decoder, keys, flat(obs), flat(act))
    err = jnp.mean((pred - flat(nxt)) ** 2 / scale, axis=-1)
    w = flat(mask).astype(jnp.float32)
    return jnp.sum(err * w) / jnp.maximum(jnp.sum(w), 1.0)


def model_mse_fitness(base, model: TransitionModel, weight: float, scale):
    """Variant 2c: `base` (the members' cross-entropy) + `weight` x `model_mse` of the member's evolved model."""

    def fitness(policy, agent, data, genome):
        return base(policy, agent, data, genome) + weight * model_mse(model, genome["dynamics"], data, scale)

    return fitness


def evolved_model_hooks(model: TransitionModel, decoder0):
    """(init_genome, genome_to_env_params) of variants 2a-2c: the genome's `"dynamics"` leaf is the model's decoder,
    starting at `decoder0`, and it replaces the learned environment's weights."""

    def init_genome(reward):
        def init(key):
            return {"reward": reward.init(key), "dynamics": decoder0}

        return init

    def to_env_params(genome, base):
        return with_decoder(base, genome["dynamics"])

    return init_genome, to_env_params


def open_loop(model: TransitionModel, decoder, obs0, actions, key) -> jax.Array:
    """What a model believes: from the real first observation `obs0` [obs_dim], the observations it predicts under a
    recorded action sequence `actions` [T, ...] (open loop, one sample per step) -> [T + 1, obs_dim]."""

    def step(obs, xs):
        action, k = xs
        nxt = model.step(decoder, k, obs, action)
        return nxt, nxt

    _, path = jax.lax.scan(step, obs0, (actions, jax.random.split(key, actions.shape[0])))
    return jnp.concatenate([obs0[None], path])
