"""Offline EvIL's pieces (`evil.offline`) and its stage's checks (`pipeline.offline`)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil import offline
from evil.config import EvilConfig, InnerLoopConfig, OfflineConfig
from evil.demos import rollout
from evil.envs import make_env
from evil.envs.learned import ModelConfig, learned_spec, make_model, one_step_mse
from evil.es import make_evil
from evil.evaluate import random_act_fn
from evil.fitness import select_fitness
from evil.params import ConfigError
from evil.ppo import PPOConfig

POINTMASS = make_env("pointmass", fixed_goal=True)


def demos(n=2, key=0):
    act = random_act_fn(POINTMASS.env, POINTMASS.train_params)
    return rollout(POINTMASS.env, POINTMASS.train_params, act, jax.random.PRNGKey(key), n)


def test_the_goal_distance_reward_is_a_function_of_the_distance_alone():
    reward = offline.GoalDistanceRewardConfig(hidden=8).build(POINTMASS)
    params = reward.init(jax.random.PRNGKey(0))
    at = lambda pos, goal: reward(params, None, None, jnp.asarray([*pos, *goal], jnp.float32))
    # The same distance anywhere in the arena, in any direction: the same reward; another distance: another.
    assert np.isclose(at((0.1, 0.2), (0.4, 0.6)), at((-0.5, 0.0), (-0.5, -0.5)), atol=1e-6)
    assert not np.isclose(at((0.1, 0.2), (0.4, 0.6)), at((0.1, 0.2), (0.1, 0.25)))
    with pytest.raises(ValueError, match="needs \\[agent_x, agent_y, goal_x, goal_y\\]"):
        offline.GoalDistanceRewardConfig().build(dataclasses.replace(POINTMASS, obs_dim=3))


def test_the_joint_fitness_adds_the_evolved_models_error_on_the_demos():
    d = demos()
    model = make_model(ModelConfig(kind="mlp", hidden=8, layers=1), POINTMASS)
    decoder = model.init(jax.random.PRNGKey(1))["decoder"]
    data = {k: jnp.asarray(getattr(d, k)) for k in ("obs", "actions", "next_obs", "mask")}
    # In units of 1 it is the one-step MSE the library reports for the same decoder (an MLP: no sampling).
    np.testing.assert_allclose(
        offline.model_mse(model, decoder, data, 1.0), one_step_mse(model, decoder, d, jax.random.PRNGKey(0)), rtol=1e-5
    )
    obs, _, nxt = d.flat()
    assert np.isclose(offline.step_scale(d), np.mean((nxt - obs) ** 2))
    base = lambda policy, agent, data, genome: jnp.asarray(2.0)
    scale = offline.step_scale(d)
    fit = offline.model_mse_fitness(base, model, 3.0, scale)
    expected = 2.0 + 3.0 * offline.model_mse(model, decoder, data, scale)
    np.testing.assert_allclose(fit(None, None, data, {"dynamics": decoder}), expected, rtol=1e-6)


def test_an_evolved_model_is_a_genome_leaf_that_reaches_the_learned_env():
    """2a-2c: one generation of EvIL trains members in a population of DIFFERENT learned environments."""
    d = demos(1)
    model = make_model(ModelConfig(kind="mlp", hidden=8, layers=1), POINTMASS)
    decoder0 = model.init(jax.random.PRNGKey(0))["decoder"]
    inside = learned_spec(POINTMASS, model, decoder0, d)
    ppo = PPOConfig(num_envs=4, num_steps=20, num_minibatches=2, update_epochs=1, hidden=8)
    cfg = EvilConfig(population=4, generations=1, chunk=1, inner=InnerLoopConfig(start=1, fixed=1, max=1), ppo=ppo)
    cfg = dataclasses.replace(cfg, distill=dataclasses.replace(cfg.distill, enabled=False))
    reward = cfg.reward.build(inside)
    init_genome, to_env = offline.evolved_model_hooks(model, decoder0)
    base = select_fitness(cfg.fitness, 0.0, False)
    fitness = offline.model_mse_fitness(base, model, 1.0, offline.step_scale(d))
    evil = make_evil(
        cfg,
        inside,
        d,
        inside.train_params,
        init_genome=init_genome(reward),
        genome_to_env_params=to_env,
        fitness_fn=fitness,
        diagnostics=False,
    )
    state = evil.init(jax.random.PRNGKey(1))
    genome = evil.mean_genome(state)
    assert jax.tree.all(jax.tree.map(np.array_equal, genome["dynamics"], decoder0))
    state2, rows = evil.generation(state, jax.random.PRNGKey(2))
    moved = evil.mean_genome(state2)["dynamics"]
    assert not jax.tree.all(jax.tree.map(np.allclose, moved, decoder0))  # ES moved the model's weights
    assert np.isfinite(np.asarray(rows["fitness"])).all()
    reached = to_env(evil.mean_genome(state2), inside.train_params).decoder
    assert jax.tree.all(jax.tree.map(np.array_equal, reached, moved))


def test_the_stage_refuses_an_evolved_vae_naming_the_key():
    from evil.config import Config
    from pipeline.offline import check_config

    cfg = Config(offline=OfflineConfig(evolved=ModelConfig(kind="vae")))
    with pytest.raises(ConfigError, match="offline.evolved.kind='vae'"):
        check_config("2a", cfg)
    check_config("2d", cfg)  # a fitted model may be a VAE
