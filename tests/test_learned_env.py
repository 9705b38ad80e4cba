"""The learned environment (`evil.envs.learned`): a transition model as a gymnax env whose weights are its params."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.demos import policy_act_fn, rollout
from evil.envs import make_env
from evil.envs.learned import (
    LearnedEnv,
    ModelConfig,
    fit_model,
    learned_spec,
    make_model,
    one_step_mse,
    training_rows,
    with_decoder,
)
from evil.envs.pointmass import PointMass
from evil.evaluate import random_act_fn
from evil.ppo import PPOConfig, make_policy, make_train
from evil.schema import ConfigError, validate

POINTMASS = make_env("pointmass")


def uniform_actions(key, obs, state):
    return jax.random.uniform(key, (2,), minval=-1.0, maxval=1.0)


@pytest.fixture(scope="module")
def covering():
    """Random-action rollouts of the true Pointmass (every direction of motion seen): a fit set and a held-out set."""
    fit = rollout(POINTMASS.env, POINTMASS.train_params, uniform_actions, jax.random.PRNGKey(0), 50)
    held = rollout(POINTMASS.env, POINTMASS.train_params, uniform_actions, jax.random.PRNGKey(1), 50)
    return fit, held


def steps_without_a_redraw(demos):
    """Held-out (obs, action, next_obs) minus the steps that reach the goal (the agent is then re-drawn at random:
    no model can predict where), as a demo set of one step per trajectory."""
    obs, act, nxt = demos.flat()
    reached = np.asarray(demos.rewards).reshape(-1)[np.asarray(demos.mask).reshape(-1)] > 0
    keep = ~reached
    return dataclasses.replace(
        demos,
        obs=obs[keep][:, None],
        actions=act[keep][:, None],
        next_obs=nxt[keep][:, None],
        rewards=np.zeros((keep.sum(), 1), np.float32),
        mask=np.ones((keep.sum(), 1), bool),
    )


@pytest.mark.parametrize("kind", ["vae", "mlp"])
def test_a_model_fit_on_covering_data_predicts_held_out_steps(covering, kind):
    fit, held = covering
    model = make_model(ModelConfig(kind=kind), POINTMASS)
    params, history = fit_model(model, fit, jax.random.PRNGKey(2))
    assert history["loss"][-1] < history["loss"][0]  # (the goal re-draws keep the MSE itself from falling far)
    plain = steps_without_a_redraw(held)
    mse = one_step_mse(model, params["decoder"], plain, jax.random.PRNGKey(3))
    obs, _, nxt = plain.flat()
    standing_still = float(np.mean((obs - nxt) ** 2))  # the references: predict no motion at all, an untrained model
    untrained = one_step_mse(model, model.init(jax.random.PRNGKey(2))["decoder"], plain, jax.random.PRNGKey(3))
    assert mse < 0.1 * standing_still and mse < 0.1 * untrained, (mse, standing_still, untrained)
    assert mse < 1e-3  # the stated bound (a step moves up to 0.1 per axis: an error of 0.03 per axis)


def test_the_vae_decodes_starts_at_the_demos_first_observation():
    """Fit on one trajectory, as offline EvIL is: its one start is what the prior decodes to."""
    demos = rollout(POINTMASS.env, POINTMASS.train_params, uniform_actions, jax.random.PRNGKey(4), 1)
    model = make_model(ModelConfig(kind="vae"), POINTMASS)
    params, history = fit_model(model, demos, jax.random.PRNGKey(5))
    starts = jax.vmap(model.start, in_axes=(None, 0))(params["decoder"], jax.random.split(jax.random.PRNGKey(6), 64))
    error = np.linalg.norm(np.asarray(starts) - np.asarray(demos.obs[0, 0]), axis=-1)
    assert error.mean() < 0.05, error.mean()
    assert np.isfinite(history["kl"]).all() and history["kl"][-1] >= 0.0


def test_the_learned_env_steps_in_its_box_with_no_reward_and_ends_at_its_horizon():
    model = make_model(ModelConfig(kind="vae"), POINTMASS)
    decoder = model.init(jax.random.PRNGKey(0))["decoder"]
    # A decoder that pushes every observation far out: predictions must be clipped to the box.
    decoder = jax.tree.map(lambda x: x + 5.0, decoder)
    demos = rollout(POINTMASS.env, POINTMASS.train_params, uniform_actions, jax.random.PRNGKey(2), 1)
    spec = learned_spec(POINTMASS, model, decoder, demos, max_steps=7)
    assert (spec.name, spec.obs_dim, spec.action_dim, spec.discrete) == ("pointmass", 4, 2, False)
    params = spec.params("train")
    env = spec.env
    obs, state = env.reset(jax.random.PRNGKey(1), params)
    dones, rewards = [], []
    for t in range(9):
        obs, state, reward, term, trunc, _ = env.step(jax.random.PRNGKey(10 + t), state, jnp.ones(2), params)
        assert np.all(np.abs(np.asarray(obs)) <= 1.0)
        dones.append(bool(term | trunc))
        rewards.append(float(reward))
    assert dones == [False] * 6 + [True] + [False] * 2  # truncated after max_steps, then a fresh episode
    assert rewards == [0.0] * 9  # the true reward is never visible inside a learned environment
    assert env == LearnedEnv(model) and hash(env) == hash(LearnedEnv(model))
    assert env != LearnedEnv(make_model(ModelConfig(kind="mlp"), POINTMASS))


def test_training_rows_keep_a_seeded_fraction_of_transitions_and_every_start(covering):
    fit, _ = covering
    model = make_model(ModelConfig(kind="vae"), POINTMASS)
    assert training_rows(make_model(ModelConfig(kind="mlp"), POINTMASS), fit)["target"].shape[0] == len(fit.flat()[0])
    n = fit.flat()[0].shape[0]
    whole = training_rows(model, fit)
    assert whole["target"].shape[0] == n + fit.num_trajectories
    a = training_rows(model, fit, jax.random.PRNGKey(0), 0.2)
    b = training_rows(model, fit, jax.random.PRNGKey(0), 0.2)
    c = training_rows(model, fit, jax.random.PRNGKey(1), 0.2)
    assert a["target"].shape[0] == int(np.ceil(0.2 * n)) + fit.num_trajectories
    np.testing.assert_array_equal(a["target"], b["target"])
    assert not np.array_equal(a["target"], c["target"])
    # Every trajectory's start is kept, flagged as a start.
    np.testing.assert_array_equal(a["target"][-fit.num_trajectories :], np.asarray(fit.obs[:, 0]))
    assert np.all(np.asarray(a["cond"][-fit.num_trajectories :, -1]) == 1.0)
    with pytest.raises(ValueError, match="fraction must lie in"):
        training_rows(model, fit, jax.random.PRNGKey(0), 0.0)
    with pytest.raises(ValueError, match="observations of size 4, the model 3"):
        training_rows(dataclasses.replace(model, obs_dim=3), fit)


def test_a_population_of_models_trains_in_one_vmapped_ppo_call_and_the_policy_works_in_the_true_env(covering):
    """Env params are traced: two decoders (a fitted one, a random one) in one compiled call; the agent trained in
    the fitted model on a distance reward reaches goals in the TRUE Pointmass, far more often than a random policy
    and than the agent trained in the random model (the references, same keys)."""
    fit, _ = covering
    model = make_model(ModelConfig(kind="mlp"), POINTMASS)
    fitted = fit_model(model, fit, jax.random.PRNGKey(7))[0]["decoder"]
    untrained = model.init(jax.random.PRNGKey(8))["decoder"]
    spec = learned_spec(POINTMASS, model, fitted, fit)
    stacked = jax.tree.map(lambda *x: jnp.stack(x), spec.train_params, with_decoder(spec.train_params, untrained))

    def closer(params, obs, action, next_obs):  # a known reward: the negative distance to the goal after the step
        return -jnp.linalg.norm(next_obs[:2] - next_obs[2:])

    ppo = PPOConfig(num_envs=16, num_steps=20, lr=3e-3, anneal_lr=True, gamma=0.95, ent_coef=0.0, init_log_std=-0.5)
    train = make_train(ppo, spec.env, closer, max_updates=100)
    traces = []

    def one(env_params):
        traces.append(1)
        return train(jax.random.PRNGKey(9), None, env_params, 100)[0].agent

    agents = jax.jit(jax.vmap(one))(stacked)
    assert len(traces) == 1
    np.testing.assert_array_equal(spec.train_params.starts, np.asarray(fit.obs[:, 0]))  # the MLP env's starts
    policy = make_policy(ppo, 2, False)

    def true_return(act_fn):
        traj = rollout(POINTMASS.env, POINTMASS.train_params, act_fn, jax.random.PRNGKey(11), 64)
        return float((traj.rewards * traj.mask).sum(axis=1).mean())

    in_fitted = true_return(policy_act_fn(policy, jax.tree.map(lambda x: x[0], agents)))
    in_random = true_return(policy_act_fn(policy, jax.tree.map(lambda x: x[1], agents)))
    random_policy = true_return(random_act_fn(POINTMASS.env, POINTMASS.train_params))
    assert in_fitted > random_policy + 1.0 and in_fitted > in_random + 1.0, (in_fitted, in_random, random_policy)


def test_a_discrete_model_one_hot_encodes_its_actions():
    grid = make_env("gridworld")
    model = make_model(ModelConfig(kind="mlp"), grid)
    assert model.discrete and model.cond_dim == grid.obs_dim + 4 + 1
    cond = model.condition(jnp.zeros(grid.obs_dim), jnp.asarray(2), jnp.asarray(0.0))
    np.testing.assert_array_equal(np.asarray(cond[grid.obs_dim : grid.obs_dim + 4]), [0, 0, 1, 0])
    demos = rollout(grid.env, grid.train_params, random_act_fn(grid.env, grid.train_params), jax.random.PRNGKey(3), 2)
    spec = learned_spec(grid, model, model.init(jax.random.PRNGKey(0))["decoder"], demos)
    obs, state = spec.env.reset(jax.random.PRNGKey(1), spec.train_params)
    obs2, *_ = spec.env.step(jax.random.PRNGKey(2), state, 3, spec.train_params)
    assert obs2.shape == (grid.obs_dim,) and spec.env.action_space().n == 4


def test_a_bad_model_config_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match="key 'kind'.*'vae', 'mlp'.*'gru'"):
        validate(ModelConfig, ModelConfig(kind="gru"), "params.yaml")
    with pytest.raises(ConfigError, match="key 'fraction'"):
        validate(ModelConfig, ModelConfig(fraction=1.5), "params.yaml")


class Untouchable(PointMass):
    """A Pointmass whose dynamics raise: what runs inside a learned environment must never call them."""

    def step_env(self, *args, **kwargs):
        raise AssertionError("the true environment's step was called")

    def reset_env(self, *args, **kwargs):
        raise AssertionError("the true environment's reset was called")


def test_the_learned_env_meets_the_env_contract_and_never_touches_the_true_one(covering):
    fit, _ = covering
    model = make_model(ModelConfig(kind="vae"), POINTMASS)
    decoders = [model.init(jax.random.PRNGKey(k))["decoder"] for k in range(3)]
    spec = learned_spec(dataclasses.replace(POINTMASS, env=Untouchable()), model, decoders[0], fit)
    env, params = spec.env, spec.train_params
    obs, state = jax.jit(env.reset)(jax.random.PRNGKey(0), params)
    step = jax.jit(env.step)
    obs2, state2, reward, term, trunc, info = step(jax.random.PRNGKey(1), state, jnp.zeros(2), params)
    assert obs.shape == obs2.shape == (4,) and obs.dtype == jnp.float32 and info["final_observation"].shape == (4,)
    assert env.observation_space(params).contains(obs2) and env.action_space(params).shape == (2,)
    # vmap over EnvParams: three models, one call, three different next observations from one state.
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *[with_decoder(params, d) for d in decoders])
    many = jax.vmap(lambda p: env.step(jax.random.PRNGKey(1), state, jnp.ones(2), p)[0])(stacked)
    assert many.shape == (3, 4) and len({tuple(np.round(np.asarray(m), 6)) for m in many}) == 3
    # PPO and rollouts inside it run with a true env whose step and reset raise.
    ppo = PPOConfig(num_envs=4, num_steps=20, num_minibatches=2, update_epochs=1, hidden=8)
    train = make_train(ppo, env, lambda p, o, a, n: -jnp.linalg.norm(n[:2] - n[2:]), max_updates=2)
    agent = jax.jit(lambda k: train(k, None, params, 2)[0].agent)(jax.random.PRNGKey(2))
    traj = rollout(env, params, policy_act_fn(make_policy(ppo, 2, False), agent), jax.random.PRNGKey(3), 2)
    assert traj.obs.shape == (2, 20, 4)
