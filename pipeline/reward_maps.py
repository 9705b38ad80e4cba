"""Reward maps for the dashboard: a learned reward evaluated over agent positions, beside the true reward.

Gridworld: for fixed goal cells, the learned state-only reward r(s') of landing on each cell, per goal stage
(stage 0: both goals present; stage 1: goal 1 found), on the train and the test wall layouts. The true reward
pays 1 for entering the next goal. The app only draws these arrays.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from evil.envs import DYNAMICS, gridworld

DEFAULT_GOALS = ((0, 4), (4, 0))  # far corners, on opposite sides of the test wall


def reward_maps(spec, reward, params, goals=DEFAULT_GOALS) -> dict[str, np.ndarray]:
    size = int(np.asarray(spec.train_params.walls).shape[0])
    g1, g2 = (jnp.asarray(g, jnp.int32) for g in goals)
    cells = jnp.stack(jnp.meshgrid(jnp.arange(size), jnp.arange(size), indexing="ij"), -1).reshape(-1, 2)
    out = {"goals": np.asarray(goals, np.int32)}
    for dyn in DYNAMICS:
        params_env = spec.params(dyn)
        for stage, (goal1, goal2) in enumerate(((g1, g2), (None, g2))):
            obs = jax.vmap(lambda rc, p=params_env, a=goal1, b=goal2: gridworld.obs_from_positions(p, rc, a, b))(cells)
            action = jnp.zeros(len(cells), jnp.int32)
            values = jax.vmap(lambda o, a: reward(params, o, a, o))(obs, action)
            walls = np.asarray(params_env.walls, bool)
            out[f"{dyn}_stage{stage}"] = np.where(walls, np.nan, np.asarray(values).reshape(size, size))
            out[f"{dyn}_walls"] = walls
    true0, true1 = np.zeros((size, size)), np.zeros((size, size))
    true0[goals[0]] = 1.0
    true1[goals[1]] = 1.0
    out["true_stage0"], out["true_stage1"] = true0, true1
    return out


def reacher_reward_maps(reward, params, goal=(1.0, 1.0), resolution: int = 41) -> dict[str, np.ndarray]:
    """Reacher: the learned r(s') over the reachable workspace (fingertip positions, elbow-up inverse
    kinematics, joints at rest) for a fixed goal, beside the true reward exp(-|fingertip - goal|^2)."""
    xs = np.linspace(-2.0, 2.0, resolution, dtype=np.float32)
    gx, gy = np.meshgrid(xs, xs)  # [H, W]: y down the rows
    radius = np.hypot(gx, gy)
    reach = radius <= 2.0
    phi = np.arctan2(gy, gx)
    delta = np.arccos(np.clip(radius / 2.0, 0.0, 1.0))
    a0, a1 = phi - delta, phi + delta  # absolute link angles; fingertip = sum of the two unit links
    obs = (
        np.stack(
            [
                np.cos(a0),
                np.cos(a1),
                np.sin(a0),
                np.sin(a1),
                np.zeros_like(a0),
                np.zeros_like(a0),
                np.full_like(a0, goal[0]),
                np.full_like(a0, goal[1]),
            ],
            axis=-1,
        )
        .reshape(-1, 8)
        .astype(np.float32)
    )
    action = jnp.zeros((len(obs), 2), jnp.float32)
    learned = np.asarray(jax.vmap(lambda o, a: reward(params, o, a, o))(jnp.asarray(obs), action)).reshape(gx.shape)
    true = np.exp(-((gx - goal[0]) ** 2 + (gy - goal[1]) ** 2))
    return {
        "x": xs,
        "y": xs,
        "goal": np.asarray(goal, np.float32),
        "learned": np.where(reach, learned, np.nan),
        "true": np.where(reach, true, np.nan),
    }
