"""A learned environment: a transition model fit (or evolved) from expert trajectories, as a gymnax `Environment`
whose weights are its `EnvParams` (offline EvIL, issue 15; the paper's section 3.2 and Appendix C.4).

The model predicts the next observation from the current one and the action, as a residual
``s' = s + f(s, a, z)``; the learned environment's state is its observation. Two kinds (`ModelConfig.kind`):

* ``"vae"``: a conditional VAE. The decoder ``p(s' | s, a, z)`` is a Gaussian of fixed std `obs_std` around
  ``s + f(s, a, z)``, the prior ``p(z) = N(0, I)``, the encoder ``q(z | s, a, s')``. The encoder sees ``s'``
  because it is the posterior of what the decoder must reconstruct: a ``q(z | s, a)`` would carry no information
  about ``s'`` that the decoder does not already have, so the latent could not explain the spread of ``s'`` and the
  model would reduce to a regression plus noise. Only the decoder lives in the environment: a step decodes at
  ``z ~ N(0, I)``, as the paper samples its VAE.
* ``"mlp"``: a deterministic ``s' = s + f(s, a)`` fit by mean squared error (no latent, no encoder).

Initial states: the VAE decodes them from ``z ~ N(0, I)``, as the paper does. A start is one more output of the
same decoder, the condition ``(s = 0, a = 0, start = 1)`` with the trajectory's first observation as its target (a
transition's condition has ``start = 0``). A deterministic MLP could only decode the *mean* start (one start and one
goal for every episode, which no policy learns to leave), so the MLP environment draws its starts from the data's
first observations (`EnvParams.starts`). The reward inside is 0: the true reward is never visible in a learned
environment, PPO learns from the reward function it is given. Episodes last `max_steps_in_episode` steps (the true
Pointmass's T = 20 by default) and observations are clipped to the box `obs_low`..`obs_high` of `EnvParams` (the
state space is part of the problem's definition, not of its dynamics).

`fit_model(model, demos, key)` fits the whole model (ELBO or MSE, optax Adam, full batch: an offline data set is a
few hundred transitions) on a demo set's valid transitions and starts, optionally on a seeded fraction of the
transitions; `one_step_mse` scores a decoder on held-out transitions. Everything is pure and jittable, and a
population of decoders (stacked `EnvParams`) trains in one vmapped PPO call: the env holds only static sizes.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from gymnax.environments import environment, spaces

from evil.envs.registry import EnvSpec
from evil.networks import ACTIVATIONS, MLP
from evil.schema import at_least, one_of, positive, unit

MODEL_KINDS = ("vae", "mlp")


@dataclass(frozen=True)
class ModelConfig:
    """A transition model and how it is fit. `obs_std` is the VAE likelihood's fixed std (the reconstruction term
    is ``|s' - mean|^2 / (2 obs_std^2)`` per dimension), `beta` the weight of its KL term."""

    kind: str = one_of("vae", MODEL_KINDS)
    hidden: int = at_least(64, 1)
    layers: int = at_least(2, 1)
    latent: int = at_least(2, 1)
    activation: str = one_of("tanh", ACTIVATIONS)
    obs_std: float = positive(0.05)
    beta: float = at_least(1.0, 0.0)
    steps: int = at_least(2000, 1)
    lr: float = positive(1e-3)
    # The fraction of the demo transitions the model is fit on (the paper's weaker model 2e: 0.2); starts are kept.
    fraction: float = unit(1.0, strict_low=True)


