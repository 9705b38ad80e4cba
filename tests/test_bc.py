"""Behavioural cloning: learns from oracle experts (discrete and continuous) and keeps the best-validation params."""

import evil  # noqa: F401, I001  (sets the safe XLA flags before jax is imported)

import jax
import numpy as np
import pytest

from evil import oracles
from evil.baselines.bc import BCConfig, make_bc, split_demos
from evil.demos import rollout
from evil.envs import make_env
from evil.evaluate import demos_cross_entropy, episode_returns, evaluate_policy, random_act_fn
from evil.ppo import PPOConfig, init_agent, make_policy


def take(demos, start, stop):
    return jax.tree.map(lambda x: x[start:stop], demos)


@pytest.fixture(scope="module")
def grid(gridworld_oracle_demos):
    # One rollout compile for the whole module: 600 oracle trajectories, sliced by each test.
    spec = make_env("gridworld")
    return spec, gridworld_oracle_demos(spec, jax.random.PRNGKey(0), 600)


def random_return(spec, key, episodes):
    act = random_act_fn(spec.env, spec.train_params)
    return float(jax.jit(lambda k: episode_returns(spec.env, spec.train_params, act, k, episodes))(key).mean())


def test_bc_clones_gridworld_oracle(grid):
    spec, all_demos = grid
    demos, held_out = take(all_demos, 0, 400), take(all_demos, 400, 600)
    ppo_cfg = PPOConfig()
    cfg = BCConfig(epochs=60, patience=10, batch_size=128)
    agent, m = jax.jit(make_bc(cfg, ppo_cfg, spec))(jax.random.PRNGKey(2), demos)
    assert m["train_loss"].shape == m["val_loss"].shape == (cfg.epochs,)
    # Evaluated by the PPO policy code: BC agents are ordinary PPO agents.
    policy = make_policy(ppo_cfg, spec.action_dim, spec.discrete)
    out = evaluate_policy(policy, agent, spec.env, spec.train_params, jax.random.PRNGKey(3), 500, held_out)
    # Uniform is log 4 = 1.39; the oracle's own entropy (ties between shortest paths) is 0.30; BC gets ~0.59.
    assert out["cross_entropy"] < 0.6 * np.log(4), out
    rand = random_return(spec, jax.random.PRNGKey(3), 500)
    assert out["return"]["mean"] > rand + 0.5, (out, rand)


def test_early_stopping_keeps_best_validation_params(grid):
    spec, all_demos = grid
    train, val = take(all_demos, 0, 8), take(all_demos, 8, 12)
    # A tiny train set and a large step size overfit fast, so validation loss turns up and patience runs out.
    cfg, ppo_cfg = BCConfig(lr=3e-3, epochs=300, patience=15, batch_size=32, weight_decay=1e-4), PPOConfig(hidden=32)
    key = jax.random.PRNGKey(2)
    agent, m = jax.jit(make_bc(cfg, ppo_cfg, spec))(key, train, val)
    val_loss, train_loss = np.asarray(m["val_loss"]), np.asarray(m["train_loss"])
    run, best = int(m["epochs_run"]), int(m["best_epoch"])
    assert run < cfg.epochs and best == run - cfg.patience - 1, (run, best)
    assert np.all(np.isnan(val_loss[run:])) and np.all(np.isfinite(val_loss[:run]))
    assert val_loss[run - 1] > val_loss[best]  # it really got worse before stopping
    assert train_loss[run - 1] < train_loss[best]  # ... while the train loss kept falling: overfitting
    # The returned parameters are the arg-min epoch's, not the last epoch's.
    policy = make_policy(ppo_cfg, spec.action_dim, spec.discrete)
    ce = float(demos_cross_entropy(policy, agent, val))
    np.testing.assert_allclose(ce, np.nanmin(val_loss), rtol=1e-5)
    np.testing.assert_allclose(ce, float(m["best_val_loss"]), rtol=1e-5)
    # Weight decay touches the actor only: BC never trains the critic, so it stays at its initialisation.
    _, k_init, _ = jax.random.split(key, 3)
    init = init_agent(ppo_cfg, k_init, spec.obs_dim, spec.action_dim, spec.discrete)
    for a, b in zip(
        jax.tree.leaves(agent.params["params"]["critic"]), jax.tree.leaves(init.params["params"]["critic"]), strict=True
    ):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


def test_bc_gaussian_nll_clones_pointmass_controller():
    spec = make_env("pointmass")
    params = spec.train_params

    def oracle(k, obs, state):
        return oracles.pointmass_oracle_action(state, params)

    demos = jax.jit(lambda k: rollout(spec.env, params, oracle, k, 64))(jax.random.PRNGKey(0))
    cfg, ppo_cfg = BCConfig(lr=3e-3, epochs=40, patience=10, batch_size=128), PPOConfig()
    agent, m = jax.jit(make_bc(cfg, ppo_cfg, spec))(jax.random.PRNGKey(1), demos)
    val_loss = np.asarray(m["val_loss"])
    # The NLL of a deterministic controller keeps falling as the learned std shrinks.
    assert val_loss[int(m["best_epoch"])] < val_loss[0] - 2.0, val_loss
    assert np.all(np.asarray(agent.params["params"]["log_std"]) < ppo_cfg.init_log_std - 0.5)
    policy = make_policy(ppo_cfg, spec.action_dim, spec.discrete)
    out = evaluate_policy(policy, agent, spec.env, params, jax.random.PRNGKey(2), 300)
    rand = random_return(spec, jax.random.PRNGKey(2), 300)
    assert out["return"]["mean"] > rand + 1.0, (out, rand)


def test_split_demos_holds_out_whole_trajectories(grid):
    demos = take(grid[1], 0, 10)
    train, val = split_demos(jax.random.PRNGKey(1), demos, 0.2)
    assert train.num_trajectories == 8 and val.num_trajectories == 2
    rows = {tuple(np.asarray(x).ravel()) for x in np.asarray(train.obs)[:, 0]}
    assert not any(tuple(np.asarray(x).ravel()) in rows for x in np.asarray(val.obs)[:, 0])
    with pytest.raises(ValueError, match="at least 2 trajectories"):
        split_demos(jax.random.PRNGKey(1), demos.subset(1), 0.2)
