"""Helpers around gymnax ``Reacher-misc`` (2 joints, unit links, goal drawn uniformly in [-2, 2]^2).

Observation (8 floats): ``[cos a0, cos a1, sin a0, sin a1, vel0, vel1, goal_x, goal_y]``. The angles are
*absolute* link angles (gymnax sums ``cos(angles)``), so the fingertip is
``(cos a0 + cos a1, sin a0 + sin a1)``.
Dynamics: ``vel += dt * torque_scale * action``; the transfer test multiplies ``torque_scale`` by 10.

The gymnax env does NOT clip actions: the agent (policy) is responsible for clipping to [-1, 1], otherwise
``torque_scale`` would not bound the applied torque.
"""

import gymnax
import jax
import jax.numpy as jnp

MAX_STEPS = 200
TRAIN_TORQUE_SCALE = 1.0
TEST_TORQUE_SCALE = 10.0
VAL_TORQUE_SCALE = 5.0  # the validation dynamics: stronger torque too, but not the test case


def make_reacher(test_torque_scale: float = TEST_TORQUE_SCALE):
    """``(env, train_params, test_params)``; both params run ``MAX_STEPS`` steps per episode."""
    env, params = gymnax.make("Reacher-misc")
    params = params.replace(max_steps_in_episode=MAX_STEPS, torque_scale=TRAIN_TORQUE_SCALE)
    return env, params, params.replace(torque_scale=test_torque_scale)


def fingertip_xy(obs: jax.Array) -> jax.Array:
    """Fingertip position ``[..., 2]`` from observations ``[..., 8]``."""
    return jnp.stack([obs[..., 0] + obs[..., 1], obs[..., 2] + obs[..., 3]], axis=-1)


def goal_xy(obs: jax.Array) -> jax.Array:
    return obs[..., 6:8]


def true_reward(fingertip: jax.Array, goal: jax.Array) -> jax.Array:
    """gymnax's reward ``exp(-|fingertip - goal|^2)``, evaluated at the state *after* the step."""
    return jnp.exp(-jnp.sum((fingertip - goal) ** 2, axis=-1))