@dataclass(frozen=True)
class TransitionModel:
    """The model's shapes and config (hashable: a jit static); its weights are the pytree `init` returns."""

    cfg: ModelConfig
    obs_dim: int
    action_dim: int
    discrete: bool = False

    @property
    def latent(self) -> int:
        return self.cfg.latent if self.cfg.kind == "vae" else 0

    @property
    def cond_dim(self) -> int:
        return self.obs_dim + self.action_dim + 1

    def _net(self, out_dim: int, out_scale: float) -> MLP:
        hidden = (self.cfg.hidden,) * self.cfg.layers
        return MLP(hidden=hidden, out_dim=out_dim, activation=self.cfg.activation, out_scale=out_scale)

    @property
    def decoder_net(self) -> MLP:
        return self._net(self.obs_dim, 0.01)  # starts near the identity step s' = s

    @property
    def encoder_net(self) -> MLP:
        return self._net(2 * self.latent, 0.01)  # starts near the prior: mean 0, log-variance 0

    def condition(self, obs, action, start) -> jax.Array:
        """The decoder's input without the latent: ``[s, a, start]`` (one-hot `a` if discrete; continuous `a` as
        the environment receives it, clipped to [-1, 1] like `evil.ppo.to_env_action`)."""
        a = jax.nn.one_hot(action, self.action_dim) if self.discrete else jnp.clip(action, -1.0, 1.0)
        start = jnp.asarray(start, jnp.float32)[..., None]
        return jnp.concatenate([obs, a, start], axis=-1).astype(jnp.float32)

    def init(self, key) -> dict:
        """Weights `{"decoder": ..., "encoder": ...}` (the MLP model has no encoder)."""
        k_dec, k_enc = jax.random.split(key)
        cond = jnp.zeros(self.cond_dim)
        params = {"decoder": self.decoder_net.init(k_dec, jnp.zeros(self.cond_dim + self.latent))}
        if self.latent:
            params["encoder"] = self.encoder_net.init(k_enc, jnp.concatenate([cond, jnp.zeros(self.obs_dim)]))
        return params

    def decode(self, decoder, obs, cond, z) -> jax.Array:
        """The decoder's mean for the next observation: ``obs + f(cond, z)``."""
        x = jnp.concatenate([cond, z], axis=-1) if self.latent else cond
        return obs + self.decoder_net.apply(decoder, x)

    def encode(self, encoder, cond, next_obs) -> tuple[jax.Array, jax.Array]:
        out = self.encoder_net.apply(encoder, jnp.concatenate([cond, next_obs], axis=-1))
        return out[..., : self.latent], out[..., self.latent :]

    def sample_z(self, key, batch_shape=()) -> jax.Array:
        return jax.random.normal(key, (*batch_shape, self.latent))

    def step(self, decoder, key, obs, action) -> jax.Array:
        """One sampled next observation from the prior: what the environment does."""
        cond = self.condition(obs, action, jnp.zeros(obs.shape[:-1]))
        return self.decode(decoder, obs, cond, self.sample_z(key, obs.shape[:-1]))

    def start(self, decoder, key) -> jax.Array:
        """One sampled initial observation: the start condition decoded at ``z ~ N(0, I)``."""
        obs = jnp.zeros(self.obs_dim)
        cond = self.condition(obs, self._no_action(), jnp.ones(()))
        return self.decode(decoder, obs, cond, self.sample_z(key))

    def _no_action(self):
        return jnp.zeros((), jnp.int32) if self.discrete else jnp.zeros(self.action_dim)

    def loss(self, params, batch: dict, key) -> tuple[jax.Array, dict]:
        """The negative ELBO per row (VAE) or the mean squared error (MLP), averaged over `batch["weight"]`."""
        cond, obs, target, w = batch["cond"], batch["obs"], batch["target"], batch["weight"]
        mean_w = lambda v: jnp.sum(v * w) / jnp.maximum(jnp.sum(w), 1.0)
        if not self.latent:
            sq = jnp.sum((self.decode(params["decoder"], obs, cond, None) - target) ** 2, axis=-1)
            return mean_w(sq), {"mse": mean_w(sq / self.obs_dim), "kl": jnp.zeros(())}
        mu, logvar = self.encode(params["encoder"], cond, target)
        z = mu + jnp.exp(0.5 * logvar) * jax.random.normal(key, mu.shape)
        sq = jnp.sum((self.decode(params["decoder"], obs, cond, z) - target) ** 2, axis=-1)
        kl = 0.5 * jnp.sum(jnp.exp(logvar) + mu**2 - 1.0 - logvar, axis=-1)
        nll = sq / (2 * self.cfg.obs_std**2)
        return mean_w(nll + self.cfg.beta * kl), {"mse": mean_w(sq / self.obs_dim), "kl": mean_w(kl)}


def make_model(cfg: ModelConfig, spec) -> TransitionModel:
    """The transition model of an `EnvSpec`'s observation and action sizes."""
    return TransitionModel(cfg, int(spec.obs_dim), int(spec.action_dim), bool(spec.discrete))


