"""The known simulator's one-step error on the demos' transitions: a fitness term for environment recovery.

When the simulator is known except some of its parameters (CartPole's gravity, the Pointmass obstacle), every
demonstrated transition (s, a, s') is evidence about them that the cross-entropy of a trained policy hardly sees
(the expert balances the pole alike under many gravities; the point slides around an obstacle almost as it walks
an open arena). A member's parameters predict s' from (s, a): `transition_error` is the mean miss over the demos'
valid steps, and `with_transition_error` adds `model_weight` x it to EvIL's fitness. The genome reaches the
simulator through the same `genome_to_env_params` hook as the members' PPO, so nothing here is env-specific but
`step_error`.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from evil.envs.pointmass import apply_action

# step_error(env_params, obs, action, next_obs) -> the squared miss of one step (a scalar, in the caller's units)
StepError = Callable[..., jax.Array]


def step_errors(step_error: StepError, hook):
    """`errors(genome, data) -> (float[steps], float[steps])`: `step_error` of every demo step (episodes
    flattened) at the genome's env params (`hook(genome, data["env_params"])`), and the steps' validity
    (`data["mask"]`, 1 or 0)."""

    def errors(genome, data):
        params = hook(genome, data["env_params"])
        flat = lambda x: x.reshape((-1,) + x.shape[2:])
        obs, act, nxt = flat(data["obs"]), flat(data["actions"]), flat(data["next_obs"])
        sq = jax.vmap(lambda o, a, n: step_error(params, o, a, n))(obs, act, nxt)
        return sq, flat(data["mask"]).astype(jnp.float32)

    return errors


def transition_error(step_error: StepError, hook):
    """`error(genome, data)`: `step_errors` averaged over the demos' valid steps."""
    errors = step_errors(step_error, hook)

    def error(genome, data):
        sq, w = errors(genome, data)
        return (sq * w).sum() / jnp.maximum(w.sum(), 1.0)

    return error


def with_transition_error(base, error, model_weight: float):
    """The fitness `base(policy, agent, data, genome) + model_weight * error(genome, data)` (lower is better)."""

    def fitness(policy, agent, data, genome):
        return base(policy, agent, data, genome) + model_weight * error(genome, data)

    return fitness


def pointmass_predict(params, obs, action) -> tuple[jax.Array, jax.Array]:
    """The simulator's next position from observation `obs` and `action`, and whether that step lands on the goal
    and so re-draws the agent at random (never with `terminate_on_goal`), i.e. predicts no position at all."""
    pos = apply_action(params, obs[:2], action)
    redrawn = (jnp.linalg.norm(pos - obs[2:4]) < params.goal_radius) & ~params.terminate_on_goal
    return pos, redrawn


def pointmass_step_error(params, obs, action, next_obs) -> jax.Array:
    """Squared distance between the simulator's next position and the observed one, in units of one step length
    (1: missed by `step_size`). 0 where the simulator predicts a re-draw (`pointmass_predict`): any observed next
    position is consistent with it. A member whose obstacle blocks a reach that the expert made is charged the
    whole miss."""
    pos, redrawn = pointmass_predict(params, obs, action)
    miss = jnp.sum((pos - next_obs[:2]) ** 2) / params.step_size**2
    return jnp.where(redrawn, 0.0, miss)
