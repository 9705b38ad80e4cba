"""Distillation: from the mean itself, L1 shrinks while the reward on demo states stays close to the mean's."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from evil.demos import rollout
from evil.distill import demo_features, distill, relative_error
from evil.envs import make_env
from evil.evaluate import random_act_fn
from evil.fitness import l1_norm
from evil.rewards import make_learned_reward


@functools.cache
def _random_walks(episodes):
    spec = make_env("gridworld")
    act = random_act_fn(spec.env, spec.train_params)
    # The distillation only needs states; random-walk episodes stand in for the expert's (masked, padded).
    return spec, jax.jit(lambda k: rollout(spec.env, spec.train_params, act, k, episodes))(jax.random.PRNGKey(0))


def _gridworld_states(state_action=False, episodes=8):
    spec, demos = _random_walks(episodes)
    reward = make_learned_reward(spec.obs_dim, spec.action_dim, spec.discrete, state_action=state_action)
    return reward, demos


def test_demo_features_cover_obs_and_next_obs_under_the_mask():
    reward, demos = _gridworld_states()
    feats, w = demo_features(reward, demos)
    n, t = demos.mask.shape
    assert feats.shape == (2 * n * t, reward.input_dim) and w.shape == (2 * n * t,)
    assert float(w.sum()) == 2 * float(demos.mask.sum())
    sa_reward, _ = _gridworld_states(state_action=True)
    feats, w = demo_features(sa_reward, demos)
    assert feats.shape == (n * t, sa_reward.input_dim) and float(w.sum()) == float(demos.mask.sum())


def test_distill_shrinks_l1_and_keeps_demo_values_close():
    reward, demos = _gridworld_states()
    feats, w = demo_features(reward, demos)
    mean = reward.init(jax.random.PRNGKey(1))
    # The default DistillConfig (100 Adam steps, lr 1e-3, l1 1e-4), jitted as EvIL runs it.
    run = jax.jit(lambda target, init: distill(reward, target, init, feats, 100, 1e-3, 1e-4, weights=w))
    params, info = run(mean, mean)
    info = jax.device_get(info)
    assert float(info["mse_before"]) == 0.0  # initialised at the mean itself
    np.testing.assert_allclose(float(info["l1_before"]), float(l1_norm(mean)), rtol=1e-6)
    np.testing.assert_allclose(float(info["l1_after"]), float(l1_norm(params)), rtol=1e-6)
    assert info["l1_after"] < 0.7 * info["l1_before"], info
    rel = relative_error(reward, params, mean, feats, w)
    assert rel < 0.1, rel
    assert float(info["mse"]) < 0.01 * float(np.var(np.asarray(reward.values(mean, feats))[np.asarray(w) > 0]))


def test_padded_rows_are_ignored_and_zero_steps_is_identity():
    reward, demos = _gridworld_states()
    feats, w = demo_features(reward, demos)
    mean = reward.init(jax.random.PRNGKey(2))
    run = jax.jit(lambda x, w: distill(reward, mean, mean, x, 10, 1e-3, 1e-4, weights=w)[0])
    keep = np.asarray(w) > 0
    a = run(feats[keep], jnp.ones(int(keep.sum())))
    noisy = jnp.where(jnp.asarray(keep)[:, None], feats, 50.0)  # garbage in the padding rows
    b = run(noisy, w)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-4, atol=1e-6)
    same, info = jax.jit(lambda m: distill(reward, m, m, feats, 0, 1e-3, 1e-4, weights=w))(mean)
    for x, y in zip(jax.tree.leaves(same), jax.tree.leaves(mean), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert float(info["l1_after"]) == float(info["l1_before"])


def _unused_input_weight_run(optimizer, steps, lr, l1, w0=0.5):
    """A linear reward of 3 inputs whose first input is 0 on every state: its weight (set to w0) has no MSE
    gradient. -> that weight after `steps` distillation steps (float32)."""
    reward = make_learned_reward(3, 2, True, layers=0)
    states = jnp.asarray(np.random.default_rng(0).normal(size=(40, 3)), jnp.float32).at[:, 0].set(0.0)
    params = reward.init(jax.random.PRNGKey(0))
    kernel = params["params"]["MLP_0"]["Dense_0"]["kernel"]
    params["params"]["MLP_0"]["Dense_0"]["kernel"] = kernel.at[0, 0].set(w0)
    run = jax.jit(lambda p: distill(reward, p, p, states, steps, lr, l1, optimizer=optimizer)[0])
    return np.float32(run(params)["params"]["MLP_0"]["Dense_0"]["kernel"][0, 0])


def test_sgd_shrinks_an_unneeded_weight_by_lr_times_l1_per_step_and_adam_by_about_lr():
    lr, l1 = 0.01, 1e-3
    for steps in (1, 5):
        # Plain (sub)gradient steps: d|w|/dw = sign(w), so each step takes exactly lr * l1 off (in float32).
        expected = np.float32(0.5)
        for _ in range(steps):
            expected = np.float32(expected - np.float32(np.float32(lr) * np.float32(l1)))
        assert _unused_input_weight_run("sgd", steps, lr, l1) == expected
        # Adam normalises the step: about lr per step whatever l1 is (here 10 000 times lr * l1).
        np.testing.assert_allclose(0.5 - _unused_input_weight_run("adam", steps, lr, l1), steps * lr, rtol=1e-3)
    np.testing.assert_allclose(0.5 - _unused_input_weight_run("adam", 5, lr, 1e-1), 5 * lr, rtol=1e-3)
    np.testing.assert_allclose(0.5 - _unused_input_weight_run("sgd", 5, lr, 1e-1), 5 * lr * 1e-1, rtol=1e-4)


def test_unknown_distillation_optimizer_is_named():
    reward, demos = _gridworld_states()
    feats, w = demo_features(reward, demos)
    mean = reward.init(jax.random.PRNGKey(2))
    with pytest.raises(ValueError, match="distillation optimizer 'rmsprop'.*adam"):
        distill(reward, mean, mean, feats, 1, 1e-3, 1e-4, weights=w, optimizer="rmsprop")