# --- the data a model is fit on ---------------------------------------------------------------------------------
def training_rows(model: TransitionModel, demos, key=None, fraction: float = 1.0) -> dict:
    """Every valid transition of `demos` and (VAE) every trajectory's start, as the arrays `TransitionModel.loss`
    takes.

    With `fraction` < 1, a seeded subset of ``ceil(fraction * n)`` transitions is kept (`key` draws it); the starts
    are always kept (a model must be able to begin an episode)."""
    if demos.obs.shape[-1] != model.obs_dim:
        raise ValueError(f"demos have observations of size {demos.obs.shape[-1]}, the model {model.obs_dim}")
    if demos.discrete != model.discrete:
        raise ValueError("demos and model disagree on discrete vs continuous actions")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction}")
    obs, act, nxt = demos.flat()
    n = obs.shape[0]
    if n == 0:
        raise ValueError("demos hold no valid transition")
    if fraction < 1.0:
        if key is None:
            raise ValueError("a fraction below 1 needs a key to draw the subset")
        keep = np.sort(np.asarray(jax.random.permutation(key, n))[: max(1, math.ceil(fraction * n))])
        obs, act, nxt = obs[keep], act[keep], nxt[keep]
    starts = np.asarray(demos.obs)[:, 0] if model.latent else np.zeros((0, model.obs_dim), np.float32)
    zeros_obs = np.zeros_like(starts)
    zeros_act = np.zeros((starts.shape[0], *act.shape[1:]), act.dtype)
    cond = np.concatenate(
        [
            np.asarray(model.condition(jnp.asarray(obs), jnp.asarray(act), jnp.zeros(len(obs)))),
            np.asarray(model.condition(jnp.asarray(zeros_obs), jnp.asarray(zeros_act), jnp.ones(len(starts)))),
        ]
    )
    return {
        "cond": jnp.asarray(cond),
        "obs": jnp.asarray(np.concatenate([obs, zeros_obs]), jnp.float32),
        "target": jnp.asarray(np.concatenate([nxt, starts]), jnp.float32),
        "weight": jnp.ones(len(cond), jnp.float32),
    }


@functools.partial(jax.jit, static_argnames=("model",))
def _fit(model: TransitionModel, params, rows: dict, key):
    tx = optax.adam(model.cfg.lr)

    def step(carry, k):
        params, opt_state = carry
        (loss, parts), grads = jax.value_and_grad(model.loss, has_aux=True)(params, rows, k)
        updates, opt_state = tx.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), opt_state), {"loss": loss, **parts}

    (params, _), history = jax.lax.scan(step, (params, tx.init(params)), jax.random.split(key, model.cfg.steps))
    return params, history


def fit_model(model: TransitionModel, demos, key) -> tuple[dict, dict]:
    """Fit the model on `demos` (`model.cfg.fraction` of the transitions, every start) -> (weights, history).

    `history` holds the training loss (negative ELBO or MSE), the reconstruction MSE per dimension and the KL per
    step (`model.cfg.steps` full-batch Adam steps at `model.cfg.lr`). The key draws the initial weights, the subset
    and the VAE's latent samples."""
    k_init, k_subset, k_fit = jax.random.split(key, 3)
    rows = training_rows(model, demos, k_subset, model.cfg.fraction)
    params, history = _fit(model, model.init(k_init), rows, k_fit)
    return params, {k: np.asarray(v) for k, v in history.items()}


@functools.partial(jax.jit, static_argnames=("model",))
def _one_step(model: TransitionModel, decoder, obs, act, nxt, key):
    pred = jax.vmap(model.step, in_axes=(None, 0, 0, 0))(decoder, jax.random.split(key, obs.shape[0]), obs, act)
    return jnp.mean((pred - nxt) ** 2)


def one_step_mse(model: TransitionModel, decoder, demos, key) -> float:
    """Mean squared error per dimension of one sampled model step against `demos`' real next observations."""
    obs, act, nxt = demos.flat()
    return float(_one_step(model, decoder, jnp.asarray(obs), jnp.asarray(act), jnp.asarray(nxt), key))


# --- the environment --------------------------------------------------------------------------------------------
@struct.dataclass
class EnvState(environment.EnvState):
    obs: jax.Array
    time: int


