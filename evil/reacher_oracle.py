"""A near-optimal Reacher controller that knows the dynamics: the reference of a Reacher dynamics family.

gymnax Reacher-misc moves each *absolute* link angle as a double integrator, ``vel += dt * torque_scale * a`` with
``a`` in [-1, 1], and pays ``exp(-|fingertip - goal|^2)`` per step. The controller solves the two-link inverse
kinematics for the goal (clipped to the reachable disc, |goal| <= 2: an unreachable goal is best pointed at) and
drives each angle there with the time-optimal rule of a double integrator whose acceleration is bounded by
`torque_scale`: track the braking curve ``v* = -sign(e) sqrt(2 beta torque |e|)``, which arrives with zero velocity.
It reads the env params (the torque), as an oracle may; a fresh PPO agent on the true reward is no reference at a
small budget (it barely beats a random policy at low torque, so normalised returns blow up).
Kept out of evil/oracles.py for now only so that the experts stage (which depends on that file) keeps its lock;
`evil.family_judge.family_oracle` is the one place that picks an env's oracle for a family.
"""

from __future__ import annotations

import jax.numpy as jnp

BRAKING_MARGIN = 0.8  # brake at 80 % of the largest deceleration: a discrete step overshoots the exact curve
TRACK_STEPS = 2.0  # reach the braking curve's velocity in about this many steps


def _wrap(angle):
    return (angle + jnp.pi) % (2 * jnp.pi) - jnp.pi


def target_angles(goal, angles):
    """Absolute angles (two unit links) that put the fingertip on `goal` (clipped to |goal| <= 2), of the two
    elbow solutions the one nearer the current `angles`."""
    dist = jnp.clip(jnp.linalg.norm(goal), 1e-6, 2.0)
    heading = jnp.arctan2(goal[1], goal[0])
    spread = jnp.arccos(dist / 2.0)
    a = jnp.stack([heading + spread, heading - spread])
    b = jnp.stack([heading - spread, heading + spread])
    far = lambda t: jnp.abs(_wrap(t - angles)).sum()  # noqa: E731
    return jnp.where(far(a) <= far(b), a, b)


def reacher_oracle_action(state, params):
    """Action in [-1, 1]^2 for a gymnax Reacher `state` under `params` (torque_scale, dt)."""
    torque = jnp.maximum(params.torque_scale, 1e-6)
    error = _wrap(state.angles - target_angles(state.goal_xy, state.angles))
    wanted = -jnp.sign(error) * jnp.sqrt(2.0 * BRAKING_MARGIN * torque * jnp.abs(error))
    return jnp.clip((wanted - state.angle_vels) / (TRACK_STEPS * params.dt * torque), -1.0, 1.0)


def reacher_oracle_act_fn(env_params):
    return lambda key, obs, state: reacher_oracle_action(state, env_params)
