"""Evolved potential-based shaping (`evil.shaping`): r' = r + γΦ(s') − Φ(s), judged by how fast r is learned."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.demos import rollout
from evil.envs import make_env
from evil.envs.pointmass import PointMass
from evil.evaluate import random_act_fn
from evil.ppo import PPOConfig
from evil.schema import ConfigError, validate
from evil.shaping import PotentialNet, ShapedReward, ShapingConfig, ShapingSearch, learning_curve, make_shaped, steps_to

POINTMASS = make_env("pointmass", fixed_goal=True)
PPO = PPOConfig(num_envs=4, num_steps=20, num_minibatches=2, update_epochs=1, hidden=8, gamma=0.95, init_log_std=-0.5)


def near_goal(params, obs, action, next_obs):
    """A stand-in for a recovered reward: 1 while the agent is within 0.25 of the goal."""
    return (jnp.linalg.norm(obs[:2] - obs[2:]) < 0.25).astype(jnp.float32)


class Scrambled(PointMass):
    """Pointmass with its true reward replaced by noise: what a shaping fitness reads must not change."""

    def step_env(self, key, state, action, params):
        obs, state, reward, term, info = super().step_env(key, state, action, params)
        return obs, state, 100.0 * jax.random.normal(jax.random.fold_in(key, 7)), term, info


def trajectory(n=12):
    traj = rollout(
        POINTMASS.env,
        POINTMASS.train_params,
        random_act_fn(POINTMASS.env, POINTMASS.train_params),
        jax.random.PRNGKey(0),
        1,
        n,
    )
    return traj.obs[0], traj.actions[0], traj.next_obs[0]


def test_a_fresh_potential_is_no_shaping_and_any_potential_telescopes():
    cfg = ShapingConfig(hidden=8)
    shaped = make_shaped(near_goal, cfg, PPO)
    phi0 = shaped.potential.init(jax.random.PRNGKey(1), jnp.zeros(4))
    obs, act, nxt = trajectory()
    r = jax.vmap(near_goal, in_axes=(None, 0, 0, 0))(None, obs, act, nxt)
    r0 = jax.vmap(shaped, in_axes=(None, 0, 0, 0))((None, phi0), obs, act, nxt)
    np.testing.assert_array_equal(r0, r)  # the zero output layer: generation 0's mean is the unshaped reward
    # Any Φ: the discounted shaped return is the discounted return + γ^T Φ(s_T) − Φ(s_0) (Ng et al.'s argument).
    phi = jax.tree.map(lambda x: x + jax.random.normal(jax.random.PRNGKey(2), x.shape), phi0)
    shaped_r = jax.vmap(shaped, in_axes=(None, 0, 0, 0))((None, phi), obs, act, nxt)
    discount = PPO.gamma ** jnp.arange(len(r))
    potential = lambda s: shaped.potential.apply(phi, s)
    # Only within a stretch the agent moves continuously (a goal re-draw breaks s'_t = s_{t+1}).
    assert np.allclose(nxt[:-1], obs[1:])
    expected = jnp.sum(discount * r) + PPO.gamma ** len(r) * potential(nxt[-1]) - potential(obs[0])
    np.testing.assert_allclose(jnp.sum(discount * shaped_r), expected, rtol=1e-5, atol=1e-5)
    assert not np.allclose(shaped_r, r)


def test_the_learning_curve_never_reads_the_true_reward():
    scrambled = dataclasses.replace(POINTMASS, env=Scrambled())
    shaped = make_shaped(near_goal, ShapingConfig(hidden=8), PPO)
    phi = shaped.potential.init(jax.random.PRNGKey(1), jnp.zeros(4))
    demos = rollout(
        POINTMASS.env,
        POINTMASS.train_params,
        random_act_fn(POINTMASS.env, POINTMASS.train_params),
        jax.random.PRNGKey(3),
        4,
    )

    def curve(spec):
        run = jax.jit(lambda k: learning_curve(shaped, PPO, spec, spec.train_params, None, phi, k, 6, 2, demos, 8))
        scores, steps = run(jax.random.PRNGKey(4))
        return {k: np.asarray(v) for k, v in scores.items()}, np.asarray(steps)

    (plain, steps), (noise, _) = curve(POINTMASS), curve(scrambled)
    # Trained on r', scored by r or on the demos: nothing the fitness reads depends on the env's reward.
    for measure in ("reward", "cross_entropy"):
        assert plain[measure].shape == (3,)
        np.testing.assert_array_equal(plain[measure], noise[measure])
    # The reporting measure does read it: the comparison above could fail.
    assert not np.array_equal(plain["true_return"], noise["true_return"])
    assert list(steps) == [2 * 80, 4 * 80, 6 * 80]


def test_a_generation_scores_every_member_from_one_key_and_starts_at_no_shaping():
    cfg = ShapingConfig(population=4, num_updates=4, every=2, episodes=4, hidden=8, measure="cross_entropy")
    demos = rollout(
        POINTMASS.env,
        POINTMASS.train_params,
        random_act_fn(POINTMASS.env, POINTMASS.train_params),
        jax.random.PRNGKey(3),
        4,
    )
    search = ShapingSearch(cfg, PPO, POINTMASS, POINTMASS.train_params, near_goal, None, demos)
    state = search.init(jax.random.PRNGKey(0))
    obs, act, nxt = trajectory()
    unshaped = jax.vmap(near_goal, in_axes=(None, 0, 0, 0))(None, obs, act, nxt)
    at_mean = jax.vmap(search.shaped, in_axes=(None, 0, 0, 0))((None, search.mean_phi(state)), obs, act, nxt)
    np.testing.assert_array_equal(at_mean, unshaped)
    state2, row = search.generation(state, jax.random.PRNGKey(5))
    assert row["fitness"].shape == (4,) and np.isfinite(row["fitness"]).all()
    assert int(state2.generation) == 1 and row["mean_curve"].shape == (2,)
    assert not np.allclose(
        search.mean_phi(state2)["params"]["Dense_0"]["kernel"], search.phi0["params"]["Dense_0"]["kernel"]
    )


def test_the_true_reward_is_refused_as_a_fitness():
    with pytest.raises(ValueError, match="must not read the true reward"):
        ShapingSearch(ShapingConfig(measure="true_return"), PPO, POINTMASS, POINTMASS.train_params, near_goal)
    with pytest.raises(ConfigError, match="key 'measure'.*'reward', 'cross_entropy'.*'true_return'"):
        validate(ShapingConfig, ShapingConfig(measure="true_return"), "params.yaml")
    with pytest.raises(ValueError, match="needs the expert's demos"):
        ShapingSearch(ShapingConfig(measure="cross_entropy"), PPO, POINTMASS, POINTMASS.train_params, near_goal)
    with pytest.raises(ValueError, match="shorter than one scoring interval"):
        shaped = ShapedReward(near_goal, PotentialNet(4, 1), 0.9)
        learning_curve(shaped, PPO, POINTMASS, POINTMASS.train_params, None, {}, None, 1, 2)


def test_steps_to_a_threshold():
    steps = jnp.asarray([100, 200, 300])
    assert float(steps_to(jnp.asarray([0.1, 0.95, 0.99]), steps, 0.9)) == 200
    assert np.isnan(float(steps_to(jnp.asarray([0.1, 0.5, 0.8]), steps, 0.9)))