@struct.dataclass
class EnvParams(environment.EnvParams):
    decoder: Any = None  # the transition model's decoder weights (the VAE's encoder is not needed to act)
    obs_low: Any = None  # float32[obs_dim]: the observation box every prediction is clipped to
    obs_high: Any = None
    starts: Any = None  # float32[N, obs_dim]: the MLP environment's initial observations (the data's first ones)
    max_steps_in_episode: int = 20


class LearnedEnv(environment.Environment[EnvState, EnvParams]):
    """The environment a transition model defines. Equal by model, so jit caches are shared between instances."""

    def __init__(self, model: TransitionModel):
        super().__init__()
        self.model = model

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.model == self.model

    def __hash__(self) -> int:
        return hash((type(self), self.model))

    @property
    def default_params(self) -> EnvParams:
        big = jnp.full(self.model.obs_dim, jnp.inf, jnp.float32)
        decoder = self.model.init(jax.random.PRNGKey(0))["decoder"]
        return EnvParams(decoder=decoder, obs_low=-big, obs_high=big, starts=jnp.zeros((1, self.model.obs_dim)))

    def _clip(self, obs, params: EnvParams):
        return jnp.clip(obs, params.obs_low, params.obs_high).astype(jnp.float32)

    def step_env(self, key, state: EnvState, action, params: EnvParams):
        obs = self._clip(self.model.step(params.decoder, key, state.obs, action), params)
        state = EnvState(obs=obs, time=state.time + 1)
        info = {"discount": self.discount(state, params)}
        return obs, state, jnp.zeros((), jnp.float32), jnp.array(False), info

    def reset_env(self, key, params: EnvParams):
        if self.model.latent:
            obs = self.model.start(params.decoder, key)
        else:
            obs = params.starts[jax.random.randint(key, (), 0, params.starts.shape[0])]
        obs = self._clip(obs, params)
        return obs, EnvState(obs=obs, time=0)

    def get_obs(self, state: EnvState, params: EnvParams, key=None) -> jax.Array:
        return state.obs

    def is_terminated(self, state: EnvState, params: EnvParams) -> jax.Array:
        return jnp.array(False)

    @property
    def name(self) -> str:
        return f"Learned-{self.model.cfg.kind}"

    @property
    def num_actions(self) -> int:
        return self.model.action_dim

    def action_space(self, params: EnvParams | None = None):
        if self.model.discrete:
            return spaces.Discrete(self.model.action_dim)
        return spaces.Box(-1.0, 1.0, (self.model.action_dim,), jnp.float32)

    def observation_space(self, params: EnvParams) -> spaces.Box:
        low = -jnp.inf if params.obs_low is None else params.obs_low
        high = jnp.inf if params.obs_high is None else params.obs_high
        return spaces.Box(low, high, (self.model.obs_dim,), jnp.float32)


def learned_spec(base: EnvSpec, model: TransitionModel, decoder, demos, max_steps: int | None = None) -> EnvSpec:
    """An `EnvSpec` for the environment `model` with weights `decoder` defines, in place of the true env `base`:
    the same name, sizes and observation box, `base`'s episode length unless `max_steps` is given, and `demos`'
    first observations as the MLP environment's starts. Its train, val and test params are the one learned
    `EnvParams`: a learned environment has one dynamics, the data's."""
    space = base.env.observation_space(base.train_params)
    shape = (model.obs_dim,)
    params = EnvParams(
        decoder=decoder,
        obs_low=jnp.broadcast_to(jnp.asarray(space.low, jnp.float32), shape),
        obs_high=jnp.broadcast_to(jnp.asarray(space.high, jnp.float32), shape),
        starts=jnp.asarray(np.asarray(demos.obs)[:, 0], jnp.float32),
        max_steps_in_episode=int(max_steps or base.train_params.max_steps_in_episode),
    )
    fields = {"env": LearnedEnv(model), "train_params": params, "test_params": params, "val_params": params}
    return dataclasses.replace(base, **fields)


def with_decoder(params: EnvParams, decoder) -> EnvParams:
    """`params` with other weights: the `genome_to_env_params` of an ES that evolves the model (variants 2a-2c)."""
    return params.replace(decoder=decoder)
